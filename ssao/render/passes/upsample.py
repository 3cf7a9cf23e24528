"""Upsample: a half-res AO to a full-size (AO, depth) texture, depth-aware; used by the AO
stage for callers that need full-size AO (the frame pipeline upsamples in the composite)."""
from __future__ import annotations

from .. import constants
from .blur import pow2_define
from .common import draw_fullscreen, fullscreen_spec


def spec(detail: bool = False, detail_normals: bool = True, normal_weight: bool = True, ortho: bool = False,
         pow2: dict | None = None):
    return fullscreen_spec("upsample.frag", DETAIL=int(detail), DETAIL_NORMALS=int(detail and detail_normals),
                           DETAIL_NORMAL_WEIGHT=int(detail and detail_normals and normal_weight),
                           DETAIL_ORTHO=int(detail and ortho), **(pow2 or {}))


SPEC = spec()


def run(lib, fbo, ao_tex, depth, blur, normal=None, camera=None) -> None:
    """`blur`: the BlurSettings (sharpness and mode). The detail mode needs `camera` and
    reads `normal` (None: the plane from the depth alone)."""
    textures = {"u_ao": ao_tex, "u_depth": depth}
    uniforms = {"u_sharpness": float(blur.depth_sharpness)}
    detail = blur.mode == "detail"
    if detail:
        if normal is not None:
            textures["u_normal"] = normal
        uniforms.update({**constants.view_uniforms(camera, *depth.size), **constants.detail_uniforms(blur)})
    draw_fullscreen(lib, spec(detail, normal is not None, blur.normal_power > 0, detail and camera.is_ortho,
                              pow2_define(blur, detail)), fbo, textures, uniforms)
