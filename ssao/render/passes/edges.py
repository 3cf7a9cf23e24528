"""Sobel edge detection over the eye depth: the mask of pixels that get the per-sample blur."""
from __future__ import annotations

from .common import draw_fullscreen, fullscreen_spec

SPEC = fullscreen_spec("edges.frag")


def run(lib, fbo, depth, edge_threshold: float) -> None:
    draw_fullscreen(lib, SPEC, fbo, {"u_depth": depth}, {"u_edge_threshold": float(edge_threshold)})
