"""The frame pipeline: owns the GL context, render targets and programs, orders the passes
(Scene3D -> resolve -> HBAO or ray-march -> blur X, Y -> composite) and returns numpy images
plus per-pass GPU times."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from . import constants
from ..scene.camera import Camera, apply_controls, fit_clip_planes, frame_bounds, grid_projection, look_at, widened
from ..errors import UserError
from .ao_stage import AOStage
from .passes import composite as composite_pass
from .passes import resolve as resolve_pass
from .passes import scene3d as scene3d_pass
from ..scene.scene import Scene
from .settings import COVERAGE_MODES, RenderSettings
from .shaders import ShaderLibrary

GL_RGBA8_SNORM = 0x8F97
MEMORY_BUDGET_BYTES = 6 * 1024**3
AO_GBUFFER = True  # a half-res AO's own G-buffer where ao_gbuffer allows it (False: for A/B tests)
MARCH_DRAW = True  # the full-res bitmask's march depth drawn over the band where march_drawn allows it
AO_CARRY_OUT = True  # a half-res AO blurred at its resolution hands the composite its normals (False: A/B)
PACKED_SCENE = True  # with an AO-resolution G-buffer, Scene3D's depth and normal in one target (False: A/B)


@dataclass
class Frame:
    """One rendered frame. Images are top row first; depth is linear eye depth, 0 = background."""

    color: np.ndarray          # (H, W, 3) float32 linear composite, colour x AO, over the background
    scene_color: np.ndarray    # (H, W, 3) float32 linear Scene3D colour before AO, over the background
    depth: np.ndarray          # (H, W) float32
    normal: np.ndarray         # (H, W, 3) float32 eye-space (GL convention: +z toward the camera)
    ao: np.ndarray             # (H, W) float32 final AO, 1 = unoccluded
    ao_raw: np.ndarray | None  # AO before blur, at AO resolution
    edges: np.ndarray | None = None  # MSAA edge mask (1 = edge), when the edge path ran
    depth2: np.ndarray | None = None   # second depth layer (--depth-layers 2), linear, 0 = none
    normal2: np.ndarray | None = None  # its normals (H, W, 4): w = +1 front face, -1 back face, 0 none
    # (H, W, 3) float32 unit bent normals, GL eye space like `normal`, 0 on background; on
    # request (render(bent_normals=True), gtao and bitmask). Unblurred; a half-res AO's are
    # repeated to full size.
    bent_normal: np.ndarray | None = None
    # (H, W) float32 coverage of the resolved MSAA samples (0 background, 1 inside, between on
    # edges): the alpha of a transparent background, by which color and scene_color are then
    # premultiplied.
    alpha: np.ndarray | None = None
    # (H, W) float32 the materials' occlusion textures' contribution (1 = none, and on the
    # background), on request (render(baked_ao_out=True)).
    baked_ao: np.ndarray | None = None
    timings: dict = field(default_factory=dict)  # pass name -> GPU ms
    camera: Camera | None = None
    radius: float = 0.0
    # render(encode_into=...): the composite wrote the picture's PNG bytes into that texture
    encoded: bool = False

    @property
    def background(self) -> np.ndarray:
        return self.depth <= 0.0


def scene_camera(scene: Scene, camera: Camera | None = None, *, orbit=(0.0, 0.0), zoom=1.0, fovy=None,
                 translate=(0.0, 0.0, 0.0), eye=None, target=None) -> tuple[Scene, Camera]:
    """The scene moved by `translate` and the camera to render it with: the given one, else a
    perspective camera at `eye` looking at `target` (world units, +Y up), else the file's first
    camera, else a framing of the bounds before the move (so the model moves in the picture);
    then orbit/zoom/fovy; clip planes from the moved bounds."""
    centre = scene.centre
    if camera is None and eye is not None:
        camera = look_at_camera(eye, target)
    cam = camera or scene.camera or frame_bounds(scene.bounds)
    scene = scene.translated(translate)
    cam = apply_controls(cam, centre, orbit=orbit, zoom=zoom, fovy=fovy)
    return scene, fit_clip_planes(cam, scene.bounds)


def look_at_camera(eye, target, yfov_degrees: float = 60.0) -> Camera:
    """A perspective camera at `eye` looking at `target`, +Y up."""
    import math

    e, t = (np.asarray(v, dtype=np.float64) for v in (eye, target))
    if e.shape != (3,) or t.shape != (3,) or not (np.all(np.isfinite(e)) and np.all(np.isfinite(t))):
        raise UserError(f"eye and target must be 3 finite numbers each, got {eye!r} and {target!r}")
    if np.allclose(e, t):
        raise UserError("the camera's eye and target coincide")
    return Camera(pose=look_at(e, t), yfov=math.radians(yfov_degrees))


def render_size(settings: RenderSettings) -> tuple[int, int]:
    """The size the passes run at: the requested size plus the guard band on each side."""
    gx, gy = constants.guard_band_pad(settings.width, settings.height, settings.guard_band)
    return settings.width + 2 * gx, settings.height + 2 * gy


def band_crop(settings: RenderSettings) -> tuple[int, int, int, int]:
    """The requested pixels (x, y, w, h) in the centre of the image the passes run at
    (render_size): all of it without a guard band."""
    w, h = render_size(settings)
    return (w - settings.width) // 2, (h - settings.height) // 2, settings.width, settings.height


def ao_gbuffer(settings: RenderSettings, samples: int, mapped_ao_normals: bool = False,
               triangles: int | None = None) -> bool:
    """Whether a frame's AO reads a G-buffer drawn at its own resolution (GBUFFER_GRID of
    glsl/common/view.glsl) rather than the full-res one: the half-res bitmask that marches its
    own grid (constants.depth_grid), one sample a pixel, one depth layer, the triangles'
    normals, blurred (if at all) at the AO's resolution and upsampled by the detail weights.
    Everything else those passes read is then at the AO's resolution, so with a guard band
    the full-res Scene3D draws only the kept pixels (the band feeds the AO alone). With
    `triangles` (the scene's), only where that pays for the second draw of the scene
    (second_draw_pays: the colour draw then skips all of the band)."""
    ao, blur = settings.ao, settings.blur
    if not (ao.enabled and constants.depth_grid(ao.technique, ao, settings.gtao) and samples == 1
            and ao.depth_layers == 1 and not mapped_ao_normals and blur.mode == "detail"
            and (not blur.enabled or blur.resolution == "ao")):
        return False
    return triangles is None or second_draw_pays(settings, triangles, settings.width * settings.height)


# A second draw of the scene (ao_gbuffer's, march_drawn's) pays off where the band's pixels that
# the colour draw then skips number at least this many per triangle: on llvmpipe one
# triangle's vertex work costs about what ten such pixels' colour draw does (BENCHMARKS.md,
# attempts 90 and 93: the samurai and panda views, 103k-125k triangles, were slower with it at
# 640x480, faster at 1600x1200).
SECOND_DRAW_PIXELS_PER_TRIANGLE = 10


def second_draw_pays(settings: RenderSettings, triangles: int, kept_pixels: int) -> bool:
    """Whether the band's pixels the colour draw skips (all of the guard band's image but
    `kept_pixels`) are at least SECOND_DRAW_PIXELS_PER_TRIANGLE a triangle of the scene."""
    w, h = render_size(settings)
    return w * h - kept_pixels >= SECOND_DRAW_PIXELS_PER_TRIANGLE * triangles


def march_drawn(settings: RenderSettings, samples: int, mapped_ao_normals: bool = False,
                triangles: int | None = None) -> bool:
    """Whether a frame under a guard band draws the full-res bitmask's march depth (the
    thickness prepass's output: glsl/common/slab.glsl) with Scene3D's depth-and-normal program
    over the whole band, and Scene3D's colour draw covers only the pixels the passes after the
    AO read (the crop and the blur's reach): the band feeds the march alone, and one R32F
    target there costs less than Scene3D's three plus the prepass (BENCHMARKS.md, attempt 83).
    One sample a pixel and one depth layer (the resolve and the peel read all of layer 1).
    With `triangles` (the scene's), only where that pays for the second draw of the scene
    (second_draw_pays)."""
    ao = settings.ao
    if not (ao.enabled and ao.technique == "bitmask" and not ao.half_res and settings.gtao.adaptive_thickness
            and samples == 1 and ao.depth_layers == 1 and not mapped_ao_normals):
        return False
    if triangles is None:
        return True
    # what the colour draw then covers
    region = AOStage.regions(render_size(settings), settings, band_crop(settings))["ao"]
    return second_draw_pays(settings, triangles, region[2] * region[3])


def unpack_normals(packed: np.ndarray) -> np.ndarray:
    """Normals packed as glsl/common/packed_normal.glsl packs an 8-bit snorm texel (float32
    bits: the three bytes low first) back to float32 (..., 3), as GL reads an RGBA8_SNORM
    texel: max(c x (1 / 127), -1) in float32, as llvmpipe reads one back."""
    b = np.ascontiguousarray(packed, np.float32).view(np.uint32)
    c = np.stack([(b >> s) & 0xFF for s in (0, 8, 16)], -1).astype(np.uint8).view(np.int8)
    return np.maximum(c.astype(np.float32) * np.float32(1.0 / 127.0), np.float32(-1.0))


def _crop_texels(tex, comps: int, crop, scale: int, dtype=np.float32) -> np.ndarray:
    """The texels of `tex` (a grid of `scale` full-res pixels a texel, holding the region from
    its texel 0 at passes.common.origin) under the full-res pixels `crop` (x, y, w, h; x and y
    even; a half-res grid rounds up at odd sizes), top row first."""
    from .passes.common import origin

    x0, y0, w, h = crop
    ox, oy = origin(tex)
    a = np.frombuffer(tex.read(), dtype=dtype).reshape(tex.height, tex.width, comps)
    x, y = x0 // scale - ox, y0 // scale - oy
    return a[y:y + -(-h // scale), x:x + -(-w // scale)][::-1]


def estimate_bytes(width: int, height: int, samples: int, layers: int = 1) -> int:
    """GPU memory of one frame's targets, estimated before allocation."""
    per_sample = 8 + 4 + 4 + 4          # colour (RGBA16F), depth, normal, z-buffer
    per_pixel = 16 + 3 * 8 + 8 + 16 + 16  # resolved, AO (RG32F x 3), upsample or edges, composite, slack
    per_layer = 4 + 4 + 4               # a peeled layer's depth, normal and z-buffer
    return width * height * (per_sample * samples + per_pixel + per_layer * (layers - 1))


class Renderer:
    """Renders scenes headless. A context manager that owns (and releases) its GL objects;
    reuse one Renderer for many frames."""

    def __init__(self, ctx=None, *, backend: str = "auto", device: int | None = None, glsl_dir=None):
        from .context import create_context

        self._own_ctx = ctx is None
        self.ctx = ctx if ctx is not None else create_context(backend, device)
        self.lib = ShaderLibrary(self.ctx, glsl_dir)
        self._targets: dict = {}
        self._target_key = None
        self._mesh = None
        self._mesh_key = None
        self._order_view = None  # the view the index buffer is ordered for
        self.ao_stage = AOStage(self.ctx, self.lib)
        self._queries: dict = {}
        self._timing = True  # render(timed=...)
        self._srgb8_table = None  # render(encode_into=...)'s table, made on first use
        self._picture_kept = True  # whether the last render wrote picture_texture() (keep_picture)
        self.last_inputs: dict | None = None  # the last frame's AO inputs (ao_inputs)

    # --- capabilities -------------------------------------------------------------------
    @property
    def max_texture_size(self) -> int:
        return int(self.ctx.info["GL_MAX_TEXTURE_SIZE"])

    def supported_samples(self) -> list[int]:
        lim = min(int(self.ctx.max_samples), int(self.ctx.info.get("GL_MAX_COLOR_TEXTURE_SAMPLES", self.ctx.max_samples)))
        return [s for s in (1, 2, 4, 8, 16, 32) if s <= lim]

    def check(self, settings: RenderSettings) -> int:
        """Validate size (with the guard band) and MSAA against the driver before allocating;
        returns the sample count."""
        w, h = render_size(settings)
        mts = self.max_texture_size
        # The size asked for; where only the guard band takes it over a limit, say so.
        asked = f"size {settings.width}x{settings.height}"
        banded = f"{asked} with the guard band {settings.guard_band:g}: {w}x{h}"
        smaller_band = " (use a smaller --guard-band, or 0)"
        if max(settings.size) > mts:
            raise UserError(f"{asked} exceeds GL_MAX_TEXTURE_SIZE {mts} of this driver")
        if w > mts or h > mts:
            raise UserError(f"{banded} exceeds GL_MAX_TEXTURE_SIZE {mts} of this driver{smaller_band}")
        mode = settings.msaa.mode
        samples = settings.msaa.samples
        if samples not in self.supported_samples():
            raise UserError(
                f"msaa {mode} needs {samples} colour samples; this driver supports "
                f"{', '.join(map(str, self.supported_samples()))}")
        if mode in COVERAGE_MODES:
            print(f"warning: msaa {mode} is a coverage (CSAA) mode; coverage sampling is unavailable in "
                  f"OpenGL core, rendering {samples} colour samples", file=sys.stderr)
        budget = f"of GPU memory, over the {MEMORY_BUDGET_BYTES / 2**30:.0f} GiB budget"
        need = estimate_bytes(settings.width, settings.height, samples, settings.ao.depth_layers)
        if need > MEMORY_BUDGET_BYTES:
            raise UserError(f"{asked} at {samples} samples needs about {need / 2**30:.1f} GiB {budget}")
        need = estimate_bytes(w, h, samples, settings.ao.depth_layers)
        if need > MEMORY_BUDGET_BYTES:
            raise UserError(f"{banded} at {samples} samples needs about {need / 2**30:.1f} GiB {budget}{smaller_band}")
        return samples

    # --- resources ----------------------------------------------------------------------
    def _release_targets(self):
        for obj in self._targets.values():
            obj.release()
        self._targets = {}
        self._target_key = None

    def _ensure_targets(self, size, samples, layers=1, baked=False, out_size=None, grid=None, march=False,
                        packed=False):
        """The frame's targets: Scene3D's at `size`, the composite's at `out_size` (the crop:
        all it writes; default `size`); with `grid` (the AO's size), also the AO-resolution
        G-buffer (depth, normal) that a half-res AO reads instead (ao_gbuffer); with `march`,
        the full-res march depth at `size` (march_drawn). `packed` (one sample a pixel):
        Scene3D's depth and normal in one RG32F target, "depth" (glsl/scene3d.frag's
        PACKED_NORMAL), and no "normal"."""
        out_size = out_size or size
        key = (size, samples, layers, baked, out_size, grid, march, packed)
        if key == self._target_key:
            return self._targets
        self._release_targets()
        ctx, t = self.ctx, {}
        # Linear colour in half floats: 8 bits of linear light would band the darks once encoded.
        t["color"] = ctx.texture(size, 4, dtype="f2")
        t["depth"] = ctx.texture(size, 2 if packed else 1, dtype="f4")
        if not packed:
            t["normal"] = ctx.texture(size, 4, dtype="f1", internal_format=GL_RGBA8_SNORM)
        for k in ("depth", "normal") if not packed else ("depth",):
            t[k].filter = (ctx.NEAREST if hasattr(ctx, "NEAREST") else 0x2600,) * 2
        if baked:  # --baked-ao-out: 1 - the baked occlusion (glsl/scene3d.frag's BAKED_AO_OUT)
            t["baked"] = ctx.texture(size, 1, dtype="f1")
        if samples > 1:
            t["color_ms"] = ctx.texture(size, 4, dtype="f2", samples=samples)
            t["depth_ms"] = ctx.texture(size, 1, dtype="f4", samples=samples)
            t["normal_ms"] = ctx.texture(size, 4, dtype="f1", samples=samples, internal_format=GL_RGBA8_SNORM)
            t["zbuf_ms"] = ctx.depth_renderbuffer(size, samples=samples)
            extra = []
            if baked:
                t["baked_ms"] = ctx.texture(size, 1, dtype="f1", samples=samples)
                t["fbo_baked_ms"] = ctx.framebuffer([t["baked_ms"]])
                t["fbo_baked"] = ctx.framebuffer([t["baked"]])
                extra = [t["baked_ms"]]
            t["fbo_scene"] = ctx.framebuffer([t["color_ms"], t["depth_ms"], t["normal_ms"], *extra], t["zbuf_ms"])
            t["fbo_color_ms"] = ctx.framebuffer([t["color_ms"]])
            t["fbo_color"] = ctx.framebuffer([t["color"]])
            t["fbo_resolve"] = ctx.framebuffer([t["depth"], t["normal"]])
        else:
            t["zbuf"] = ctx.depth_renderbuffer(size)
            extra = [t["baked"]] if baked else []
            t["fbo_scene"] = ctx.framebuffer([t["color"], t["depth"], *([] if packed else [t["normal"]]), *extra],
                                             t["zbuf"])
            if baked:
                t["fbo_baked"] = ctx.framebuffer([t["baked"]])
        # RGB colour x AO, A the AO: one float target (EXR/TIFF keep it unquantized), the size
        # of what is kept (llvmpipe clears every byte it allocates)
        t["out_color"] = ctx.texture(out_size, 4, dtype="f4")
        t["fbo_out"] = ctx.framebuffer([t["out_color"]])

        def depth_normal(at, depth_key, normal_key, name):  # one sample a pixel, filtered as depth
            t[depth_key] = ctx.texture(at, 1, dtype="f4")
            t[normal_key] = ctx.texture(at, 4, dtype="f1", internal_format=GL_RGBA8_SNORM)
            for k in (depth_key, normal_key):
                t[k].filter = t["depth"].filter
            t[f"zbuf_{name}"] = ctx.depth_renderbuffer(at)
            t[f"fbo_{name}"] = ctx.framebuffer([t[depth_key], t[normal_key]], t[f"zbuf_{name}"])

        if layers > 1:  # the peeled layer: one sample a pixel, as the AO reads the first
            depth_normal(size, "depth2", "normal2", "peel")
        if grid:  # the AO-resolution G-buffer: texel c the surface at pixel 2c of the guard band's image
            depth_normal(grid, "grid_depth", "grid_normal", "grid")
        if march:  # the march depth alone: Scene3D's G-buffer program, its normal output unattached
            t["march"] = ctx.texture(size, 1, dtype="f4")
            t["march"].filter = t["depth"].filter
            t["zbuf_march"] = ctx.depth_renderbuffer(size)
            t["fbo_march"] = ctx.framebuffer([t["march"]], t["zbuf_march"])
        self._targets, self._target_key = t, key
        return t

    def _ensure_mesh(self, scene: Scene, view: np.ndarray, shading=scene3d_pass.Shading()):
        # Keyed on the programs too: a shader reload replaces them and the VAOs must follow.
        normals = scene.normals is not None
        progs = tuple(id(self.lib.get(scene3d_pass.spec_for(m, normals=normals, shading=shading)))
                      for m in ([None] if scene.looks is None else scene.materials))
        key = (id(scene), progs, shading)
        if key != self._mesh_key:
            # The draw orders depend on the scene alone: a shader reload keeps them.
            old = self._mesh
            orders = old.orders if old is not None and old.scene is scene else None
            self._release_mesh()
            if not sum(len(idx) for _, _, idx in scene.meshes):
                raise UserError(f"scene {scene.name + ' ' if scene.name else ''}has no triangles to render")
            self._mesh, self._mesh_key = scene3d_pass.Geometry(self.ctx, self.lib, scene, orders, shading), key
        view_key = np.asarray(view, dtype=np.float64).tobytes()
        if view_key != self._order_view:  # the index order is a function of the view alone
            self._mesh.order(view)
            self._order_view = view_key
        return self._mesh

    def _release_mesh(self):
        if self._mesh is not None:
            self._mesh.release()
        self._mesh, self._mesh_key = None, None
        self._order_view = None

    def _timed(self, name, timings, fn):
        """fn() under the timer query of pass `name` (unless render(timed=False)); its result."""
        if not self._timing:
            return fn()
        q = self._queries.get(name)
        if q is None:
            q = self._queries[name] = self.ctx.query(time=True)
            with q:  # llvmpipe reports garbage for a query object's first use
                pass
            _ = q.elapsed
        t0 = time.perf_counter()
        with q:
            out = fn()
        ns = q.elapsed
        if ns >= 0xFFFFFFFF:  # llvmpipe: invalid result when the draw JIT-compiles; use wall time
            self.ctx.finish()
            ns = (time.perf_counter() - t0) * 1e9
        timings[name] = ns / 1e6
        return out

    # --- rendering ----------------------------------------------------------------------
    def render(self, scene: Scene, camera: Camera | None = None, settings: RenderSettings | None = None,
               *, read_back: bool = True, bent_normals: bool = False, baked_ao_out: bool = False,
               mapped_ao_normals: bool = False, timed: bool = True, encode_into=None, keep_picture: bool = True,
               **overrides) -> Frame:
        """Render one frame. `camera` defaults to the scene's (or a framing of its bounds);
        keyword overrides use the flat setting names (`quality="high"`, `directions=8`).
        `bent_normals` (techniques gtao and bitmask) also fills Frame.bent_normal, `baked_ao_out`
        Frame.baked_ao (the setting `baked_ao` says whether occlusion textures are drawn).
        `mapped_ao_normals` gives the AO the colour's shading normals (vertex normals bent by
        the normal maps) instead of the triangles' own: a measurement's variant (QUALITY.md,
        normal maps and the AO), not the method.
        `read_back`: True reads every image into the Frame; "color" the picture alone
        (Frame.color, Frame.ao and, with a transparent background, Frame.alpha; the others
        stay None: what a plain `ssao render` and `ssao view` show); False none.
        `timed`: fill Frame.timings (a timer query around each pass, whose result waits for the
        pass: on llvmpipe about 2 ms of a 640x480 frame); False leaves it empty.
        `encode_into`: an RGBA8 texture of the requested size in this Renderer's context, for an
        opaque picture's PNG bytes, top row first (what ssao view shows): the half-res detail
        composite writes them as it composites (Frame.encoded True); elsewhere it is left alone
        (Frame.encoded False) and picture_texture() holds the picture to encode.
        `keep_picture`: False (with `encode_into` and no read-back) skips the linear picture
        where the composite writes the bytes, so picture_texture() is None until the next
        render; elsewhere it is kept (the bytes still need it)."""
        self.make_current()
        self._timing = timed
        settings = settings or RenderSettings()
        if overrides:
            settings = settings.with_overrides(**overrides)
        if camera is None:
            scene, camera = scene_camera(scene)
        samples = self.check(settings)
        # With a guard band every pass runs on the larger image seen by a widened camera, and
        # the read-back crops the requested pixels out of its centre.
        w, h = render_size(settings)
        banded = (w, h) != settings.size
        crop = band_crop(settings)
        view_cam = widened(camera, settings.height, h) if banded else camera
        ao_s = settings.ao
        layers = ao_s.depth_layers
        use_ao = ao_s.enabled and ao_s.technique != "none"
        if bent_normals and not use_ao:
            raise UserError("bent normals need AO: drop --no-ao / --technique none")
        # A half-res AO that reads its own grid alone gets a G-buffer drawn at its resolution
        # over the band; the full-res Scene3D then draws the kept pixels alone.
        grid = (constants.ao_size(w, h, True) if AO_GBUFFER and banded and composite_pass.computes(self.ctx)
                and ao_gbuffer(settings, samples, mapped_ao_normals, scene.triangle_count) else None)
        march = MARCH_DRAW and banded and not grid and march_drawn(settings, samples, mapped_ao_normals,
                                                                   scene.triangle_count)
        packed = PACKED_SCENE and grid is not None  # the composite alone reads Scene3D's depth and normal
        t = self._ensure_targets(settings.size if grid else (w, h), samples, layers, baked_ao_out, settings.size,
                                 grid, march, packed)
        shading = scene3d_pass.Shading(settings.normal_maps, settings.baked_ao, baked_ao_out, mapped_ao_normals)
        geometry = self._ensure_mesh(scene, camera.view, shading)
        radius = constants.ao_radius(ao_s, scene.diagonal)
        timings: dict = {}
        lib = self.lib
        proj = view_cam.projection(w / h)
        # Without the band's pixels: the band's image, shifted so that the target holds the crop.
        scene_view = (-crop[0], -crop[1], w, h) if grid else None
        # With the march depth drawn over the band, the colour draw covers what the AO pass's
        # centres, the blur and the composite read: the crop and the blur's taps around it.
        scissor = self.ao_stage.regions((w, h), settings, crop)["ao"] if march else None
        self._timed("scene3d", timings, lambda: scene3d_pass.run(
            lib, t["fbo_scene"], geometry, camera.view, proj, diffuse=settings.diffuse, ortho=camera.is_ortho,
            cull=settings.cull_back_faces, viewport=scene_view, scissor=scissor, packed=packed))
        if march:  # timed as the thickness prepass, whose output it draws (an AO cost)
            self._timed("thickness", timings, lambda: scene3d_pass.run(
                lib, t["fbo_march"], geometry, camera.view, proj, diffuse=False, ortho=camera.is_ortho,
                cull=settings.cull_back_faces, gbuffer=True))
        if grid:
            self._timed("scene3d_ao", timings, lambda: scene3d_pass.run(
                lib, t["fbo_grid"], geometry, camera.view, grid_projection(proj, (w, h), grid), diffuse=False,
                ortho=camera.is_ortho, cull=settings.cull_back_faces, gbuffer=True))
        if samples > 1:
            self._timed("resolve", timings, lambda: resolve_pass.run(
                lib, t["fbo_color_ms"], t["fbo_color"], t["depth_ms"], t["normal_ms"], t["fbo_resolve"],
                baked=(t["fbo_baked_ms"], t["fbo_baked"]) if baked_ao_out else None))
        if layers > 1:
            self._timed("peel", timings, lambda: scene3d_pass.run(
                lib, t["fbo_peel"], geometry, camera.view, proj, diffuse=False, ortho=camera.is_ortho,
                peel=(t["depth"], constants.PEEL_EPSILON)))
        ao_depth, ao_normal = (t["grid_depth"], t["grid_normal"]) if grid else (t["depth"], t["normal"])
        ao_tex, ao_scale, edges = None, 1, None
        if use_ao:
            ao_tex, ao_scale, edges = self.ao_stage.run(
                ao_depth, ao_normal, view_cam, settings, radius,
                lambda name, fn: self._timed(name, timings, fn),
                depth_ms=t.get("depth_ms"), bent_normals=bent_normals, normal_ms=t.get("normal_ms"),
                layer2=(t["depth2"], t["normal2"]) if layers > 1 else None,
                crop=crop if banded else None, full_size=(w, h) if grid else None,
                march_depth=t["march"] if march else None, snorm_normals=True, carry_out=AO_CARRY_OUT)
        else:
            ao_tex = t["depth"]  # unused by the composite when use_ao is off
        self.last_inputs = {"size": (w, h), "camera": view_cam, "radius": radius, "depth": ao_depth,
                            "normal": ao_normal, "layer2": (t["depth2"], t["normal2"]) if layers > 1 else None,
                            "gbuffer_grid": grid is not None}
        background = settings.background_color
        encoded = None
        if encode_into is not None and not background.transparent:
            if tuple(encode_into.size) != tuple(settings.size):
                raise ValueError(f"encode_into is {encode_into.size}, the picture {settings.size}")
            if self._srgb8_table is None:
                self._srgb8_table = composite_pass.srgb8_table_texture(self.ctx)
            encoded = (encode_into, self._srgb8_table)
        encode_only = encoded is not None and not keep_picture and not read_back
        wrote = self._timed("composite", timings, lambda: composite_pass.run(
            lib, t["fbo_out"], t["color"], ao_tex, t["depth"], ao_scale, use_ao, settings.blur,
            t.get("depth_ms"), edges, normal=t.get("normal"), normal_ms=t.get("normal_ms"), camera=view_cam,
            background=background.rgb, region=crop, full_size=(w, h), image_origin=crop[:2] if grid else (0, 0),
            grid_normal=t["grid_normal"] if grid else None, encoded=encoded, encode_only=encode_only))
        self._picture_kept = not (wrote and encode_only)
        # The crop of the scene's targets: all of them without the band's pixels.
        scene_crop = (0, 0, *settings.size) if grid else crop
        frame = Frame(None, None, None, None, None, None, timings=timings, camera=camera, radius=radius,
                      encoded=wrote)
        if read_back == "color":
            self._read_back(frame, t, crop, scene_crop, use_ao, edges, background, composite_only=True)
        elif read_back:
            self._read_back(frame, t, crop, scene_crop, use_ao, edges, background, half_res=ao_s.half_res)
            if bent_normals:
                frame.bent_normal = self._read_bent(crop, ao_s.half_res, frame.depth)
        return frame

    def _read_bent(self, crop, half_res, depth):
        w, h = crop[2:]
        b = _crop_texels(self.ao_stage.bent, 4, crop, 2 if half_res else 1)[..., :3]
        if half_res:  # AO texel (i, j) covers full-res pixels (2i, 2j) .. (2i+1, 2j+1) (GL rows:
            b = np.repeat(np.repeat(b, 2, 0), 2, 1)[-h:, :w]  # bottom first, so the top row can go)
        return np.where((depth > 0)[..., None], b, np.float32(0.0)).astype(np.float32)

    def _read_back(self, frame, t, crop, scene_crop, use_ao, edges, background, composite_only=False,
                   half_res=False):
        x0, y0, w, h = crop  # the requested image inside the AO's targets (all of them
        # without a guard band); x0 and y0 are even, so a half-res texture crops at x0/2, y0/2.
        # scene_crop: the same in Scene3D's targets; the composite's is all of its target.

        # Each image is one copy out of the bytes GL returns (flipped to top row first): in a
        # fresh process most of the read-back's time is first touches of new memory.
        def view(fbo, attachment, comps, dtype="f4", viewport=scene_crop):
            raw = fbo.read(viewport=viewport, components=comps, attachment=attachment, dtype=dtype)
            a = np.frombuffer(raw, dtype=np.float32 if dtype == "f4" else np.uint8)
            return a.reshape(h, w, comps)[::-1]


        # np.array(copy=True), not ascontiguousarray: a one-row image's view is already
        # contiguous and would stay a read-only view of GL's bytes.
        def img(fbo, attachment, comps, dtype="f4"):
            a = view(fbo, attachment, comps, dtype)
            return np.array(a if comps > 1 else a[..., 0], order="C", copy=True)

        out = view(t["fbo_out"], 0, 4, viewport=(0, 0, w, h))
        frame.color = np.array(out[..., :3], order="C", copy=True)
        frame.ao = np.array(out[..., 3], order="C", copy=True)
        scene_fbo = t.get("fbo_color") or t["fbo_scene"]
        if composite_only:  # the picture alone; its alpha where the background is transparent
            if background.transparent:
                frame.alpha = np.array(view(scene_fbo, 0, 4)[..., 3], order="C", copy=True)
            return
        scene_rgba = view(scene_fbo, 0, 4)  # premultiplied: the resolve averaged background samples' 0
        frame.alpha = np.array(scene_rgba[..., 3], order="C", copy=True)
        frame.scene_color = np.array(scene_rgba[..., :3], order="C", copy=True)
        if any(background.rgb):  # the composite adds the background; the colour buffer has none
            frame.scene_color += (1.0 - frame.alpha)[..., None] * np.asarray(background.rgb, np.float32)
        if "fbo_baked" in t:
            frame.baked_ao = np.subtract(np.float32(1.0), img(t["fbo_baked"], 0, 1, "f1") / np.float32(255.0),
                                         dtype=np.float32)
        res_fbo = t.get("fbo_resolve")
        if res_fbo is not None:
            frame.depth, frame.normal = img(res_fbo, 0, 1), img(res_fbo, 1, 3)
        elif "normal" not in t:  # packed (glsl/scene3d.frag's PACKED_NORMAL)
            dn = img(t["fbo_scene"], 1, 2)
            frame.depth, frame.normal = np.array(dn[..., 0], order="C"), unpack_normals(dn[..., 1])
        else:
            frame.depth, frame.normal = img(t["fbo_scene"], 1, 1), img(t["fbo_scene"], 2, 3)
        if use_ao:
            raw = self.ao_stage.ao_raw  # RG, or RGBA with the normals carried for the blur
            frame.ao_raw = np.ascontiguousarray(_crop_texels(raw, raw.components, crop, 2 if half_res else 1)[..., 0])
        if edges is not None:
            frame.edges = (_crop_texels(edges, 1, crop, 1, np.uint8)[..., 0] > 127).astype(np.float32)
        if "fbo_peel" in t:
            # The peel stores back faces' depths negated (glsl/scene3d.frag); normal2's w has the facing.
            frame.depth2, frame.normal2 = np.abs(img(t["fbo_peel"], 0, 1)), img(t["fbo_peel"], 1, 4)

    def picture_texture(self):
        """The last frame's composite target, in this Renderer's context: linear RGB x AO in
        RGB, the AO in A, float32, bottom row first, the requested size (the crop). What
        Frame.color and Frame.ao are read from; valid until the next render. None where that
        render did not keep it (render(keep_picture=False))."""
        return self._targets.get("out_color") if self._picture_kept else None

    def make_current(self) -> None:
        """Make this Renderer's context current: creating or releasing another context
        (a second Renderer, say) leaves a different one, or none, current."""
        if self.ctx is not None:
            self.ctx.__enter__()  # (never __exit__: that un-currents a standalone EGL context)

    def release(self) -> None:
        """Release every GL object (and the context, if this Renderer made it)."""
        if self.ctx is None:
            return
        self.make_current()
        self._release_targets()
        self._release_mesh()
        self.ao_stage.release()
        for q in self._queries.values():
            if hasattr(q, "release"):
                q.release()
        self._queries.clear()
        if self._srgb8_table is not None:
            self._srgb8_table.release()
            self._srgb8_table = None
        self.lib.release()
        if self._own_ctx and self.ctx is not None:
            self.ctx.release()
            self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
