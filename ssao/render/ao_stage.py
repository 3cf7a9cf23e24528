"""The AO stage: HBAO or ray-march, Sobel edges under MSAA, and the two blur passes, run on
any depth + normal textures. The frame pipeline uses it after Scene3D; the Python API uses it
on a caller's own textures."""
from __future__ import annotations

from . import constants
from ..errors import UserError
from .settings import NORMAL_TECHNIQUES, SLICE_TECHNIQUES
from .passes import bitmask as bitmask_pass
from .passes.common import packed_normals_in
from .passes import blur as blur_pass
from .passes import edges as edges_pass
from .passes import gtao as gtao_pass
from .passes import hbao as hbao_pass
from .passes import normals as normals_pass
from .passes import raymarch as raymarch_pass
from .passes import thickness as thickness_pass
from .passes import upsample as upsample_pass


def _grow(rect, dx: int, dy: int, size) -> tuple:
    x0, y0, w, h = rect
    x1, y1 = min(x0 + w + dx, size[0]), min(y0 + h + dy, size[1])
    x0, y0 = max(x0 - dx, 0), max(y0 - dy, 0)
    return (x0, y0, x1 - x0, y1 - y0)


def _texels(rect, aosize) -> tuple:
    """The half-res AO texels of a full-res pixel rectangle (texel c is pixels 2c, 2c + 1)."""
    x0, y0, w, h = rect
    return _grow((x0 // 2, y0 // 2, (x0 + w + 1) // 2 - x0 // 2, (y0 + h + 1) // 2 - y0 // 2), 0, 0, aosize)


def pass_regions(size, aosize, crop, *, half_res: bool, ao_res_blur: bool, blur: bool, taps: int) -> dict:
    """Viewports (x, y, w, h) of the AO stage's passes when only `crop` (full-res pixels) of a
    `size` frame is kept (a guard band): each pass covers what the next ones read. The blur's Y
    pass reads `taps` rows of the X pass's output around each pixel, which reads `taps` columns
    of the AO around each; a half-res upsample reads the 2x2 texels from p >> 1. Keys: "ao",
    "blur_x", "blur_y" (on the blurred grid) and "edges" (full res)."""
    if ao_res_blur and blur:
        out = _grow(_texels(crop, aosize), 1, 1, aosize)  # the composite's 2x2 gathers
        return {"blur_y": out, "blur_x": _grow(out, 0, taps, aosize), "ao": _grow(out, taps, taps, aosize),
                "edges": crop}
    if not blur:
        ao = _grow(_texels(crop, aosize), 1, 1, aosize) if half_res else crop
        return {"ao": ao, "edges": crop}
    blur_x = _grow(crop, 0, taps, size)
    ao = _grow(crop, taps, taps, size)
    return {"blur_y": crop, "blur_x": blur_x, "edges": blur_x,
            "ao": _grow(_texels(ao, aosize), 1, 1, aosize) if half_res else ao}


class AOStage:
    """Owns the AO render targets and the jitter texture; release() frees them."""

    def __init__(self, ctx, lib):
        self.ctx, self.lib = ctx, lib
        self._t: dict = {}
        self._key = None
        self._jitter = None
        self._jitter_key = None
        self._march_depth = None

    def _targets(self, size, boxes: dict, edges: bool, full_copy: bool, bent: bool = False,
                 slab=None, normals: bool = False, blur: bool = True, carry: bool = False,
                 ao_carry: bool = False, out_carry: bool = False):
        """`boxes`: the texels (x, y, w, h) the raw AO ("ao"), the blur's X pass ("blur_x") and
        its output ("blur_y") hold in their grids (all of it, or under a guard band what the
        later passes read: pass_regions): each target is that big, `texture.extra` its (x, y)
        (passes.common.origin). `slab`: None, or the size of the bitmask's thickness prepass
        target. `blur`: whether the blur's targets are needed; `carry`: the X pass's target
        holds the normals too (RGBA32F: blur_pass.carries_normals); `ao_carry`: the AO pass's
        target too (the slice engines'); `out_carry`: the Y pass's too (for the composite)."""
        key = (size, tuple(sorted(boxes.items())), edges, full_copy, bent, slab, normals, blur, carry, ao_carry,
               out_carry)
        if key != self._key:
            self._release_targets()
            c, t = self.ctx, {}

            def region(box, comps=2):  # RG32F: (AO, the depth it belongs to), read by the blur in one fetch
                tex = c.texture(box[2:], comps, dtype="f4")
                tex.extra = tuple(box[:2])
                return tex

            t["ao_raw"] = region(boxes["ao"], 4 if ao_carry else 2)
            names = ["ao_raw"]
            if blur:
                t["ao_tmp"] = region(boxes["blur_x"], 4 if carry else 2)
                t["ao_blur"] = region(boxes["blur_y"], 4 if out_carry else 2)
                names += ["ao_tmp", "ao_blur"]
            if full_copy:  # blurred at the AO's resolution, upsampled for the caller
                t["ao_full"] = c.texture(size, 2, dtype="f4")
                names.append("ao_full")
            for k in names:
                t[k].repeat_x = t[k].repeat_y = False  # clamp to edge: the upsample gathers 2x2
                t["fbo_" + k] = c.framebuffer([t[k]])
            if slab:  # the bitmask's depth with its slab factor packed in (full res, or its grid)
                t["slab"] = c.texture(slab, 1, dtype="f4")
                t["slab"].filter = (0x2600, 0x2600)  # GL_NEAREST
                t["fbo_slab"] = c.framebuffer([t["slab"]])
            if normals:  # reconstructed from depth (depth-only input), GL eye space
                t["normal"] = c.texture(size, 4, dtype="f4")
                t["normal"].filter = (0x2600, 0x2600)  # GL_NEAREST
                t["fbo_normal"] = c.framebuffer([t["normal"]])
            if bent:  # the AO pass's second output, unblurred, at the AO's resolution
                t["bent"] = c.texture(boxes["ao"][2:], 4, dtype="f4")
                t["bent"].extra = t["ao_raw"].extra
                t["fbo_ao_raw_bent"] = c.framebuffer([t["ao_raw"], t["bent"]])
            if edges:
                t["edges"] = c.texture(size, 1, dtype="f1")
                t["fbo_edges"] = c.framebuffer([t["edges"]])
            self._t, self._key = t, key
        return self._t

    def jitter(self, seed: int, directions: int):
        key = (seed, directions)
        if key != self._jitter_key:
            if self._jitter is not None:
                self._jitter.release()
            data = constants.jitter_data(seed, directions)
            self._jitter = self.ctx.texture(data.shape[1::-1], 4, data.tobytes(), dtype="f4")
            self._jitter_key = key
        return self._jitter

    @staticmethod
    def regions(size, settings, crop) -> dict:
        """pass_regions for a `size` frame of `settings` of which only `crop` is kept."""
        ao = settings.ao
        ao_res_blur = ao.half_res and settings.blur.resolution == "ao"
        taps = constants.blur_kernel(settings.blur, 2 if ao_res_blur else 1)[0]
        return pass_regions(size, constants.ao_size(size[0], size[1], ao.half_res), crop, half_res=ao.half_res,
                            ao_res_blur=ao_res_blur, blur=settings.blur.enabled, taps=taps)

    def run(self, depth, normal, camera, settings, radius, timed, depth_ms=None, use_normals=True,
            full_size_blur=False, bent_normals=False, normal_ms=None, layer2=None, crop=None, full_size=None,
            march_depth=None, snorm_normals=False, carry_out=False):
        """AO for `depth` (R32F linear eye depth, 0 = background) and `normal` (GL eye space).
        Returns (ao texture, full-res pixels per AO texel, edge texture or None).
        `timed(name, fn)` runs a pass under a timer. A half-res AO blurred at its own
        resolution comes back half size (scale 2), unless `full_size_blur`: then it is
        upsampled depth-aware to full size. `bent_normals` (gtao, bitmask): the AO pass also
        writes its unblurred bent normals, at the AO's resolution, into `self.bent`.
        `normal_ms` (with `depth_ms`) feeds the detail blur's per-sample path at MSAA edges.
        `layer2`: (depth, normal) textures of the second depth layer (--depth-layers 2), for
        the engines that read it (ray-march, bitmask). `crop` (x, y, w, h): the only pixels
        the caller reads (a guard band); the passes then run on what those need alone.
        `full_size` (w, h): `depth` and `normal` are an AO-resolution G-buffer of a w x h image
        (texel c the surface at pixel 2c: the pipeline's, where ao_gbuffer says so), which the
        half-res bitmask that marches its own grid reads at every step (GBUFFER_GRID); its
        depth has the slab factor packed in already (glsl/common/slab.glsl: no prepass).
        `march_depth`: the full-res bitmask's march depth, drawn already at `depth`'s size
        (the pipeline's, where march_drawn says so): no prepass either. `snorm_normals`:
        `normal` holds 8-bit signed normalized texels (the pipeline's), so the detail blur's X
        pass may hand them to its Y pass (blur_pass.carries_normals); with `carry_out` as well,
        a half-res AO blurred at its own resolution comes back with them too (RGBA32F, the
        normal texel packed in the third channel: common/packed_normal.glsl), so that the
        composite reads a texel's AO, depth and normal in one fetch (passes.common.packed_normals_in)."""
        lib = self.lib
        size = tuple(full_size or depth.size)
        gbuffer_grid = full_size is not None
        ao = settings.ao
        scale = 2 if ao.half_res else 1
        aosize = constants.ao_size(size[0], size[1], ao.half_res)
        ao_res_blur = ao.half_res and settings.blur.resolution == "ao"
        use_edges = depth_ms is not None and settings.msaa.edge_threshold > 0
        if bent_normals and ao.technique not in SLICE_TECHNIQUES:
            raise UserError(f"bent normals come from the slice engines ({', '.join(SLICE_TECHNIQUES)}), "
                            f"not {ao.technique}")
        slab = ao.technique == "bitmask" and settings.gtao.adaptive_thickness
        grid = constants.depth_grid(ao.technique, ao, settings.gtao)  # the prepass at the AO's resolution
        rebuild = ao.technique in NORMAL_TECHNIQUES and not use_normals
        if gbuffer_grid and (not grid or rebuild or use_edges or full_size_blur or layer2 is not None
                             or (settings.blur.enabled and not ao_res_blur)):
            raise ValueError("an AO-resolution G-buffer feeds the half-res bitmask on its own grid alone")
        blursize = aosize if ao_res_blur else size
        regions = {} if crop is None else self.regions(size, settings, crop)
        boxes = {"ao": regions.get("ao", (0, 0, *aosize)), "blur_x": regions.get("blur_x", (0, 0, *blursize)),
                 "blur_y": regions.get("blur_y", (0, 0, *blursize))}
        # the normals the blur reads: the caller's (rebuilt ones are float)
        carry = (settings.blur.enabled and snorm_normals and use_normals and not rebuild
                 and blur_pass.carries_normals(settings.blur, True))
        ao_carry = carry and ao.technique in (*SLICE_TECHNIQUES, "hbao")  # the engines that write it
        out_carry = carry and carry_out and ao_res_blur and not full_size_blur
        if march_depth is not None and (gbuffer_grid or grid or not slab):
            raise ValueError("a drawn march depth feeds the full-res bitmask with adaptive thickness alone")
        prepass = slab and not gbuffer_grid and march_depth is None
        t = self._targets(size, boxes, use_edges, ao_res_blur and settings.blur.enabled and full_size_blur,
                          bent_normals, (aosize if grid else size) if prepass else None, rebuild,
                          settings.blur.enabled, carry, ao_carry, out_carry)
        self._march_depth = depth if gbuffer_grid else march_depth if march_depth is not None else t.get("slab")
        if rebuild:  # depth only: these engines have no no-normals path, so normals come from depth
            timed("normals", lambda: normals_pass.run(lib, t["fbo_normal"], depth, camera, size))
            normal, use_normals = t["normal"], True
        if "fbo_edges" in t:  # full res, drawn where the blur reads it
            t["fbo_edges"].extra = regions.get("edges")  # draw_fullscreen's viewport; None: all
        pattern = constants.slice_pattern(ao, settings.gtao) if ao.technique in SLICE_TECHNIQUES else ao
        jitter = self.jitter(ao.seed, pattern.directions)
        ao_fbo = t["fbo_ao_raw_bent"] if bent_normals else t["fbo_ao_raw"]
        if ao.technique == "gtao":
            timed("gtao", lambda: gtao_pass.run(lib, ao_fbo, depth, normal, jitter, ao, settings.gtao, radius,
                                                camera, size, bent_normals, ao_carry))
        elif ao.technique == "bitmask":
            if march_depth is None:  # an AO-resolution G-buffer's depth is the prepass's output already
                march_depth = depth
            if prepass:
                timed("thickness", lambda: thickness_pass.run(lib, t["fbo_slab"], depth, normal, camera, size,
                                                                  2 if grid else 1, gbuffer_grid))
                march_depth = t["slab"]
            timed("bitmask", lambda: bitmask_pass.run(lib, ao_fbo, march_depth, normal, jitter, ao, settings.gtao,
                                                      radius, camera, size, bent_normals, layer2, gbuffer_grid,
                                                      ao_carry))
        elif ao.technique == "hbao":
            timed("hbao", lambda: hbao_pass.run(lib, t["fbo_ao_raw"], depth, normal, jitter, ao, settings.hbao,
                                                radius, camera, size, use_normals, ao_carry))
        else:
            timed("raymarch", lambda: raymarch_pass.run(lib, t["fbo_ao_raw"], depth, normal, jitter, ao,
                                                        settings.raymarch, radius, camera, size, layer2))
        edges = None
        if use_edges:
            timed("edges", lambda: edges_pass.run(lib, t["fbo_edges"], depth, settings.msaa.edge_threshold))
            edges = t["edges"]
        if not settings.blur.enabled:
            return t["ao_raw"], scale, edges
        bl = settings.blur
        # The detail mode's geometry: normals (None on the no-normals path) and the camera.
        geo = {"normal": normal if use_normals else None, "normal_ms": normal_ms, "camera": camera,
               "full_size": size, "gbuffer_grid": gbuffer_grid, "carry_normals": carry, "ao_carries": ao_carry}
        y_geo = {**geo, "carry_out": out_carry}
        if ao_res_blur:
            timed("blur_x", lambda: blur_pass.run(lib, t["fbo_ao_tmp"], t["ao_raw"], depth, bl, (1, 0), scale,
                                                  ao_res=True, **geo))
            timed("blur_y", lambda: blur_pass.run(lib, t["fbo_ao_blur"], t["ao_tmp"], depth, bl, (0, 1), scale,
                                                  ao_res=True, **y_geo))
            if not full_size_blur:
                return t["ao_blur"], scale, edges
            timed("upsample", lambda: upsample_pass.run(lib, t["fbo_ao_full"], t["ao_blur"], depth, bl,
                                                        geo["normal"], camera))
            return t["ao_full"], 1, edges
        ms = depth_ms if use_edges else None
        suffix = "_ss" if use_edges else ""  # supersampled at edge pixels
        timed("blur_x" + suffix, lambda: blur_pass.run(lib, t["fbo_ao_tmp"], t["ao_raw"], depth, bl,
                                                       (1, 0), scale, ms, edges, **geo))
        timed("blur_y" + suffix, lambda: blur_pass.run(lib, t["fbo_ao_blur"], t["ao_tmp"], depth, bl,
                                                       (0, 1), 1, ms, edges, **geo))
        return t["ao_blur"], 1, edges

    @property
    def ao_raw(self):
        return self._t.get("ao_raw")

    @property
    def ao_region(self):
        """The AO texels (x, y, w, h) the last run's AO pass drew: all of its target, which
        holds that region of the AO's grid."""
        tex = self._t.get("ao_raw")
        return None if tex is None else (*tex.extra, *tex.size)

    @property
    def march_depth(self):
        """The last run's bitmask march depth (the thickness prepass's output, or the
        AO-resolution G-buffer's depth), or None."""
        return self._march_depth

    @property
    def carried_normals(self) -> bool:
        """Whether the last run's AO pass wrote the normal texels into its target too (an
        RGBA32F ao_raw: the slice engines and HBAO under the detail blur)."""
        return packed_normals_in(self._t.get("ao_raw"))

    @property
    def bent(self):
        """The last run's bent-normal texture (RGBA32F, GL eye space), or None."""
        return self._t.get("bent")

    def _release_targets(self):
        for obj in self._t.values():
            obj.release()
        self._t, self._key, self._march_depth = {}, None, None

    def release(self) -> None:
        self._release_targets()
        if self._jitter is not None:
            self._jitter.release()
            self._jitter, self._jitter_key = None, None
