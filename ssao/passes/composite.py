"""Composite: colour x AO, with depth-aware upsampling of an unblurred half-res AO."""
from __future__ import annotations

from .common import draw_fullscreen, fullscreen_spec

SPEC = fullscreen_spec("composite.frag")


def run(lib, fbo, color, ao_tex, depth, ao_scale, use_ao) -> None:
    draw_fullscreen(lib, SPEC, fbo, {"u_color": color, "u_ao": ao_tex, "u_depth": depth},
                    {"u_ao_scale": ao_scale, "u_use_ao": 1.0 if use_ao else 0.0})
