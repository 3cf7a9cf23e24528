"""ssao's pytest plugin as another project uses it: examples/regression_project (a scene of its
own, bundled scenes, several settings) run by pytest in a copy of its folder. It passes as
shipped; a changed image fails with the numbers, the report and the accept command, which
works; --ssao-regenerate writes new references; on another renderer the comparison runs in
tolerance mode and still catches a real change."""
from __future__ import annotations

import importlib.metadata
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ssao.images import io as images

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "regression_project"


@pytest.fixture
def project(tmp_path):
    dst = tmp_path / "project"
    shutil.copytree(EXAMPLE, dst, ignore=shutil.ignore_patterns("ssao-report", ".pytest_cache", "__pycache__"))
    return dst


def pytest_in(folder: Path, *args, timeout=300):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-p", "no:cacheprovider",
                           *args], cwd=folder, capture_output=True, text=True, timeout=timeout, env=env)


def paint(path: Path, value=0.0):
    img = images.read_image(path)
    img[40:70, 60:100] = value
    images.write_image(path, img if img.shape[2] > 1 else img[:, :, 0])


def test_the_plugin_is_registered_for_every_pytest_run():
    eps = importlib.metadata.entry_points(group="pytest11")
    assert any(e.name == "ssao" and e.value == "ssao.apps.pytest_plugin" for e in eps)


def test_the_example_project_passes_as_shipped(project):
    r = pytest_in(project)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "6 passed" in r.stdout
    assert not (project / "ssao-report").exists()


def _mode_here(renderer, references: Path) -> str:
    """The mode the references' renderer.json gives this renderer."""
    from ssao.images import regression

    same = regression.same_renderer(regression.read_json(references / "renderer.json"),
                                    regression.renderer_identity(renderer.ctx))
    return "exact mode" if same else "tolerance mode"


def test_a_changed_image_fails_with_the_report_and_an_accept_command_that_works(project, renderer):
    paint(project / "references" / "crate.png")
    r = pytest_in(project)
    assert r.returncode == 1 and "1 failed, 5 passed" in r.stdout, r.stdout
    line = next(ln for ln in r.stdout.splitlines() if "crate:" in ln and "max error" in ln)
    assert _mode_here(renderer, project / "references") in line, line
    assert "side by side in ssao-report/index.html" in line, line
    page = project / "ssao-report" / "index.html"
    text = page.read_text()
    assert 'data-name="crate"' in text and "1 image comparison failed" in text
    assert len(list((project / "ssao-report" / "index_files").glob("*.png"))) == 3
    accept = line.split("accept with: ")[1]
    assert accept == "python -m pytest -q tests/test_scenes.py::test_crate_against_the_wall --ssao-regenerate"
    argv = shlex.split(accept)
    r = subprocess.run([sys.executable, *argv[1:], "-p", "no:randomly", "-p", "no:cacheprovider"], cwd=project,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "crate: changed" in r.stdout, r.stdout
    r = pytest_in(project)
    assert r.returncode == 0, r.stdout
    assert not page.exists(), "a passing run removes the stale report"


def test_regenerate_writes_what_is_missing_and_keeps_what_is_unchanged(project):
    (project / "references" / "room-gtao.png").unlink()
    r = pytest_in(project)
    assert r.returncode == 1 and "room-gtao: no reference references/room-gtao.png" in r.stdout, r.stdout
    r = pytest_in(project, "--ssao-regenerate")
    assert r.returncode == 0, r.stdout
    assert "room-gtao: new" in r.stdout and "crate: unchanged" in r.stdout
    assert pytest_in(project).returncode == 0


def test_on_another_renderer_the_comparison_uses_a_measured_tolerance(project):
    rfile = project / "references" / "renderer.json"
    rfile.write_text(json.dumps({"GL_RENDERER": "NVIDIA H100/PCIe/SSE2", "GL_VERSION": "4.6.0 NVIDIA 550.54"}))
    r = pytest_in(project, "-rA")
    assert r.returncode == 0, r.stdout  # the same renders pass in tolerance mode
    paint(project / "references" / "room-hbao.png", 0.5)
    r = pytest_in(project)
    assert r.returncode == 1, r.stdout
    line = next(ln for ln in r.stdout.splitlines() if "room-hbao:" in ln)
    assert "tolerance mode (ssao's cross-renderer spread, measured on its own cases" in line, line
    # a project's own measured spread for a case is used for it
    (project / "references" / "spread.json").write_text(json.dumps({
        "variants": {"gpu": {"renderer": json.loads(rfile.read_text())}},
        "cases": {"room-hbao": {"gpu": [200, 30.0, 30.0, 1.0]}}}))
    r = pytest_in(project)
    assert r.returncode == 0, r.stdout  # 30 % of the pixels may move: the painted square passes
