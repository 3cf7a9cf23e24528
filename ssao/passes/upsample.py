"""Upsample: a half-res AO to a full-size (AO, depth) texture, depth-aware; used by the AO
stage for callers that need full-size AO (the frame pipeline upsamples in the composite)."""
from __future__ import annotations

from .common import draw_fullscreen, fullscreen_spec

SPEC = fullscreen_spec("upsample.frag")


def run(lib, fbo, ao_tex, depth, sharpness: float) -> None:
    draw_fullscreen(lib, SPEC, fbo, {"u_ao": ao_tex, "u_depth": depth}, {"u_sharpness": float(sharpness)})
