"""Separable cross bilateral blur: one program, run X then Y with a direction uniform. Under
MSAA, edge pixels are blurred per sample (against each sample's depth) and averaged."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(blur, samples: int = 1):
    return fullscreen_spec("blur.frag", KERNEL_RADIUS=blur.radius, MSAA_SAMPLES=samples)


def run(lib, fbo, ao_tex, depth, blur, direction, ao_scale, depth_ms=None, edges=None) -> None:
    textures = {"u_ao": ao_tex, "u_depth": depth}
    samples = 1
    if depth_ms is not None and edges is not None:
        textures.update({"u_depth_ms": depth_ms, "u_edges": edges})
        samples = depth_ms.samples
    draw_fullscreen(lib, spec(blur, samples), fbo, textures,
                    {**constants.blur_uniforms(blur), "u_direction": direction,
                     "u_ao_shift": int(ao_scale).bit_length() - 1})
