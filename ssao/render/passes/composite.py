"""Composite: colour x AO, with depth-aware upsampling of a half-res AO (per sample at MSAA
edge pixels; with --blur-mode detail, by the detail weights of glsl/common/detail_weight.glsl)."""
from __future__ import annotations

import numpy as np

from .. import constants
from ..shaders import ProgramSpec
from .blur import pow2_define
from .common import draw_fullscreen, fullscreen_spec, origin_uniforms, packed_normals_in

# composite_half.comp's work group in AO texels (each 2 x 2 pixels): one row 64 texels long, read
# along the images' rows; on llvmpipe the composite takes about 0.7x of 8 x 8's time, the same output
BLOCK = (64, 1)
USE_COMPUTE = True  # the half-res detail composite as composite_half.comp where it applies
AO_NORMALS = True  # its texels' normals from an AO texture that carries them (False: fetched, for A/B tests)


def spec(upsample: bool, samples: int = 1, detail: bool = False, normal_weight: bool = True, ortho: bool = False,
         pow2: dict | None = None):
    return fullscreen_spec("composite.frag", UPSAMPLE=int(upsample), MSAA_SAMPLES=samples, DETAIL=int(detail),
                           DETAIL_NORMAL_WEIGHT=int(detail and normal_weight), DETAIL_ORTHO=int(detail and ortho),
                           **(pow2 or {}))


def computes(ctx) -> bool:
    """Whether the half-res detail composite runs as composite_half.comp on this context."""
    return USE_COMPUTE and ctx.version_code >= 430


def srgb8_table_texture(ctx):
    """ssao.images.color.srgb8_table as an R8 texture of 512 texels a row, for
    glsl/common/srgb8.glsl (the caller releases it)."""
    from ...images.color import srgb8_table

    table = srgb8_table()
    rows = -(-table.size // 512)
    return ctx.texture((512, rows), 1, np.pad(table, (0, rows * 512 - table.size)).tobytes(), dtype="f1",
                       alignment=1)


def run(lib, fbo, color, ao_tex, depth, ao_scale, use_ao, blur, depth_ms=None, edges=None, *,
        normal=None, normal_ms=None, camera=None, background=(0.0, 0.0, 0.0), region=None, full_size=None,
        image_origin=(0, 0), grid_normal=None, encoded=None, encode_only=False) -> bool:
    """Into `fbo` (the size of `region`, the pixels kept: x, y, w, h of the images the AO
    was computed over, `full_size`; default all of `depth`). `background`: linear RGB added
    where the colour's coverage (its alpha) is short of 1. `image_origin`: the pixel where
    `color`, `depth` and `normal` start (they may cover the region alone: a half-res AO's
    split G-buffer, whose AO-resolution normals are `grid_normal`; composite_half.comp). A
    two-channel `depth` with no `normal` holds the normals too (Scene3D's PACKED_NORMAL).
    `encoded` = (an RGBA8 texture of the region's size, the srgb8_table_texture): where the
    composite runs as composite_half.comp it also writes the opaque picture's PNG bytes there,
    top row first, and returns True; elsewhere it returns False and leaves it. With
    `encode_only` it then writes those bytes alone, and `fbo` is left as it was."""
    full_size = tuple(full_size or depth.size)
    region = tuple(int(v) for v in (region or (0, 0, *full_size)))
    upsample = use_ao and ao_scale > 1
    detail = upsample and blur.mode == "detail"
    packed = normal is None and depth.components == 2  # Scene3D's PACKED_NORMAL target: depth, normal
    if (grid_normal is not None or packed) and not (detail and computes(lib.ctx) and depth_ms is None):
        raise ValueError("an AO-resolution G-buffer is composited by composite_half.comp alone")
    textures = {"u_color": color, "u_ao": ao_tex, "u_depth": depth}
    uniforms = {"u_use_ao": 1.0 if use_ao else 0.0, "u_sharpness": float(blur.depth_sharpness),
                "u_background": tuple(float(c) for c in background), "u_out_origin": region[:2]}
    samples = 1
    per_sample = upsample and depth_ms is not None and edges is not None
    if per_sample:
        textures.update({"u_depth_ms": depth_ms, "u_edges": edges})
        samples = depth_ms.samples
    if detail:
        if normal is not None:
            textures["u_normal"] = normal
        if per_sample:
            textures["u_normal_ms"] = normal_ms
        uniforms.update({**constants.view_uniforms(camera, *full_size), **constants.detail_uniforms(blur)})
        if not per_sample and (normal is not None or packed) and computes(lib.ctx):
            if grid_normal is not None and not (AO_NORMALS and packed_normals_in(ao_tex)):
                textures["u_grid_normal"] = grid_normal
            uniforms["u_image_origin"] = tuple(int(v) for v in image_origin)
            _run_blocks(lib, fbo, textures, uniforms, blur, camera, region, grid_normal is not None, encoded,
                        encode_only)
            return encoded is not None
    draw_fullscreen(lib, spec(upsample, samples, detail, blur.normal_power > 0, detail and camera.is_ortho,
                              pow2_define(blur, detail)), fbo, textures, uniforms, viewport=(0, 0, *region[2:]))
    return False


def half_spec(normal_weight: bool = True, ortho: bool = False, pow2: dict | None = None,
              gbuffer_grid: bool = False, encode: bool = False, encode_only: bool = False,
              ao_normals: bool = False, packed_depth: bool = False) -> ProgramSpec:
    return ProgramSpec.make(compute="composite_half.comp", DETAIL_NORMAL_WEIGHT=int(normal_weight),
                            DETAIL_ORTHO=int(ortho), **(pow2 or {}), **({"GBUFFER_GRID": 1} if gbuffer_grid else {}),
                            **({"ENCODE_SRGB8": 1} if encode else {}),
                            **({"ENCODE_ONLY": 1} if encode and encode_only else {}),
                            **({"AO_NORMALS": 1} if ao_normals and normal_weight else {}),
                            **({"PACKED_DEPTH": 1} if packed_depth else {}))


def _run_blocks(lib, fbo, textures, uniforms, blur, camera, region, gbuffer_grid=False, encoded=None,
                encode_only=False) -> None:
    """The half-res detail composite by 2x2 pixel blocks (glsl/composite_half.comp) of
    `region` into `fbo`'s colour target (and the PNG bytes into `encoded`'s texture: run)."""
    spec = half_spec(blur.normal_power > 0, camera.is_ortho, pow2_define(blur, True), gbuffer_grid,
                     encoded is not None, encode_only, AO_NORMALS and packed_normals_in(textures["u_ao"]),
                     "u_normal" not in textures)
    out = fbo.color_attachments[0]
    if encoded is not None:
        textures = {**textures, "u_srgb8_table": encoded[1]}
    values = {**origin_uniforms(lib.get(spec), out, textures), **uniforms, "u_region": region}
    for unit, (name, tex) in enumerate(textures.items()):
        tex.use(location=unit)
        values[name] = unit
    prog = lib.set_uniforms(spec, values)
    out.bind_to_image(0, read=False, write=True)
    if encoded is not None:
        encoded[0].bind_to_image(1, read=False, write=True)
    x, y, w, h = region
    groups = (-(-((w + 1) // 2) // BLOCK[0]), -(-((h + 1) // 2) // BLOCK[1]))
    prog.run(*groups)
    lib.ctx.memory_barrier()
