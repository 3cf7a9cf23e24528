"""Image-diff regression suite: every bundled scene, rendered with each AO technique on the
whitepaper's settings and with the defaults users get (`ssao render` and `--preset accurate`),
at full and half resolution, MSAA 1 and 4; the AO buffer compared with reference_images/.

The references are the final AO buffer (after blur and MSAA resolve), stored as 8-bit grey
PNG: it is what the AO engines produce, without the diffuse shading that would hide a change
of occlusion in dark or textured areas. The fresh render is quantized exactly like the stored
reference before comparing.

Every case compares pixels on every renderer (ssao.images.regression):
* on the renderer in reference_images/renderer.json, exactly: no pixel two levels off, at most
  0.02 % of the pixels one level off;
* elsewhere, with the tolerance the case's measured cross-renderer spread needs
  (reference_images/spread.json, made by `make spreads`).
A case skips only where the renderer lacks a feature it needs (4x MSAA), and says which.
SSAO_REGRESSION_MODE=tolerance judges in tolerance mode on the reference renderer too.

A failing case writes tests/_diffs/index.html (reference, render and heat map side by side,
the metrics and the command that accepts that case alone). `make references` (this file
with --regenerate-references) rewrites the references and prints per case: new / changed
(with max error) / unchanged.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from ssao.images import io as images, regression

from ssao.apps import pytest_plugin
from ssao.images.imagediff import Verdict
from ssao.images.regression import LSB, Tolerance, quantize  # noqa: F401  (quantize: shared with the harness)

REPO = Path(__file__).resolve().parents[1]
# SSAO_REFERENCE_DIR: compare with another folder of references (the report tests tamper with copies)
REF_DIR = Path(os.environ.get("SSAO_REFERENCE_DIR") or REPO / "reference_images")
DIFF_DIR = Path(__file__).resolve().parent / "_diffs"
RENDERER_FILE = REF_DIR / regression.RENDERER_FILE
SPREAD_FILE = REF_DIR / regression.SPREAD_FILE

WIDTH, HEIGHT = 400, 300
SCENES = ("nave", "room", "spheres", "thin")
# The whitepaper's method per technique (on the bundled `whitepaper` preset, which does not
# move with ssao's AO defaults; every face drawn, below, as these references were made).
# Every face drawn (--no-cull-back-faces), as these references were made before ssao culled the
# back faces of single-sided materials by default: they pin the engines; the default cases
# below pin what users get.
_ALL_FACES = dict(cull_back_faces=False)
TECHNIQUES = {
    "hbao-low": dict(technique="hbao", quality="low", **_ALL_FACES),
    "hbao-normal": dict(technique="hbao", quality="normal", **_ALL_FACES),
    "hbao-high": dict(technique="hbao", quality="high", **_ALL_FACES),
    "raymarch": dict(technique="raymarch", **_ALL_FACES),
    # The slice engines at the slices x steps of their first default levels, pinned by value
    # so that a later change of levels or defaults does not move these references.
    "gtao-high": dict(technique="gtao", directions=4, steps=16, **_ALL_FACES),
    "bitmask-medium": dict(technique="bitmask", directions=4, steps=8, thickness_fraction=0.2, **_ALL_FACES),
}
# The defaults as users get them, pinned by value: `ssao render`'s default settings and the
# bundled `accurate` preset. test_pinned_defaults_are_the_defaults fails when the defaults
# change; then update these values, run `make references` and say why in the commit.
DEFAULT_PINNED = dict(
    technique="bitmask", directions=2, steps=20, contrast=1.3, sample_power=1.75, radius_scale=1.0,
    thickness_fraction=0.1125, adaptive_thickness=True, falloff_range=0.2, thin_occluder_compensation=0.0,
    depth_layers=1, guard_band=0.3, seed=0, blur=True, blur_mode="detail", blur_radius=3,
    blur_sharpness=2560.0, blur_normal_power=32.0, blur_res="ao", edge_threshold=0.02, cull_back_faces=True,
)
ACCURATE_PINNED = dict(DEFAULT_PINNED, directions=4, steps=28, sample_power=2.0, thickness_fraction=0.0875,
                       depth_layers=2)
DEFAULTS = {"default": DEFAULT_PINNED, "accurate": ACCURATE_PINNED}
CONFIGS = (*TECHNIQUES, *DEFAULTS)
RESOLUTIONS = {"full": False, "half": True}
MSAA = ("1", "4")


@dataclass(frozen=True)
class Case:
    scene: str
    technique: str     # a key of TECHNIQUES or DEFAULTS
    resolution: str
    msaa: str

    @property
    def id(self) -> str:
        return f"{self.scene}-{self.technique}-{self.resolution}-msaa{self.msaa}"

    @property
    def reference_path(self) -> Path:
        return REF_DIR / f"{self.id}.png"

    @property
    def overrides(self) -> dict:
        base = TECHNIQUES.get(self.technique) or DEFAULTS[self.technique]
        return dict(base, half_res=RESOLUTIONS[self.resolution], msaa=self.msaa)


CASES = [Case(s, t, r, m) for s in SCENES for t in CONFIGS for r in RESOLUTIONS for m in MSAA]


# --- helpers shared with tests/test_harness.py and tests/spreads.py ---------------------------

def case_settings(case: Case, **extra):
    """The RenderSettings of a case (plus flat overrides such as contrast=). The technique
    cases: the technique on the whitepaper's settings; half-res cases blur at the AO's
    resolution (`blur_res = "ao"`, ssao's half-res path) instead of the whitepaper's full-res
    blur; the slice engines keep their own contrast and level. The default cases: ssao's
    defaults, as pinned above."""
    from ssao.render.settings import SLICE_TECHNIQUES, RenderSettings, load_preset

    if case.technique in DEFAULTS:
        s = RenderSettings(width=WIDTH, height=HEIGHT)
        return s.with_overrides(**{**case.overrides, **extra})
    base = load_preset("whitepaper")
    if case.overrides.get("technique") in SLICE_TECHNIQUES:
        # the preset's directions, steps and contrast would set the slice engines' too
        base = {k: v for k, v in base.items() if k not in ("directions", "steps", "contrast")}
    if case.overrides.get("half_res"):
        base["blur_res"] = "ao"
    s = RenderSettings(width=WIDTH, height=HEIGHT).with_overrides(**base)
    return s.with_overrides(**{**case.overrides, **extra})


_SCENES: dict = {}


def case_scene_camera(name: str):
    """The bundled scene and its default camera (with clip planes), loaded once."""
    if name not in _SCENES:
        from ssao.render.pipeline import scene_camera
        from ssao.scene.scene import load_scene

        _SCENES[name] = scene_camera(load_scene(name))
    return _SCENES[name]


def render_case(renderer, case: Case, camera=None, **extra) -> np.ndarray:
    """Render a case and return its AO buffer quantized like the stored 8-bit reference."""
    scene, cam = case_scene_camera(case.scene)
    frame = renderer.render(scene, camera or cam, case_settings(case, **extra))
    return quantize(frame.ao)


def read_reference(path: Path) -> np.ndarray:
    return regression.read_reference(path, 1)


def compare_to(image: np.ndarray, reference: np.ndarray, tol: Tolerance):
    return regression.compare(image, reference, tol)


def accept_command(case: Case) -> str:
    return pytest_plugin.accept_command(f"tests/test_regression.py::test_matches_reference[{case.id}]",
                                        "--regenerate-references")


def assert_matches(image: np.ndarray, reference: np.ndarray, judgement: regression.Judgement, name: str,
                   config=None, accept: str | None = None):
    """Compare; on FAIL add the case to the run's report (tests/_diffs/index.html, written at
    the end of the run, when `config` is given) and raise AssertionError with the numbers."""
    result = compare_to(image, reference, judgement.tolerance)
    # the run compared: its report is rewritten (or a stale one removed) at the end
    entries = pytest_plugin.session_of(config).page(pytest_plugin.report_page(config)) if config else None
    if result.verdict is Verdict.FAIL:
        where = ""
        if entries is not None:
            entries.append(pytest_plugin.failure_entry(name, result, image, reference, judgement, accept or ""))
            where = f"; side by side in {pytest_plugin.report_page(config)}"
        raise AssertionError(
            f"{name}: {result.reason()}; max error {result.max_error:.4g} at ({result.max_x}, {result.max_y}), "
            f"mean {result.mean_error:.3g}, {result.percent_fail:.3f}% pixels over {judgement.tolerance.fail:.4g} "
            f"[{judgement.describe()}]{where}" + (f"; accept with: {accept}" if accept else ""))
    return result


def recorded_renderer() -> dict | None:
    return regression.read_json(RENDERER_FILE)


def forced_tolerance_mode() -> bool:
    return os.environ.get("SSAO_REGRESSION_MODE", "") == "tolerance"


def judgement_for(case: Case, now: dict) -> regression.Judgement:
    recorded = None if forced_tolerance_mode() else recorded_renderer()
    return regression.judge(case.id, recorded, now, regression.SpreadTable.load(SPREAD_FILE))


def missing_feature(renderer, case: Case) -> str | None:
    """Why this renderer cannot render a case (None when it can)."""
    from ssao.render.settings import MSAA_MODES

    need = MSAA_MODES[case.msaa]
    have = renderer.supported_samples()
    if need not in have:
        return f"needs {need}x MSAA; this renderer supports {', '.join(map(str, have))} samples"
    return None


# --- fixtures ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def regenerate(request):
    return bool(request.config.getoption("--regenerate-references", default=False))


@pytest.fixture(scope="module")
def renders(renderer):
    """Case id -> quantized AO render, so property and pixel tests share one render."""
    cache: dict = {}

    def get(case: Case) -> np.ndarray:
        reason = missing_feature(renderer, case)
        if reason:
            pytest.skip(reason)
        if case.id not in cache:
            cache[case.id] = render_case(renderer, case)
        return cache[case.id]

    return get


@pytest.fixture(scope="module")
def now(renderer):
    return regression.renderer_identity(renderer.ctx)


@pytest.fixture(scope="module")
def regeneration(request, now, regenerate):
    """Regenerating: the renderer.json to write. On a renderer other than the recorded one,
    only the whole suite may be regenerated (references of two renderers would not mix)."""
    if not regenerate:
        return None
    recorded = recorded_renderer()
    if not regression.same_renderer(recorded, now) or recorded != now:
        selected = [i for i in request.session.items if i.originalname == "test_matches_reference"]
        if len(selected) < len(CASES) and recorded is not None:
            pytest.fail(f"the references were made on {regression.describe_renderer(recorded)}, this is "
                        f"{regression.describe_renderer(now)}: regenerate all of them (make references), "
                        f"not {len(selected)} of {len(CASES)}", pytrace=False)
        REF_DIR.mkdir(exist_ok=True)
        RENDERER_FILE.write_text(json.dumps(now, indent=2) + "\n")
        request.config._ssao_regen_log.append(f"renderer.json: {regression.describe_renderer(now)}")
    return now


def _record_metrics(case: Case, result, judgement) -> None:
    """SSAO_REGRESSION_METRICS=FILE: one JSON line per compared case (make mutants reads them)."""
    path = os.environ.get("SSAO_REGRESSION_METRICS")
    if path:
        with open(path, "a") as fh:
            fh.write(json.dumps({"case": case.id, "max_error": result.max_error, "mean_error": result.mean_error,
                                 "verdict": result.verdict.name, "mode": judgement.mode}) + "\n")


# --- tests ------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_render_properties(case, renders):
    """Holds on any renderer: the right size, finite AO in [0, 1], some occlusion, no NaN."""
    img = renders(case)
    assert img.shape == (HEIGHT, WIDTH, 1)
    assert np.isfinite(img).all()
    assert img.min() >= 0.0 and img.max() <= 1.0
    assert img.min() < 0.9, "every bundled scene has visible occlusion somewhere"
    assert np.mean(img) > 0.5, "most of every scene is mostly unoccluded"


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_matches_reference(case, renders, now, regenerate, regeneration, request):
    img = renders(case)
    path = case.reference_path
    if regenerate:
        log = request.config._ssao_regen_log
        if not path.exists():
            status = "new"
        else:
            old = read_reference(path)
            if old.shape != img.shape:
                status = f"changed (shape {old.shape} -> {img.shape})"
            else:
                r = regression.compare(img, old, Tolerance(0.0, 0.0, 1.0))
                status = ("unchanged" if r.identical else
                          f"changed (max error {r.max_error:.4g}, {r.n_fail} pixels differ, "
                          f"mean {r.mean_error:.3g})")
        if status != "unchanged":
            images.write_image(path, img)
        log.append(f"{case.id}: {status}")
        return
    if not path.exists():
        pytest.fail(f"missing reference {path.relative_to(REPO)}; accept this render with: {accept_command(case)}")
    j = judgement_for(case, now)
    ref = read_reference(path)
    try:
        result = assert_matches(img, ref, j, case.id, request.config, accept_command(case))
    except AssertionError:
        _record_metrics(case, compare_to(img, ref, j.tolerance), j)
        raise
    _record_metrics(case, result, j)


def test_no_stale_references(regenerate, request):
    """Every PNG in reference_images/ belongs to a case (regeneration removes the others)."""
    known = {c.reference_path.name for c in CASES}
    stale = sorted(p for p in REF_DIR.glob("*.png") if p.name not in known)
    if regenerate:
        for p in stale:
            p.unlink()
            request.config._ssao_regen_log.append(f"{p.name}: removed (no such case)")
        return
    assert not stale, f"references without a case: {[p.name for p in stale]}"


def test_pinned_defaults_are_the_defaults():
    """The default cases render what users get: every setting, as the engine renders it, of
    DEFAULT_PINNED equals ssao render's defaults, and ACCURATE_PINNED the bundled accurate
    preset. When a default changes on purpose, update the pinned values, run `make
    references` and give the reason in the commit."""
    from ssao.render.settings import FLAT_NAMES, RenderSettings, apply_flat, flat_value, load_preset

    base = RenderSettings(width=WIDTH, height=HEIGHT)
    for name, pinned, want in (("default", DEFAULT_PINNED, base),
                               ("accurate", ACCURATE_PINNED, apply_flat(base, load_preset("accurate")))):
        got = apply_flat(base, pinned)
        moved = {k: (flat_value(got, k), flat_value(want, k)) for k in FLAT_NAMES
                 if flat_value(got, k) != flat_value(want, k)}
        assert not moved, (f"the {name} settings moved (pinned, now): {moved}; update {name.upper()}_PINNED in "
                           f"tests/test_regression.py and run `make references`")


def test_every_case_has_a_measured_spread():
    """reference_images/spread.json covers every case (`make spreads` measures it)."""
    table = regression.SpreadTable.load(SPREAD_FILE)
    assert table is not None, "no reference_images/spread.json: run `make spreads`"
    missing = [c.id for c in CASES if c.id not in table.cases]
    assert not missing, f"cases without a measured spread (run `make spreads`): {missing}"
    assert len(table.variants) >= 3
