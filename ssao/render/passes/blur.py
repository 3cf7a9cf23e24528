"""Separable cross bilateral blur: one program, run X then Y with a direction uniform. Under
MSAA, edge pixels are blurred per sample (against each sample's depth) and averaged. With
--blur-mode detail the weights also read the normals and eye positions (glsl/blur.frag)."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def carries_normals(blur, normals: bool) -> bool:
    """Whether the X pass can hand the Y pass its taps' normals in its output (CARRY_NORMALS of
    glsl/blur.frag, an RGBA32F X target): the detail mode's normal weight, with normals, which
    must be 8-bit signed normalized texels (the pipeline's normal buffer: they are packed)."""
    return CARRY_NORMALS and blur.mode == "detail" and normals and blur.normal_power > 0


CARRY_NORMALS = True  # False: the Y pass fetches its taps' normals itself (for A/B tests)


def spec(blur, samples: int = 1, ao_shift: int = 0, ao_res: bool = False, grid_scale: int = 1,
         detail_normals: bool = True, ortho: bool = False, gbuffer_grid: bool = False, carry: int = 0):
    detail = blur.mode == "detail"
    texel_shift = (int(grid_scale).bit_length() - 1) if ao_res else ao_shift
    return fullscreen_spec("blur.frag", KERNEL_RADIUS=constants.blur_kernel(blur, grid_scale)[0],
                           MSAA_SAMPLES=samples, AO_SHIFT=ao_shift, AO_RES=int(ao_res), DETAIL=int(detail),
                           DETAIL_NORMALS=int(detail and detail_normals), TEXEL_SHIFT=texel_shift if detail else 0,
                           DETAIL_NORMAL_WEIGHT=int(detail and detail_normals and blur.normal_power > 0),
                           DETAIL_ORTHO=int(detail and ortho), **pow2_define(blur, detail),
                           **({"GBUFFER_GRID": 1} if gbuffer_grid and detail else {}),
                           **({"CARRY_NORMALS": carry} if carry else {}))


def pow2_define(blur, detail: bool) -> dict:
    """DETAIL_POW2 where the detail weights take the normal power by squaring."""
    k = constants.detail_pow2(blur.normal_power) if detail else None
    return {} if k is None else {"DETAIL_POW2": k}


def run(lib, fbo, ao_tex, depth, blur, direction, ao_scale, depth_ms=None, edges=None, ao_res=False, *,
        normal=None, normal_ms=None, camera=None, full_size=None, gbuffer_grid=False,
        carry_normals=False, ao_carries=False, carry_out=False) -> None:
    """One blur direction into `fbo`. `ao_scale`: full-res pixels per texel of `ao_tex`. With
    `ao_res`, the blur runs on the AO's own grid (fbo at the AO's size; depth unused by the
    bilateral mode). The detail mode needs `camera` and reads `normal` (None: the plane from
    the depth alone) and, at MSAA edges, `normal_ms`. `full_size`: the full-res image's size
    (default `depth`'s); `gbuffer_grid` (with `ao_res`): `depth` and `normal` are at the AO's
    resolution (the pipeline's AO-resolution G-buffer). `carry_normals` (where carries_normals
    allows it; `normal` 8-bit signed normalized): the X pass (direction (1, 0)) writes the
    normal texels into its RGBA32F `fbo`'s third channel and the Y pass reads its taps'
    normals from `ao_tex`, the X pass's output; `ao_carries`: `ao_tex`, the AO pass's output,
    carries them already (the slice engines' CARRY_NORMALS), so the X pass reads its taps'
    normals from it too; `carry_out` (the Y pass, `ao_res`): the Y pass writes them on into its
    RGBA32F `fbo`'s third channel too, for the composite."""
    textures = {"u_ao": ao_tex} if ao_res else {"u_ao": ao_tex, "u_depth": depth}
    samples = 1
    per_sample = depth_ms is not None and edges is not None and not ao_res
    if per_sample:
        textures.update({"u_depth_ms": depth_ms, "u_edges": edges})
        samples = depth_ms.samples
    grid = ao_scale if ao_res else 1
    shift = 0 if ao_res else int(ao_scale).bit_length() - 1
    uniforms = {**constants.blur_uniforms(blur, grid), "u_direction": direction}
    if blur.mode == "detail":
        textures["u_depth"] = depth
        if normal is not None:  # the centre's normal; with a normal power, the taps' too
            textures["u_normal"] = normal
            if per_sample:
                textures["u_normal_ms"] = normal_ms
        uniforms.update(constants.view_uniforms(camera, *(full_size or depth.size)))
    carry = 0
    if carry_normals and carries_normals(blur, normal is not None):
        carry = (1 | (2 if ao_carries else 0)) if tuple(direction) == (1, 0) else 2 | (4 if carry_out and ao_res else 0)
    draw_fullscreen(lib, spec(blur, samples, shift, ao_res, grid, normal is not None,
                              blur.mode == "detail" and camera.is_ortho, gbuffer_grid and ao_res, carry), fbo,
                    textures, uniforms)
