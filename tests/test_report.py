"""The visual reports: `ssao diff DIR_A DIR_B --report PAGE` (folders matched by relative path,
sorted by error, missing images listed, diff's exit codes, bad input leaves no page) and a
failing regression run's tests/_diffs/index.html; both loaded in headless Chromium, as a user
sees them: the images are on the page pixel for pixel and the numbers are there."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from browser import show
from conftest import run_cli
from ssao.images import io as images, report

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def folders(tmp_path):
    """Two batch-like output folders: one image changed (a square), one a little, one the same,
    one only in A, one only in B, one in a subfolder."""
    rng = np.random.default_rng(3)
    a, b = tmp_path / "after", tmp_path / "before"
    for d in (a / "sub", b / "sub"):
        d.mkdir(parents=True)
    base = rng.random((48, 64, 3)).astype(np.float32)
    images.write_image(a / "same.png", base)
    images.write_image(b / "same.png", base)
    changed = base.copy()
    changed[8:20, 30:44] = 1.0
    images.write_image(a / "sub" / "square.png", changed)
    images.write_image(b / "sub" / "square.png", base)
    slight = base.copy()
    slight[0, 0] = np.clip(slight[0, 0] + 3 / 255, 0, 1)
    images.write_image(a / "slight.png", slight)
    images.write_image(b / "slight.png", base)
    images.write_image(a / "new.png", base)
    images.write_image(a / "new2.png", base)
    images.write_image(b / "gone.exr", base[:, :, :1])
    (a / "manifest.jsonl").write_text("{}\n")  # not an image: not compared
    return a, b


def test_folders_are_matched_by_path_sorted_by_error_and_missing_ones_listed(folders, tmp_path):
    a, b = folders
    page = tmp_path / "out" / "report.html"
    r = run_cli("diff", a, b, "--report", page, "--fail", "0.05", "--warn", "0.001")
    assert r.returncode == 2, r.stderr  # a FAIL and two missing images
    lines = r.stdout.strip().splitlines()
    rows = [ln.split()[:2] for ln in lines[:-2]]
    assert rows == [["MISSING", "gone.exr"], ["MISSING", "new.png"], ["MISSING", "new2.png"],
                    ["FAIL", "sub/square.png"], ["WARN", "slight.png"], ["PASS", "same.png"]], lines
    summary = lines[-2]
    assert summary.startswith("FAIL: 6 images: 1 failed, 1 warned, 1 passed (1 identical)"), summary
    assert "2 only in A, 1 only in B" in summary and lines[-1] == f"report: {page}"
    text = page.read_text()
    assert summary in text
    # sorted by error: the missing first, then the square (max 1 - base), the slight change
    order = [m for m in re.findall(r'<section class="entry" id="[^"]+" data-name="([^"]+)"', text)]
    assert order == ["gone.exr", "new.png", "new2.png", "sub/square.png", "slight.png"], order
    assert "cp " + str(a / "sub" / "square.png") in text and "rm " + str(b / "gone.exr") in text
    # the JSON says the same
    j = json.loads(run_cli("diff", a, b, "--json", "--fail", "0.05", "--warn", "0.001").stdout)
    assert j["exit_code"] == 2 and j["summary"] == summary
    assert [p["path"] for p in j["pairs"]] == ["gone.exr", "new.png", "new2.png", "sub/square.png", "slight.png",
                                               "same.png"]
    square = next(p for p in j["pairs"] if p["path"] == "sub/square.png")
    assert square["fail_pixels"] == 12 * 14 and square["verdict"] == "FAIL"


def test_folder_exit_codes_follow_the_worst_pair(folders, tmp_path):
    a, b = folders
    same = tmp_path / "same"
    shutil.copytree(b, same)
    assert run_cli("diff", b, same).returncode == 0
    for p in ("sub/square.png", "gone.exr"):
        (a / p).unlink(missing_ok=True)
    shutil.copy(b / "gone.exr", a / "gone.exr")
    shutil.copy(b / "sub" / "square.png", a / "sub" / "square.png")
    (a / "new.png").unlink()
    (a / "new2.png").unlink()
    r = run_cli("diff", a, b, "--warn", "0.001", "--fail", "0.05")
    assert r.returncode == 1, r.stdout  # only the slight change: WARN
    assert r.stdout.strip().splitlines()[-1].startswith("WARN: 4 images")
    # an image on one side only is a failure by itself
    shutil.copy(b / "same.png", same / "extra.png")
    r = run_cli("diff", b, same)
    assert r.returncode == 2, r.stdout
    assert r.stdout.strip().splitlines()[-1].startswith("FAIL: 5 images: 0 failed, 0 warned, 4 passed (4 identical); "
                                                         "0 only in A, 1 only in B"), r.stdout


@pytest.mark.parametrize("bad", ["no-such-folder", "unreadable", "file-and-folder", "empty"])
def test_bad_input_is_one_error_line_exit_3_and_no_report(folders, tmp_path, bad):
    a, b = folders
    page = tmp_path / "deep" / "er" / "report.html"
    if bad == "no-such-folder":
        args = (a, tmp_path / "nope")
    elif bad == "unreadable":
        (a / "sub" / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
        args = (a, b)
    elif bad == "file-and-folder":
        args = (a, b / "same.png")
    else:
        (tmp_path / "e1").mkdir()
        (tmp_path / "e2").mkdir()
        args = (tmp_path / "e1", tmp_path / "e2")
    r = run_cli("diff", *args, "--report", page)
    assert r.returncode == 3, (r.stdout, r.stderr)
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), r.stderr
    assert not (tmp_path / "deep").exists(), "a partial report (or its folder) was left"


def test_bad_input_leaves_an_earlier_report_as_it_was(folders, tmp_path):
    a, b = folders
    page = tmp_path / "report.html"
    assert run_cli("diff", a, b, "--report", page).returncode == 2
    before = page.read_text()
    files = sorted(p.name for p in report.assets_dir_for(page).iterdir())
    (b / "sub" / "broken.png").write_bytes(b"garbage")
    assert run_cli("diff", a, b, "--report", page).returncode == 3
    assert page.read_text() == before and sorted(p.name for p in report.assets_dir_for(page).iterdir()) == files
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary files left"


def test_two_files_with_a_report_and_the_report_must_be_html(folders, tmp_path):
    a, b = folders
    page = tmp_path / "one.html"
    r = run_cli("diff", a / "sub" / "square.png", b / "sub" / "square.png", "--report", page)
    assert r.returncode == 2 and "report: " in r.stdout
    assert 'data-name="square.png"' in page.read_text()
    r = run_cli("diff", a, b, "--report", tmp_path / "report.png")
    assert r.returncode == 3 and "must name an .html page" in r.stderr


def test_heat_map_scale_and_colours():
    a = np.zeros((2, 3, 1), np.float32)
    b = a.copy()
    b[0, 1] = 0.05   # x10 = 0.5: between red and yellow
    b[0, 2] = 0.5    # saturates: white
    b[1, 0] = np.nan
    h = report.heat_map(b, a)
    assert h[1, 1].tolist() == [0, 0, 0]
    assert h[0, 2].tolist() == [1, 1, 1]
    assert h[1, 0].tolist() == [1, 0, 1]  # a NaN against a number: magenta
    assert h[0, 1, 0] > h[0, 1, 2] and 0 < h[0, 1, 1] < 1


# --- as a user sees it -------------------------------------------------------------------------

def _keep(shown, name):
    """SSAO_SCREENSHOT_DIR=FOLDER keeps the screenshots (for a look, or the notes)."""
    folder = os.environ.get("SSAO_SCREENSHOT_DIR")
    if folder:
        images.write_image(Path(folder) / name, shown.screenshot)


@pytest.mark.needs_system("chromium")
def test_the_folder_report_in_chromium_shows_the_images_and_numbers(folders, tmp_path):
    a, b = folders
    page = tmp_path / "report.html"
    r = run_cli("diff", a, b, "--report", page, "--fail", "0.05", "--warn", "0.001")
    assert r.returncode == 2
    shown = show(page, 1000, 2600)
    assert all(loaded for _, _, loaded in shown.images) and len(shown.images) == 9, shown.images
    assert 'data-images-loaded="9"' in shown.dom
    text = shown.text()
    summary = r.stdout.strip().splitlines()[-2]
    assert summary in text
    square_max = json.loads(run_cli("diff", a, b, "--json").stdout)["pairs"]
    want = next(p for p in square_max if p["path"] == "sub/square.png")
    assert f"{want['max_error']:.6g}" in text and "168 (" in text  # the square's 12 x 14 failing pixels
    # each image of the square's entry is on screen pixel for pixel: B, A and the heat map
    entry = [(src, rect) for src, rect, _ in shown.images if "sub_square" in src]
    assert len(entry) == 3
    ref, new, heat = (shown.crop(rect) for _, rect in entry)
    assert np.array_equal(ref, images.read_image(b / "sub" / "square.png"))
    assert np.array_equal(new, images.read_image(a / "sub" / "square.png"))
    hot = heat.max(axis=2) > 0.5
    ys, xs = np.nonzero(hot)
    assert (ys.min(), ys.max(), xs.min(), xs.max()) == (8, 19, 30, 43), "the heat map shows the square"
    assert not hot[:8].any() and not hot[20:].any()
    _keep(shown, "folder-report-screenshot.png")


def _tampered_references(tmp_path, cases):
    """A copy of reference_images/ where the cases' references have a bright square painted in."""
    refs = tmp_path / "refs"
    refs.mkdir()
    src = REPO / "reference_images"
    for name in ("renderer.json", "spread.json"):
        shutil.copy(src / name, refs / name)
    for case in cases:
        img = images.read_image(src / f"{case}.png")
        img[100:130, 200:240] = 0.0
        images.write_image(refs / f"{case}.png", img[:, :, 0])
    return refs


@pytest.mark.needs_system("chromium")
def test_a_failing_regression_run_writes_the_report_a_user_can_read(tmp_path, renderer):
    from test_plugin import _mode_here

    cases = ["room-hbao-low-full-msaa1", "spheres-default-half-msaa4"]
    refs = _tampered_references(tmp_path, cases)
    page = tmp_path / "diffs" / "index.html"
    sel = "test_matches_reference and (" + " or ".join(cases) + ")"
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-p", "no:cacheprovider",
                        "tests/test_regression.py", "-k", sel, "-o", f"ssao_report={page}"],
                       cwd=REPO, capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, SSAO_REFERENCE_DIR=str(refs)))
    assert r.returncode == 1, r.stdout[-2000:]
    assert "2 failed" in r.stdout and f"side by side in {page}" in r.stdout, r.stdout[-2000:]
    text = page.read_text()
    for case in cases:
        cmd = f"python -m pytest -q 'tests/test_regression.py::test_matches_reference[{case}]' --regenerate-references"
        assert cmd in text.replace("&#x27;", "'"), cmd
    shown = show(page, 1400, 1800)
    assert all(loaded for _, _, loaded in shown.images) and len(shown.images) == 6, shown.images
    words = shown.text()
    assert "2 image comparisons failed" in words and _mode_here(renderer, refs) in words
    # the pytest failure line's numbers are on the page
    for case in cases:
        line = next(ln for ln in r.stdout.splitlines() if case in ln and "max error" in ln)
        max_err = re.search(r"max error ([0-9.e-]+) at", line).group(1)
        assert f"max error {float(max_err):.4g}" in words, (case, max_err)
    # the first entry (the larger error) on screen: reference with the dark square, the render
    # without it, the heat map bright exactly there
    ref, new, heat = (shown.crop(rect) for _, rect, _ in shown.images[:3])
    assert ref.shape == (300, 400, 3)
    assert (ref[100:130, 200:240] == 0).all() and (new[100:130, 200:240] > 0).any()
    hot = heat.max(axis=2) > 0.2
    ys, xs = np.nonzero(hot)
    assert ys.min() >= 100 and ys.max() < 130 and xs.min() >= 200 and xs.max() < 240
    _keep(shown, "regression-report-screenshot.png")
    # a passing run of the same cases removes the stale report
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-p", "no:cacheprovider",
                        "tests/test_regression.py", "-k", sel, "-o", f"ssao_report={page}"],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:]
    assert not page.exists() and not report.assets_dir_for(page).exists()
