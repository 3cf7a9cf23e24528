"""Ground-truth-based AO pass (Jimenez et al. 2016): slices with both horizons."""
from __future__ import annotations

from .. import constants
from .common import draw_slice_pass, fullscreen_spec


def spec(ao, gtao, ortho=False, bent_normals=False, carry_normals=False):
    return fullscreen_spec("gtao.frag", **constants.gtao_defines(ao, gtao, ortho, bent_normals),
                           **({"CARRY_NORMALS": 1} if carry_normals else {}))


def run(lib, fbo, depth, normal, jitter, ao, gtao, radius, camera, full_size, bent_normals=False,
        carry_normals=False) -> None:
    """Draw into `fbo` (AO resolution; a second attachment takes the bent normals).
    `carry_normals`: `fbo`'s RGBA32F target also gets each pixel's 8-bit normal texel, packed,
    for the detail blur."""
    draw_slice_pass(lib, spec(ao, gtao, camera.is_ortho, bent_normals, carry_normals), fbo, depth, normal, jitter,
                    constants.gtao_uniforms(ao, gtao, radius, camera, *full_size))
