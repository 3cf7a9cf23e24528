"""Fetch-limit kernel (glsl/fetchlimit.frag): the HBAO pass's texel reads with trivial
arithmetic, the floor that `ssao bench` measures the AO pass against."""
from __future__ import annotations

from .. import constants
from .hbao import draw_pattern_pass


def run(lib, fbo, depth, normal, jitter, ao, hbao, radius, camera, full_size, use_normals=True) -> None:
    """Draw the kernel into `fbo` (AO resolution) with the HBAO pass's inputs."""
    w, h = full_size
    draw_pattern_pass("fetchlimit.frag", constants.pattern_uniforms(ao, radius, camera, w, h),
                      lib, fbo, depth, normal, jitter, ao, hbao, camera, use_normals)
