"""`ssao view`: the whitepaper's interactive sample ("Running the Sample", Bavoil & Sainz 2008)
as a live window.

The window holds a GL 4.5 core context (glfw); the `Renderer` of `ssao render` draws into its
own targets in that context, its picture is quantized exactly as the PNG that `ssao render`
writes (on the GPU, by the same table, where the picture is opaque; a transparent background
or a debug view is read back and quantized as the PNG is), and those pixels are drawn 1:1
into the left of the window, so the view shows what `ssao render` writes with the same flags. Dear ImGui (imgui-bundle, with its GLFW
and OpenGL 3 backends) draws the control panel on the right.

While the camera moves, a frame slower than 10 fps is previewed at a lower size and refined
at full settings once the camera stops."""
from __future__ import annotations

import contextlib
import io
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import DriverError, UserError

PANEL_WIDTH = 360
BACKGROUND = (0.12, 0.12, 0.12)  # the window around the view and the panel
MIN_WINDOW_HEIGHT = 760
BELOW_VIEW_MIN = 110        # room under the view for the key table and messages
ORBIT_DEG_PER_PIXEL = 0.25
ZOOM_PER_WHEEL_STEP = 1.1
KEY_STEP = 0.02            # A/D, W/S, Q/E move the model by this fraction of the scene diagonal
SETTLE_S = 0.2             # the camera counts as stopped after this long without motion
IDLE_WAIT_S = 1.0 / 30.0   # the loop's event wait while nothing needs rendering
PANEL_REFRESH_S = 0.5      # the panel's per-frame numbers (times, fps, a moving camera's flags) refresh this often
CACHE_CHROME = True        # the panel drawn again only when its pixels change (ViewApp.compose)
PENDING_MAX_FRAMES = 4     # frames the view's input waits for ImGui to take the events before it
SIGNIFICANT = 10           # digits kept of each camera control, so the printed flags are exact

KEYS_HELP = (  # two columns under the view: the first five, then the rest
    ("Left drag", "orbit"), ("Wheel", "zoom"), ("Middle drag", "pan"), ("R", "reload every shader"),
    ("F12", "save a screenshot"), ("A / D", "move the model along X"), ("W / S", "along Y"),
    ("Q / E", "along Z"), ("Ctrl+S", "save the settings as a preset"), ("Esc", "quit"),
)

NO_DISPLAY_HINT = "use `ssao render` to write an image or `ssao watch` to re-render it on every change"


def check_display() -> None:
    """UserError (exit 2) with a hint at the headless commands where no display can be opened."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError(f"ssao view needs a display and DISPLAY is not set: {NO_DISPLAY_HINT}")


def _num(v: float) -> float:
    return float(f"{float(v):.{SIGNIFICANT}g}") + 0.0  # + 0.0: no -0 in the printed flags


def _fmt(v: float) -> str:
    return f"{v:.{SIGNIFICANT}g}"


@dataclass(frozen=True)
class Controls:
    """The camera as `ssao render`'s flags (--orbit, --zoom, --translate, --fovy), changed by
    the mouse and keys, over the base camera --eye/--target give (kept as given). Values are
    kept to SIGNIFICANT digits so `flags()` reproduces them."""

    orbit: tuple = (0.0, 0.0)
    zoom: float = 1.0
    translate: tuple = (0.0, 0.0, 0.0)
    fovy: float | None = None
    eye: tuple | None = None
    target: tuple | None = None

    def kwargs(self) -> dict:
        out = {"orbit": self.orbit, "zoom": self.zoom, "translate": self.translate, "fovy": self.fovy}
        if self.eye is not None:  # as cli.options.camera_controls gives them
            out.update(eye=self.eye, target=self.target)
        return out

    def flags(self) -> str:
        """The flags that give `ssao render` this camera."""
        out = [f"--orbit={','.join(map(_fmt, self.orbit))}", f"--zoom {_fmt(self.zoom)}",
               f"--translate={','.join(map(_fmt, self.translate))}"]
        if self.fovy is not None:
            out.append(f"--fovy {_fmt(self.fovy)}")
        if self.eye is not None:
            out += [f"--eye={','.join(map(_fmt, self.eye))}", f"--target={','.join(map(_fmt, self.target))}"]
        return " ".join(out)

    def orbited(self, dx: float, dy: float) -> "Controls":
        """A left drag of (dx, dy) pixels: yaw and pitch (pitch held within +-90 degrees)."""
        yaw = (self.orbit[0] - dx * ORBIT_DEG_PER_PIXEL + 180.0) % 360.0 - 180.0
        pitch = min(90.0, max(-90.0, self.orbit[1] + dy * ORBIT_DEG_PER_PIXEL))
        return replace(self, orbit=(_num(yaw), _num(pitch)))

    def zoomed(self, steps: float) -> "Controls":
        return replace(self, zoom=_num(min(1e3, max(1e-3, self.zoom * ZOOM_PER_WHEEL_STEP ** steps))))

    def moved(self, delta, decimals: int | None = None) -> "Controls":
        """The model moved by `delta`, rounded to `decimals` places (a pan's float dust off)."""
        moved = (a + b for a, b in zip(self.translate, delta))
        return replace(self, translate=tuple(_num(v if decimals is None else round(v, decimals)) for v in moved))


def pan_delta(camera, centre, dx: float, dy: float, view_height: int) -> np.ndarray:
    """World translation of the model for a middle drag of (dx, dy) pixels (y down): the
    point at the orbit centre follows the cursor."""
    right, up = camera.pose[:3, 0], camera.pose[:3, 1]
    if camera.is_ortho:
        per_pixel = 2.0 * camera.ymag / view_height
    else:
        dist = float(np.linalg.norm(camera.pose[:3, 3] - np.asarray(centre, dtype=float)))
        per_pixel = 2.0 * dist * math.tan(camera.yfov / 2.0) / view_height
    return (right * dx - up * dy) * per_pixel


def window_layout(size, screen=None) -> tuple[tuple[int, int], tuple[int, int]]:
    """(shown view size, window size) for a view of `size` beside the panel: 1:1 where the
    window fits `screen` (the monitor's work area), else the view shown scaled down to fit
    (the renders, screenshots included, stay at `size`)."""
    w, h = size
    scale = 1.0
    if screen is not None:
        sw, sh = screen
        scale = min(1.0, max(sw - PANEL_WIDTH, 1) / w, max(sh, 1) / h)
    shown = (max(1, round(w * scale)), max(1, round(h * scale)))
    win_h = max(shown[1], MIN_WINDOW_HEIGHT)
    if screen is not None:
        win_h = max(shown[1], min(win_h, screen[1]))
    return shown, (shown[0] + PANEL_WIDTH, win_h)


def key_step(diagonal: float) -> float:
    """The model move of one key press: KEY_STEP of the diagonal, rounded to 1, 2 or 5 x 10^k."""
    raw = max(diagonal * KEY_STEP, 1e-9)
    k = math.floor(math.log10(raw))
    return min((m * 10.0 ** k for m in (1, 2, 5, 10)), key=lambda s: abs(math.log(s / raw)))


def fresh_path(folder: Path, stem: str, suffix: str) -> Path:
    """`folder/stem-N.suffix` for the first N >= 1 not taken: a save never replaces a file."""
    n = 1
    while (folder / f"{stem}-{n}{suffix}").exists():
        n += 1
    return folder / f"{stem}-{n}{suffix}"


def preview_settings(settings, full_seconds: float, budget_seconds: float):
    """Cheaper settings for a moving camera: the size divided by 2 (or up to 4, aiming at
    `budget_seconds` from the full frame's time), no MSAA, the blur kernel scaled with it."""
    scale = min(4, max(2, math.ceil(math.sqrt(full_seconds / budget_seconds))))
    w, h = settings.size
    return settings.with_overrides(size=(max(1, -(-w // scale)), max(1, -(-h // scale))), msaa="1",
                                   blur_radius=settings.blur.kernel_radius // scale)


_BLIT_VS = """#version 450 core
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""
# The view's pixel q (top row first) samples texel q of the image uploaded top row first:
# 1:1 with NEAREST it is the texel itself; a preview is upscaled with LINEAR. An RGBA picture
# (--background transparent: straight alpha) is shown over a grey checker; RGB ones have alpha 1.
_BLIT_FS = """#version 450 core
uniform sampler2D u_image;
uniform vec2 u_origin;   // the view's bottom-left corner in window pixels
uniform vec2 u_size;     // the view's size in window pixels
layout(location = 0) out vec4 o_color;
void main() {
    vec2 q = gl_FragCoord.xy - u_origin;
    vec4 c = texture(u_image, vec2(q.x, u_size.y - q.y) / u_size);
    vec3 checker = vec3(mod(floor(q.x / 8.0) + floor(q.y / 8.0), 2.0) > 0.5 ? 0.6 : 0.4);
    o_color = vec4(c.rgb * c.a + checker * (1.0 - c.a), 1.0);
}
"""


class _Blitter:
    """glBlitFramebuffer between a moderngl framebuffer and the window, by rectangle: moderngl's
    copy_framebuffer copies whole framebuffers from the corner. A copy costs the window about
    0.1 ms on llvmpipe where a textured draw of the same pixels costs it 1.5 to 3.5."""

    READ, DRAW, COLOR_BIT, NEAREST, SAMPLE_BUFFERS = 0x8CA8, 0x8CA9, 0x4000, 0x2600, 0x80A8

    def __init__(self, get_proc_address):
        import ctypes

        def fn(name, *args):
            address = get_proc_address(name)
            if not address:
                raise DriverError(f"the window's OpenGL has no {name}")
            return ctypes.CFUNCTYPE(None, *args)(address)

        u, i = ctypes.c_uint, ctypes.c_int
        self._bind = fn("glBindFramebuffer", u, u)
        self._blit = fn("glBlitFramebuffer", i, i, i, i, i, i, i, i, u, u)
        get = fn("glGetIntegerv", u, ctypes.POINTER(i))
        samples = i(0)
        self._bind(self.DRAW, 0)
        get(self.SAMPLE_BUFFERS, ctypes.byref(samples))
        # a multisampled window (a driver's forced MSAA) takes no blit into it: draw instead
        self.usable = samples.value == 0

    def blit(self, src_glo: int, src: tuple, dst: tuple) -> None:
        """Colour from (x0, y0, x1, y1) of framebuffer `src_glo` to (x0, y0, x1, y1) of the
        window (y1 < y0 flips), nearest. Leaves the window bound for both reading and drawing."""
        self._bind(self.READ, src_glo)
        self._bind(self.DRAW, 0)
        self._blit(*src, *dst, self.COLOR_BIT, self.NEAREST)
        self._bind(self.READ, 0)


def chrome_signature(draw_data, picture_rect, vtx_bytes: int = 20, idx_bytes: int = 4, known=None):
    """What ImGui's `draw_data` draws, as bytes (the vertices, indices and commands of every
    list: equal bytes draw equal pixels), and whether any command draws over a pixel centre of
    `picture_rect` (x0, y0, x1, y1, window pixels from the top left; None: no picture), whose
    pixels change with every render: the box of its triangles' vertices within its clip
    rectangle (a window's background is clipped to the whole window, not to its own rect).
    None for the bytes where a texture waits for an update, which the next draw makes.
    `vtx_bytes`, `idx_bytes`: sizeof(ImDrawVert) and sizeof(ImDrawIdx) (imgui.VERTEX_SIZE,
    imgui.INDEX_SIZE). `known`: (bytes, picture_rect, over) of an earlier call, whose answer
    stands for the same bytes and rectangle (the boxes are not measured again)."""
    import ctypes

    for tex in draw_data.textures or ():
        if tex.status != 0:  # ImTextureStatus_OK: the backend has work to do in the next draw
            return None, True
    parts, lists = [], []
    for dl in draw_data.cmd_lists:
        v, ix = dl.vtx_buffer, dl.idx_buffer
        vb = ctypes.string_at(v.data_address(), v.size() * vtx_bytes)
        ib = ctypes.string_at(ix.data_address(), ix.size() * idx_bytes)
        parts += [vb, ib]
        cmds = []
        for cmd in dl.cmd_buffer:
            r = cmd.clip_rect
            cmds.append(((r.x, r.y, r.z, r.w), cmd.elem_count, cmd.idx_offset, cmd.vtx_offset))
            parts.append(repr((r.x, r.y, r.z, r.w, cmd.elem_count, cmd.idx_offset, cmd.vtx_offset,
                               cmd.get_tex_id())).encode())
        lists.append((vb, ib, cmds))
    d = draw_data
    parts.append(repr((d.display_pos.x, d.display_pos.y, d.display_size.x, d.display_size.y,
                       d.framebuffer_scale.x, d.framebuffer_scale.y)).encode())
    sig = b"\0".join(parts)
    if known is not None and known[0] == sig and known[1] == picture_rect:
        return sig, known[2]
    over = False
    for vb, ib, cmds in lists if picture_rect else ():
        pos = np.frombuffer(vb, np.float32).reshape(-1, vtx_bytes // 4)[:, :2]
        idx = np.frombuffer(ib, np.uint32 if idx_bytes == 4 else np.uint16)
        for (rx0, ry0, rx1, ry1), count, offset, vtx in cmds:
            if over or not count:
                continue
            p = pos[idx[offset:offset + count].astype(np.int64) + vtx]
            x0, y0 = np.maximum(p.min(axis=0), (rx0, ry0))
            x1, y1 = np.minimum(p.max(axis=0), (rx1, ry1))
            px0, py0, px1, py1 = picture_rect
            over = bool(x0 < px1 - 0.5 and x1 > px0 + 0.5 and y0 < py1 - 0.5 and y1 > py0 + 0.5)
    return sig, over


class Display:
    """The 8-bit view image as a texture and the program that draws it into the window."""

    def __init__(self, ctx, lib):
        self.ctx, self.lib = ctx, lib  # lib: the Renderer's ShaderLibrary (glsl/encode.frag)
        self.prog = ctx.program(vertex_shader=_BLIT_VS, fragment_shader=_BLIT_FS)
        self.vao = ctx.vertex_array(self.prog, [])
        self.tex = None
        self.fbo = None      # over tex, for encode()
        self.table = None    # glsl/common/srgb8.glsl's table, made on first use
        self.copyable = False  # tex holds an opaque encode() at 1:1: draw() may copy it (_Blitter)
        self.has_image = False  # tex holds a picture (target() may have just made it)

    def _texture(self, w: int, h: int, c: int, smooth: bool) -> None:
        import moderngl

        if self.tex is None or self.tex.size != (w, h) or self.tex.components != c:
            self._release_texture()
            self.tex = self.ctx.texture((w, h), c, dtype="f1", alignment=1)
            self.has_image = False  # until a picture is written into it
            if c == 1:
                self.tex.swizzle = "RRR1"
        self.tex.filter = (moderngl.LINEAR, moderngl.LINEAR) if smooth else (moderngl.NEAREST, moderngl.NEAREST)

    def upload(self, pixels: np.ndarray, smooth: bool) -> None:
        """Show `pixels` (H x W x C uint8, top row first)."""
        h, w, c = pixels.shape
        self._texture(w, h, c, smooth)
        self.tex.write(np.ascontiguousarray(pixels).tobytes())
        self.copyable, self.has_image = False, True

    def target(self, size: tuple[int, int], smooth: bool):
        """The texture a render may write its picture's PNG bytes into (Renderer.render's
        encode_into) to be shown at 1:1 (None for a scaled view: encode() then). Made here at
        `size`, from the first frame on (a program compiled later would be timed as a frame);
        a new one shows nothing until a picture is written into it."""
        if smooth:
            return None
        self._picture_target(*size, False)
        return self.tex

    def _picture_target(self, w: int, h: int, smooth: bool) -> None:
        """tex as an RGBA8 picture of w x h, and fbo over it."""
        self._texture(w, h, 4, smooth)
        if self.fbo is None:
            self.fbo = self.ctx.framebuffer([self.tex])

    def encoded(self) -> None:
        """target() now holds a picture's bytes, written by the render's composite."""
        self.copyable, self.has_image = True, True

    @property
    def shows(self) -> bool:
        """Whether draw() draws a picture."""
        return self.tex is not None and self.has_image

    def encode(self, picture, smooth: bool) -> None:
        """Show the opaque composite texture `picture` (Renderer.picture_texture) as its PNG's
        bytes, without reading it back: the same pixels as upload(png_pixels(main_image(...)))
        (glsl/encode.frag)."""
        from ..render.passes.common import fullscreen_spec
        from ..render.passes.composite import srgb8_table_texture

        if self.table is None:
            self.table = srgb8_table_texture(self.ctx)
        spec = fullscreen_spec("encode.frag")
        w, h = picture.size
        self._picture_target(w, h, smooth)
        self.fbo.use()
        self.ctx.viewport = (0, 0, w, h)
        picture.use(0)
        self.table.use(1)
        self.lib.set_uniforms(spec, {"u_picture": 0, "u_srgb8_table": 1})
        self.lib.fullscreen(spec).render(vertices=3)
        self.copyable, self.has_image = not smooth, True

    def draw(self, fb_height: int, size: tuple[int, int], blitter: "_Blitter | None" = None) -> None:
        """Into the window's top left corner at `size`: copied by `blitter` where the texture
        is an opaque picture at that size (its rows flipped by the copy), else drawn."""
        if not self.shows:
            return
        w, h = size
        if blitter is not None and blitter.usable and self.copyable and self.tex.size == (w, h) \
                and self.fbo is not None:
            blitter.blit(self.fbo.glo, (0, 0, w, h), (0, fb_height, w, fb_height - h))
            self.ctx.screen.use()
            return
        self.ctx.viewport = (0, fb_height - h, w, h)
        self.tex.use(0)
        self.prog["u_image"].value = 0
        self.prog["u_origin"].value = (0.0, float(fb_height - h))
        self.prog["u_size"].value = (float(w), float(h))
        self.vao.render(vertices=3)

    def _release_texture(self) -> None:
        for obj in (self.fbo, self.tex):
            if obj is not None:
                obj.release()
        self.tex = self.fbo = None

    def release(self) -> None:
        self._release_texture()
        for obj in (self.vao, self.prog, self.table):
            if obj is not None:
                obj.release()
        self.table = None


class ViewApp:
    """One `ssao view` session: window, Renderer, panel, input and the frame loop."""

    def __init__(self, args, parser):
        from .plan import camera_controls, settings_from_args
        from ..images.io import check_output_path
        from ..evaluation.views import scene_file, view_placement

        self.args, self.parser = args, parser
        if args.exit_after is not None and args.exit_after < 1:
            raise UserError(f"--exit-after must be at least 1, got {args.exit_after}")
        if not math.isfinite(args.spin):
            raise UserError(f"--spin must be a finite number, got {args.spin}")
        if not (math.isfinite(args.preview_fps) and args.preview_fps >= 0):
            raise UserError(f"--preview-fps must be 0 or more, got {args.preview_fps}")
        path, self.label = scene_file(args.scene)  # a view name: its model (fetched once)
        self.scene_path = self.cli_path = path.resolve()
        for out in (args.screenshot, args.window_screenshot):
            if out:
                check_output_path(out, inputs=[self.scene_path])
        # Panel changes in the order made, replayed over the flags: a quality level goes to the
        # engine that was chosen when it was set (settings.apply_flat), so the order counts.
        self.edits: list[tuple[str, object]] = []
        self.settings = settings_from_args(args)
        placement = view_placement(args.scene, camera_controls(args))
        # A view's camera, as `ssao render VIEW` places it; the controls move it. It belongs
        # to the view's model: other models picked in the panel get their own camera.
        self.view_camera = placement.pop("camera", None)
        self.cli_controls = Controls(**{k: (tuple(v) if isinstance(v, (list, tuple)) else v)
                                        for k, v in placement.items()})
        self.controls = self.cli_controls
        self.scene = self._load(self.scene_path)
        self.scene_gen = 0                        # counts scene changes (ids of freed objects recur)
        self.moved_scene = None                   # ((scene_gen, translate), the scene moved by it)
        self.camera = None                        # the camera of the last render
        self.failed_key = None                    # what the last failed render was rendered from
        self.status = ""                          # last save/reload message
        self.errors: dict = {}                    # "shader" / "render" / "input" -> text, shown in red
        self.warned: set[str] = set()
        self.frame = None                         # the last full frame (None after a preview)
        self.last_full = None                     # (timings, frame number) of the last full frame, kept
                                                  # through later previews: --timings prints it
        self.frame_key = None                     # what it was rendered from
        self.shown_key = None                     # what the displayed image was rendered from
        self.dirty = True
        self.last_motion = -1e9
        self.full_seconds = 0.0                   # a full frame's time (the faster of the last two)
        self._full_times: list[float] = []
        self.render_times: list[float] = []       # wall time of each render, for the fps
        self._steady: dict[str, tuple[float, str]] = {}  # steady_text: name -> (when shown, text)
        self._timed_at = -math.inf                # perf_counter of the last timed render
        self._timed_for = None                    # its (settings, preview)
        self._chrome = self._chrome_sig = None    # compose's kept panel and its draw data's bytes
        self._chrome_known = None  # chrome_signature's last answer, for its `known`
        self.frames = self.renders = self.previews = 0
        self.drag = None                          # (button, x, y) of a drag in the view
        self.cursor = (0.0, 0.0)                  # the cursor as the events so far leave it
        self.pending: list = []                   # the view's input from callbacks, in order: (what, args)
        self.pending_frames = 0                   # frames the oldest pending input has waited
        self.rects: dict = {}                     # panel widget -> window rectangle

    # --- scene, camera, settings ---------------------------------------------------------
    def _load(self, path):
        # --scene-index names a scene of the file given on the command line, not of the others
        from ..scene.scene import load_scene

        given = Path(path).resolve() == self.cli_path
        return load_scene(path, getattr(self.args, "scene_index", None) if given else None)

    def scene_and_camera(self):
        """`pipeline.scene_camera` with the current controls, as `ssao render` calls it; the
        moved scene is reused while the translation stays (the mesh stays uploaded)."""
        from ..render.pipeline import scene_camera

        base = self.view_camera if self.scene_path == self.cli_path else None
        moved, camera = scene_camera(self.scene, base, **self.controls.kwargs())
        key = (self.scene_gen, self.controls.translate)
        if self.moved_scene is not None and self.moved_scene[0] == key:
            moved = self.moved_scene[1]
        self.moved_scene = (key, moved)
        return moved, camera

    def set_scene(self, scene, path=None) -> None:
        self.scene, self.moved_scene = scene, None
        self.scene_gen += 1
        if path is not None:
            self.scene_path = Path(path).resolve()
        self.dirty = True

    def key(self, settings) -> tuple:
        """What a frame is rendered from."""
        return (self.scene_gen, self.controls, settings)

    def reload_settings(self) -> None:
        """Flags (and the preset file, which may have changed) with the panel's edits on top."""
        from .plan import settings_from_args
        from ..render.settings import apply_flat

        settings = settings_from_args(self.args)
        for name, value in self.edits:
            settings = apply_flat(settings, {name: value})
        self.settings = settings
        self.dirty = True

    def set_setting(self, name: str, value) -> None:
        from .view_panel import setting_value, technique_fits

        changes = {name: value}
        if name == "technique":  # what the new engine needs first (at most 16 slices)
            changes = {**technique_fits(self.settings, value), **changes}
        settings = self.settings
        try:
            for n, v in changes.items():
                settings = settings.with_overrides(**{n: v})
        except UserError as exc:
            self.fail(str(exc))
            return
        for n, v in changes.items():
            if n != name:
                self.say(f"{n} {setting_value(self.settings, n)} -> {v} for {value}")
            # a dragged slider gives one change a frame: keep its last value only
            self.edits = self.edits[:-1] if self.edits and self.edits[-1][0] == n else self.edits
            self.edits.append((n, v))
        self.settings = settings
        self.errors.pop("input", None)
        self.dirty = True

    def switch_scene(self, path: Path) -> None:
        try:
            scene = self._load(path)
        except UserError as exc:
            self.fail(str(exc))
            return
        self.set_scene(scene, path)
        self.controls = self.cli_controls
        self._watch_scene()

    @property
    def stem(self) -> str:
        """What saved files are named after: the view (or scene) given on the command line
        while its model is shown, else the shown file's stem."""
        return self.label if self.scene_path == self.cli_path else self.scene_path.stem

    @property
    def decimals(self) -> int:
        """Places kept of the model's position: a millionth of the scene's size."""
        return max(0, 6 - math.floor(math.log10(max(self.scene.diagonal, 1e-30))))

    def move_camera(self, controls: Controls) -> None:
        if controls != self.controls:
            self.controls = controls
            self.last_motion = time.monotonic()
            self.dirty = True

    # --- messages ------------------------------------------------------------------------
    def fail(self, text: str, kind: str = "input") -> None:
        """An error shown in the panel and printed on stderr as `error: ...`; the view goes on.
        It stays shown until the same kind of step (a reload, a render, an input) succeeds."""
        self.errors[kind] = text
        lines = text.splitlines() or ["failed"]
        print(f"error: {lines[0]}", file=sys.stderr)
        for line in lines[1:]:
            print(f"    {line}", file=sys.stderr)
        sys.stderr.flush()

    def say(self, text: str) -> None:
        self.status = text
        print(text, flush=True)

    # --- rendering -----------------------------------------------------------------------
    def render(self, settings, preview: bool, read_back: bool = False):
        """Render, show and (full frames) keep the frame. Returns the frame or None. An opaque
        picture is shown from the GPU and nothing is read back (Frame.color stays None) unless
        `read_back` (a screenshot); else the picture alone (what the view shows and a screenshot
        saves), or everything where a debug view asks for the frame's other images."""
        from ..images.io import png_pixels
        from ..images.outputs import main_image

        key = self.key(settings)
        t0 = time.perf_counter()
        captured = io.StringIO()
        on_gpu = not (read_back or settings.debug_view or settings.background_color.transparent)
        smooth = preview or self.view_size != self.settings.size
        try:
            scene, camera = self.scene_and_camera()  # UserError: e.g. moved behind the camera
            with contextlib.redirect_stderr(captured):
                # The picture alone, without the frame's other images (a debug view reads them).
                # Timed (a query around each pass, which waits for it) a few times a second:
                # the panel shows them at most every PANEL_REFRESH_S (--timings: every frame).
                # Any change of the settings (or preview to full) is timed at once, so the
                # panel never shows another setting's times beside this frame.
                timed = (self.args.timings or t0 - self._timed_at >= PANEL_REFRESH_S / 2
                         or (settings, preview) != self._timed_for)
                # The picture's bytes written by the composite itself where it can (the half-res
                # detail composite), into the texture shown: no encode pass.
                target = self.display.target(settings.size, smooth) if on_gpu else None
                # Nothing reads the linear picture once its bytes are written (a screenshot
                # renders again): keep_picture=False skips it.
                frame = self.renderer.render(scene, camera, settings, timed=timed, encode_into=target,
                                             keep_picture=False, read_back=(
                                                 False if on_gpu else True if settings.debug_view else "color"))
                if timed:
                    self._timed_at, self._timed_for = t0, (settings, preview)
            if on_gpu and frame.encoded:
                self.display.encoded()
            elif on_gpu:
                self.display.encode(self.renderer.picture_texture(), smooth)
            else:
                pixels = png_pixels(main_image(frame, settings))
        except UserError as exc:
            self.failed_key = key
            self.fail(str(exc), "render")
            return None
        except Exception as exc:  # e.g. a uniform renamed in a shader but not in its pass
            self.failed_key = key
            self.fail(f"{type(exc).__name__}: {exc}", "render")
            return None
        finally:
            for line in captured.getvalue().splitlines():  # the driver's warnings, once each
                if line not in self.warned:
                    self.warned.add(line)
                    print(line, file=sys.stderr, flush=True)
        if not on_gpu:
            self.display.upload(pixels if pixels.ndim == 3 else pixels[:, :, None], smooth)
        seconds = time.perf_counter() - t0
        self.render_times = [t for t in self.render_times if t0 - t < 1.0] + [t0]
        self.renders += 1
        self.shown_key, self.camera, self.failed_key = key, camera, None
        if frame.timings:
            self.shown_timings = dict(frame.timings)
        self.shown_preview, self.shown_seconds = preview, seconds
        self.radius = frame.radius
        if preview:
            self.previews += 1
            self.frame = None
        else:
            # The faster of the last two: a frame that compiled shaders is not the usual one.
            self._full_times = (self._full_times + [seconds])[-2:]
            self.full_seconds = min(self._full_times) if len(self._full_times) > 1 else 0.0
            self.frame, self.frame_key = frame, key
            if frame.timings:
                self.last_full = (dict(frame.timings), self.frames + 1)
            self.errors.pop("render", None)
        return frame

    def render_if_needed(self) -> None:
        now = time.monotonic()
        moving = now - self.last_motion < SETTLE_S
        if self.dirty:
            self.dirty = False
            fps = self.args.preview_fps
            if moving and fps > 0 and self.full_seconds > 1.0 / fps:
                self.render(preview_settings(self.settings, self.full_seconds, 1.0 / fps), preview=True)
            else:
                self.render(self.settings, preview=False)
        elif self.frame is None and self.shown_key is not None and not moving \
                and self.failed_key != self.key(self.settings):
            self.render(self.settings, preview=False)  # refine the last preview

    def reload_shaders(self, force: bool) -> None:
        """R (force: every program) or a saved shader file: recompile, keep the last good
        programs on an error and report it as file:line."""
        errors = self.renderer.lib.reload(force=force)
        if errors:
            self.fail("\n".join(errors) + "\nthe last good programs stay in use", "shader")
        else:
            fixed = self.errors.pop("shader", None) is not None
            n = len(self.renderer.lib.reloaded)
            if n or not fixed:
                self.say(f"reloaded {n} shader program(s)")
            else:  # the fix brought back the sources of the programs kept in use
                self.say("the shaders compile again (the programs in use are theirs)")
        self.dirty = True

    # --- saving --------------------------------------------------------------------------
    def save_screenshot(self, path=None) -> None:
        """F12: the 3D view at full settings, as `ssao render` writes it."""
        from ..images.io import write_image
        from ..images.outputs import main_image

        frame = self.full_frame()
        if frame is None:
            return
        path = Path(path) if path else fresh_path(Path.cwd(), f"{self.stem}-view", ".png")
        try:
            write_image(path, main_image(frame, self.settings, path))
        except UserError as exc:
            self.fail(str(exc))
            return
        self.say(f"saved {path}")

    def save_preset(self) -> None:
        """Ctrl+S: the current settings as a TOML preset for --preset (the camera as a comment)."""
        from ..images.io import write_text
        from ..render.settings import preset_text

        path = fresh_path(Path.cwd(), f"{self.stem}-view", ".toml")
        comment = (f"Saved by ssao view from {self.scene_path.name}.\n"
                   f"camera: {self.controls.flags()}")
        try:
            write_text(path, preset_text(self.settings, comment))
        except (OSError, UserError) as exc:
            self.fail(f"cannot save the preset {path}: {exc}")
            return
        self.say(f"saved {path} (read it with --preset {path.name}; camera: {self.controls.flags()})")

    def full_frame(self):
        """The frame at full settings for the current camera, rendered now if the last one
        was a preview, is stale or was shown from the GPU alone (the same pixels: renders are
        deterministic)."""
        if self.frame is not None and self.frame_key == self.key(self.settings) and self.frame.color is not None:
            return self.frame
        return self.render(self.settings, preview=False, read_back=True)  # bit for bit what was shown

    # --- window and input ----------------------------------------------------------------
    def _open_window(self):
        try:
            from imgui_bundle import imgui  # first: points the glfw package at its libglfw
            import glfw
            import moderngl
        except ImportError as exc:
            raise UserError(f"ssao view needs the view extra ({exc.name} is missing): pip install 'ssao[view]'") \
                from None
        self.imgui, self.glfw = imgui, glfw
        glfw.ERROR_REPORTING = "raise"
        try:
            if not glfw.init():
                raise glfw.GLFWError("glfw could not start")
        except glfw.GLFWError as exc:
            raise UserError(f"ssao view cannot open a window ({_glfw_message(exc)}): {NO_DISPLAY_HINT}") from None
        screen = None
        monitor = glfw.get_primary_monitor()
        if monitor:
            screen = tuple(glfw.get_monitor_workarea(monitor)[2:]) or None
        self.view_size, window_size = window_layout(self.settings.size, screen)
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 4)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 5)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        try:
            self.window = glfw.create_window(*window_size,
                                             f"ssao view - {self.scene_path.name}", None, None)
            glfw.make_context_current(self.window)
        except glfw.GLFWError as exc:
            glfw.terminate()
            raise DriverError(f"cannot open an OpenGL 4.5 core window ({_glfw_message(exc)})") from None
        glfw.ERROR_REPORTING = "warn"
        glfw.swap_interval(0)  # the loop paces itself; a blocked swap would hide render time
        self.ctx = moderngl.create_context(require=450)
        for cb, fn in ((glfw.set_key_callback, self._on_key), (glfw.set_scroll_callback, self._on_scroll),
                       (glfw.set_mouse_button_callback, self._on_button),
                       (glfw.set_cursor_pos_callback, self._on_cursor)):
            cb(self.window, fn)  # before ImGui's backend, which chains to them
        self.cursor = glfw.get_cursor_pos(self.window)
        imgui.create_context()
        imgui.get_io().set_ini_filename(None)  # no imgui.ini in the user's folder
        style = imgui.get_style()
        style.item_spacing, style.frame_padding = imgui.ImVec2(6, 2), imgui.ImVec2(4, 1)
        import ctypes

        imgui.backends.glfw_init_for_opengl(ctypes.cast(self.window, ctypes.c_void_p).value, True)
        imgui.backends.opengl3_init("#version 450")

    def _close_window(self) -> None:
        imgui, glfw = self.imgui, self.glfw
        imgui.backends.opengl3_shutdown()
        imgui.backends.glfw_shutdown()
        imgui.destroy_context()
        self.ctx.release()  # moderngl's hold on the window's context; the window owns the context
        glfw.destroy_window(self.window)
        glfw.terminate()

    def _wants(self, what: str) -> bool:
        io_ = self.imgui.get_io()
        return bool(io_.want_capture_mouse if what == "mouse" else io_.want_capture_keyboard)

    def _over_view(self) -> bool:
        """Whether a mouse event belongs to the 3D view: the cursor, where this event finds it
        (the cursor callbacks before it moved it there), is over the view, and no panel widget
        holds the mouse (a slider being dragged) nor is a popup open. Not ImGui's hover state,
        which is the previous frame's: a fast move onto the panel and a scroll would zoom."""
        x, y = self.cursor
        w, h = self.view_size
        if not (0 <= x < w and 0 <= y < h):
            return False
        imgui = self.imgui
        return not (imgui.is_any_item_active() or imgui.is_popup_open("", imgui.PopupFlags_.any_popup_id))

    def _on_key(self, window, key, scancode, action, mods) -> None:
        if action not in (self.glfw.PRESS, self.glfw.REPEAT) or self._wants("keyboard"):
            return
        self.pending.append(("key", (key, mods, action)))

    def handle_pending(self) -> None:
        """The view's input, in the order it came, once ImGui has taken every event queued before
        it: ImGui spreads a click over two frames, and a key after a click on the panel (F12,
        Ctrl+S) must see the click's effect. Called after the panel is drawn; input waits at
        most a few frames (continuous mouse motion would keep ImGui's queue from emptying)."""
        if not self.pending:
            return
        drained = self.imgui.get_current_context().input_events_queue.size() == 0
        self.pending_frames += 1
        if not drained and self.pending_frames < PENDING_MAX_FRAMES:
            return
        todo, self.pending, self.pending_frames = self.pending, [], 0
        for what, args in todo:
            if what == "key":
                self.handle_key(*args)
            elif what == "zoom":
                self.move_camera(self.controls.zoomed(args))
            elif what == "orbit":
                self.move_camera(self.controls.orbited(*args))
            elif what == "pan" and self.camera is not None:
                centre = np.asarray(self.scene.centre, dtype=float) + self.controls.translate
                delta = pan_delta(self.camera, centre, *args, self.view_size[1])
                self.move_camera(self.controls.moved(delta, self.decimals))

    def handle_key(self, key, mods, action) -> None:
        g = self.glfw
        ctrl = bool(mods & g.MOD_CONTROL)
        if key == g.KEY_ESCAPE:
            g.set_window_should_close(self.window, True)
        elif key == g.KEY_S and ctrl:
            if action == g.PRESS:
                self.save_preset()
        elif key == g.KEY_F12:
            if action == g.PRESS:
                self.save_screenshot()
        elif key == g.KEY_R and not ctrl:
            if action == g.PRESS:
                self.reload_shaders(force=True)
        elif not ctrl:
            axes = {g.KEY_A: (0, -1), g.KEY_D: (0, 1), g.KEY_S: (1, -1), g.KEY_W: (1, 1),
                    g.KEY_Q: (2, -1), g.KEY_E: (2, 1)}
            if key in axes:
                axis, sign = axes[key]
                delta = [0.0, 0.0, 0.0]
                delta[axis] = sign * key_step(self.scene.diagonal)
                self.move_camera(self.controls.moved(delta, self.decimals))

    def _on_scroll(self, window, dx, dy) -> None:
        if self._over_view():
            self.pending.append(("zoom", dy))

    def _on_button(self, window, button, action, mods) -> None:
        g = self.glfw
        x, y = self.cursor  # where the button went down, not where the cursor is by now
        if action == g.PRESS and self.drag is None and self._over_view():
            self.drag = (button, x, y)
        elif action == g.RELEASE and self.drag is not None and self.drag[0] == button:
            self.drag = None

    def _on_cursor(self, window, x, y) -> None:
        self.cursor = (x, y)
        if self.drag is None:
            return
        button, x0, y0 = self.drag
        dx, dy = x - x0, y - y0
        self.drag = (button, x, y)
        if button == self.glfw.MOUSE_BUTTON_LEFT:
            self.pending.append(("orbit", (dx, dy)))
        elif button == self.glfw.MOUSE_BUTTON_MIDDLE:
            self.pending.append(("pan", (dx, dy)))

    # --- file watching -------------------------------------------------------------------
    def _start_watch(self) -> None:
        self.watcher = None
        if self.args.no_watch:
            return
        try:
            import watchfiles  # noqa: F401
        except ImportError:
            print("warning: watchfiles is not installed: files are not watched (R reloads the shaders)",
                  file=sys.stderr)
            return
        self._watch_scene()

    def _watch_scene(self) -> None:
        """(Re)start the watcher on the shader folder, the scene's files and the preset."""
        if self.args.no_watch:
            return
        from .reload import ChangeWatcher, scene_files
        from ..render.settings import bundled_presets

        old = getattr(self, "watcher", None)
        if old is not None:
            old.stop()
        self.scene_deps = set(scene_files(self.scene_path))
        self.preset_file = None
        if self.args.preset:
            p = Path(self.args.preset)
            self.preset_file = (p if p.exists() else bundled_presets()[self.args.preset]).resolve()
        watched = sorted(self.scene_deps | ({self.preset_file} if self.preset_file else set()))
        self.watcher = ChangeWatcher(Path(self.renderer.lib.root).resolve(), watched).start()

    def poll_watch(self) -> None:
        if getattr(self, "watcher", None) is None:
            return
        try:
            changed = self.watcher.wait(timeout=0)
        except UserError as exc:
            self.fail(str(exc))
            self.watcher.stop()
            self.watcher = None
            return
        if not changed:
            return
        changed = {Path(c).resolve() for c in changed}
        glsl = Path(self.renderer.lib.root).resolve()
        if any(c.is_relative_to(glsl) for c in changed):
            self.reload_shaders(force=False)
        if changed & self.scene_deps:
            try:
                self.set_scene(self._load(self.scene_path))
                self.say(f"reloaded {self.scene_path.name}")
            except UserError as exc:
                self.fail(str(exc))
        if self.preset_file in changed:
            try:
                self.reload_settings()
                self.say(f"reloaded {self.preset_file.name}")
            except UserError as exc:
                self.fail(str(exc))

    # --- the panel -----------------------------------------------------------------------
    def draw_panel(self, fb_size) -> None:
        from .view_panel import draw_controls, panel_controls, scene_choices

        imgui = self.imgui
        win_w, win_h = self.glfw.get_window_size(self.window)
        imgui.set_next_window_pos((max(0, win_w - PANEL_WIDTH), 0))
        imgui.set_next_window_size((PANEL_WIDTH, win_h))
        flags = (imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse)
        imgui.begin("ssao view", None, flags)
        imgui.push_item_width(PANEL_WIDTH * 0.5)

        def model():  # the bundled scenes, this file and the scene files beside it
            if getattr(self, "_scenes_for", None) != self.scene_path:
                self._scenes, self._scenes_for = scene_choices(self.scene_path), self.scene_path
            labels = [label for label, _ in self._scenes]
            idx = next((i for i, (_, p) in enumerate(self._scenes) if p == self.scene_path), 0)
            changed, idx = imgui.combo("Model", idx, labels)
            if changed:
                self.switch_scene(self._scenes[idx][1])

        if not hasattr(self, "_controls"):
            self._controls = panel_controls(self.parser)
        changes = draw_controls(imgui, self._controls, self.settings,
                                supported_samples=self.renderer.supported_samples(),
                                auto_radius=getattr(self, "radius", 0.0), after={"msaa": model},
                                rects=self.rects)
        for name, value in changes.items():
            self.set_setting(name, value)
        self._draw_presets()
        imgui.pop_item_width()
        imgui.separator_text("camera")
        imgui.text_wrapped(self.steady_text("camera", self.controls.flags()))
        if self.view_size != self.settings.size:
            imgui.text_wrapped(f"shown at {self.view_size[0]}x{self.view_size[1]} to fit the screen; renders and "
                               f"screenshots are {self.settings.width}x{self.settings.height}")
        if imgui.small_button("reset camera"):
            self.move_camera(self.cli_controls)
        self._draw_timings()
        below = win_h - self.view_size[1]
        if below < BELOW_VIEW_MIN:  # no room under the view: messages and keys go here
            self._draw_messages()
            if imgui.collapsing_header("keys"):
                for k, what in KEYS_HELP:
                    imgui.bullet_text(f"{k}: {what}")
        imgui.end()
        if self.shown_key is None and self.errors:
            self._draw_no_image(win_w, win_h)
        elif below >= BELOW_VIEW_MIN:
            imgui.set_next_window_pos((0, self.view_size[1]))
            imgui.set_next_window_size((max(1, win_w - PANEL_WIDTH), below))
            imgui.begin("##below", None, flags | imgui.WindowFlags_.no_title_bar)
            half = len(KEYS_HELP) // 2
            rows = [f"{left[0]:<12}{left[1]:<26}{right[0]:<8}{right[1]}"
                    for left, right in zip(KEYS_HELP[:half], KEYS_HELP[half:])]
            if max(imgui.calc_text_size(r).x for r in rows) > imgui.get_content_region_avail().x:
                rows = [f"{k:<12}{what}" for k, what in KEYS_HELP]  # a narrow view: one column
            for row in rows:
                imgui.text(row)
            self._draw_messages()
            imgui.end()

    def no_image_reason(self) -> str:
        """Why the view has shown no image yet: the first line of the error that stopped it."""
        text = self.errors.get("render") or self.errors.get("shader") or next(iter(self.errors.values()), "")
        return (text.splitlines() or ["no frame rendered"])[0]

    def _draw_no_image(self, win_w, win_h) -> None:
        """No frame rendered yet (e.g. shaders broken from the start): the error, in red, in the
        whole column left of the panel, where the image would be, with what to do and the keys;
        the panel stays usable."""
        imgui = self.imgui
        flags = (imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse
                 | imgui.WindowFlags_.no_title_bar)
        imgui.set_next_window_pos((0, 0))
        imgui.set_next_window_size((max(1, win_w - PANEL_WIDTH), win_h))
        imgui.begin("##no-image", None, flags)
        imgui.push_style_color(imgui.Col_.text, (1.0, 0.35, 0.3, 1.0))
        imgui.text_wrapped("no image: the first render failed")
        for text in self.errors.values():
            imgui.text_wrapped(text)
        imgui.pop_style_color()
        imgui.text_wrapped("Fix the shader (saved files are reloaded; R reloads them all) or change a "
                           "setting in the panel.")
        if self.status:
            imgui.text_wrapped(self.status)
        imgui.separator()
        for k, what in KEYS_HELP:
            imgui.text_wrapped(f"{k}: {what}")
        imgui.end()

    def _draw_messages(self) -> None:
        imgui = self.imgui
        if self.errors:
            imgui.push_style_color(imgui.Col_.text, (1.0, 0.35, 0.3, 1.0))
            for text in self.errors.values():
                imgui.text_wrapped(text)
            imgui.pop_style_color()
        if self.status:
            imgui.text_wrapped(self.status)

    def _draw_presets(self) -> None:
        from ..render.settings import bundled_presets, load_preset

        imgui = self.imgui
        names = list(bundled_presets())
        if imgui.begin_combo("Preset", "load..."):
            for name in names:
                if imgui.selectable(name, False)[0]:
                    try:
                        # the technique first: the preset's quality level is its engine's
                        for k, v in sorted(load_preset(name).items(), key=lambda kv: kv[0] != "technique"):
                            self.set_setting(k, v)
                    except UserError as exc:
                        self.fail(str(exc))
            imgui.end_combo()

    def steady_text(self, name: str, text: str) -> str:
        """`text` as the panel shows it: a new value at most every PANEL_REFRESH_S, so numbers
        that change every frame (the per-pass times, the fps, a spinning camera's flags) can be
        read, and the panel's pixels stay the same between refreshes (compose draws it again
        only then). A value that changes after a quiet spell shows at once; the last one of a
        burst shows within PANEL_REFRESH_S (the loop wakes every IDLE_WAIT_S)."""
        now = time.monotonic()
        shown = self._steady.setdefault(name, (now, text))
        if shown[1] != text and now - shown[0] >= PANEL_REFRESH_S:
            self._steady[name] = shown = (now, text)
        return shown[1]

    def _draw_timings(self) -> None:
        imgui = self.imgui
        imgui.separator_text("GPU time per pass")
        timings = getattr(self, "shown_timings", {})
        times = self.render_times
        fps = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 2 and times[-1] > times[0] else 0.0
        shown = getattr(self, "shown_seconds", 0.0) * 1e3
        kind = "preview" if getattr(self, "shown_preview", False) else "full"
        rows = [f"{name:<12} {ms:8.2f} ms" for name, ms in timings.items()]
        rows.append(f"{'total':<12} {sum(timings.values()):8.2f} ms")
        rows.append(f"frame {shown:.1f} ms ({kind}); " + (f"{fps:.1f} fps" if fps else "idle"))
        for row in self.steady_text("timings", "\n".join(rows)).split("\n"):
            imgui.text(row)

    # --- the loop ------------------------------------------------------------------------
    def run(self) -> int:
        from ..render.pipeline import Renderer

        args = self.args
        if args.backend != "auto" or args.device is not None:
            print("warning: --backend and --device do not apply to ssao view: it renders in its window's "
                  "OpenGL context", file=sys.stderr)
        self._open_window()
        self.display = None
        self.watcher = None
        self.renderer = None
        try:
            self.renderer = Renderer(ctx=self.ctx, glsl_dir=args.glsl_dir)
            self.renderer.check(self.settings)  # a bad --msaa or --size before the first frame
            self.display = Display(self.ctx, self.renderer.lib)
            self.blitter = _Blitter(self.glfw.get_proc_address)
            self._start_watch()
            return self._loop()
        finally:
            if self.watcher is not None:
                self.watcher.stop()
            self._release_chrome()
            if self.display is not None:
                self.display.release()
            if self.renderer is not None:
                self.renderer.release()
            self._close_window()

    def _loop(self) -> int:
        glfw, imgui, args = self.glfw, self.imgui, self.args
        t_first = None
        while True:
            busy = self.dirty or args.spin or self.pending or (self.frame is None and self.shown_key is not None)
            if busy:
                glfw.poll_events()
            else:
                glfw.wait_events_timeout(IDLE_WAIT_S)
            self.poll_watch()
            if args.spin:
                self.move_camera(self.controls.orbited(-args.spin / ORBIT_DEG_PER_PIXEL, 0.0))
            imgui.backends.opengl3_new_frame()
            imgui.backends.glfw_new_frame()
            imgui.new_frame()
            fb_w, fb_h = glfw.get_framebuffer_size(self.window)
            self.draw_panel((fb_w, fb_h))
            self.handle_pending()
            imgui.render()
            self.render_if_needed()
            self.renderer.make_current()
            self.compose(fb_w, fb_h)
            self.frames += 1
            if self.frames == 1:
                w, h = self.settings.size
                t_first = time.perf_counter()
                layout = os.environ.get("SSAO_VIEW_LAYOUT")
                if layout:  # for tests and scripts that click the panel
                    import json

                    from ..images.io import write_text

                    write_text(layout, json.dumps({k: [round(v) for v in r] for k, r in self.rects.items()}))
                shown = "" if self.view_size == (w, h) else f", shown at {self.view_size[0]}x{self.view_size[1]}"
                print(f"opened {self.scene_path.name} at {w}x{h} (window {fb_w}x{fb_h}{shown})", flush=True)
            if glfw.window_should_close(self.window) or (args.exit_after and self.frames >= args.exit_after):
                if args.window_screenshot:  # the last frame as drawn, before the swap
                    self._save_window(args.window_screenshot, fb_w, fb_h)
                break
            glfw.swap_buffers(self.window)
        elapsed = time.perf_counter() - t_first if t_first else 0.0
        fps = (self.frames - 1) / elapsed if elapsed > 0 else 0.0
        print(f"view: {self.frames} frames, {self.renders} renders ({self.previews} previews) in {elapsed:.2f} s: "
              f"{fps:.1f} fps", flush=True)
        print(f"camera: {self.controls.flags()}", flush=True)
        if args.timings:
            self._print_timings()
        if self.shown_key is None:
            # Nothing was ever shown (shaders broken from the start, a scene that cannot be
            # drawn): the session failed, whatever the window showed meanwhile.
            print(f"error: ssao view closed without rendering a frame: {self.no_image_reason()}", file=sys.stderr)
            return 2
        if args.screenshot:
            frame = self.full_frame()
            if frame is None:
                print("error: no screenshot written: the last render failed", file=sys.stderr)
                return 2
            from ..images.io import write_image
            from ..images.outputs import main_image

            write_image(args.screenshot, main_image(frame, self.settings, args.screenshot))
            print(args.screenshot, flush=True)
        return 0

    def _print_timings(self) -> None:
        """--timings: the passes of the last full frame, whatever followed it (--spin previews),
        or why there is none."""
        from .plan import print_timings

        if self.last_full is None:
            why = (f"every render failed: {self.no_image_reason()}" if self.renders == 0 else
                   "every frame was a preview while the camera moved (--preview-fps 0 renders full frames)")
            print(f"timings: no full frame was rendered: {why}", flush=True)
            return
        timings, number = self.last_full
        w, h = self.settings.size
        print(f"timings of the last full frame (frame {number} of {self.frames}, {w}x{h}):", flush=True)
        print_timings(timings)
        sys.stdout.flush()

    def compose(self, fb_w: int, fb_h: int) -> None:
        """The window's picture: the background, the view's image and ImGui's panel over them.
        The panel (with the background around the image) is kept in a framebuffer of its own
        and drawn again only when ImGui's draw data changes (chrome_signature), then copied in
        each frame; where ImGui draws over the image (a popup, a tooltip) or cannot be compared,
        everything is drawn straight into the window. On llvmpipe the clear and the panel's
        draw took about 7 ms of a 65 ms frame at 640x480; the copy takes about 0.1."""
        if fb_w <= 0 or fb_h <= 0:  # minimized: nothing to draw into
            return
        imgui, ctx = self.imgui, self.ctx
        draw_data = imgui.get_draw_data()
        shown = self.display.shows
        sig, over = (None, True)
        if CACHE_CHROME and self.blitter.usable:
            rect = (0, 0, *self.view_size) if shown else None
            sig, over = chrome_signature(draw_data, rect, getattr(imgui, "VERTEX_SIZE", 20),
                                         getattr(imgui, "INDEX_SIZE", 4), known=self._chrome_known)
            self._chrome_known = (sig, rect, over) if sig is not None else None
        if sig is None or over:
            self._chrome_sig = None
            ctx.screen.use()
            ctx.viewport = (0, 0, fb_w, fb_h)
            ctx.clear(*BACKGROUND)
            self.display.draw(fb_h, self.view_size, self.blitter)
            imgui.backends.opengl3_render_draw_data(draw_data)
            return
        chrome = self._chrome
        if chrome is None or chrome.size != (fb_w, fb_h):
            self._release_chrome()
            tex = ctx.texture((fb_w, fb_h), 4)
            try:
                self._chrome = chrome = ctx.framebuffer([tex])
            except Exception:
                tex.release()
                raise
        if sig != self._chrome_sig:
            chrome.use()
            ctx.viewport = (0, 0, fb_w, fb_h)
            ctx.clear(*BACKGROUND)
            imgui.backends.opengl3_render_draw_data(draw_data)
            self._chrome_sig = sig
        # the chrome around the image (right of it, and below it), then the image
        vw, vh = (min(v, f) for v, f in zip(self.view_size, (fb_w, fb_h))) if shown else (0, 0)
        for x0, y0, x1, y1 in ((vw, 0, fb_w, fb_h), (0, 0, vw, fb_h - vh)):  # bottom-left origin
            if x1 > x0 and y1 > y0:
                self.blitter.blit(chrome.glo, (x0, y0, x1, y1), (x0, y0, x1, y1))
        ctx.screen.use()
        ctx.viewport = (0, 0, fb_w, fb_h)
        self.display.draw(fb_h, self.view_size, self.blitter)

    def _release_chrome(self) -> None:
        if self._chrome is not None:
            self._chrome.color_attachments[0].release()
            self._chrome.release()
        self._chrome = self._chrome_sig = None

    def _save_window(self, path, fb_w, fb_h) -> None:
        """The whole window (view and panel) as drawn, before the swap."""
        from ..images.io import write_image

        raw = self.ctx.screen.read(viewport=(0, 0, fb_w, fb_h), components=3)
        write_image(path, np.frombuffer(raw, np.uint8).reshape(fb_h, fb_w, 3)[::-1])


def _glfw_message(exc) -> str:
    text = str(exc)
    if "b'" in text:  # pyglfw: "(65550) b'X11: Failed to open display :9'"
        text = text.split("b'", 1)[1].rstrip("'")
    return text
