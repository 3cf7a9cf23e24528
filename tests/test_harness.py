"""The regression harness can fail: renders perturbed by a contrast change of 0.05 or a
one-pixel camera shift must FAIL the comparison of tests/test_regression.py, in exact mode and
in tolerance mode with the widest measured spread, and an identical render must PASS with zero
error. The baselines are fresh renders, not the stored references, so these tests hold on any
renderer. Also: which mode and tolerance a renderer gets (ssao.images.regression.judge)."""
from __future__ import annotations

import dataclasses
import math
import subprocess

import numpy as np
import pytest

from test_regression import (CASES, DIFF_DIR, HEIGHT, REPO, SPREAD_FILE, Case, assert_matches,
                             case_scene_camera, case_settings, compare_to, quantize, render_case)

from ssao.images import regression
from ssao.images.imagediff import Verdict
from ssao.images.regression import LSB, CaseSpread, Judgement, SpreadTable

# Every scene with every configuration, cycling through the resolution x MSAA combinations, so
# each axis value is covered without rendering all cases again.
_COMBOS = [("full", "1"), ("half", "4"), ("full", "4"), ("half", "1")]
_SCENES = sorted({c.scene for c in CASES})
_TECHS = list(dict.fromkeys(c.technique for c in CASES))
SAMPLE = [c for c in CASES
          if (c.resolution, c.msaa) == _COMBOS[(_SCENES.index(c.scene) + _TECHS.index(c.technique)) % 4]]
assert len(SAMPLE) == len(_SCENES) * len(_TECHS)

EXACT = Judgement("exact", regression.EXACT, "test")
_BASE: dict = {}


def widest(case: Case) -> Judgement:
    """Tolerance mode as an unmeasured renderer gets it: the largest spread measured for the case."""
    table = SpreadTable.load(SPREAD_FILE)
    return regression.judge(case.id, None, {"GL_RENDERER": "an unmeasured GPU", "GL_VERSION": "?"}, table)


def base_render(renderer, case: Case) -> np.ndarray:
    if case.id not in _BASE:
        _BASE[case.id] = render_case(renderer, case)
    return _BASE[case.id]


def one_pixel_right(case: Case):
    """The case's camera moved along its own +x by the world width of one pixel at the depth
    of the scene centre, so the image content there moves one pixel to the left."""
    scene, cam = case_scene_camera(case.scene)
    if cam.is_ortho:
        pixel = 2.0 * cam.ymag / HEIGHT
    else:
        depth = float(np.dot(scene.centre - cam.pose[:3, 3], -cam.pose[:3, 2]))
        pixel = 2.0 * depth * math.tan(cam.yfov / 2.0) / HEIGHT
    pose = np.array(cam.pose, dtype=np.float64, copy=True)
    pose[:3, 3] += pose[:3, 0] * pixel
    return dataclasses.replace(cam, pose=pose)


@pytest.mark.parametrize("case", SAMPLE, ids=lambda c: c.id)
def test_identical_render_passes_with_zero_error(case, renderer):
    base = base_render(renderer, case)
    again = render_case(renderer, case)
    result = assert_matches(again, base, EXACT, f"harness-identical-{case.id}")
    assert result.verdict is Verdict.PASS
    assert result.max_error == 0.0 and result.n_fail == 0 and result.identical


@pytest.mark.parametrize("delta", [0.05, -0.05])
@pytest.mark.parametrize("case", SAMPLE, ids=lambda c: c.id)
def test_contrast_change_fails(case, delta, renderer):
    from ssao.render.settings import flat_value

    base = base_render(renderer, case)
    contrast = flat_value(case_settings(case), "contrast") + delta  # the case's own engine's contrast
    perturbed = render_case(renderer, case, contrast=contrast)
    for j in (EXACT, widest(case)):
        result = compare_to(perturbed, base, j.tolerance)
        assert result.verdict is Verdict.FAIL, f"contrast {contrast} passed in {j.describe()}: {result.reason()}"


@pytest.mark.parametrize("case", SAMPLE, ids=lambda c: c.id)
def test_one_pixel_camera_shift_fails(case, renderer):
    base = base_render(renderer, case)
    scene, cam = case_scene_camera(case.scene)
    settings = case_settings(case)
    frame = renderer.render(scene, one_pixel_right(case), settings)
    for j in (EXACT, widest(case)):
        result = compare_to(quantize(frame.ao), base, j.tolerance)
        assert result.verdict is Verdict.FAIL, f"1-pixel shift passed in {j.describe()}: {result.reason()}"
    # It really is a shift of about one pixel to the left: moving the depth image back by one
    # column brings it closer to the original than leaving it, or moving it the other way
    # (not exactly equal: parallax). AO itself is not checked this way: its per-pixel sampling
    # pattern is tied to the screen, not to the geometry.
    depth0 = renderer.render(scene, cam, settings).depth
    d = frame.depth
    undone = np.abs(d[:, :-1] - depth0[:, 1:]).mean()
    assert undone < np.abs(d - depth0).mean()
    assert undone < np.abs(d[:, 1:] - depth0[:, :-1]).mean()


def test_failure_names_the_numbers_and_the_accept_command(renderer):
    case = SAMPLE[0]
    base = base_render(renderer, case)
    perturbed = render_case(renderer, case, contrast=1.45)
    with pytest.raises(AssertionError) as info:
        assert_matches(perturbed, base, EXACT, "harness-selftest", accept="ACCEPT-ME")
    text = str(info.value)
    assert "harness-selftest" in text and "max error" in text and "exact mode" in text and "ACCEPT-ME" in text


def test_the_diff_folder_is_gitignored():
    ignored = subprocess.run(["git", "check-ignore", "-q", str(DIFF_DIR / "index.html")], cwd=REPO)
    assert ignored.returncode == 0, f"{DIFF_DIR} is not gitignored"


def test_passing_comparison_reports_nothing(renderer):
    case = SAMPLE[0]
    base = base_render(renderer, case)
    assert assert_matches(base.copy(), base, EXACT, "harness-pass").identical


# --- which mode, which tolerance ----------------------------------------------------------------

MADE = {"GL_RENDERER": "llvmpipe (LLVM 15.0.6, 256 bits)", "GL_VERSION": "4.5 (Core Profile) Mesa 22.3.6",
        "cpu": "sse4_1 sse4_2 avx avx2 fma f16c"}
NARROW = dict(MADE, GL_RENDERER="llvmpipe (LLVM 15.0.6, 128 bits)")
OLD_CPU = dict(NARROW, cpu="sse4_1 sse4_2")
GPU = {"GL_RENDERER": "NVIDIA H100/PCIe/SSE2", "GL_VERSION": "4.6.0 NVIDIA 550.54"}


def _table():
    return SpreadTable(
        variants={"narrow": {"renderer": NARROW}, "old-cpu": {"renderer": OLD_CPU}},
        cases={"a": {"narrow": CaseSpread(0, 0.0, 0.0, 0.0), "old-cpu": CaseSpread(40, 0.2, 0.5, 0.01)},
               "b": {"narrow": CaseSpread(1, 0.0, 0.01, 0.0), "old-cpu": CaseSpread(3, 0.05, 0.1, 0.001)}},
        about={})


def test_the_reference_renderer_compares_exactly_and_others_by_their_measured_spread():
    table = _table()
    j = regression.judge("a", MADE, dict(MADE), table)
    assert j.mode == "exact" and j.tolerance == regression.EXACT
    assert j.tolerance.hardfail < 2 * LSB and j.tolerance.fail < LSB
    # a measured renderer gets its own spread: nothing measured, nothing more than exact's levels
    j = regression.judge("a", MADE, NARROW, table)
    assert j.mode == "tolerance" and "narrow" in j.why and j.tolerance.hardfail < 2 * LSB
    # the old CPU's 40 levels on 0.2 % of the pixels are allowed it, with room
    j = regression.judge("a", MADE, OLD_CPU, table)
    assert j.tolerance.hardfail > 40 * LSB and j.tolerance.failpercent >= 0.3 - 1e-9
    # an unmeasured renderer: the largest measured for the case
    j = regression.judge("b", MADE, GPU, table)
    assert "largest" in j.why and 3 * LSB < j.tolerance.hardfail < 5 * LSB
    # a case never measured: the largest of all cases
    j = regression.judge("c", MADE, GPU, table)
    assert j.tolerance.hardfail > 40 * LSB
    # a renderer.json of before the CPU entry matches on the GL strings
    assert regression.same_renderer({k: MADE[k] for k in ("GL_RENDERER", "GL_VERSION")}, MADE)
    assert not regression.same_renderer(MADE, dict(MADE, cpu="sse4_1 sse4_2"))


def test_a_cpu_told_to_act_older_reads_as_the_older_cpu(monkeypatch):
    monkeypatch.delenv("GALLIUM_OVERRIDE_CPU_CAPS", raising=False)
    mine = set(regression.cpu_flags().split())
    monkeypatch.setenv("GALLIUM_OVERRIDE_CPU_CAPS", "sse4.1")
    older = set(regression.cpu_flags().split())
    assert older == mine - {"avx", "avx2", "fma", "f16c", "avx512f", "avx512vl", "avx512bw", "avx512dq"}
    monkeypatch.setenv("GALLIUM_OVERRIDE_CPU_CAPS", "ssse3")
    assert regression.cpu_flags() == ""


def test_the_tolerance_covers_each_measured_spread_and_no_more():
    for s in (CaseSpread(0, 0, 0, 0), CaseSpread(1, 0, 0.3, 0.01), CaseSpread(214, 0.301, 0.4, 0.05),
              CaseSpread(7, 0.01, 0.05, 0.001)):
        t = regression.tolerance_from_spread(s)
        assert t.hardfail >= s.max_levels * LSB and t.failpercent >= s.over_one_percent
        assert t.hardfail <= max(1.5, 1.25 * s.max_levels + 0.5) * LSB + 1e-12
    assert regression.tolerance_from_spread(CaseSpread(1, 0, 0.3, 0.01)) == regression.TOLERANCE_FLOOR


def test_the_stored_spread_allows_the_128_bit_llvmpipe_no_more_than_exact_mode():
    """Measured: llvmpipe at 128 bits renders every case as at 256 bits, so tolerance mode there
    is as strict as exact mode (a mutant two levels off anywhere fails)."""
    table = SpreadTable.load(SPREAD_FILE)
    names = [n for n, v in table.variants.items() if "128 bits" in v["renderer"]["GL_RENDERER"]
             and "Mesa 22.3.6" in v["renderer"]["GL_VERSION"] and "avx2" in v["renderer"].get("cpu", "")]
    assert names, "no 128-bit llvmpipe was measured"
    ident = table.variants[names[0]]["renderer"]
    for case in CASES:
        j = regression.judge(case.id, MADE, ident, table)
        assert j.tolerance.hardfail <= 1.5 * LSB, (case.id, j.describe())


def test_a_case_skips_only_for_a_missing_msaa_mode_and_says_which():
    from types import SimpleNamespace

    from test_regression import missing_feature

    two = SimpleNamespace(supported_samples=lambda: [1, 2])
    msaa4 = next(c for c in CASES if c.msaa == "4")
    assert missing_feature(two, msaa4) == "needs 4x MSAA; this renderer supports 1, 2 samples"
    assert missing_feature(two, next(c for c in CASES if c.msaa == "1")) is None
