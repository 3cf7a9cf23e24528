"""Composite: colour x AO, with depth-aware upsampling of a half-res AO (per sample at MSAA
edge pixels; with --blur-mode detail, by the detail weights of glsl/common/detail_weight.glsl)."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(upsample: bool, samples: int = 1, detail: bool = False, normal_weight: bool = True):
    return fullscreen_spec("composite.frag", UPSAMPLE=int(upsample), MSAA_SAMPLES=samples, DETAIL=int(detail),
                           DETAIL_NORMAL_WEIGHT=int(detail and normal_weight))


def run(lib, fbo, color, ao_tex, depth, ao_scale, use_ao, blur, depth_ms=None, edges=None, *,
        normal=None, normal_ms=None, camera=None, background=(0.0, 0.0, 0.0)) -> None:
    """`background`: linear RGB added where the colour's coverage (its alpha) is short of 1."""
    upsample = use_ao and ao_scale > 1
    detail = upsample and blur.mode == "detail"
    textures = {"u_color": color, "u_ao": ao_tex, "u_depth": depth}
    uniforms = {"u_use_ao": 1.0 if use_ao else 0.0, "u_sharpness": float(blur.depth_sharpness),
                "u_background": tuple(float(c) for c in background)}
    samples = 1
    per_sample = upsample and depth_ms is not None and edges is not None
    if per_sample:
        textures.update({"u_depth_ms": depth_ms, "u_edges": edges})
        samples = depth_ms.samples
    if detail:
        textures["u_normal"] = normal
        if per_sample:
            textures["u_normal_ms"] = normal_ms
        uniforms.update({**constants.view_uniforms(camera, *depth.size), **constants.detail_uniforms(blur)})
    draw_fullscreen(lib, spec(upsample, samples, detail, blur.normal_power > 0), fbo, textures, uniforms)
