"""Horizon-based AO pass (low / normal / high quality)."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(ao, hbao, use_normals=True, ortho=False):
    return fullscreen_spec("hbao.frag", **constants.hbao_defines(ao, hbao, use_normals, ortho))


def run(lib, fbo, depth, normal, jitter, ao, hbao, radius, camera, full_size, use_normals=True) -> None:
    w, h = full_size
    draw_fullscreen(lib, spec(ao, hbao, use_normals, camera.is_ortho), fbo,
                    {"u_depth": depth, "u_normal": normal, "u_jitter": jitter},
                    constants.hbao_uniforms(ao, hbao, radius, camera, w, h))
