"""`ssao bench`: the whitepaper's table layout, the JSON records and the plot, the fetch-limit
kernel's equivalence with the AO pass. Tiny sizes and one frame: timings are never asserted."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli
from ssao.apps import bench
from ssao.render import constants
from ssao.render.passes.common import draw_fullscreen, fullscreen_spec
from ssao.render.pipeline import render_size, scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import DEFAULT_SLICE_QUALITY, SLICE_QUALITIES, RenderSettings

RECORD_KEYS = {"msaa", "half_res", "directions", "steps", "blur", "frame_ms", "passes", "fetch_limit_ms"}
# The whitepaper's columns per table (directions x steps), in order.
LAYOUT = [("4xAA", ["6x6", "8x8", "8x8 NoBlur"]), ("NoAA", ["6x6", "8x8", "8x8 NoBlur"]),
          ("NoAA", ["12x6", "16x8", "16x8 NoBlur"])]


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    js, png = out / "bench.json", out / "bench.png"
    r = run_cli("bench", "--size", "64x48", "--frames", "1", "--warmup", "0", "--json", js, "--plot", png,
                timeout=300)
    assert r.returncode == 0, r.stderr
    return r, json.loads(js.read_text()), png


def test_json_has_a_complete_record_for_every_configuration(bench_run):
    _, data, _ = bench_run
    recs = data["records"]
    assert len(recs) == 24
    want = {(msaa, half, d, s, blur, res) for title, msaa, cols in [("4xAA", 4, [(6, 6, 1), (8, 8, 1), (8, 8, 0)]),
                                                                     ("NoAA", 1, [(6, 6, 1), (8, 8, 1), (8, 8, 0)]),
                                                                     ("NoAA", 1, [(12, 6, 1), (16, 8, 1), (16, 8, 0)])]
            for half, res in ((False, "ao"), (True, "ao"), (True, "full")) for d, s, blur in cols
            if blur or res == "ao"}
    assert {(r["msaa"], r["half_res"], r["directions"], r["steps"], r["blur"], r["blur_res"]) for r in recs} == want
    for r in recs:
        assert RECORD_KEYS <= set(r), r.keys()
        assert isinstance(r["half_res"], bool) and isinstance(r["blur"], bool)
        assert r["frame_ms"] > 0 and r["fetch_limit_ms"] > 0 and r["ao_pass_ms"] > 0
        assert {"scene3d", "hbao", "composite"} <= set(r["passes"])
        assert all(isinstance(v, float) for v in r["passes"].values())
        assert ("resolve" in r["passes"]) == (r["msaa"] > 1)
        assert any(n.startswith("blur") for n in r["passes"]) == r["blur"]
    assert data["size"] == [64, 48] and data["scene"] == "nave" and data["frames"] == 1
    assert "llvmpipe" in data["device"] or data["device"]
    assert [t["name"] for t in data["targets"]] and all(t["value"] is not None for t in data["targets"])


def test_markdown_reproduces_the_whitepaper_layout(bench_run):
    r, _, _ = bench_run
    lines = r.stdout.splitlines()
    headers = [i for i, line in enumerate(lines) if line.startswith("| 64x48 ")]
    assert len(headers) == 3
    for i, (title, cols) in zip(headers, LAYOUT):
        assert lines[i] == f"| 64x48 {title} | " + " | ".join(cols) + " |"
        assert lines[i + 2].startswith("| Full-Res AO | ") and lines[i + 3].startswith("| Half-Res AO | ")
        assert lines[i + 4].startswith("| Half-Res AO, full-res blur | ")
        for row in lines[i + 2:i + 4]:
            cells = row.strip("|").split("|")[1:]
            assert len(cells) == 3 and all(" ms (" in c and "fps)" in c for c in cells)
        cells = lines[i + 4].strip("|").split("|")[1:]  # no NoBlur cell in the full-res blur row
        assert all(" ms (" in c for c in cells[:2]) and cells[2].strip() == "-"
    assert "### Per-pass breakdown (median ms)" in r.stdout and "| AO / limit |" in r.stdout
    assert "### Targets" in r.stdout and "Device: " in r.stdout
    assert "[24/24]" in r.stderr  # progress on stderr, the table alone on stdout
    # Each column's definition under the per-pass table.
    for col in ("**Pass columns**", "**frame**", "**AO pass**", "**fetch limit**", "**AO / limit**"):
        assert f"- {col}" in r.stdout, col


def test_the_bench_says_what_it_will_do_and_shows_progress_with_an_eta(bench_run):
    """Up front: the configurations, frames and a time estimate; then (stderr not a terminal)
    a line per configuration warmed up and per round, each with the time left."""
    r, _, _ = bench_run
    err = r.stderr.splitlines()
    assert err[0].startswith("ssao bench: 24 configuration(s) on nave at 64x48 (4xaa-full-6x6, ")
    assert "0 warm-up frame(s), then 1 measured round(s)" in err[0] and " by a rough estimate" in err[0]
    assert sum("warmed up " in line and " left (" in line for line in err) == 24
    assert any(line.startswith("round 1/1 over 24 configurations") and " left (" in line for line in err)


def test_progress_on_a_terminal_is_a_tqdm_bar_with_an_eta():
    import io

    out = io.StringIO()
    p = bench.Progress(out, tty=True)
    p.say("plan")
    p.start(4)
    for i in range(4):
        p.advance(1, f"round {i + 1}/4: cfg")
    p.close()
    text = out.getvalue()
    assert text.startswith("plan\n") and "4/4" in text and "frame" in text and "<" in text  # tqdm's ETA field


def test_plot_is_a_png(bench_run):
    _, _, png = bench_run
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_configs_filter_and_ids():
    ids = [c.id for c in bench.configurations()]
    assert len(ids) == len(set(ids)) == 24
    assert [c.id for c in bench.configurations("noaa-*-8x8")] == ["noaa-full-8x8", "noaa-half-8x8"]
    assert {c.column for c in bench.configurations("4xaa-*")} == {"6x6", "8x8", "8x8 NoBlur"}


@pytest.mark.parametrize("args, message", [
    (["--size", "0x10"], "size"),
    (["--frames", "0"], "--frames"),
    (["--configs", "nothing-*"], "matches no configuration"),
    (["--plot", "{tmp}/b.jpg"], ".png"),
    (["--json", "{tmp}/missing/b.json"], "folder does not exist"),
])
def test_bad_input_is_one_error_line_and_writes_nothing(tmp_path, args, message):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    r = run_cli("bench", "--size", "16x12", "--frames", "1", "--warmup", "0", "--configs", "noaa-full-6x6",
                *args)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("error:") and len(r.stderr.strip().splitlines()) == 1 and message in r.stderr
    assert "Traceback" not in r.stderr and list(tmp_path.iterdir()) == []


def _draw(renderer, pair, shader, s, **defines):
    """One of the two kernels with extra defines, on the pair's inputs and viewport; its output."""
    tech = s.ao.technique
    textures = {"u_depth": pair.march_depth, "u_normal": pair.normal, "u_jitter": pair.jitter}
    size, cam = pair.size, pair.camera
    dual = pair.layer2 is not None and tech == "bitmask"
    if dual:
        textures["u_depth2"] = pair.layer2[0]
    if pair.gbuffer_grid:  # the normal at the AO's resolution (the pipeline's own G-buffer there)
        defines = {"GBUFFER_GRID": 1, **defines}
    if tech == "hbao":
        spec = fullscreen_spec(shader, **constants.hbao_defines(s.ao, s.hbao), **defines)
        uniforms = (constants.hbao_uniforms(s.ao, s.hbao, pair.radius, cam, *size)
                    if shader == "hbao.frag" else constants.pattern_uniforms(s.ao, pair.radius, cam, *size))
    elif shader == "fetchlimit.frag":
        pat = constants.slice_pattern(s.ao, s.gtao)
        spec = fullscreen_spec(shader, **constants.hbao_defines(pat, s.hbao.__class__(quality="normal")),
                               **constants.depth_grid_define(tech, s.ao, s.gtao), **({"DUAL_LAYER": 1} if dual else {}),
                               LOCKSTEP=1,
                               **defines)
        uniforms = constants.pattern_uniforms(pat, constants.slice_reach(tech, s.gtao, pair.radius), cam, *size)
    else:
        fn = constants.gtao_defines if tech == "gtao" else constants.bitmask_defines
        spec = fullscreen_spec(shader, **(fn(s.ao, s.gtao) if tech == "gtao" else fn(s.ao, s.gtao, dual_layer=dual)),
                               **defines)
        fn = constants.gtao_uniforms if tech == "gtao" else constants.bitmask_uniforms
        uniforms = fn(s.ao, s.gtao, pair.radius, cam, *size)
    draw_fullscreen(renderer.lib, spec, pair.fbo, textures, uniforms)
    return _region(pair.read(), pair.fbo.extra)


def _region(img, region):
    """The part of a whole AO texture (top row first) inside a viewport (x, y, w, h) in GL rows
    (None: all of it)."""
    if region is None:
        return img
    x, y, w, h = region
    return img[img.shape[0] - y - h:img.shape[0] - y, x:x + w]


CASES = [dict(), dict(half_res=True, directions=6, steps=6), dict(quality="low"),
         dict(quality="high", directions=4, msaa="4"), dict(technique="gtao", quality="medium"),
         dict(technique="gtao", half_res=True, directions=3, steps=5), dict(technique="bitmask", quality="medium"),
         dict(technique="bitmask", quality="low", adaptive_thickness=False, msaa="4"),
         dict(guard_band=0.3), dict(guard_band=0.3, half_res=True), dict(guard_band=0.3, depth_layers=2),
         dict(technique="hbao", guard_band=0.3),
         # a radius wider than the image, an odd step count: every march of many pixels leaves
         # the image before its last step (the slice engines' loop stops there), some mid-pair
         dict(technique="bitmask", radius_scale=30.0, directions=4, steps=9),
         dict(technique="gtao", radius_scale=30.0, directions=4, steps=9)]
CASE_IDS = ["normal-8x8", "half-6x6", "low", "high-msaa4", "gtao-medium", "gtao-half-3x5", "bitmask-medium",
            "bitmask-low-fixed-msaa4", "band", "band-half", "band-2layers", "hbao-band", "bitmask-wide-odd",
            "gtao-wide-odd"]


@pytest.fixture(params=CASES, ids=CASE_IDS)
def kernels(request, renderer):
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=96, height=72).with_overrides(**{"directions": 8, "steps": 8, "blur": False,
                                                              "guard_band": 0.0, **request.param})
    frame = renderer.render(scene, cam, s)
    pair = bench.KernelPair(renderer, frame, cam, s)
    yield frame, pair, s, renderer
    pair.release()


def test_the_bench_times_the_pipelines_ao_pass_on_the_frames_inputs(kernels):
    """The "AO pass" column times the frame's own pass column's draw: the same program on the
    same inputs (with the guard band, the second layer, the march depth) over the same
    region, so its output is the frame's AO texture, bit for bit."""
    frame, pair, s, renderer = kernels
    pair.ao()
    x, y, w, h = renderer.ao_stage.ao_region
    aosize = constants.ao_size(*render_size(s), s.ao.half_res)
    # under a guard band the target holds what the crop reads alone, inside the AO's grid
    assert ((x, y, w, h) == (0, 0, *aosize)) == (s.guard_band == 0)
    assert 0 <= x and 0 <= y and x + w <= aosize[0] and y + h <= aosize[1]
    assert pair.target.size == (w, h) and pair.target.extra == (x, y)
    tex = renderer.ao_stage.ao_raw
    ours = np.frombuffer(tex.read(), np.float32).reshape(h, w, tex.components)[::-1, :, 0]
    assert np.array_equal(pair.read(), ours)
    if s.guard_band == 0:
        assert np.array_equal(pair.read(), frame.ao_raw)


def test_fetch_limit_reads_the_texels_the_ao_pass_reads(renderer, kernels):
    _, pair, s, _ = kernels
    shader = {"hbao": "hbao.frag", "gtao": "gtao.frag", "bitmask": "bitmask.frag"}[s.ao.technique]
    ao_reads = _draw(renderer, pair, shader, s, COUNT_FETCHES=1)
    fl_reads = _draw(renderer, pair, "fetchlimit.frag", s, COUNT_FETCHES=1)
    assert np.array_equal(ao_reads, fl_reads)
    assert ao_reads.max() > s.ao.steps  # the count covers real marches, several directions deep


def test_bench_of_a_slice_engine(tmp_path):
    """--technique bitmask: its quality levels beside the whitepaper-default HBAO frame, with
    each AO pass against its fetch limit and issue 18's cost target; --preset adds a preset's
    frame with its ratio to the same baseline."""
    js = tmp_path / "b.json"
    default = DEFAULT_SLICE_QUALITY["bitmask"]
    r = run_cli("bench", "--technique", "bitmask", "--size", "48x36", "--frames", "1", "--warmup", "0",
                "--configs", f"bitmask-low,bitmask-{default}*,noaa-full-16x8", "--preset", "accurate",
                "--json", js, timeout=300)
    assert r.returncode == 0, r.stderr
    data = json.loads(js.read_text())
    ids = [rec["id"] for rec in data["records"]]
    # Its default level also at half res and 4xAA.
    assert ids == ["bitmask-low", f"bitmask-{default}", f"bitmask-{default}-half", f"bitmask-{default}-4xaa",
                   "noaa-full-16x8", "preset-accurate"]
    for rec in data["records"]:
        assert rec["fetch_limit_ms"] > 0 and rec["ao_pass_ms"] > 0
        assert rec["technique"] in rec["passes"]
    assert [rec["technique"] for rec in data["records"]] == ["bitmask"] * 4 + ["hbao", "bitmask"]
    assert (data["records"][1]["directions"], data["records"][1]["steps"]) == SLICE_QUALITIES[default]
    assert "thickness" in data["records"][0]["passes"]  # the adaptive thickness's prepass
    assert "peel" in data["records"][-1]["passes"]  # the accurate preset's second depth layer
    assert "peel" not in data["records"][1]["passes"]
    t = data["targets"][0]
    assert t["goal"] == "<= 1.0x" and t["value"] > 0 and "whitepaper-default HBAO" in t["name"]
    assert [x["goal"] for x in data["targets"][1:3]] == ["<= 1.6x", ">= 3.5x"] and data["targets"][2]["value"] > 0
    assert data["targets"][-1]["name"].startswith("preset accurate frame / whitepaper-default HBAO")
    d, st = SLICE_QUALITIES[default]
    assert f"| bitmask {default} {d}x{st}, Full-Res AO |" in r.stdout and "frame / HBAO 16x8" in r.stdout
    assert "| bitmask preset accurate, Full-Res AO |" in r.stdout


def test_the_tables_run_on_the_whitepaper_preset_and_slice_levels_on_the_defaults():
    """The whitepaper's tables time the whitepaper's method (the SDK's settings), whatever
    ssao's defaults; a slice engine's default level is the default frame."""
    from ssao.render.settings import whitepaper_settings

    cfg = next(c for c in bench.configurations() if c.id == bench.BASELINE_ID)
    # (blur_res, which only a half-res AO reads, is the table cell's)
    assert cfg.settings((64, 48)) == whitepaper_settings(size="64x48", blur_res="ao")
    eng = next(c for c in bench.configurations(technique="bitmask")
               if c.id == f"bitmask-{DEFAULT_SLICE_QUALITY['bitmask']}")
    assert eng.settings((64, 48)) == RenderSettings(width=64, height=48).with_overrides(
        technique="bitmask", quality=DEFAULT_SLICE_QUALITY["bitmask"])


def test_every_renderer_of_a_run_is_released(monkeypatch, tmp_path):
    """One Renderer per set of render targets, each released at the end: two --preset files of
    one name (one id, the same targets) share one, which once left a Renderer unreleased."""
    import ssao.render.pipeline
    from ssao.render.settings import bundled_presets

    made, released = [], []

    class Counted(ssao.render.pipeline.Renderer):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            made.append(self)

        def release(self):
            released.append(self)
            super().release()

    monkeypatch.setattr(ssao.render.pipeline, "Renderer", Counted)
    copy = tmp_path / "accurate.toml"
    copy.write_text(bundled_presets()["accurate"].read_text())
    result = bench.run_bench("room", "16x12", frames=1, warmup=0, configs=bench.BASELINE_ID,
                             presets=("accurate", str(copy)))
    assert [r["id"] for r in result["records"]] == [bench.BASELINE_ID, "preset-accurate", "preset-accurate"]
    assert len(made) == 2 and {id(r) for r in made} == {id(r) for r in released}


def test_configurations_share_a_renderer_only_with_the_same_targets():
    size = (64, 48)
    keys = [bench.target_key(c.settings(size)) for c in bench.configurations()]
    # The whitepaper's 24 cells: MSAA x (full, half, half with full-res blur) x blur on/off.
    assert len(set(keys)) == 10
    base = next(c for c in bench.configurations() if c.id == bench.BASELINE_ID).settings(size)
    for over in (dict(guard_band=0.3), dict(depth_layers=2), dict(technique="bitmask"), dict(msaa="4")):
        assert bench.target_key(base.with_overrides(**over)) != bench.target_key(base), over
    assert bench.target_key(base.with_overrides(directions=4)) == bench.target_key(base)
