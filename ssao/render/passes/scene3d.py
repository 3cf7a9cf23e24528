"""Scene3D: one draw writes colour, linear eye depth and eye-space normal (MRT).

A scene without materials is one draw of SPEC (the sample's flat green). A scene with
materials (ssao.scene.materials) is one draw per batch of materials that share GL state (textures
and samplers, alpha cut-out, culling), with the shader variant the batch needs (defines
MATERIALS, TEXTURED, ALPHA_CUTOUT, NORMAL_MAP, OCCLUSION_MAP, UNLIT; see spec_for). A
cut-out's fragment shader discards texels below the cutoff, so they are missing from colour,
depth and normals alike (and from the AO). A scene with vertex normals shades its colour with
them (VERTEX_NORMALS); the normal buffer stays the triangles' own (glsl/common/shading.glsl)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...scene import materials as mt
from ..shaders import ProgramSpec

SPEC = ProgramSpec.make(vertex="scene3d.vert", fragment="scene3d.frag")
GL_SRGB8_ALPHA8 = 0x8C43
# Texture units: the base colour, the peel's layer-1 depth, the normal map, the occlusion.
UNIT_BASE, UNIT_PEEL, UNIT_NORMAL, UNIT_OCCLUSION = 0, 1, 2, 3


@dataclass(frozen=True)
class Shading:
    """What Scene3D draws of the materials' other textures (RenderSettings.normal_maps and
    baked_ao), whether it writes the baked occlusion to its own target (--baked-ao-out), and
    whether the normal buffer takes the shading normal (a measurement's variant)."""

    normal_maps: bool = True
    baked_ao: bool = True
    baked_out: bool = False
    ao_mapped_normal: bool = False

GRID = 32  # draw-order bins per axis


class DrawOrder:
    """Front-to-back draw order, so that the depth test rejects hidden fragments before they
    are shaded (on llvmpipe Scene3D is 10 to 25 % faster on the bundled scenes). Triangles are
    binned once, by centroid, on a GRID^3 grid over the scene; per camera the bins are drawn
    nearest first (file order within a bin). A camera change costs a sort of the bins and one
    pass over the indices, not a sort of the triangles. Pure numpy: no GL."""

    def __init__(self, positions: np.ndarray, triangles: np.ndarray) -> None:
        tri = np.asarray(triangles, dtype=np.uint32).reshape(-1, 3)
        pos = np.asarray(positions, dtype=np.float32)
        c = (pos[tri[:, 0]] + pos[tri[:, 1]] + pos[tri[:, 2]]) / np.float32(3.0)
        lo, hi = c.min(axis=0), c.max(axis=0)
        cell = np.clip(((c - lo) / np.maximum(hi - lo, 1e-30) * GRID).astype(np.int32), 0, GRID - 1)
        bin_id = (cell[:, 0] + GRID * (cell[:, 1] + GRID * cell[:, 2])).astype(np.uint16)  # GRID^3 <= 2^16
        order = np.argsort(bin_id, kind="stable")  # a radix sort on uint16
        self.triangles = tri[order]
        b = bin_id[order]
        self.start = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        self.count = np.diff(np.r_[self.start, len(b)])
        self.centre = np.add.reduceat(c[order].astype(np.float64), self.start, axis=0) / self.count[:, None]

    def indices(self, view: np.ndarray) -> np.ndarray:
        """The flat uint32 index array for `view` (world to GL eye, camera looking down -z)."""
        v = np.asarray(view, dtype=np.float64)
        c = self.centre  # element-wise, not a BLAS matmul: the same bits on any CPU
        depth = -(c[:, 0] * v[2, 0] + c[:, 1] * v[2, 1] + c[:, 2] * v[2, 2] + v[2, 3])
        bins = np.argsort(depth, kind="stable")
        count = self.count[bins]
        # Output slot k of a bin maps to its start + (k - the bin's first slot).
        perm = np.arange(len(self.triangles)) + np.repeat(self.start[bins] - (np.cumsum(count) - count), count)
        return self.triangles[perm].reshape(-1)


def _per_vertex(scene, arrays, comps: int) -> np.ndarray | None:
    """One array per mesh (None: zeros) concatenated as float32; None if every one is None."""
    if arrays is None or all(a is None for a in arrays):
        return None
    return np.concatenate([a if a is not None else np.zeros((len(p), comps), "f4")
                           for a, (_, p, _) in zip(arrays, scene.meshes)]).astype("f4")


def vertex_streams(scene) -> dict:
    """A scene's vertex attributes by their Scene3D input name (in_position, in_color, in_uv,
    in_normal, in_tangent, in_normal_uv, in_occlusion_uv), float32, each only where some mesh
    has it. Pure numpy."""
    out = {"in_position": np.concatenate([p for _, p, _ in scene.meshes]).astype("f4")}
    nrm = _per_vertex(scene, scene.normals, 3)
    if nrm is not None:
        out["in_normal"] = nrm
    if scene.looks is not None:
        out["in_color"] = np.concatenate([lk.colors for lk in scene.looks]).astype("f4")
        for name, attr, comps in (("in_uv", "uv", 2), ("in_tangent", "tangents", 4),
                                  ("in_normal_uv", "normal_uv", 2), ("in_occlusion_uv", "occlusion_uv", 2)):
            a = _per_vertex(scene, [getattr(lk, attr) for lk in scene.looks], comps)
            if a is not None:
                out[name] = a
    return out


STREAM_FORMATS = {"in_position": "3f", "in_color": "4f", "in_uv": "2f", "in_normal": "3f", "in_tangent": "4f",
                  "in_normal_uv": "2f", "in_occlusion_uv": "2f"}


def batches(scene) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, list]:
    """A scene's vertex data and draw batches, pure numpy: positions (N,3) f4, colours (N,4)
    f4 and uvs (N,2) f4 (None for a scene without materials), and [(Material, triangles
    (T,3) u4)] in order of first use. Without materials: one batch of every triangle, in
    file order. Triangles of mirrored meshes are turned back to counter-clockwise."""
    streams = vertex_streams(scene)
    starts = np.cumsum([0] + [len(p) for _, p, _ in scene.meshes[:-1]])
    pos = streams["in_position"]
    if scene.looks is None:
        tri = np.concatenate([idx.astype(np.uint32) + np.uint32(b) for (_, _, idx), b in zip(scene.meshes, starts)])
        return pos, None, None, [(None, tri)]
    colors, uvs = streams["in_color"], streams.get("in_uv")
    tris, mats = [], []
    for (_, _, idx), lk, b in zip(scene.meshes, scene.looks, starts):
        t = idx.astype(np.uint32) + np.uint32(b)
        tris.append(t[:, [0, 2, 1]] if lk.mirrored else t)
        mats.append(lk.material)
    tri, mat = np.concatenate(tris), np.concatenate(mats)
    keys = [m.state_key() for m in scene.materials]
    first = {}
    for k, key in enumerate(keys):
        first.setdefault(key, k)
    batch_of = np.array([first[key] for key in keys], dtype=np.int32)[mat]  # one id per state
    out = []
    for b in dict.fromkeys(batch_of.tolist()):  # in order of first use
        out.append((scene.materials[b], np.ascontiguousarray(tri[batch_of == b])))
    return pos, colors, uvs, out


def spec_for(material, peel: bool = False, *, normals: bool = False, shading: Shading = Shading(),
             gbuffer: bool = False, packed: bool = False) -> ProgramSpec:
    """The Scene3D program a batch of `material` draws with (None: a scene without materials),
    in a scene with vertex normals or not (`normals`), as `shading` says; with `peel`, its
    second-depth-layer variant (PEEL: glsl/scene3d.frag), which keeps the batch's cut-out so
    that holes are holes in layer 2 too, and writes only depth and normal (no shading); with
    `gbuffer`, depth and normal alone (GBUFFER: a half-res AO's G-buffer), with the cut-out;
    with `packed`, the colour draw's variant that writes depth and normal into one target
    (PACKED_NORMAL)."""
    if gbuffer:
        cutout = {} if material is None or material.cutoff is None else {"MATERIALS": 1, "ALPHA_CUTOUT": 1}
        if cutout and material.texture is not None:
            cutout["TEXTURED"] = 1
        return ProgramSpec.make(vertex="scene3d.vert", fragment="scene3d.frag", GBUFFER=1, **cutout)
    defines = {"PEEL": 1} if peel else {}
    if normals and not peel:
        defines["VERTEX_NORMALS"] = 1
    if material is not None:
        defines["MATERIALS"] = 1
        if material.texture is not None:
            defines["TEXTURED"] = 1
        if material.cutoff is not None:
            defines["ALPHA_CUTOUT"] = 1
        if not peel:
            if material.normal_map is not None and shading.normal_maps and not material.unlit:
                defines["NORMAL_MAP"] = 1
            if material.occlusion is not None and shading.baked_ao:
                defines["OCCLUSION_MAP"] = 1
            if material.unlit:
                defines["UNLIT"] = 1
    if not peel:
        if packed:
            defines["PACKED_NORMAL"] = 1
        if shading.baked_out:
            defines["BAKED_AO_OUT"] = 1
        if shading.ao_mapped_normal and "VERTEX_NORMALS" in defines:
            defines["AO_MAPPED_NORMAL"] = 1
    if not defines:
        return SPEC
    return ProgramSpec.make(vertex="scene3d.vert", fragment="scene3d.frag", **defines)


class Geometry:
    """A scene on the GPU: vertex buffers, and per batch its draw order, index buffer,
    vertex array and texture. The vertex arrays follow the programs (a shader reload replaces
    them); the draw orders depend on the scene alone and are kept."""

    def __init__(self, ctx, lib, scene, orders=None, shading: Shading = Shading()):
        self.ctx, self.scene, self.shading = ctx, scene, shading
        top = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        for m in scene.materials:  # before anything is allocated
            for what, tex in (("texture", m.texture), ("normal texture", m.normal_map and m.normal_map.texture),
                              ("occlusion texture", m.occlusion and m.occlusion.texture)):
                if tex is not None and max(tex.size) > top:
                    from ...errors import UserError

                    raise UserError(f"the {what} of material {m.name!r} is {tex.size[0]}x{tex.size[1]}, "
                                    f"over this driver's GL_MAX_TEXTURE_SIZE {top}")
        _, _, _, groups = batches(scene)
        streams = vertex_streams(scene)
        self.normals = "in_normal" in streams
        self.buffers, layout = [], []
        for name, data in streams.items():
            self.buffers.append(ctx.buffer(data.tobytes()))
            layout.append((self.buffers[-1], STREAM_FORMATS[name], name))
        self.orders = orders or [DrawOrder(streams["in_position"], tri) for _, tri in groups]
        self.draws, self._textures = [], {}
        self._layout, self._variants = layout, {}  # variant -> (its vertex arrays, their programs)
        self._specs = {}  # (id(material), variant) -> spec: the same for the Geometry's life
        for (material, tri), order in zip(groups, self.orders):
            ibo = ctx.buffer(reserve=4 * 3 * len(order.triangles))
            vao = self._vertex_array(lib.get(self.spec(material)), ibo)
            self.draws.append((material, vao, ibo, self._texture(material)))

    def spec(self, material, variant: str | None = None) -> ProgramSpec:
        """The program a batch of `material` draws with in this scene: the colour draw's, or
        a `variant`'s ("peel", "gbuffer", "packed": spec_for). Made once per material and
        variant (its materials, normals and shading are the Geometry's for its life): a frame
        asks for each several times, and Python between two passes is time the rasterizer
        waits on llvmpipe."""
        key = (id(material), variant)
        spec = self._specs.get(key)
        if spec is None:
            spec = self._specs[key] = spec_for(material, variant == "peel", normals=self.normals,
                                               shading=self.shading, gbuffer=variant == "gbuffer",
                                               packed=variant == "packed")
        return spec

    def _vertex_array(self, prog, ibo):
        used = [entry for entry in self._layout if entry[2] in prog]
        return self.ctx.vertex_array(prog, used, index_buffer=ibo, index_element_size=4)

    def vaos(self, lib, variant: str | None = None) -> list:
        """Per batch, its vertex array: the colour draw's, or one for a `variant`'s program on
        the same buffers and index order (remade when a shader reload replaces a program)."""
        if variant is None:
            return [vao for _, vao, _, _ in self.draws]
        progs = [lib.get(self.spec(material, variant)) for material, _, _, _ in self.draws]
        vaos, made_for = self._variants.get(variant, (None, None))
        if made_for is None or any(a is not b for a, b in zip(progs, made_for)):
            self._release_variant(variant)
            vaos = [self._vertex_array(prog, ibo) for prog, (_, _, ibo, _) in zip(progs, self.draws)]
            self._variants[variant] = (vaos, progs)
        return vaos

    def _release_variant(self, variant: str) -> None:
        for vao in self._variants.pop(variant, ((), None))[0]:
            vao.release()

    def _texture(self, material) -> dict:
        """The material's textures in GL by unit (the base colour sRGB, the normal map and the
        occlusion linear; each with its sampler's filters and wraps), shared by the batches
        that use them; empty without any."""
        if material is None:
            return {}
        out = {}
        spec = self.spec(material)
        if material.texture is not None:
            out[UNIT_BASE] = self._gl_texture(material.texture, material.sampler, srgb=True)
        if "NORMAL_MAP" in dict(spec.defines):
            out[UNIT_NORMAL] = self._gl_texture(material.normal_map.texture, material.normal_map.sampler, srgb=False)
        if "OCCLUSION_MAP" in dict(spec.defines):
            out[UNIT_OCCLUSION] = self._gl_texture(material.occlusion.texture, material.occlusion.sampler, srgb=False)
        return out

    def _gl_texture(self, tex, smp, srgb: bool):
        key = (id(tex), smp, srgb)
        if key not in self._textures:
            rgba = tex.rgba
            size = (rgba.shape[1], rgba.shape[0])
            fmt = {"internal_format": GL_SRGB8_ALPHA8} if srgb else {}
            gl = self.ctx.texture(size, 4, np.ascontiguousarray(rgba).tobytes(), **fmt)
            if smp.mipmaps:
                gl.build_mipmaps()
            gl.filter = (smp.min_filter, smp.mag_filter)
            # MIRRORED_REPEAT: moderngl has no such wrap; the shader mirrors the coordinate
            # into [0, 1] and clamps, which samples the same texels.
            gl.repeat_x = smp.wrap_s == mt.REPEAT
            gl.repeat_y = smp.wrap_t == mt.REPEAT
            self._textures[key] = gl
        return self._textures[key]

    def order(self, view) -> None:
        """Rewrite every index buffer front to back for `view`."""
        for (_, _, ibo, _), order in zip(self.draws, self.orders):
            ibo.write(order.indices(view).tobytes())

    def release(self) -> None:
        for variant in list(self._variants):
            self._release_variant(variant)
        for _, vao, ibo, _ in self.draws:
            vao.release()
            ibo.release()
        for buf in self.buffers:
            buf.release()
        for tex in self._textures.values():
            tex.release()
        self.draws, self.buffers, self._textures = [], [], {}


def material_uniforms(material, defines: dict) -> dict:
    """The uniforms of a batch of `material` for its program's `defines` (texture units,
    mirrored wraps, the normal map's scale, the occlusion's strength, the cutoff). Pure."""
    def mirror(smp):
        return (float(smp.wrap_s == mt.MIRRORED_REPEAT), float(smp.wrap_t == mt.MIRRORED_REPEAT))

    values = {}
    if material is None:
        return values
    if "TEXTURED" in defines:
        values.update({"u_base_color": UNIT_BASE, "u_mirror": mirror(material.sampler)})
    if "NORMAL_MAP" in defines:
        slot = material.normal_map
        values.update({"u_normal_map": UNIT_NORMAL, "u_normal_mirror": mirror(slot.sampler),
                       "u_normal_scale": float(slot.factor)})
    if "OCCLUSION_MAP" in defines:
        slot = material.occlusion
        values.update({"u_occlusion_map": UNIT_OCCLUSION, "u_occlusion_mirror": mirror(slot.sampler),
                       "u_occlusion_strength": float(slot.factor)})
    if material.cutoff is not None:
        values["u_alpha_cutoff"] = float(material.cutoff)
    return values


def run(lib, fbo, geometry, model_view: np.ndarray, projection: np.ndarray, *, diffuse: bool, ortho: bool,
        cull: bool = False, peel=None, gbuffer: bool = False, viewport=None, scissor=None,
        packed: bool = False) -> None:
    """Clear (background: colour 0, depth 0, normal 0) and draw the scene into `fbo`: each
    batch with its program, textures and cut-out; with `cull`, back faces of single-sided
    materials are culled. `peel` = (layer 1's resolved depth texture, relative epsilon) draws
    the second depth layer instead, with the batches' peel programs and no culling (a back
    face behind layer 1 is what it looks for): attachment 0 gets the depth, negated on back
    faces, 1 the normal with the facing in w. `gbuffer`: the march depth with the slab factor
    (attachment 0, background -inf) and the normal (1) alone, culled as the colour draw is (the
    AO-resolution G-buffer of a half-res bitmask, which then skips its thickness prepass).
    `viewport`: where the image lies in `fbo` (default all of it). `scissor` (x, y, w, h): the
    only pixels cleared and drawn (the rest of `fbo` keeps what it held): under a guard band,
    the pixels that the passes after it read, where another draw gives the AO its band.
    `packed`: the colour draw into (colour, depth with the normal packed: RG32F), PACKED_NORMAL."""
    import moderngl

    ctx = lib.ctx
    fbo.use()
    fbo.viewport = (0, 0, fbo.width, fbo.height)
    # the G-buffer's background depth is the march's -inf (common/slab.glsl); the normals clamp it
    fbo.clear(-math.inf if gbuffer else 0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=scissor)
    if viewport is not None:
        fbo.viewport = viewport
    fbo.scissor = scissor
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.front_face = "ccw"
    ctx.cull_face = "back"
    variant = "peel" if peel is not None else "gbuffer" if gbuffer else "packed" if packed else None
    vaos = geometry.vaos(lib, variant)
    if peel is not None:
        peel[0].use(location=UNIT_PEEL)
    for (material, _, _, textures), vao in zip(geometry.draws, vaos):
        spec = geometry.spec(material, variant)
        values = {
            "u_model_view": tuple(np.asarray(model_view, dtype="f4").T.flatten()),
            "u_projection": tuple(np.asarray(projection, dtype="f4").T.flatten()),
            "u_diffuse": 1.0 if diffuse else 0.0,
            "u_ortho": 1.0 if ortho else 0.0,
        }
        if peel is not None:
            values.update({"u_peel_depth": UNIT_PEEL, "u_peel_epsilon": float(peel[1])})
        values.update(material_uniforms(material, dict(spec.defines)))
        for unit, texture in textures.items():
            if unit == UNIT_BASE or variant in (None, "packed"):
                texture.use(unit)
        lib.set_uniforms(spec, values)
        if cull and peel is None and material is not None and not material.double_sided:
            ctx.enable(moderngl.CULL_FACE)
        else:
            ctx.disable(moderngl.CULL_FACE)
        vao.render(moderngl.TRIANGLES)
    ctx.disable(moderngl.CULL_FACE)
    ctx.disable(moderngl.DEPTH_TEST)
    fbo.scissor = None
