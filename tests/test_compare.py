"""Fidelity metrics (ssao.images.metrics), the comparison against the ray-traced ground truth
(ssao.evaluation.compare), the fidelity regression bound of HBAO normal quality, and `ssao compare`."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import run_cli

from ssao.images import metrics

# --- metrics --------------------------------------------------------------------------------

def _images(seed=0, shape=(40, 50)):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    truth = 0.5 + 0.4 * np.sin(xx / 7.0) * np.cos(yy / 5.0)
    return truth, rng


def test_identical_images():
    truth, _ = _images()
    m = metrics.compute(truth, truth)
    assert m["mae"] == 0 and m["rmse"] == 0 and m["psnr"] == 100.0
    assert m["ssim"] == pytest.approx(1.0) and m["pearson"] == pytest.approx(1.0)


def test_known_values():
    truth, rng = _images()
    cand = truth + 0.1
    m = metrics.compute(cand, truth)
    assert m["mae"] == pytest.approx(0.1) and m["rmse"] == pytest.approx(0.1)
    assert m["psnr"] == pytest.approx(20.0)
    assert m["pearson"] == pytest.approx(1.0)
    noisy = truth + rng.normal(0, 0.05, truth.shape)
    m2 = metrics.compute(noisy, truth)
    assert m2["rmse"] == pytest.approx(0.05, rel=0.05)
    assert 0 < m2["ssim"] < 1 and 0.9 < m2["pearson"] < 1


def test_affine_fit_recovers_scale_and_offset():
    truth, _ = _images()
    cand = 0.5 * truth + 0.2
    a, b = metrics.affine_fit(cand, truth)
    assert a == pytest.approx(2.0) and b == pytest.approx(-0.4)
    r = metrics.compare(cand, truth)
    assert r["raw"]["rmse"] > 0.1
    assert r["fit"]["rmse"] == pytest.approx(0, abs=1e-12) and r["fit"]["ssim"] == pytest.approx(1.0)
    # A constant candidate: no information; the fit is the truth's mean.
    a0, b0 = metrics.affine_fit(np.full_like(truth, 0.3), truth)
    assert a0 == 0 and b0 == pytest.approx(truth.mean())
    assert metrics.pearson(np.full_like(truth, 0.3), truth) == 0.0


def test_mask_restricts_every_metric():
    truth, rng = _images()
    cand = truth.copy()
    mask = np.zeros(truth.shape, bool)
    mask[:, :25] = True
    cand[~mask] = rng.random((~mask).sum())  # garbage outside the mask is ignored
    m = metrics.compute(cand, truth, mask)
    assert m["rmse"] == 0 and m["pixels"] == mask.sum()
    assert m["ssim"] == pytest.approx(1.0)


def test_ssim_matches_a_direct_window_sum():
    truth, rng = _images(shape=(30, 30))
    cand = np.clip(truth + rng.normal(0, 0.1, truth.shape), 0, 1)
    smap = metrics.ssim_map(cand, truth)
    k1 = metrics._gaussian_kernel()
    w = np.outer(k1, k1)
    r = metrics.SSIM_RADIUS
    c1, c2 = metrics.SSIM_K1 ** 2, metrics.SSIM_K2 ** 2
    for y, x in ((15, 15), (8, 20), (22, 9)):
        px = cand[y - r:y + r + 1, x - r:x + r + 1]
        py = truth[y - r:y + r + 1, x - r:x + r + 1]
        mx, my = np.sum(w * px), np.sum(w * py)
        vx, vy = np.sum(w * px * px) - mx * mx, np.sum(w * py * py) - my * my
        cxy = np.sum(w * px * py) - mx * my
        want = (2 * mx * my + c1) * (2 * cxy + c2) / ((mx * mx + my * my + c1) * (vx + vy + c2))
        assert smap[y, x] == pytest.approx(want, rel=1e-9)


# --- comparison against the ground truth --------------------------------------------------

# Measured on llvmpipe when the fidelity bound was set (QUALITY.md, "Regression bound"):
# room, 160x120, default settings, ground truth cosine 64 spp seed 0:
#   HBAO normal r = 0.912, RMSE after the affine fit = 0.050.
ROOM_HBAO_NORMAL_R = 0.912
ROOM_HBAO_NORMAL_FIT_RMSE = 0.050
MARGIN_R = 0.03
MARGIN_RMSE = 0.015


@pytest.fixture(scope="module")
def room_compare(renderer):
    pytest.importorskip("embreex")
    from ssao.evaluation.compare import run_compare
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    scene, cam = scene_camera(load_scene("room"))
    return run_compare(scene, cam, RenderSettings(width=160, height=120), spp=64, renderer=renderer,
                       warmup=False)


def test_room_hbao_normal_keeps_its_fidelity(room_compare):
    c = {c.key: c for c in room_compare.candidates}["hbao-normal"]
    r, fit_rmse = c.metrics["raw"]["pearson"], c.metrics["fit"]["rmse"]
    assert r >= ROOM_HBAO_NORMAL_R - MARGIN_R, f"HBAO normal correlation with ground truth fell to {r:.3f}"
    assert fit_rmse <= ROOM_HBAO_NORMAL_FIT_RMSE + MARGIN_RMSE, f"fitted RMSE rose to {fit_rmse:.3f}"


# The slice engines at their default levels, measured the same way when set (QUALITY.md):
# (r, fitted RMSE).
ROOM_SLICE_ENGINES = {"gtao-high": (0.9335, 0.0438), "bitmask-medium": (0.9206, 0.0477)}


@pytest.mark.parametrize("key", sorted(ROOM_SLICE_ENGINES))
def test_room_slice_engines_keep_their_fidelity_and_beat_hbao(room_compare, key):
    by = {c.key: c for c in room_compare.candidates}
    r, fit_rmse = by[key].metrics["raw"]["pearson"], by[key].metrics["fit"]["rmse"]
    want_r, want_rmse = ROOM_SLICE_ENGINES[key]
    assert r >= want_r - MARGIN_R and fit_rmse <= want_rmse + MARGIN_RMSE, (r, fit_rmse)
    assert r > by["hbao-normal"].metrics["raw"]["pearson"]


def test_compare_result_is_complete(room_compare):
    from ssao.evaluation import compare

    res = room_compare
    assert [c.key for c in res.candidates] == ["hbao-low", "hbao-normal", "hbao-high", "raymarch"] + [
        f"{t}-{q}" for t in ("gtao", "bitmask") for q in ("low", "medium", "high", "ultra")]
    assert res.depth_check["background_mismatch"] == 0
    assert res.depth_check["over_tolerance"] <= 0.001 * res.mask.size
    for c in res.candidates:
        assert c.ao.shape == (120, 160)
        assert 0.5 < c.metrics["raw"]["pearson"] <= 1
        assert c.ao_ms > 0
    data = compare.metrics_json(res)
    json.dumps(data, allow_nan=False)
    assert data["reference"]["spp"] == 64 and data["pixels_compared"] == res.mask.sum()
    md = compare.metrics_markdown(res)
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith("| technique")]
    assert len(rows) == 12
    assert "| ray-march |" in md and "| GTAO high |" in md and "| bitmask low |" in md
    sheet = compare.contact_sheet(res)
    assert sheet.dtype == np.uint8 and sheet.ndim == 3 and sheet.shape[2] == 3
    assert sheet.shape[1] > 14 * 160


def test_depth_agreement_flags_mismatches():
    from ssao.evaluation.compare import depth_agreement

    a = np.ones((4, 4), np.float32)
    b = a.copy()
    b[0, 0] = 1.01
    b[1, 1] = 0.0
    d = depth_agreement(a, b)
    assert d["over_tolerance"] == 2 and d["background_mismatch"] == 1
    assert d["max_rel"] == pytest.approx(0.01 / 1.01, rel=1e-5)


# --- the command ------------------------------------------------------------------------------

def test_cli_compare_writes_sheet_and_tables(tmp_path):
    pytest.importorskip("embreex")
    pytest.importorskip("matplotlib")
    from ssao.images.io import read_image

    out = tmp_path / "cmp"
    p = run_cli("compare", "room", "--size", "96x72", "--spp", "4", "-o", out, "--quiet", "--no-warmup")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    assert sorted(x.name for x in out.iterdir()) == ["metrics.json", "metrics.md", "sheet.png"]
    data = json.loads((out / "metrics.json").read_text())
    assert set(data["techniques"]) == {"hbao-low", "hbao-normal", "hbao-high", "raymarch"} | {
        f"{t}-{q}" for t in ("gtao", "bitmask") for q in ("low", "medium", "high", "ultra")}
    for t in data["techniques"].values():
        for part in ("raw", "fit"):
            assert set(metrics.METRIC_NAMES) <= set(t[part])
            assert all(math.isfinite(t[part][k]) for k in metrics.METRIC_NAMES)
    assert data["size"] == [96, 72] and data["command"].startswith("ssao compare room")
    md = (out / "metrics.md").read_text()
    assert "| HBAO normal |" in md and "PSNR fit" in md
    sheet = read_image(out / "sheet.png")
    assert sheet.shape[2] == 3 and sheet.shape[1] >= 6 * 96
    assert "| HBAO high |" in p.stdout and "| GTAO ultra |" in p.stdout and "| bitmask medium |" in p.stdout


@pytest.mark.parametrize("args,msg", [
    (["--technique", "hbao"], "every technique"),
    (["--quality", "high"], "every technique"),
    (["--spp", "0"], "--spp"),
    (["--directions", "99"], "directions"),
])
def test_cli_compare_bad_input(tmp_path, args, msg):
    out = tmp_path / "cmp"
    p = run_cli("compare", "room", "--size", "32x24", "-o", out, "--quiet", *args)
    assert p.returncode == 2
    assert p.stderr.startswith("error:") and msg in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()


def test_cli_compare_output_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    p = run_cli("compare", "room", "--size", "32x24", "-o", f, "--quiet")
    assert p.returncode == 2 and "not a folder" in p.stderr
    assert f.read_text() == "x"
