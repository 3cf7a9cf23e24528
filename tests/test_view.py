"""`ssao view`: the panel built from the flags, the camera controls as render flags, presets
saved by Ctrl+S, and, under Xvfb with real xdotool input, the window itself: its screenshot
equals `ssao render`, keys and the mouse move the camera, a shader typo is reported and
survived."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import require_fetched, run_cli
from ssao.images import io as images
from ssao.render.settings import DEBUG_VIEWS, FLAT_NAMES, TECHNIQUES, RenderSettings, apply_flat, load_preset, preset_text
from ssao.render.shaders import default_glsl_dir

SIZE = ("--size", "160x120")


def _view_parser():
    import argparse

    from ssao.cli import view_cmd

    sub = argparse.ArgumentParser().add_subparsers()
    view_cmd.register(sub)
    return sub.choices["view"]


# --- no display needed ------------------------------------------------------------------------
def test_panel_has_the_whitepapers_controls_built_from_the_flags():
    from ssao.apps.view_panel import panel_controls, setting_value

    parser = _view_parser()
    controls = {c.name: c for c in panel_controls(parser)}
    assert [c.name for c in panel_controls(parser)][:6] == ["msaa", "technique", "quality", "half_res", "diffuse", "ao"]
    assert controls["technique"].choices == TECHNIQUES
    quality = next(a for a in parser._actions if a.dest == "quality")
    assert controls["quality"].choices == tuple(quality.choices)
    assert controls["debug_view"].choices == ("none",) + DEBUG_VIEWS
    for name in ("half_res", "diffuse", "ao", "blur"):
        assert controls[name].kind == "check", name
    for name in ("radius_scale", "angle_bias", "directions", "steps", "attenuation", "contrast", "blur_radius",
                 "blur_sharpness", "edge_threshold"):
        assert controls[name].kind in ("int", "float"), name
    assert controls["radius"].kind == "radius"
    # every setting flag of the parser that is a choice, a switch or a number has a widget
    default = RenderSettings()
    flags = {a.dest for a in parser._actions if a.dest in FLAT_NAMES and (
        a.choices or a.nargs == 0 or a.type in (int, float) or a.dest == "radius"
        or type(setting_value(default, a.dest)) in (int, float))}
    assert flags == set(controls)


def test_a_dragged_slider_gives_the_float32_it_shows_not_its_float64_dust():
    """ImGui's sliders hold float32: 0.498 comes back as 0.49799999594688416, and a preset saved
    with Ctrl+S should say 0.498 (the same float32 on the GPU)."""
    from types import SimpleNamespace

    from ssao.apps.view_panel import draw_controls, panel_controls

    dust = float(np.float32(0.498))
    assert dust != 0.498

    class FakeImgui:  # every widget unchanged, but the radius-scale and radius sliders dragged to 0.498
        SliderFlags_ = SimpleNamespace(logarithmic=1)
        SelectableFlags_ = SimpleNamespace(disabled=1)

        def slider_float(self, label, value, lo, hi, fmt, flags=0):
            return (True, dust) if label.startswith(("Radius scale", "Radius  (auto)")) else (False, value)

        def __getattr__(self, name):
            if name in ("slider_int", "combo", "checkbox"):
                return lambda label, value, *a: (False, value)
            if name in ("get_item_rect_min", "get_item_rect_max"):
                return lambda: (0.0, 0.0)
            return lambda *a, **k: False

    changes = draw_controls(FakeImgui(), panel_controls(_view_parser()), RenderSettings(), supported_samples=(1,),
                            auto_radius=0.5)
    assert changes == {"radius_scale": 0.498, "radius": 0.498}
    assert preset_text(RenderSettings().with_overrides(**changes), "x").count("= 0.498\n") == 2


@pytest.mark.parametrize("technique", TECHNIQUES)
@pytest.mark.parametrize("blur_mode", ["bilateral", "detail"])
def test_slider_ranges_are_valid_settings_around_the_defaults(technique, blur_mode):
    """Under every technique and blur mode, as the panel shows them: each slider's default
    lies on it, both its ends and every quality choice are valid settings."""
    from ssao.apps.view_panel import for_settings, panel_controls, setting_value

    default = RenderSettings().with_overrides(technique=technique, blur_mode=blur_mode)
    for c in map(lambda c: for_settings(c, default), panel_controls(_view_parser())):
        if c.name == "quality":
            assert setting_value(default, "quality") in c.choices
            for q in c.choices:
                assert default.with_overrides(quality=q).ao.technique == technique
        if c.kind not in ("int", "float"):
            continue
        value = setting_value(default, c.name)
        assert value is None or c.lo <= value <= c.hi, c  # None: automatic (shown as such)
        for v in (c.lo, c.hi):  # both ends pass the settings' own range checks
            apply_flat(default, {c.name: int(v) if c.kind == "int" else float(v)})


def test_the_panel_offers_each_engine_its_own_quality_levels_and_directions():
    from ssao.render.settings import MAX_SLICES, QUALITIES, SLICE_QUALITIES
    from ssao.apps.view_panel import for_settings, panel_controls, technique_fits

    controls = {c.name: c for c in panel_controls(_view_parser())}
    bitmask, hbao = RenderSettings(), RenderSettings().with_overrides(technique="hbao")
    assert bitmask.ao.technique == "bitmask"  # the default
    assert for_settings(controls["quality"], bitmask).choices == tuple(SLICE_QUALITIES)
    assert for_settings(controls["quality"], hbao).choices == QUALITIES
    assert for_settings(controls["directions"], bitmask).hi == MAX_SLICES
    assert for_settings(controls["directions"], hbao).hi == 32
    # 32 directions in hbao: switching to the bitmask first brings them down to its 16 slices
    many = hbao.with_overrides(directions=32)
    fits = technique_fits(many, "bitmask")
    assert fits == {"directions": MAX_SLICES}
    assert many.with_overrides(**fits, technique="bitmask").gtao.level("bitmask") == (MAX_SLICES, 20)
    assert technique_fits(many, "raymarch") == {} and technique_fits(hbao, "bitmask") == {}


def test_a_new_setting_flag_gets_a_widget_without_code_change(monkeypatch):
    from ssao.render import settings
    from ssao.apps import view_panel

    parser = _view_parser()
    group = next(g for g in parser._action_groups if g.title == "ambient occlusion")
    group.add_argument("--made-up-thickness", type=float, default=None)
    group.add_argument("--made-up-mode", choices=("a", "b"), default=None)
    group.add_argument("--made-up-count", type=lambda t: int(t), default=None)  # a parser of its own
    monkeypatch.setitem(settings.FLAT_NAMES, "made_up_thickness", ("ao", "contrast"))
    monkeypatch.setitem(settings.FLAT_NAMES, "made_up_mode", ("ao", "technique"))
    monkeypatch.setitem(settings.FLAT_NAMES, "made_up_count", ("ao", "steps"))
    controls = {c.name: c for c in view_panel.panel_controls(parser)}
    assert controls["made_up_thickness"].kind == "float"
    assert controls["made_up_count"].kind == "int"  # from the setting's default
    assert controls["made_up_mode"].kind == "combo" and controls["made_up_mode"].choices == ("a", "b")
    assert controls["made_up_thickness"].label == "Made up thickness"


def test_switching_technique_in_the_panel_keeps_valid_settings_and_replays_them(capsys):
    """The panel's edits on a window-less view: HBAO's 32 directions come down to the
    bitmask's 16 slices when switching (and it says so), and each engine's quality level
    survives a reload of the flags (a preset file changed) in the order it was set."""
    from ssao.apps.view import ViewApp

    parser = _view_parser()
    app = ViewApp(parser.parse_args(["room", *SIZE]), parser)
    assert app.settings.ao.technique == "bitmask"
    for name, value in [("quality", "ultra"), ("technique", "hbao"), ("quality", "high"), ("directions", 20),
                        ("directions", 32), ("technique", "bitmask")]:
        app.set_setting(name, value)
    assert "error" not in capsys.readouterr().err and not app.errors
    s = app.settings
    assert s.ao.technique == "bitmask" and s.gtao.level("bitmask") == (16, 28)  # ultra's steps, 16 slices
    assert s.hbao.quality == "high" and s.gtao.quality == "ultra"
    assert app.status == "directions 32 -> 16 for bitmask"
    app.reload_settings()
    assert app.settings == s
    app.set_setting("quality", "normal")  # HBAO's, not the bitmask's: refused, nothing changes
    assert "quality must be one of low, medium, high, ultra" in app.errors["input"] and app.settings == s


def test_settings_of_another_engine_are_greyed_out():
    from ssao.apps.view_panel import applies

    assert applies("angle_bias", "hbao") and not applies("angle_bias", "raymarch")
    assert applies("rays_per_dir", "raymarch") and not applies("rays_per_dir", "hbao")
    assert applies("directions", "hbao") and applies("directions", "raymarch")
    # the default technique: its quality level and thickness apply, HBAO's angle bias and the
    # attenuation (the slice engines fall off by falloff_range, and gtao only) do not
    assert applies("quality", "bitmask") and applies("thickness_fraction", "bitmask")
    assert not applies("angle_bias", "bitmask") and not applies("attenuation", "bitmask")
    assert not applies("falloff_range", "bitmask") and applies("falloff_range", "gtao")
    assert not applies("quality", "raymarch") and not applies("thickness", "gtao")


def test_saved_preset_reads_back_as_the_same_settings(tmp_path):
    s = RenderSettings().with_overrides(size="320x200", quality="high", msaa="8q", radius=0.37, radius_scale=1.25,
                                        debug_view="depth", blur=False, half_res=True, directions=7, seed=3,
                                        attenuation=0.1 + 0.2, diffuse=False)
    path = tmp_path / "p.toml"
    path.write_text(preset_text(s, "a comment\ncamera: --zoom 2"))
    assert path.read_text().startswith("# a comment\n# camera: --zoom 2\n")
    assert apply_flat(RenderSettings(), load_preset(str(path))) == s
    assert apply_flat(RenderSettings(), load_preset_text(preset_text(RenderSettings()), tmp_path)) == RenderSettings()
    # each engine's quality level is the flat name quality: the technique's own is saved
    for technique, quality in (("hbao", "low"), ("gtao", "ultra"), ("bitmask", "medium")):
        s = RenderSettings().with_overrides(technique=technique, quality=quality, blur_mode="bilateral")
        assert f'quality = "{quality}"' in preset_text(s)
        assert apply_flat(RenderSettings(), load_preset_text(preset_text(s), tmp_path)) == s


def load_preset_text(text, folder):
    p = folder / "q.toml"
    p.write_text(text)
    return load_preset(str(p))


def test_camera_controls_print_as_render_flags_that_parse_back():
    from ssao.cli.main import build_parser
    from ssao.cli.options import camera_controls
    from ssao.apps.view import Controls

    c = Controls().orbited(37, -13).zoomed(3).moved((0.1, -0.2, 0.3), 6).moved((0.2, 0, 0), 6)
    assert c.orbit == (-9.25, -3.25) and c.translate == (0.3, -0.2, 0.3)
    assert abs(c.zoom - 1.1 ** 3) < 1e-9
    args = build_parser().parse_args(["render", *c.flags().split()])
    assert camera_controls(args) == {**c.kwargs(), "fovy": None}
    assert Controls().orbited(0, 1e4).orbit[1] == 90.0  # pitch held within +-90


def test_pan_follows_the_cursor_in_the_camera_plane():
    from ssao.scene.camera import Camera
    from ssao.apps.view import pan_delta

    cam = Camera(pose=np.eye(4))  # at the origin, looking down -Z, 60 degrees
    d = pan_delta(cam, (0, 0, -10), 12, 0, 120)
    assert d[0] > 0 and d[1] == 0 and d[2] == 0
    assert abs(d[0] - 12 * 2 * 10 * np.tan(np.radians(30)) / 120) < 1e-12
    assert pan_delta(cam, (0, 0, -10), 0, 5, 120)[1] < 0  # dragging down moves the model down


def test_window_layout_fits_the_screen():
    from ssao.apps.view import MIN_WINDOW_HEIGHT, PANEL_WIDTH, window_layout

    assert window_layout((640, 480), (1920, 1080)) == ((640, 480), (640 + PANEL_WIDTH, MIN_WINDOW_HEIGHT))
    shown, window = window_layout((1600, 1200), (1280, 1024))
    assert shown == (920, 690) and window == (920 + PANEL_WIDTH, MIN_WINDOW_HEIGHT)
    shown, window = window_layout((1600, 1200), (1280, 600))
    assert shown == (800, 600) and window == (800 + PANEL_WIDTH, 600)
    assert window_layout((160, 120), None) == ((160, 120), (160 + PANEL_WIDTH, MIN_WINDOW_HEIGHT))


def test_key_step_and_fresh_names(tmp_path):
    from ssao.apps.view import fresh_path, key_step

    assert key_step(26.0) == 0.5 and key_step(8.9) == 0.2 and key_step(100.0) == 2.0
    (tmp_path / "room-view-1.png").write_text("keep")
    assert fresh_path(tmp_path, "room-view", ".png") == tmp_path / "room-view-2.png"
    assert (tmp_path / "room-view-1.png").read_text() == "keep"


def test_fixing_a_shader_typo_says_so_though_no_program_changed(capsys):
    """The fix restores the sources of the programs kept in use: nothing recompiles, and the
    message says the shaders compile again rather than 'reloaded 0'."""
    from types import SimpleNamespace

    from ssao.apps.view import ViewApp

    lib = SimpleNamespace(errors=["glsl/hbao.frag:111: error: oops"], reloaded=[])
    lib.reload = lambda force: lib.errors
    app = object.__new__(ViewApp)
    app.renderer, app.errors, app.status, app.dirty = SimpleNamespace(lib=lib), {}, "", False
    app.reload_shaders(force=False)
    assert "hbao.frag:111" in app.errors["shader"] and "error: glsl/hbao.frag:111" in capsys.readouterr().err
    lib.errors = []
    app.reload_shaders(force=False)
    assert "shader" not in app.errors and app.status == "the shaders compile again (the programs in use are theirs)"
    lib.reloaded = ["hbao"]
    app.reload_shaders(force=True)
    assert app.status == "reloaded 1 shader program(s)"


def test_model_list_has_bundled_scenes_the_file_and_its_neighbours(tmp_path):
    from ssao.scene.scene import bundled_scenes
    from ssao.apps.view_panel import scene_choices

    for name in ("a.glb", "b.OBJ", "c.txt", "d.stl"):
        (tmp_path / name).write_text("")
    got = scene_choices(tmp_path / "a.glb")
    labels = [label for label, _ in got]
    assert labels[:len(bundled_scenes())] == list(bundled_scenes())
    assert labels[len(bundled_scenes()):] == ["a.glb", "b.OBJ", "d.stl"]
    assert [label for label, _ in scene_choices(bundled_scenes()["room"])] == list(bundled_scenes())


def test_translate_moves_a_scene_without_camera_in_the_picture():
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import from_arrays

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    scene = from_arrays(pos, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3]]))  # no camera in it
    _, still = scene_camera(scene)
    moved, cam = scene_camera(scene, translate=(1.0, 0.0, 0.0))
    assert np.array_equal(cam.pose, still.pose)  # the camera stays, the model moves
    assert np.allclose(moved.bounds, scene.bounds + [1.0, 0.0, 0.0])


def test_png_pixels_are_what_the_png_holds(tmp_path):
    rng = np.random.default_rng(1)
    a = rng.random((7, 5, 3), dtype=np.float32) * 1.2 - 0.1
    images.write_image(tmp_path / "a.png", a)
    assert np.array_equal(images.png_pixels(a), np.rint(images.read_image(tmp_path / "a.png") * 255).astype(np.uint8))


def test_without_a_display_it_exits_2_with_one_line_naming_render_and_watch():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "ssao", "view", "room"], capture_output=True, text=True, env=env,
                       timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert "ssao render" in lines[0] and "ssao watch" in lines[0]
    r = run_cli("view", "room", env={"DISPLAY": ":65000", "WAYLAND_DISPLAY": ""})  # no server there
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "ssao render" in lines[0], r.stderr


def _app(*argv):
    from ssao.apps.view import ViewApp

    parser = _view_parser()
    return ViewApp(parser.parse_args([str(a) for a in argv]), parser)


def _render_camera(*argv):
    from ssao.cli.main import build_parser
    from ssao.cli.render_cmd import place_camera, plan
    from ssao.scene.scene import load_scene

    job = plan(build_parser().parse_args(["render", *map(str, argv)]))
    return place_camera(job, load_scene(job.scene_path))[1]


@pytest.mark.parametrize("extra", [(), ("--orbit=20,5", "--zoom", "1.5")], ids=["view", "view-moved"])
def test_a_view_name_opens_the_views_model_with_the_views_camera(room_view, extra):
    """`ssao view VIEW` places the camera as `ssao render VIEW` does, the controls on top of
    it; reset camera goes back there."""
    app = _app(room_view, *extra)
    assert app.scene_path.name == "room.glb" and app.stem == room_view
    cam = app.scene_and_camera()[1]
    want = _render_camera(room_view, *extra)
    assert np.array_equal(cam.pose, want.pose) and cam.yfov == want.yfov and cam.znear == want.znear
    assert not np.array_equal(cam.pose, _render_camera("room", *extra).pose)  # not the file's camera


def test_eye_and_target_place_the_camera_and_print_back():
    from ssao.cli.main import build_parser
    from ssao.cli.options import camera_controls

    flags = ("--eye=5,2.5,5", "--target=1,0.5,1", "--orbit=10,0")
    app = _app("room", *flags)
    cam = app.scene_and_camera()[1]
    assert np.array_equal(cam.pose, _render_camera("room", *flags).pose)
    printed = app.controls.flags().split()
    assert camera_controls(build_parser().parse_args(["render", "room", *printed])) == app.controls.kwargs()


# --- a real window under Xvfb -----------------------------------------------------------------
def _xvfb(screen):
    """An Xvfb server of our own on a free display number (Xvfb picks it: -displayfd)."""
    if not (shutil.which("Xvfb") and shutil.which("xdotool")):
        yield None  # the tests using it skip (or fail in CI) through needs_system
        return
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", f"{screen}x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    assert number.isdigit(), "Xvfb did not report its display"
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


@pytest.fixture(scope="module")
def xdisplay():
    yield from _xvfb("1280x1024")


@pytest.fixture
def small_xdisplay():
    yield from _xvfb("480x360")


class View:
    """`ssao view` running on the test display; stdout and stderr collected line by line."""

    def __init__(self, display, *args, cwd=None, env=None):
        e = dict(os.environ, DISPLAY=display, **(env or {}))
        e.pop("WAYLAND_DISPLAY", None)
        self.proc = subprocess.Popen([sys.executable, "-m", "ssao", "view", *map(str, args)], cwd=cwd, env=e,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.display = display
        self.out: list[str] = []
        self.err: list[str] = []
        self.readers = [threading.Thread(target=lambda s=stream, k=sink: [k.append(line.rstrip("\n")) for line in s],
                                         daemon=True) for stream, sink in ((self.proc.stdout, self.out),
                                                                           (self.proc.stderr, self.err))]
        for t in self.readers:
            t.start()

    def wait_for(self, sink, text, timeout=60.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            hit = next((line for line in list(sink) if text in line), None)
            if hit is not None:
                return hit
            assert self.proc.poll() is None, f"ssao view exited {self.proc.returncode}: {self.err}"
            time.sleep(0.05)
        raise AssertionError(f"no line with {text!r}: out {self.out}, err {self.err}")

    def xdotool(self, *args):
        wid = self.window_id()
        cmd = [str(a).replace("WID", wid) for a in args]
        subprocess.run(["xdotool", *cmd], check=True, env=dict(os.environ, DISPLAY=self.display), timeout=20)

    def close(self, timeout=60.0) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            for t in self.readers:  # they end at the pipes' end: every line is in
                t.join(timeout=30)

    def window_id(self) -> str:
        wid = subprocess.run(["xdotool", "search", "--name", "^ssao view"], capture_output=True, text=True,
                             env=dict(os.environ, DISPLAY=self.display), timeout=10).stdout.split()
        assert wid, "no ssao view window"
        return wid[0]

    def screen(self) -> np.ndarray:
        """The window as the X server shows it now (uint8 RGB), cut out of the screen."""
        from PIL import ImageGrab

        geo = subprocess.run(["xdotool", "getwindowgeometry", "--shell", self.window_id()], capture_output=True,
                             text=True, env=dict(os.environ, DISPLAY=self.display), timeout=10).stdout
        g = dict(line.split("=", 1) for line in geo.split())
        x, y, w, h = (int(g[k]) for k in ("X", "Y", "WIDTH", "HEIGHT"))
        return np.asarray(ImageGrab.grab(bbox=(x, y, x + w, y + h), xdisplay=self.display).convert("RGB"))

    def wait_until_shown(self, want: np.ndarray, timeout=120.0) -> None:
        """Wait until the window's top-left shows `want` (uint8 HxWx3), as drawn and swapped."""
        h, w = want.shape[:2]
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert self.proc.poll() is None, f"ssao view exited {self.proc.returncode}: {self.err}"
            if np.array_equal(self.screen()[:h, :w], want):
                return
            time.sleep(0.1)
        raise AssertionError("the window never showed the expected image")

    def camera_flags(self) -> list[str]:
        """The camera the view printed on closing."""
        line = next(line for line in self.out if line.startswith("camera: "))
        return line.split("camera: ", 1)[1].split()


def _render(tmp_path, name, *flags) -> Path:
    out = tmp_path / name
    r = run_cli("render", *flags, "-o", out)
    assert r.returncode == 0, r.stderr
    return out


def _same_image(a: Path, b: Path) -> bool:
    return np.array_equal(images.read_image(a), images.read_image(b))


@pytest.mark.needs_system("xvfb", "xdotool")
@pytest.mark.parametrize("flags", [
    ("room",),
    ("nave", "--msaa", "4", "--half-res", "--preset", "8x8", "--orbit=30,10", "--translate=0.5,0,0", "--quality",
     "high", "--no-diffuse"),
    ("room", "--debug-view", "normals"),
], ids=["defaults", "msaa-halfres-camera", "debug-view"])
def test_screenshot_equals_render_with_the_same_flags(xdisplay, tmp_path, flags):
    shot = tmp_path / "shot.png"
    v = View(xdisplay, *flags, *SIZE, "--exit-after", 20, "--screenshot", shot,
             "--window-screenshot", tmp_path / "window.png")
    assert v.close() == 0, v.err
    ref = _render(tmp_path, "ref.png", *flags, *SIZE)
    assert shot.read_bytes() == ref.read_bytes()
    window = images.read_image(tmp_path / "window.png")
    assert window.shape[1] > 160 and window.shape[0] >= 120  # the view plus the panel
    # the window's left part shows the render's pixels 1:1
    assert np.array_equal(window[:120, :160], images.read_image(ref))


@pytest.mark.needs_system("xvfb", "xdotool")
def test_screenshot_of_a_named_view_equals_render_of_it(xdisplay, tmp_path):
    """A view of a real model (ssao/evaluation/views.toml), whose camera is not the file's."""
    from ssao.evaluation import views

    view = views.get("panda-arm")
    require_fetched(view.model)
    shot = tmp_path / "shot.png"
    v = View(xdisplay, view.name, *SIZE, "--exit-after", 5, "--screenshot", shot)
    assert v.close() == 0, v.err
    assert shot.read_bytes() == _render(tmp_path, "ref.png", view.name, *SIZE).read_bytes()


@pytest.mark.needs_system("xvfb", "xdotool")
def test_a_view_bigger_than_the_screen_is_shown_scaled_and_saved_at_its_size(small_xdisplay, tmp_path):
    v = View(small_xdisplay, "room", "--size", "320x240", "--exit-after", 5, "--screenshot", tmp_path / "shot.png",
             "--window-screenshot", tmp_path / "window.png")
    assert v.close() == 0, v.err
    assert any("shown at 120x90" in line for line in v.out), v.out
    assert images.read_image(tmp_path / "window.png").shape[:2] == (360, 480)
    ref = _render(tmp_path, "ref.png", "room", "--size", "320x240")
    assert (tmp_path / "shot.png").read_bytes() == ref.read_bytes()


@pytest.mark.needs_system("xvfb", "xdotool")
def test_keys_mouse_and_panel_move_the_camera_and_change_settings(xdisplay, tmp_path):
    from ssao.scene.scene import load_scene
    from ssao.apps.view import key_step

    layout = tmp_path / "layout.json"
    v = View(xdisplay, "room", *SIZE, "--screenshot", tmp_path / "shot.png", cwd=tmp_path,
             env={"SSAO_VIEW_LAYOUT": str(layout)})
    v.wait_for(v.out, "opened room.glb")
    v.xdotool("mousemove", "--window", "WID", 80, 60)
    v.xdotool("key", "--delay", 60, "d", "d", "w", "e")
    # a left drag in the view orbits, the wheel zooms; the wheel over the panel does not
    v.xdotool("mousedown", 1, "mousemove_relative", 40, 0, "mousemove_relative", 0, 8, "mouseup", 1)
    v.xdotool("click", 4)
    # a real click on the panel's Half-Res AO checkbox
    x0, y0, x1, y1 = json.loads(layout.read_text())["half_res"]
    v.xdotool("mousemove", "--window", "WID", (x0 + x1) // 2 - (x1 - x0) // 3, (y0 + y1) // 2, "click", 1)
    v.xdotool("mousemove", "--window", "WID", 400, 300, "click", 4)
    v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "--delay", 60, "F12", "ctrl+s")
    v.wait_for(v.out, "room-view-1.toml")
    v.xdotool("key", "Escape")
    assert v.close() == 0, v.err
    flags = v.camera_flags()
    step = key_step(load_scene("room").diagonal)
    assert f"--translate={2 * step:g},{step:g},{step:g}" in flags, flags
    assert flags[0] == "--orbit=-10,2" and flags[1:3] == ["--zoom", "1.1"], flags
    # what the window showed is `ssao render` with the camera it printed and the box ticked
    ref = _render(tmp_path, "ref.png", "room", *SIZE, "--half-res", *flags)
    assert (tmp_path / "shot.png").read_bytes() == ref.read_bytes()
    assert _same_image(tmp_path / "room-view-1.png", ref)  # F12
    assert not _same_image(ref, _render(tmp_path, "unmoved.png", "room", *SIZE, "--half-res"))
    saved = load_preset(str(tmp_path / "room-view-1.toml"))  # Ctrl+S
    assert saved["half_res"] is True and saved["size"] == "160x120"


@pytest.mark.needs_system("xvfb", "xdotool")
def test_a_moving_camera_is_previewed_and_refined_when_it_stops(xdisplay, tmp_path):
    # --preview-fps high enough that every 160x120 frame counts as slow
    from ssao.scene.scene import load_scene
    from ssao.apps.view import key_step

    step = key_step(load_scene("room").diagonal)
    ref = _render(tmp_path, "ref.png", "room", *SIZE, f"--translate={3 * step:g},0,0")
    v = View(xdisplay, "room", *SIZE, "--preview-fps", 1e6, "--window-screenshot", tmp_path / "window.png")
    v.wait_for(v.out, "opened room.glb")
    v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "--delay", 100, "d", "d", "d")
    # stopped: the last preview is refined, and the window shows the full frame
    v.wait_until_shown(np.rint(images.read_image(ref) * 255).astype(np.uint8))
    v.xdotool("key", "Escape")
    assert v.close() == 0, v.err
    stats = next(line for line in v.out if line.startswith("view: "))
    previews = int(stats.split("(")[1].split()[0])
    assert previews >= 1, stats
    assert f"--translate={3 * step:g},0,0" in v.camera_flags()
    assert np.array_equal(images.read_image(tmp_path / "window.png")[:120, :160], images.read_image(ref))


@pytest.mark.needs_system("xvfb", "xdotool")
def test_a_fast_move_onto_the_panel_and_a_scroll_at_once_do_not_zoom(xdisplay, tmp_path):
    """Each wheel and click goes where the cursor is at that event: moved onto the panel and
    scrolled in one go (before a frame could see the cursor there), the wheel is the panel's;
    moved back onto the view and scrolled or dragged at once, it is the view's."""
    v = View(xdisplay, "room", *SIZE, cwd=tmp_path)
    v.wait_for(v.out, "opened room.glb")
    v.xdotool("mousemove", "--window", "WID", 400, 300)  # over the panel
    # back onto the view and a drag there, in one go: it orbits (40 px: -10 degrees)
    v.xdotool("mousemove", "--window", "WID", 80, 60, "mousedown", 1, "mousemove_relative", 40, 0, "mouseup", 1)
    # onto the panel and two wheel steps up there, back onto the view and one down, in one go
    v.xdotool("mousemove", "--window", "WID", 400, 300, "click", 4, "click", 4,
              "mousemove", "--window", "WID", 80, 60, "click", 5)
    v.xdotool("key", "Escape")
    assert v.close() == 0, v.err
    flags = v.camera_flags()
    assert flags[0] == "--orbit=-10,0", flags
    assert flags[1] == "--zoom" and abs(float(flags[2]) - 1 / 1.1) < 1e-5, flags  # the view's one step down


@pytest.mark.needs_system("xvfb", "xdotool")
def test_spin_orbits_each_frame_and_preview_fps_0_renders_every_frame_in_full(xdisplay, tmp_path):
    shot = tmp_path / "shot.png"
    v = View(xdisplay, "room", *SIZE, "--spin", 7, "--exit-after", 12, "--preview-fps", 0, "--screenshot", shot)
    assert v.close() == 0, v.err
    stats = next(line for line in v.out if line.startswith("view: "))
    assert stats.startswith("view: 12 frames, 12 renders (0 previews)"), stats
    assert v.camera_flags()[0] == "--orbit=84,0"  # 12 frames x 7 degrees
    assert shot.read_bytes() == _render(tmp_path, "ref.png", "room", *SIZE, "--orbit=84,0").read_bytes()
    # with a preview rate no frame can keep, the spinning camera is previewed
    v = View(xdisplay, "room", *SIZE, "--spin", 7, "--exit-after", 12, "--preview-fps", 1e6)
    assert v.close() == 0, v.err
    stats = next(line for line in v.out if line.startswith("view: "))
    assert int(stats.split("(")[1].split()[0]) >= 5, stats


class _Vec(list):
    """An ImVector over a ctypes array, as far as chrome_signature reads one."""

    def __init__(self, ctype, values, per_item=1):
        super().__init__()
        self.array = (ctype * max(1, len(values)))(*values)
        self.n = len(values) // per_item

    def data_address(self):
        import ctypes

        return ctypes.addressof(self.array)

    def size(self):
        return self.n


def _draw_data(quads, status=0, width=1000, height=760):
    """A fake ImDrawData of one list: per quad (x0, y0, x1, y1, clip rect, colour), two
    triangles and a command of their own."""
    import ctypes
    from types import SimpleNamespace as NS

    verts, idx, cmds = [], [], []
    for x0, y0, x1, y1, clip, col in quads:
        base = len(verts) // 5
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            verts += [x, y, 0.0, 0.0, struct_col(col)]
        cmds.append(NS(clip_rect=NS(x=clip[0], y=clip[1], z=clip[2], w=clip[3]), elem_count=6,
                       idx_offset=len(idx), vtx_offset=0, get_tex_id=lambda: 1))
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    vtx = _Vec(ctypes.c_float, verts, per_item=5)  # ImDrawVert: pos, uv, col
    dl = NS(vtx_buffer=vtx, idx_buffer=_Vec(ctypes.c_uint32, idx), cmd_buffer=cmds)
    v2 = lambda x, y: NS(x=x, y=y)  # noqa: E731
    return NS(textures=[NS(status=status)], cmd_lists=[dl], display_pos=v2(0, 0),
              display_size=v2(width, height), framebuffer_scale=v2(1, 1))


def struct_col(rgba):
    """A packed ImU32 colour as the float32 whose bits it is (the fake's vertices are floats)."""
    import struct

    return struct.unpack("<f", struct.pack("<I", rgba))[0]


def test_chrome_signature_says_when_imgui_draws_over_the_picture_and_when_it_changed():
    from ssao.apps.view import chrome_signature

    picture = (0, 0, 640, 480)
    screen = (0, 0, 1000, 760)
    # the panel right of the picture and the key table under it, clipped to the whole window
    # as ImGui clips a window's background; their anti-aliased fringe ends on the picture's
    # last pixel centres (639.5, 479.5), where it is transparent
    panel = [(639.5, 0, 1000, 760, screen, 0xFF202020), (0, 479.5, 640, 760, screen, 0xFF303030)]
    sig, over = chrome_signature(_draw_data(panel), picture)
    assert sig is not None and not over
    assert chrome_signature(_draw_data(panel), picture)[0] == sig  # the same draw: the same bytes
    recoloured = [panel[0], (*panel[1][:5], 0xFF303031)]  # one vertex colour, e.g. a hovered button
    assert chrome_signature(_draw_data(recoloured), picture)[0] != sig
    moved = [panel[0], (0, 479.5, 640, 759, screen, 0xFF303030)]
    assert chrome_signature(_draw_data(moved), picture)[0] != sig
    # a popup over the picture, and one reaching a single pixel centre into it, draw over it
    assert chrome_signature(_draw_data([*panel, (100, 100, 300, 200, screen, 0xFF404040)]), picture)[1]
    assert chrome_signature(_draw_data([*panel, (639.0, 100, 700, 200, screen, 0xFF404040)]), picture)[1]
    # ... unless clipped off it
    clipped = (100, 100, 300, 200, (640, 0, 1000, 760), 0xFF404040)
    assert not chrome_signature(_draw_data([*panel, clipped]), picture)[1]
    # with no picture shown nothing is over it; a texture waiting for its update is never kept
    assert not chrome_signature(_draw_data([*panel, (100, 100, 300, 200, screen, 0)]), None)[1]
    assert chrome_signature(_draw_data(panel, status=3), picture) == (None, True)
    # `known` (the last answer) stands for the same bytes and rectangle, and for nothing else
    popup = _draw_data([*panel, (100, 100, 300, 200, screen, 0xFF404040)])
    psig, pover = chrome_signature(popup, picture)
    assert chrome_signature(popup, picture, known=(psig, picture, False)) == (psig, False)  # taken as given
    assert chrome_signature(popup, (600, 0, 640, 50), known=(psig, picture, True)) == (psig, False)  # measured
    assert chrome_signature(_draw_data(panel), picture, known=(psig, picture, True)) == (sig, False)


def test_steady_text_shows_a_new_value_at_most_every_refresh_and_a_lone_change_at_once(monkeypatch):
    import ssao.apps.view as view

    app = _app("room", *SIZE)
    now = [100.0]
    monkeypatch.setattr(view.time, "monotonic", lambda: now[0])
    assert app.steady_text("fps", "10 fps") == "10 fps"
    now[0] += 0.1
    assert app.steady_text("fps", "11 fps") == "10 fps"  # within PANEL_REFRESH_S: the old value
    now[0] += view.PANEL_REFRESH_S
    assert app.steady_text("fps", "12 fps") == "12 fps"  # the latest value, once the time is up
    assert app.steady_text("camera", "--orbit=1,0") == "--orbit=1,0"  # each text keeps its own time
    now[0] += 10.0
    assert app.steady_text("fps", "12 fps") == "12 fps"
    assert app.steady_text("fps", "13 fps") == "13 fps"  # a change after a quiet spell shows at once
    now[0] += 0.01
    assert app.steady_text("fps", "14 fps") == "13 fps"


def test_a_render_is_timed_a_few_times_a_second_and_at_once_when_the_settings_change(monkeypatch):
    """The view times a render's passes (a query per pass, which waits for it) every
    PANEL_REFRESH_S / 2, and every render whose settings differ from the last timed one's, so
    the panel never shows the times of other settings beside the frame it shows."""
    from types import SimpleNamespace as NS

    import ssao.apps.view as view

    app = _app("room", *SIZE)
    app.view_size = app.settings.size  # set when the window opens
    calls = []

    class Renderer:
        def render(self, scene, camera, settings, timed=True, read_back=False, encode_into=None, keep_picture=True):
            calls.append(timed)
            return NS(timings={"bitmask": 1.0} if timed else {}, radius=1.0, encoded=False)

        def picture_texture(self):
            return None

    app.renderer = Renderer()
    app.display = NS(encode=lambda picture, smooth: None, upload=lambda *a: None, target=lambda size, smooth: None)
    monkeypatch.setattr(app, "scene_and_camera", lambda: (None, None))
    now = [1000.0]
    monkeypatch.setattr(view.time, "perf_counter", lambda: now[0])
    for _ in range(3):  # the camera spins, the settings stay: the first alone within the period
        app.render(app.settings, preview=False)
        now[0] += 0.01
    app.render(app.settings.with_overrides(steps=4), preview=False)  # a slider moved: timed at once
    app.render(app.settings.with_overrides(steps=4), preview=True)   # a preview of it: timed too
    now[0] += view.PANEL_REFRESH_S / 2
    app.render(app.settings.with_overrides(steps=4), preview=True)   # the period is up
    assert calls == [True, False, False, True, True, True]
    assert app.shown_timings == {"bitmask": 1.0}


_COMPOSE_CHECK = """
import sys
import numpy as np
import ssao.apps.view as view
from ssao.cli.main import main

compose, counts, bad = view.ViewApp.compose, {"draws": 0, "hits": 0, "checked": 0}, []

def checked(self, fb_w, fb_h):
    backends = self.imgui.backends
    if not hasattr(backends, "_counted"):
        draw = backends.opengl3_render_draw_data
        def counted(data):
            counts["draws"] += 1
            draw(data)
        backends.opengl3_render_draw_data, backends._counted = counted, True
    before = counts["draws"]
    compose(self, fb_w, fb_h)  # as the view draws it: the kept panel where it can
    if self.frames < 5:
        return
    kept = self.ctx.screen.read(viewport=(0, 0, fb_w, fb_h))
    hit = counts["draws"] == before and self._chrome_sig is not None
    view.CACHE_CHROME, sig = False, self._chrome_sig
    try:
        compose(self, fb_w, fb_h)  # the same draw data, everything drawn straight into the window
    finally:
        view.CACHE_CHROME, self._chrome_sig = True, sig  # the kept panel stays kept
    counts["draws"] -= 1
    counts["checked"] += 1
    counts["hits"] += hit
    if self.ctx.screen.read(viewport=(0, 0, fb_w, fb_h)) != kept:
        bad.append(self.frames)

view.ViewApp.compose = checked
rc = main(sys.argv[1:])
print(f"compose-check: {counts} differing frames {bad}", flush=True)
sys.exit(rc)
"""


@pytest.mark.needs_system("xvfb", "xdotool")
def test_the_window_composed_from_the_kept_panel_equals_the_window_drawn_straight(xdisplay, tmp_path):
    """ViewApp.compose keeps ImGui's panel in a framebuffer and copies it in while the draw
    data stays the same: every frame it shows must be the pixels that drawing the same draw
    data straight into the window gives. --spin makes the panel's texts change (each a few
    times a second, steady_text), so the kept panel is drawn again in between."""
    env = dict(os.environ, DISPLAY=xdisplay)
    env.pop("WAYLAND_DISPLAY", None)
    args = ["view", "room", *SIZE, "--spin", 3, "--preview-fps", 0, "--exit-after", 90, "--no-watch"]
    r = subprocess.run([sys.executable, "-c", _COMPOSE_CHECK, *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("compose-check: "))
    counts = eval(line.split("compose-check: ", 1)[1].split(" differing")[0])  # a dict's repr
    assert line.endswith("differing frames []"), line
    assert counts["checked"] >= 80 and counts["hits"] >= 1, line  # the kept panel was shown
    assert counts["draws"] >= 3, line  # ... and drawn again when it changed


def test_preview_settings_are_smaller_and_cheaper():
    from ssao.apps.view import preview_settings

    s = RenderSettings().with_overrides(size="641x480", msaa="4", blur_radius=7)
    p = preview_settings(s, 0.15, 0.1)
    assert p.size == (321, 240) and p.msaa.mode == "1" and p.blur.radius == 3
    assert preview_settings(s, 10.0, 0.1).size == (161, 120)  # at most 4x smaller
    assert p.ao == s.ao and p.hbao == s.hbao


def _typo(glsl: Path) -> int:
    """A typo in the default technique's shader (the program the view draws with); its line."""
    f = glsl / "bitmask.frag"
    text = f.read_text()
    assert text.count("void main() {") == 1
    f.write_text(text.replace("void main() {", "void main() {\n    float oops = not_declared_anywhere;"))
    return text[:text.index("void main() {")].count("\n") + 2


@pytest.mark.needs_system("xvfb", "xdotool")
@pytest.mark.parametrize("how", ["R", "watch"])
def test_shader_typo_is_reported_with_file_line_and_survived(xdisplay, tmp_path, how):
    glsl = tmp_path / "glsl"
    shutil.copytree(default_glsl_dir(), glsl)
    shot = tmp_path / "shot.png"
    extra = ("--no-watch",) if how == "R" else ()
    v = View(xdisplay, "room", *SIZE, "--glsl-dir", glsl, "--screenshot", shot, "--window-screenshot",
             tmp_path / "window.png", *extra, cwd=tmp_path)
    v.wait_for(v.out, "opened room.glb")
    typo_line = _typo(glsl)
    if how == "R":
        # a round trip through the window (F12 saves a screenshot, and says so) after the typo:
        # not watched, it is not noticed until R
        v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "F12")
        v.wait_for(v.out, "saved ")
        assert not any("bitmask.frag" in line for line in v.err)
        v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "r")
    line = v.wait_for(v.err, "bitmask.frag:")
    assert line.startswith("error: glsl/bitmask.frag:") and "not_declared_anywhere" in line, line
    assert int(line.split("bitmask.frag:")[1].split(":")[0]) == typo_line
    v.wait_for(v.err, "last good programs stay in use")
    assert v.proc.poll() is None  # the window is alive
    v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "Escape")
    assert v.close() == 0, v.err
    # the last good programs drew the screenshot: the bundled shaders' image
    assert shot.read_bytes() == _render(tmp_path, "ref.png", "room", *SIZE).read_bytes()
    # and the window showed the error in red (nothing else in it is red)
    window = images.read_image(tmp_path / "window.png")
    red = (window[..., 0] > 0.8) & (window[..., 1] < 0.5) & (window[..., 2] < 0.5)
    assert red.sum() > 100, red.sum()


def _glsl_copy(tmp_path) -> Path:
    glsl = tmp_path / "glsl"
    shutil.copytree(default_glsl_dir(), glsl)
    return glsl


def _red(window) -> np.ndarray:
    return (window[..., 0] > 0.8) & (window[..., 1] < 0.5) & (window[..., 2] < 0.5)


@pytest.mark.needs_system("xvfb", "xdotool")
def test_shaders_broken_from_the_start_keep_a_window_with_the_error_and_exit_2(xdisplay, tmp_path):
    glsl = _glsl_copy(tmp_path)
    typo_line = _typo(glsl)
    v = View(xdisplay, "room", *SIZE, "--glsl-dir", glsl, "--window-screenshot", tmp_path / "window.png",
             "--timings", cwd=tmp_path)
    v.wait_for(v.out, "opened room.glb")
    line = v.wait_for(v.err, "bitmask.frag:")
    assert line.startswith(f"error: glsl/bitmask.frag:{typo_line}:") and "not_declared_anywhere" in line, line
    assert v.proc.poll() is None  # the window stays open
    v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "Escape")
    assert v.close() == 2, v.err
    # the reason, last, as one error line; --timings says why it has nothing to print
    assert v.err[-1].startswith("error: ssao view closed without rendering a frame: glsl/bitmask.frag:"), v.err
    assert any(l.startswith("timings: no full frame was rendered: every render failed: glsl/bitmask.frag:")
               for l in v.out), v.out
    window = images.read_image(tmp_path / "window.png")
    red = _red(window)
    assert red[:120, :160].sum() > 100, red[:120, :160].sum()  # the error, where the image would be
    assert window.shape[1] >= 160 + 300 and window[:, 200:].std() > 0.05  # and the panel beside it


@pytest.mark.needs_system("xvfb", "xdotool")
def test_shaders_fixed_after_a_broken_start_render_and_exit_0(xdisplay, tmp_path):
    glsl = _glsl_copy(tmp_path)
    good = (glsl / "bitmask.frag").read_text()
    _typo(glsl)
    shot = tmp_path / "shot.png"
    v = View(xdisplay, "room", *SIZE, "--glsl-dir", glsl, "--screenshot", shot, cwd=tmp_path)
    v.wait_for(v.err, "bitmask.frag:")
    (glsl / "bitmask.frag").write_text(good)  # watched: reloaded, then rendered
    v.wait_for(v.out, "reloaded")
    v.xdotool("mousemove", "--window", "WID", 80, 60, "key", "Escape")
    assert v.close() == 0, v.err
    assert shot.read_bytes() == _render(tmp_path, "ref.png", "room", *SIZE).read_bytes()


@pytest.mark.needs_system("xvfb", "xdotool")
def test_timings_with_spin_print_the_last_full_frame(xdisplay, tmp_path):
    # every frame after the first two full ones is a preview (--preview-fps far above llvmpipe's)
    v = View(xdisplay, "room", *SIZE, "--spin", 5, "--exit-after", 8, "--preview-fps", 1e6, "--timings")
    assert v.close() == 0, v.err
    stats = next(line for line in v.out if line.startswith("view: "))
    assert int(stats.split("(")[1].split()[0]) >= 1, stats  # previews were drawn after the full frames
    head = next(i for i, line in enumerate(v.out) if line.startswith("timings of the last full frame (frame "))
    table = v.out[head + 1:]
    assert table[0].split() == ["pass", "ms"] and "bitmask" in {r.split()[0] for r in table[1:]}
    total = next(r for r in table if r.startswith("total"))
    passes = [float(r.split()[1]) for r in table[1:table.index(total)]]
    assert abs(sum(passes) - float(total.split()[1])) < 0.01 and sum(passes) > 0
