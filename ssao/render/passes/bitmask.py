"""Visibility-bitmask AO pass (Therrien, Levesque & Gilet 2023): 32 sectors a slice. With the
adaptive thickness, `depth` is the thickness prepass's (passes/thickness.py)."""
from __future__ import annotations

from .. import constants
from .common import draw_slice_pass, fullscreen_spec


def spec(ao, gtao, ortho=False, bent_normals=False, dual_layer=False, gbuffer_grid=False, carry_normals=False):
    return fullscreen_spec("bitmask.frag", **constants.bitmask_defines(ao, gtao, ortho, bent_normals, dual_layer),
                           **({"GBUFFER_GRID": 1} if gbuffer_grid else {}),
                           **({"CARRY_NORMALS": 1} if carry_normals else {}))


def run(lib, fbo, depth, normal, jitter, ao, gtao, radius, camera, full_size, bent_normals=False,
        layer2=None, gbuffer_grid=False, carry_normals=False) -> None:
    """Draw into `fbo` (AO resolution; a second attachment takes the bent normals). `layer2`:
    (depth, normal) textures of the second depth layer, or None. `gbuffer_grid`: `normal` is
    at the AO's resolution (the pipeline's AO-resolution G-buffer). `carry_normals`: `fbo`'s
    RGBA32F target also gets each pixel's 8-bit normal texel, packed, for the detail blur."""
    draw_slice_pass(lib, spec(ao, gtao, camera.is_ortho, bent_normals, layer2 is not None, gbuffer_grid,
                              carry_normals), fbo,
                    depth, normal,
                    jitter, constants.bitmask_uniforms(ao, gtao, radius, camera, *full_size),
                    {"u_depth2": layer2[0]} if layer2 is not None else None)
