"""Helpers shared by the fullscreen passes."""
from __future__ import annotations

from ..shaders import ProgramSpec

FULLSCREEN_VERT = "common/fullscreen.vert"


def fullscreen_spec(fragment: str, **defines) -> ProgramSpec:
    return ProgramSpec.make(vertex=FULLSCREEN_VERT, fragment=fragment, **defines)


def origin(tex) -> tuple[int, int]:
    """Where texture `tex`'s texel 0 lies in the grid it belongs to: `tex.extra`, which the
    AO stage sets on targets that hold only a region of the image under a guard band (the
    texels its later passes read); (0, 0) for a texture that holds all of its grid."""
    extra = getattr(tex, "extra", None)
    return (int(extra[0]), int(extra[1])) if isinstance(extra, tuple) else (0, 0)


def packed_normals_in(tex) -> bool:
    """Whether `tex`, an AO target (AO, depth, ...), carries each texel's normal packed in its
    third channel (RGBA32F: common/packed_normal.glsl; the AO targets without it are RG32F)."""
    return tex is not None and tex.components == 4


def origin_uniforms(prog, out, textures: dict) -> dict:
    """The origins a program declares: u_out_origin of its output `out`, and u_NAME_origin
    of each input texture u_NAME (each set on every draw: a program keeps its last values)."""
    values = {"u_out_origin": origin(out), **{f"{name}_origin": origin(tex) for name, tex in textures.items()}}
    return {k: v for k, v in values.items() if k in prog}


def draw_fullscreen(lib, spec: ProgramSpec, fbo, textures: dict, uniforms: dict, viewport=None) -> None:
    """Bind `textures` (uniform name -> texture) to units 0.., set uniforms (and the origins of
    the output and the inputs: origin_uniforms; a uniform given wins), draw one triangle over
    `viewport`, else over the target's region `fbo.extra` when one is set, else over all of it."""
    values = {**origin_uniforms(lib.get(spec), fbo.color_attachments[0], textures), **uniforms}
    for unit, (name, tex) in enumerate(textures.items()):
        tex.use(location=unit)
        values[name] = unit
    lib.set_uniforms(spec, values)
    fbo.use()
    fbo.viewport = viewport or fbo.extra or (0, 0, fbo.width, fbo.height)
    lib.fullscreen(spec).render(vertices=3)


def draw_slice_pass(lib, spec: ProgramSpec, fbo, depth, normal, jitter, uniforms: dict, textures=None) -> None:
    """A slice engine's pass (gtao.frag, bitmask.frag): the depth it marches, the normals and
    the jitter of its pattern (and any other `textures`, by uniform name), into the AO target
    (and the bent normals' second attachment)."""
    draw_fullscreen(lib, spec, fbo, {"u_depth": depth, "u_normal": normal, "u_jitter": jitter, **(textures or {})},
                    uniforms)
