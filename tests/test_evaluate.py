"""The evaluation machinery: candidates as data (ssao.evaluation.evaluate), the reference cache
(ssao.evaluation.refcache), `ssao compare` across scenes, `ssao tune`, the named views and the real
models (ssao.evaluation.views, ssao.evaluation.models)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import require_fetched, run_cli

from ssao.evaluation import evaluate
from ssao.errors import UserError


# --- candidates as data -------------------------------------------------------------------

def test_parse_candidate_inline_and_preset(tmp_path):
    c = evaluate.parse_candidate("hb10:technique=hbao,angle_bias=10,blur=false,quality=high")
    assert c.key == "hb10" and c.overrides == {"technique": "hbao", "angle_bias": 10, "blur": False,
                                                "quality": "high"}
    p = tmp_path / "mine.toml"
    p.write_text("directions = 8\nsteps = 4\n")
    c2 = evaluate.parse_candidate(str(p))
    assert c2.key == "mine" and c2.overrides == {"directions": 8, "steps": 4}


@pytest.mark.parametrize("text,msg", [
    ("x:directions=99", "directions"),
    ("x:nonsense=1", "unknown setting"),
    ("x:size=10x10", "cannot set size"),
    ("x:angle_bias", "not name=value"),
    (":technique=hbao", "KEY:name=value"),
])
def test_parse_candidate_refuses_bad_specs(text, msg):
    with pytest.raises(UserError, match=msg):
        evaluate.parse_candidate(text)


def test_load_candidates_file(tmp_path):
    (tmp_path / "p.toml").write_text("directions = 8\n")
    f = tmp_path / "c.toml"
    f.write_text('[a]\nlabel = "A one"\ntechnique = "raymarch"\n\n[b]\npreset = "p.toml"\nsteps = 4\n')
    cands = evaluate.load_candidates(f)
    assert [(c.key, c.label) for c in cands] == [("a", "A one"), ("b", "b")]
    assert cands[1].overrides == {"directions": 8, "steps": 4}
    f.write_text("x = 1\n")
    with pytest.raises(UserError, match="must be a table"):
        evaluate.load_candidates(f)
    with pytest.raises(UserError, match="given twice"):
        evaluate.unique([cands[0], cands[0]])


def test_pareto_front():
    pts = {"a": (1.0, 0.80), "b": (2.0, 0.85), "c": (3.0, 0.84), "d": (2.5, 0.90), "e": (1.0, 0.70)}
    assert evaluate.pareto_front(pts) == ["a", "b", "d"]


def test_noise_ceiling_matches_the_correlation_of_a_noisy_estimate():
    from types import SimpleNamespace

    rng = np.random.default_rng(1)
    exact = rng.uniform(0.3, 1.0, (200, 200))
    se = np.full(exact.shape, 0.05)
    truth = SimpleNamespace(ao=exact + rng.normal(0, 0.05, exact.shape), stderr=se)
    mask = np.ones(exact.shape, bool)
    measured = np.corrcoef(exact.ravel(), truth.ao.ravel())[0, 1]
    assert evaluate.noise_ceiling(truth, mask) == pytest.approx(measured, abs=0.003)


# --- the reference cache --------------------------------------------------------------------

def test_reference_cache_reuses_and_keys(tmp_path, monkeypatch):
    pytest.importorskip("embreex")
    from ssao.evaluation import refcache
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene

    monkeypatch.setenv("SSAO_CACHE_DIR", str(tmp_path))
    scene, cam = scene_camera(load_scene("room"))
    kw = dict(radius=0.4, spp=4, seed=0)
    a, hit_a = refcache.cached_reference(scene, cam, 32, 24, **kw)
    b, hit_b = refcache.cached_reference(scene, cam, 32, 24, **kw)
    assert not hit_a and hit_b
    for k in ("ao", "depth", "stderr"):
        assert np.array_equal(getattr(a, k), getattr(b, k))
    files = list((tmp_path / "references").glob("*.npz"))
    assert len(files) == 1
    key = refcache.reference_key(scene, cam, 32, 24, weighting="cosine", attenuation=1.0, breakdown=False, **kw)
    assert files[0].stem == key
    # Everything the image depends on is in the key.
    _, cam2 = scene_camera(load_scene("room"), orbit=(5.0, 0.0))
    moved = scene.translated((0.0, 0.0, 1e-3))
    others = {refcache.reference_key(s, c, w, 24, radius=r, spp=n, weighting="cosine", attenuation=1.0, seed=sd,
                                     breakdown=False)
              for s, c, w, r, n, sd in ((scene, cam2, 32, 0.4, 4, 0), (moved, cam, 32, 0.4, 4, 0),
                                        (scene, cam, 33, 0.4, 4, 0), (scene, cam, 32, 0.5, 4, 0),
                                        (scene, cam, 32, 0.4, 8, 0), (scene, cam, 32, 0.4, 4, 1))}
    assert len(others) == 6 and key not in others
    # A damaged entry is traced again, not trusted.
    files[0].write_bytes(b"not a zip")
    c, hit_c = refcache.cached_reference(scene, cam, 32, 24, **kw)
    assert not hit_c and np.array_equal(c.ao, a.ao)


# --- ssao compare across scenes ---------------------------------------------------------------

def test_cli_compare_across_scenes_with_candidates(tmp_path):
    pytest.importorskip("embreex")
    pytest.importorskip("matplotlib")
    out = tmp_path / "q"
    p = run_cli("compare", "room", "spheres", "--size", "64x48", "--spp", "4", "-o", out, "--quiet", "--no-warmup",
                "--candidate", "blur:technique=hbao", "--candidate", "noblur:technique=hbao,blur=false")
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["pareto.png", "room", "spheres", "summary.json", "summary.md",
                                                     "views.png"]
    assert sorted(x.name for x in (out / "room").iterdir()) == ["metrics.json", "metrics.md", "sheet.png"]
    data = json.loads((out / "summary.json").read_text())
    assert data["scenes"] == ["room", "spheres"] and list(data["candidates"]) == ["blur", "noblur"]
    for key in ("blur", "noblur"):
        rs = [json.loads((out / s / "metrics.json").read_text())["techniques"][key]["raw"]["pearson"]
              for s in ("room", "spheres")]
        agg = data["aggregate"][key]["r"]
        assert agg["mean"] == pytest.approx(np.mean(rs)) and agg["worst"] == pytest.approx(min(rs))
    for sc in ("room", "spheres"):
        assert 0 < data["scene_info"][sc]["ceiling"] <= 1
    md = (out / "summary.md").read_text()
    assert "### affine Pearson r" in md and "| noblur" in md and "| mean | worst |" in md
    # The truths went to the cache: loading them again traces nothing.
    from ssao.render.settings import RenderSettings

    truths = evaluate.load_truths(["room", "spheres"], RenderSettings(width=64, height=48), spp=4)
    assert all(t.from_cache for t in truths)


def test_splice_replaces_between_markers(tmp_path):
    f = tmp_path / "Q.md"
    f.write_text("head\n<!-- quality-tables:begin -->\nold\n<!-- quality-tables:end -->\ntail\n")
    evaluate.splice(f, "new table")
    assert f.read_text() == "head\n<!-- quality-tables:begin -->\nnew table\n<!-- quality-tables:end -->\ntail\n"
    f.write_text("no markers")
    with pytest.raises(UserError, match="markers"):
        evaluate.splice(f, "x")


@pytest.mark.parametrize("args,msg", [
    (["--candidate", "x:directions=0"], "directions"),
    (["--candidate", "a:technique=hbao", "--candidate", "a:technique=raymarch"], "given twice"),
    (["--repeats", "0"], "--repeats"),
    ([], "scene twice"),
    (["--candidates", "missing.toml"], "cannot read candidates"),
])
def test_cli_compare_bad_candidates(tmp_path, args, msg):
    p = run_cli("compare", "room", *(["room"] if msg == "scene twice" else []), "--size", "32x24", "-o",
                tmp_path / "o", "--quiet", *args)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error:") and msg in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists()


# --- ssao tune --------------------------------------------------------------------------------

def test_tune_writes_a_preset_that_scores_at_least_the_start(tmp_path, renderer):
    pytest.importorskip("embreex")
    from ssao.cli.main import main
    from ssao.render.settings import RenderSettings, load_preset

    out = tmp_path / "tuned.toml"
    p = run_cli("tune", "room", "thin", "--size", "96x72", "--spp", "8", "--budget", "4", "--quiet", "-o", out)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("step")]
    assert len(lines) >= 3 and all("mean r" in ln for ln in lines)
    text = out.read_text()
    # no --technique: the default's parameters are tuned, from the default settings
    default = RenderSettings().ao.technique
    assert text.startswith("# Written by `ssao tune") and f'technique = "{default}"' in text
    # Score the start and the written preset the same way (the cached truths, the same renderer).
    st = RenderSettings(width=96, height=72)
    truths = evaluate.load_truths(["room", "thin"], st, spp=8)
    cands = [evaluate.CandidateSpec("start", "start", {}),
             evaluate.CandidateSpec("tuned", "tuned", load_preset(str(out)))]
    agg = evaluate.run(truths, cands, st, renderer=renderer, warmup=False).aggregate()
    assert agg["tuned"]["r"]["mean"] >= agg["start"]["r"]["mean"]
    # the default settings are where the search started: the same score as it reported
    reported = float(text.split("# Start: mean r ", 1)[1].split(",")[0])
    assert abs(agg["start"]["r"]["mean"] - reported) < 1e-4, (agg["start"]["r"]["mean"], reported)
    assert agg["tuned"]["r"]["worst"] >= agg["start"]["r"]["worst"] - 0.01
    # `--preset` accepts it.
    assert main(["render", "room", "--size", "32x24", "--preset", str(out), "-o", str(tmp_path / "x.png")]) == 0


def test_tune_search_is_deterministic(renderer):
    pytest.importorskip("embreex")
    from ssao.evaluation import tune
    from ssao.render.settings import RenderSettings

    st = RenderSettings(width=48, height=36)
    truths = evaluate.load_truths(["room", "spheres"], st, spp=4)
    space = [p for p in tune.load_space("hbao") if p.name in ("angle_bias", "attenuation")]
    start = {"technique": "hbao", "angle_bias": 30.0, "attenuation": 1.0}
    runs = [tune.search(tune.Tuner(truths, st, renderer, log=lambda m: None), start, space, budget=3)
            for _ in range(2)]
    (p1, b1, f1, h1), (p2, b2, f2, h2) = runs
    def scores(h):  # the times differ from run to run; the scores and choices may not
        return [{k: v for k, v in e.items() if k != "ao_ms"} for e in h]

    assert p1 == p2 and scores(h1) == scores(h2) and b1.mean >= f1.mean and len(h1) >= 3


@pytest.mark.parametrize("args,msg", [
    ([], "give the scenes"),
    (["room", "--budget", "0"], "--budget"),
    (["room", "--technique", "none"], "nothing to tune"),
    (["room", "-o", "x.png"], ".toml"),
    (["room", "--space", "nope.toml"], "parameter space"),
])
def test_tune_bad_input(tmp_path, capsys, args, msg):
    from ssao.cli.main import main

    argv = ["tune", *args]
    if "-o" not in args:
        argv += ["-o", str(tmp_path / "p.toml")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and msg in err and "Traceback" not in err
    assert not (tmp_path / "p.toml").exists()


def test_tune_space_is_checked(tmp_path):
    from ssao.evaluation import tune

    for tech in ("hbao", "raymarch"):
        assert tune.load_space(tech)
    bad = tmp_path / "s.toml"
    bad.write_text('[hbao]\nangle_bias = { type = "float", min = 5.0, max = 1.0, step = 1.0 }\n')
    with pytest.raises(UserError, match="min < max"):
        tune.load_space("hbao", str(bad))
    bad.write_text('[hbao]\nradiuss = { type = "bool" }\n')
    with pytest.raises(UserError, match="not a setting"):
        tune.load_space("hbao", str(bad))
    p = tune.Param("steps", "int", 2, 32, 4)
    assert tune.neighbours(p, 30, 4) == [32, 26] and tune.neighbours(p, 2, 4) == [6]
    assert tune.neighbours(tune.Param("blur", "bool"), True, None) == [False]


# --- named views and real models ----------------------------------------------------------------

def test_views_catalogue_is_consistent():
    from ssao.evaluation import models, views
    from ssao.scene.scene import bundled_scenes

    cat = views.views()
    ev = views.evaluation_set()
    assert set(ev) <= set(cat) and len(ev) == len(set(ev))
    assert {"nave", "room", "spheres", "thin"} <= set(ev)
    assert sum(views.get(n).is_real for n in ev) >= 5
    for v in cat.values():
        assert v.model in bundled_scenes() or v.model in models.MODELS
        assert (v.eye is None) == (v.target is None)
        if v.eye is not None:
            assert "--eye=" in v.flags() and "--target=" in v.flags()


def test_eye_and_target_flags(tmp_path):
    p = run_cli("render", "room", "--size", "32x24", "--eye=4,2,4", "-o", tmp_path / "a.png")
    assert p.returncode == 2 and "--eye and --target go together" in p.stderr
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene

    _, cam = scene_camera(load_scene("room"), eye=(4.0, 2.0, 4.0), target=(1.0, 0.0, 1.0))
    assert np.allclose(cam.pose[:3, 3], (4, 2, 4))
    fwd = -cam.pose[:3, 2]
    assert np.allclose(fwd, np.array([-3.0, -2.0, -3.0]) / math.sqrt(22.0))


def test_urdf_rpy_is_fixed_axis_xyz():
    from ssao.evaluation.models import _rpy

    def rx(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    r, p, y = 0.3, -1.1, 2.0
    assert np.allclose(_rpy((r, p, y)), rz(y) @ ry(p) @ rx(r))


@pytest.mark.parametrize("name,triangles", [("samurai", 124706), ("panda", 102751), ("bicycle", 17630)])
def test_real_models_load(name, triangles):
    require_fetched(name)
    from ssao.evaluation import models
    from ssao.scene.scene import load_scene

    s = load_scene(models.model_path(name))
    # The loader drops zero-area triangles (83 of the samurai's 124,789).
    assert s.triangle_count == triangles
    assert 0.5 < s.bounds[1][1] - s.bounds[0][1] < 40  # Y is up: a plausible height in metres


def test_real_view_renders(renderer):
    require_fetched("samurai")
    from ssao.render.settings import RenderSettings
    from ssao.evaluation.views import open_scene

    scene, cam, _ = open_scene("samurai-eaves")
    f = renderer.render(scene, cam, RenderSettings(width=64, height=48))
    fg = f.depth > 0
    assert fg.mean() > 0.6 and 0.3 < f.ao[fg].mean() < 1.0


def test_cli_reference_reads_the_cache(tmp_path):
    pytest.importorskip("embreex")
    args = ("reference", "room", "--size", "32x24", "--spp", "4", "--quiet", "--json")
    a = run_cli(*args, "-o", tmp_path / "a.exr")
    b = run_cli(*args, "-o", tmp_path / "b.exr")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert json.loads(a.stdout)["from_cache"] is False and json.loads(b.stdout)["from_cache"] is True
    from ssao.images.io import read_image

    assert np.array_equal(read_image(tmp_path / "a.exr"), read_image(tmp_path / "b.exr"))
