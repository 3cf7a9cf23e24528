"""Horizon-based AO pass (low / normal / high quality)."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(ao, hbao, use_normals=True, ortho=False, fragment="hbao.frag", extra=None):
    return fullscreen_spec(fragment, **constants.hbao_defines(ao, hbao, use_normals, ortho), **(extra or {}))


def draw_pattern_pass(fragment, uniforms, lib, fbo, depth, normal, jitter, ao, hbao, camera, use_normals,
                      extra=None, textures=None) -> None:
    """A pass over the HBAO sampling pattern (hbao.frag, or the bench's fetchlimit.frag);
    `extra`: more defines (the bitmask's DEPTH_GRID, DUAL_LAYER), `textures` more inputs."""
    draw_fullscreen(lib, spec(ao, hbao, use_normals, camera.is_ortho, fragment, extra), fbo,
                    {"u_depth": depth, "u_normal": normal, "u_jitter": jitter, **(textures or {})}, uniforms)


def run(lib, fbo, depth, normal, jitter, ao, hbao, radius, camera, full_size, use_normals=True,
        carry_normals=False) -> None:
    """Draw into `fbo` (AO resolution). `carry_normals` (with `use_normals`): `fbo`'s RGBA32F
    target also gets each pixel's 8-bit normal texel, packed, for the detail blur."""
    w, h = full_size
    draw_pattern_pass("hbao.frag", constants.hbao_uniforms(ao, hbao, radius, camera, w, h),
                      lib, fbo, depth, normal, jitter, ao, hbao, camera, use_normals,
                      {"CARRY_NORMALS": 1} if carry_normals and use_normals else None)
