"""Normals from depth (RGBA32F, GL eye space) for the engines that need normals when the
caller has none: the Python API's depth-only input."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec():
    return fullscreen_spec("normals.frag")


def run(lib, fbo, depth, camera, full_size) -> None:
    w, h = full_size
    draw_fullscreen(lib, spec(), fbo, {"u_depth": depth}, constants.view_uniforms(camera, w, h))
