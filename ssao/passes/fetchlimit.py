"""Fetch-limit kernel (glsl/fetchlimit.frag): the HBAO pass's texel reads with trivial
arithmetic, the floor that `ssao bench` measures the AO pass against."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(ao, hbao, use_normals=True, ortho=False):
    return fullscreen_spec("fetchlimit.frag", **constants.hbao_defines(ao, hbao, use_normals, ortho))


def run(lib, fbo, depth, normal, jitter, ao, hbao, radius, camera, full_size, use_normals=True) -> None:
    """Draw the kernel into `fbo` (AO resolution) with the HBAO pass's inputs."""
    w, h = full_size
    draw_fullscreen(lib, spec(ao, hbao, use_normals, camera.is_ortho), fbo,
                    {"u_depth": depth, "u_normal": normal, "u_jitter": jitter},
                    constants.pattern_uniforms(ao, radius, camera, w, h))
