"""The bitmask's adaptive-thickness prepass: the depth with the slab factor 1 / cos(alpha)
packed into its low mantissa bits (R32F), read by the bitmask's march in one fetch a sample."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(ortho=False, gbuffer_grid=False):
    return fullscreen_spec("thickness.frag", ORTHO=1 if ortho else 0, **({"GBUFFER_GRID": 1} if gbuffer_grid else {}))


def run(lib, fbo, depth, normal, camera, full_size, ao_scale: int = 1, gbuffer_grid: bool = False) -> None:
    """Into `fbo`: full size, or at the AO's resolution (`ao_scale` 2: the half-res march's
    depth grid). `gbuffer_grid`: `depth` and `normal` are at the AO's resolution too."""
    w, h = full_size
    draw_fullscreen(lib, spec(camera.is_ortho, gbuffer_grid), fbo, {"u_depth": depth, "u_normal": normal},
                    {**constants.view_uniforms(camera, w, h), "u_ao_scale": int(ao_scale)})
