"""`ssao watch`: the change watcher, the live session (last good program and image kept),
and the command in a subprocess noticing an edit."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ssao.apps.reload import ChangeWatcher, LiveSession, scene_files, watch_loop
from ssao.render.shaders import default_glsl_dir


@pytest.fixture
def glsl_copy(tmp_path):
    dst = tmp_path / "glsl"
    shutil.copytree(default_glsl_dir(), dst)
    return dst


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))


# --- no GL ------------------------------------------------------------------------------------
def test_scene_files_include_a_gltf_buffer_beside_it(tmp_path):
    doc = {"asset": {"version": "2.0"}, "buffers": [{"uri": "mesh%20data.bin", "byteLength": 4},
                                                     {"uri": "data:application/octet-stream;base64,AAAA"}]}
    (tmp_path / "s.gltf").write_text(json.dumps(doc))
    assert scene_files(tmp_path / "s.gltf") == [(tmp_path / "s.gltf").resolve(), (tmp_path / "mesh data.bin").resolve()]
    assert scene_files(tmp_path / "x.glb") == [(tmp_path / "x.glb").resolve()]


def test_watcher_sees_shader_scene_and_preset_edits_and_ignores_output_and_dotfiles(tmp_path, glsl_copy):
    elsewhere = tmp_path / "work"
    elsewhere.mkdir()
    preset, scene, output = elsewhere / "p.toml", elsewhere / "s.glb", elsewhere / "out.png"
    for f in (preset, scene):
        f.write_text("x")
    with ChangeWatcher(glsl_copy, [preset, scene], ignore=[output], debounce_ms=400) as w:
        # start() came back once the watches are in place: an edit now is seen
        (glsl_copy / "common" / "view.glsl").write_text("// edited\n")
        assert (glsl_copy / "common" / "view.glsl").resolve() in _wait(w)
        preset.write_text("directions = 4\n")
        assert preset.resolve() in _wait(w)
        tmp = elsewhere / "s.glb.new"  # an editor's save-by-rename
        tmp.write_text("y")
        os.replace(tmp, scene)
        assert scene.resolve() in _wait(w)
        output.write_text("image")
        (elsewhere / "unrelated.txt").write_text("z")
        (glsl_copy / ".hbao.frag.swp").write_text("swap")
        assert w.wait(timeout=0.8) == set()


def _wait(w, limit=5.0):
    end = time.monotonic() + limit
    while time.monotonic() < end:
        got = w.wait(timeout=0.2)
        if got:
            return got
    return set()


# --- with GL: the live session ---------------------------------------------------------------
@pytest.fixture
def session_parts(request, renderer, glsl_copy, tmp_path):
    """A live session on the room at 160x120: the default settings, or (indirect parameter)
    those of another technique."""
    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    r = Renderer(ctx=renderer.ctx, glsl_dir=glsl_copy)
    scene = load_scene("room")
    output = tmp_path / "live.png"
    logs = {"out": _Log(), "err": _Log()}
    technique = getattr(request, "param", None)
    settings = RenderSettings(width=160, height=120)
    if technique is not None:
        settings = settings.with_overrides(technique=technique)
    session = LiveSession(r, output, lambda: scene_camera(scene), lambda: settings,
                          stdout=logs["out"], stderr=logs["err"])
    yield session, output, logs
    r.release()


class _Log:
    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass


# technique -> its shader, a typo (old, new, Mesa's message) and an edit that lightens the AO
TYPOS = {
    "bitmask": ("bitmask.frag", ("vec3 V = view_vector(P);", "vec3 V = view_vector(PP);", "`PP' undeclared"),
                ("o_ao = vec2(clamp(1.0 - u_contrast * (1.0 - ao)",
                 "o_ao = vec2(clamp(1.0 - 0.25 * u_contrast * (1.0 - ao)")),
    "hbao": ("hbao.frag", ("float sin_from_tan(float t) { return t * inversesqrt(1.0 + t * t); }",
                           "float sin_from_tan(float t) { return t * inversesqrt(1.0 + t * t) }", "syntax error"),
             ("o_ao = vec2(clamp(1.0 - ao * u_ao_scale_factor",
              "o_ao = vec2(clamp(1.0 - 0.25 * ao * u_ao_scale_factor")),
}


@pytest.mark.parametrize("session_parts,technique", [(None, "bitmask"), ("hbao", "hbao")],
                         ids=["default", "hbao"], indirect=["session_parts"])
def test_typo_keeps_program_and_image_and_the_fix_is_picked_up(session_parts, technique, glsl_copy):
    session, output, logs = session_parts
    name, (old, typo, message), (before, after) = TYPOS[technique]
    first = session.step()
    assert first.ok and output.is_file()
    assert set(first.timings) >= {"scene3d", technique, "composite"}  # the default: the bitmask
    assert "render 1: scene3d" in logs["out"].text and f"-> {output}" in logs["out"].text
    good = output.read_bytes()
    shader = glsl_copy / name
    original = shader.read_text()
    line = original[:original.index(old)].count("\n") + 1
    _edit(shader, old, typo)
    bad = session.step([shader])
    assert not bad.ok and f"glsl/{name}:{line}: error: {message}" in bad.error, bad.error
    assert f"glsl/{name}:{line}: error" in logs["err"].text and "kept" in logs["err"].text
    assert output.read_bytes() == good
    # A scene-only change while the shader is still broken re-reports the error, writes nothing.
    assert not session.step([Path("unrelated")]).ok and output.read_bytes() == good
    assert original.count(before) == 1
    shader.write_text(original.replace(before, after))
    fixed = session.step([shader])
    assert fixed.ok and output.read_bytes() != good
    assert session.last_good is fixed


@pytest.mark.parametrize("technique", ["gtao", "bitmask"])
def test_slice_engine_reloads_after_an_edit_of_their_shared_include(renderer, glsl_copy, tmp_path, technique):
    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    scene, output = load_scene("room"), tmp_path / "live.png"
    with Renderer(ctx=renderer.ctx, glsl_dir=glsl_copy) as r:
        session = LiveSession(r, output, lambda: scene_camera(scene),
                              lambda: RenderSettings(width=96, height=72).with_overrides(
                                  technique=technique, quality="low"), stdout=_Log(), stderr=_Log())
        first = session.step()
        assert first.ok and technique in first.timings
        good = output.read_bytes()
        include = glsl_copy / "common" / "slices.glsl"
        _edit(include, "    return sl.cos_g + sl.gamma * sl.sin_g;", "    return 2.0 * (sl.cos_g + sl.gamma * sl.sin_g);")
        again = session.step([include])
        assert again.ok and output.read_bytes() != good


def test_broken_at_start_writes_nothing_then_recovers(session_parts, glsl_copy):
    session, output, logs = session_parts
    output.write_bytes(b"previous image")
    _edit(glsl_copy / "blur.frag", "void main()", "void main(")
    res = session.step()
    assert not res.ok and "glsl/blur.frag:" in res.error
    assert output.read_bytes() == b"previous image"
    assert "not written" in logs["err"].text
    _edit(glsl_copy / "blur.frag", "void main(", "void main()")
    assert session.step([glsl_copy / "blur.frag"]).ok
    assert output.read_bytes() != b"previous image"


def test_watch_loop_renders_after_an_edit(session_parts, glsl_copy):
    session, output, _ = session_parts
    with ChangeWatcher(glsl_copy, debounce_ms=400) as w:
        timer = threading.Timer(0.5, lambda: _edit(glsl_copy / "composite.frag", "ao = mix(1.0, ao, u_use_ao);",
                                                   "ao = mix(1.0, ao * ao, u_use_ao);"))
        timer.start()
        try:
            last = watch_loop(session, w, max_renders=2, poll=0.1)
        finally:
            timer.cancel()
    assert last.ok and last.index == 2 and any("composite.frag" in c for c in last.changed)


# --- the command in a subprocess -------------------------------------------------------------
def _read_until(proc, lines, needle, limit):
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if any(needle in line for line in lines):
            return True
        if proc.poll() is not None:
            return any(needle in line for line in lines)
        time.sleep(0.05)
    return False


def test_watch_command_notices_an_edit_and_exits_cleanly_on_ctrl_c(tmp_path, glsl_copy):
    out = tmp_path / "live.png"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "ssao", "watch", "spheres", "-o", str(out), "--size", "160x120",
                             "--glsl-dir", str(glsl_copy)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    lines, errs = [], []
    readers = [threading.Thread(target=lambda s=s, acc=acc: acc.extend(iter(s.readline, "")), daemon=True)
               for s, acc in ((proc.stdout, lines), (proc.stderr, errs))]
    for t in readers:
        t.start()
    try:
        assert _read_until(proc, lines, "render 1:", 12), (lines, errs)
        first = out.read_bytes()
        _edit(glsl_copy / "composite.frag", "ao = mix(1.0, ao, u_use_ao);", "ao = mix(1.0, ao * ao * ao, u_use_ao);")
        assert _read_until(proc, lines, "render 2:", 6), (lines, errs)
        assert out.read_bytes() != first
        assert any("changed: " in l and "composite.frag" in l for l in lines)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for t in readers:
            t.join(timeout=2)
    assert rc == 0, errs
    assert not any("Traceback" in e for e in errs), errs


def test_scene_reloads_only_when_a_scene_file_changed(renderer, glsl_copy, tmp_path):
    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    calls = []
    scene_path = tmp_path / "s.glb"

    def load():
        calls.append(1)
        return scene_camera(load_scene("spheres"))

    with Renderer(ctx=renderer.ctx, glsl_dir=glsl_copy) as r:
        s = LiveSession(r, tmp_path / "o.png", load, lambda: RenderSettings(width=160, height=120),
                        scene_files=[scene_path], stdout=_Log(), stderr=_Log())
        assert s.step().ok and s.step([glsl_copy / "hbao.frag"]).ok and len(calls) == 1
        assert s.step([scene_path]).ok and len(calls) == 2


def test_watch_takes_a_view_name_with_the_views_camera(cli, room_view, tmp_path, monkeypatch):
    """`ssao watch VIEW` renders what `ssao render VIEW` does (the view's camera, not the
    model file's), named after the view."""
    monkeypatch.chdir(tmp_path)
    size = ("--size", "64x48")
    rc, out, err = cli("watch", room_view, *size, "--max-renders", "1")
    assert rc == 0, err
    rc, _, err = cli("render", room_view, *size, "-o", "render.png")
    assert rc == 0, err
    assert (tmp_path / f"{room_view}.png").read_bytes() == (tmp_path / "render.png").read_bytes()
    rc, _, err = cli("render", "room", *size, "-o", "file-camera.png")
    assert rc == 0 and (tmp_path / "file-camera.png").read_bytes() != (tmp_path / "render.png").read_bytes()
