"""Composite: colour x AO, with depth-aware upsampling of a half-res AO (per sample at MSAA
edge pixels)."""
from __future__ import annotations

from .common import draw_fullscreen, fullscreen_spec


def spec(upsample: bool, samples: int = 1):
    return fullscreen_spec("composite.frag", UPSAMPLE=int(upsample), MSAA_SAMPLES=samples)


def run(lib, fbo, color, ao_tex, depth, ao_scale, use_ao, sharpness, depth_ms=None, edges=None) -> None:
    upsample = use_ao and ao_scale > 1
    textures = {"u_color": color, "u_ao": ao_tex, "u_depth": depth}
    samples = 1
    if upsample and depth_ms is not None and edges is not None:
        textures.update({"u_depth_ms": depth_ms, "u_edges": edges})
        samples = depth_ms.samples
    draw_fullscreen(lib, spec(upsample, samples), fbo, textures,
                    {"u_use_ao": 1.0 if use_ao else 0.0, "u_sharpness": float(sharpness)})
