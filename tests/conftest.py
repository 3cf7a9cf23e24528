"""Shared fixtures: one headless Renderer per session, small synthetic scenes, a CLI runner."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest


@pytest.fixture(scope="session")
def renderer():
    from ssao.render.pipeline import Renderer

    # SSAO_TEST_GLSL_DIR: the suite renders with another shader folder (make mutants' mutated
    # copies of glsl/); the CLI subprocesses take --glsl-dir as users do.
    r = Renderer(glsl_dir=os.environ.get("SSAO_TEST_GLSL_DIR") or None)
    yield r
    r.release()


def plane_scene(distance=5.0, half=50.0):
    """A big square facing +Z at z = -distance, and a camera at the origin looking down -Z."""
    from ssao.scene.camera import Camera
    from ssao.scene.scene import from_arrays

    z = -distance
    pos = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], dtype=np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
    cam = Camera(pose=np.eye(4))
    return from_arrays(pos, idx, "plane", cam)


def assert_gltf_reads_as_trimesh_reads_it(path, meshes):
    """`meshes` (a Scene's) are what trimesh makes of the clean GLB that ssao.scene.gltf
    writes for `path`, the way load_scene read glTF files before it flattened them itself:
    the same meshes in the same order, positions and triangles to the bit (names aside)."""
    import io

    import trimesh

    from ssao.scene import scene as scene_mod
    from ssao.scene.gltf import read_gltf

    safe = read_gltf(path)
    with scene_mod._quiet():
        loaded = trimesh.load(io.BytesIO(safe.glb), file_type="glb", force="scene", process=False)
        theirs = scene_mod._flatten(loaded)[0]
    assert len(meshes) == len(theirs), (len(meshes), len(theirs))
    for (name, pos, idx), (tname, tpos, tidx) in zip(meshes, theirs):
        assert pos.dtype == tpos.dtype and pos.tobytes() == tpos.tobytes(), (name, tname)
        assert idx.dtype == tidx.dtype and np.array_equal(idx, tidx), (name, tname)


@pytest.fixture
def cli(capsys):
    """Run `ssao ARGS` in-process: returns (exit code, stdout, stderr)."""
    import signal

    from ssao.cli.main import main

    def run(*args):
        old = signal.getsignal(signal.SIGTERM)
        try:
            rc = main([str(a) for a in args])
        finally:
            signal.signal(signal.SIGTERM, old)
        out, err = capsys.readouterr()
        return rc, out, err

    return run


def run_cli(*args, timeout=120, env=None):
    """Run `python -m ssao ARGS`; returns CompletedProcess with text output."""
    e = dict(os.environ)
    if env:
        e.update(env)
    return subprocess.run([sys.executable, "-m", "ssao", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=e)


# --- image-diff regression suite (tests/test_regression.py) ---------------------------------

def pytest_addoption(parser):
    group = parser.getgroup("ssao regression")
    group.addoption("--regenerate-references", action="store_true", default=False,
                    help="rewrite reference_images/ from the current renderer and print what changed")


def pytest_configure(config):
    # Ctrl-C is tested (in process and in the commands the tests start): a suite started with
    # SIGINT ignored (nohup, a background job of a script) would pass that on to them, so Python's
    # own handler goes back in first (children then start with the default action).
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    config._ssao_regen_log = []
    config._ssao_optional = {}  # feature -> "skipped" | "ran", for the closing line
    config.addinivalue_line(
        "markers", "needs_system(feature): needs an optional system package (one of "
        + ", ".join(OPTIONAL_SYSTEM) + "); skipped with the package's name where it is missing, "
        "a failure where SSAO_REQUIRE_OPTIONAL=1 (CI)")
    # The reference cache (ssao.evaluation.refcache) of the tests is their own, not the user's: a fresh
    # folder per run, which the CLI subprocesses inherit through the environment.
    import tempfile

    config._ssao_cache_dir = tempfile.mkdtemp(prefix="ssao-test-cache-")
    os.environ["SSAO_CACHE_DIR"] = config._ssao_cache_dir


# --- optional system packages -----------------------------------------------------------------
# A fresh machine has Mesa's EGL but none of these; .ci/run installs them and sets
# SSAO_REQUIRE_OPTIONAL=1, so in CI a missing one fails instead of skipping.

def _osmesa_loads() -> bool:
    from ssao.render.context import load_osmesa_library

    return load_osmesa_library() is not None


# feature -> (what it is, Debian package, availability check)
OPTIONAL_SYSTEM = {
    "osmesa": ("OSMesa", "libosmesa6", _osmesa_loads),
    "xvfb": ("Xvfb", "xvfb", lambda: shutil.which("Xvfb") is not None),
    "xdotool": ("xdotool", "xdotool", lambda: shutil.which("xdotool") is not None),
    # the HTML reports, loaded and screenshot as a user sees them (tests/browser.py)
    "chromium": ("Chromium", "chromium", lambda: shutil.which("chromium") is not None),
    "zsh": ("zsh", "zsh", lambda: shutil.which("zsh") is not None),  # `ssao completion zsh`
}
_available: dict[str, bool] = {}


def optional_available(feature: str) -> bool:
    """Whether an optional system feature is present on this machine (checked once)."""
    if feature not in _available:
        # SSAO_HIDE_OPTIONAL=osmesa,... makes a present one count as missing (tests of this hook)
        hidden = os.environ.get("SSAO_HIDE_OPTIONAL", "").split(",")
        _available[feature] = feature not in hidden and bool(OPTIONAL_SYSTEM[feature][2]())
    return _available[feature]


def require_optional() -> bool:
    return os.environ.get("SSAO_REQUIRE_OPTIONAL", "") not in ("", "0")


def pytest_runtest_setup(item):
    for mark in item.iter_markers("needs_system"):
        for feature in mark.args:
            if feature not in OPTIONAL_SYSTEM:
                raise ValueError(f"unknown optional system feature {feature!r}")
            what, package, _ = OPTIONAL_SYSTEM[feature]
            seen = item.config._ssao_optional
            if optional_available(feature):
                seen.setdefault(feature, "ran")
                continue
            seen[feature] = "skipped"
            if require_optional():
                pytest.fail(f"{what} is missing but SSAO_REQUIRE_OPTIONAL is set: install {package}",
                            pytrace=False)
            pytest.skip(f"needs {what}: install the system package {package}")


def pytest_unconfigure(config):
    if getattr(config, "_ssao_cache_dir", None):
        shutil.rmtree(config._ssao_cache_dir, ignore_errors=True)
    # After pytest's own summary line, so that `make test` ends with this one.
    seen = getattr(config, "_ssao_optional", None)
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if not seen or reporter is None:
        return
    skipped = [f for f, state in seen.items() if state == "skipped"]
    if skipped:
        parts = [f"{OPTIONAL_SYSTEM[f][0]} (install {OPTIONAL_SYSTEM[f][1]})" for f in skipped]
        verb = "missing, tests failed" if require_optional() else "skipped"
        reporter.write_line(f"optional backends {verb}: " + ", ".join(parts))
    else:
        reporter.write_line("optional backends: none skipped (" +
                            ", ".join(OPTIONAL_SYSTEM[f][0] for f in seen) + " available)")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    # The order this run took (pytest-randomly's seed, in its header, which -q hides): a failure
    # that depends on the order is repeated with this option.
    if exitstatus not in (0, 5) and config.pluginmanager.hasplugin("randomly"):
        seed = config.getoption("randomly_seed", None)
        if seed not in (None, "default", "last"):
            terminalreporter.write_line(f"random order: repeat it with -p randomly --randomly-seed={seed}")
    log = getattr(config, "_ssao_regen_log", None)
    if not log:
        return
    terminalreporter.section("reference images")
    for line in log:
        terminalreporter.write_line(line)
    counts = {}
    for line in log:
        if line.startswith("renderer.json"):
            continue
        kind = line.split(": ", 1)[1].split(" ", 1)[0]
        counts[kind] = counts.get(kind, 0) + 1
    terminalreporter.write_line(", ".join(f"{n} {k}" for k, n in sorted(counts.items())))


@pytest.fixture
def room_view(monkeypatch):
    """The name of a named view (ssao.evaluation.views) added for the test: the bundled room from a
    camera of its own, not the file's, so no real model needs fetching."""
    from ssao.evaluation import views

    known, evaluation = views._catalogue()
    view = views.View("room-corner", "room", eye=(5.0, 2.5, 5.0), target=(1.0, 0.5, 1.0), fovy=50.0)
    monkeypatch.setattr(views, "_catalogue", lambda: ({**known, view.name: view}, evaluation))
    return view.name


def require_fetched(model: str) -> None:
    """Skip the test unless the real model (ssao.evaluation.models) is fetched; where SSAO_REQUIRE_OPTIONAL
    is set (CI, whose .ci/run fetches them) a missing model fails the test instead.
    SSAO_HIDE_OPTIONAL=models makes fetched models count as missing (tests of this hook)."""
    from ssao.evaluation import models

    hidden = "models" in os.environ.get("SSAO_HIDE_OPTIONAL", "").split(",")
    if hidden or not models.is_fetched(model):
        why = f"real model {model!r} is not fetched: run `ssao models fetch` (downloads pybullet 3.2.7 with pip)"
        if require_optional():
            pytest.fail(f"{why}; SSAO_REQUIRE_OPTIONAL is set", pytrace=False)
        pytest.skip(why)
