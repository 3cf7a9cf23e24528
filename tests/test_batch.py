"""`ssao batch`: jobs files mean what the flags mean, output equals `ssao render`'s byte for
byte (locally and on a Dask LocalCluster), resume redoes only what is missing, failures are
recorded without stopping the others, Ctrl-C leaves a consistent manifest."""
from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_cli

SIZE = "64x48"
EPOCH = {"SOURCE_DATE_EPOCH": "1700000000"}  # EXR/TIFF headers carry a date: fix it for byte compares


def write_jobs(path: Path, jobs) -> Path:
    path.write_text("".join((j if isinstance(j, str) else json.dumps(j)) + "\n" for j in jobs))
    return path


def manifest(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "manifest.jsonl").read_text().splitlines()]


# --- job keys and values, without GL ------------------------------------------------------------

def test_every_render_flag_is_a_job_key_and_new_ones_follow():
    from ssao.cli.jobs import NOT_JOB_KEYS, Schema, render_parser

    parser = render_parser()
    schema = Schema.from_parser(parser)
    keys = set(schema.keys())
    gl = {a.dest for g in parser._action_groups if g.title == "GL" for a in g._group_actions}
    assert gl == {"backend", "device", "glsl_dir"}
    for a in parser._actions:
        if a.dest in NOT_JOB_KEYS or a.dest == "help" or a.dest in gl:
            assert a.dest not in keys
            continue
        assert a.dest in keys, a.dest
        for opt in a.option_strings:
            if opt.startswith("--"):
                assert opt[2:].replace("-", "_") in keys, opt
    for k in ("scene", "output", "ao_out", "depth_out", "normal_out", "color_out", "size", "orbit", "zoom",
              "translate", "fovy", "preset", "technique", "radius", "half_res", "blur", "no_blur"):
        assert k in keys, k
    # a flag another change adds to `ssao render` is a key with no change to the batch code
    parser.add_argument("--thickness-of-things", type=float, default=None)
    assert "thickness_of_things" in Schema.from_parser(parser).keys()


def test_a_line_parses_as_the_same_flags_do():
    from ssao.cli.jobs import Schema, render_parser

    schema = Schema.from_parser(render_parser())
    cases = [
        ({"scene": "room", "orbit": [-30, 10.5], "half_res": True, "radius": 0.25, "seed": 3, "size": "80x60"},
         ["room", "--orbit=-30,10.5", "--half-res", "--radius", "0.25", "--seed", "3", "--size", "80x60"]),
        ({"scene": "nave", "half_res": False, "no_blur": True, "ao": False, "translate": "1,0,-2"},
         ["nave", "--full-res", "--no-blur", "--no-ao", "--translate=1,0,-2"]),
        ({"scene": "-odd-name.glb", "blur": True, "diffuse": False, "msaa": 4, "zoom": 1e-3},
         ["--blur", "--no-diffuse", "--msaa", "4", "--zoom", "0.001", "--", "-odd-name.glb"]),
        ({"output": "x.png", "technique": None}, ["-o", "x.png"]),
    ]
    for job, argv in cases:
        assert vars(schema.parse(job)) == vars(render_parser().parse_args(argv)), job


@pytest.mark.parametrize("job, fragment", [
    ({"radius": "abc"}, "radius: invalid float value: 'abc'"),
    ({"technique": "nope"}, "technique: invalid choice: 'nope'"),
    ({"half_res": 1}, "half_res must be true or false, got 1"),
    ({"no_blur": False}, "no_blur can only be true"),
    ({"radius": True}, "radius takes a value, not true"),
    ({"orbit": [1, [2]]}, "orbit must be a value or a list of values"),
    ({"scene": 3}, "scene must be a string"),
])
def test_bad_values_are_errors_of_their_job(job, fragment):
    from ssao.cli.jobs import Schema, render_parser
    from ssao.errors import UserError

    with pytest.raises(UserError) as exc:
        Schema.from_parser(render_parser()).parse(job)
    assert fragment in str(exc.value)


@pytest.mark.parametrize("lines, fragment", [
    (['{"scene": "nave", "radious": 1}'], "jobs.jsonl line 1: unknown key 'radious'; did you mean 'radius'?"),
    (['{"scene": "nave"}', '{"scene": "nave", "backend": "egl"}'],
     "line 2: backend is set for the whole batch: use `ssao batch --backend`"),
    (['{"scene": "nave", "timings": true}'], "timings is not a job key"),
    (['{"scene": "nave"', ], "line 1: not JSON"),
    (['["nave"]'], "a job is a JSON object of render flags, got list"),
    (["", "  "], "has no jobs"),
    (['{"scene": "nave", "size": "8x8"}', '{"scene": "room", "output": "nave.png"}'],
     "line 2: output"),
    (['{"scene": "nave", "output": "a/b/v.png"}', '{"scene": "room", "output": "c/d.png", "ao_out": "a/b/v.png"}'],
     "line 2: output"),
])
def test_an_invalid_jobs_file_is_exit_2_before_any_render(cli, tmp_path, lines, fragment):
    jobs = write_jobs(tmp_path / "jobs.jsonl", lines)
    rc, out, err = cli("batch", jobs, "--out", tmp_path / "out" / "run")
    assert rc == 2
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert fragment in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jobs.jsonl"]  # no --out, no output folders


def test_bad_turntable_arguments_are_exit_2_leaving_nothing(cli, tmp_path):
    for argv, fragment in ((["--turntable", "0", "nave"], "--turntable must be at least 1"),
                           (["--turntable", "2"], "needs at least one scene"),
                           (["--turntable", "2", tmp_path / "nope.glb"], "scene file not found"),
                           (["--turntable", "2", "nave", "nave"], "is also written by")):
        rc, _, err = cli("batch", *argv, "--out", tmp_path / "out", "--size", SIZE)
        assert rc == 2 and err.startswith("error: ") and fragment in err, (argv, err)
        assert not (tmp_path / "out").exists(), argv


def test_out_that_cannot_be_made_is_exit_2(cli, tmp_path):
    (tmp_path / "file").write_text("")
    jobs = write_jobs(tmp_path / "jobs.jsonl", [{"scene": "nave", "size": SIZE}])
    rc, _, err = cli("batch", jobs, "--out", tmp_path / "file" / "out")
    assert rc == 2 and "is not a folder" in err, err


def test_unreadable_jobs_file_and_bad_batch_flags(cli, tmp_path):
    rc, _, err = cli("batch", tmp_path / "missing.jsonl", "--out", tmp_path / "o")
    assert rc == 2 and "jobs file not found" in err
    rc, _, err = cli("batch", tmp_path, "--out", tmp_path / "o")
    assert rc == 2 and "jobs file is a folder" in err
    jobs = write_jobs(tmp_path / "j.jsonl", [{"scene": "nave"}])
    for flags, fragment in ((["--workers", "0"], "--workers must be at least 1"), ([], "needs --out"),
                            (["--retries", "-1"], "--retries must be at least 0")):
        rc, _, err = cli("batch", jobs, *(flags + (["--out", tmp_path / "o"] if flags else [])))
        assert rc == 2 and fragment in err, err
    assert not (tmp_path / "o").exists()


def test_lp_num_threads_shares_the_cores():
    from ssao.apps.batch import lp_num_threads

    assert lp_num_threads(1, environ={}, cores=16) == 16
    assert lp_num_threads(4, environ={}, cores=16) == 4
    assert lp_num_threads(3, environ={}, cores=2) == 1
    assert lp_num_threads(2, environ={"LP_NUM_THREADS": "8"}, cores=2) is None  # the user's stays


def test_progress_is_a_bar_on_a_terminal_and_lines_otherwise():
    from ssao.apps.batch import Progress

    plain = io.StringIO()
    p = Progress(2, plain, tty=False)
    p.update("ok     line 1", True)
    p.update("FAILED line 2: boom", False)
    p.close()
    assert plain.getvalue().splitlines() == ["[1/2] ok     line 1", "[2/2] FAILED line 2: boom"]
    term = io.StringIO()
    p = Progress(2, term, tty=True)
    p.update("ok     line 1", True)
    p.update("FAILED line 2: boom", False)
    p.close()
    text = term.getvalue()
    assert "2/2" in text and "job/s" in text and "FAILED line 2: boom" in text and "[1/2]" not in text


def test_manifest_drops_a_torn_line_and_locks_its_folder(tmp_path):
    from ssao.apps.batch import Manifest
    from ssao.errors import UserError

    good = {"key": "a", "status": "ok"}
    (tmp_path / "manifest.jsonl").write_text(json.dumps({"key": "a", "status": "failed"}) + "\n"
                                            + json.dumps(good) + "\n" + '{"key": "b", "sta')
    m = Manifest(tmp_path)
    try:
        assert [json.loads(x) for x in (tmp_path / "manifest.jsonl").read_text().splitlines()] == [good]
        with pytest.raises(UserError, match="another ssao batch is running"):
            Manifest(tmp_path)
        m.append({"key": "b", "status": "ok"})
    finally:
        m.close()
    assert len((tmp_path / "manifest.jsonl").read_text().splitlines()) == 2
    Manifest(tmp_path).close()  # the lock went with the first


# --- rendering ------------------------------------------------------------------------------------

def equal_jobs(tmp: Path):
    """Jobs, and the `ssao render` calls they stand for (each job also gets --no-diffuse, given to
    `ssao batch` as every job's default)."""
    jobs = [
        {"scene": "nave", "size": SIZE, "output": "nave.png", "ao_out": "aov/nave_ao.exr",
         "depth_out": "aov/nave_depth.tif"},
        {"scene": "room", "size": SIZE, "output": "room.png", "orbit": [-30, 10], "half_res": True,
         "preset": "8x8", "normal_out": "aov/room_n.png"},
    ]
    renders = [
        ["nave", "--size", SIZE, "-o", tmp / "nave.png", "--ao-out", tmp / "nave_ao.exr",
         "--depth-out", tmp / "nave_depth.tif", "--no-diffuse"],
        ["room", "--size", SIZE, "-o", tmp / "room.png", "--orbit=-30,10", "--half-res", "--preset", "8x8",
         "--normal-out", tmp / "room_n.png", "--no-diffuse"],
    ]
    pairs = [("nave.png", "nave.png"), ("aov/nave_ao.exr", "nave_ao.exr"), ("aov/nave_depth.tif", "nave_depth.tif"),
             ("room.png", "room.png"), ("aov/room_n.png", "room_n.png")]
    return jobs, renders, pairs


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The jobs of equal_jobs rendered by `ssao batch` (two local workers) and by `ssao render`."""
    tmp = tmp_path_factory.mktemp("equal")
    jobs, renders, pairs = equal_jobs(tmp / "render")
    (tmp / "render").mkdir()
    write_jobs(tmp / "jobs.jsonl", jobs)
    res = run_cli("batch", tmp / "jobs.jsonl", "--out", tmp / "batch", "--workers", "2", "--no-diffuse", env=EPOCH)
    assert res.returncode == 0, res.stderr
    for argv in renders:
        r = run_cli("render", *argv, env=EPOCH)
        assert r.returncode == 0, r.stderr
    return tmp, pairs


def test_local_batch_equals_ssao_render_byte_for_byte(local_run):
    tmp, pairs = local_run
    for ours, theirs in pairs:
        assert (tmp / "batch" / ours).read_bytes() == (tmp / "render" / theirs).read_bytes(), ours
    recs = manifest(tmp / "batch")
    assert [r["status"] for r in recs] == ["ok", "ok"]
    assert {r["line"]: r["outputs"]["ao_out"] for r in recs if "ao_out" in r["outputs"]} == {1: "aov/nave_ao.exr"}
    assert all(r["timings"]["render_s"] > 0 and "scene3d" in r["timings"]["passes_ms"] for r in recs)
    # each of the two workers ran llvmpipe on its share of the cores (LP_NUM_THREADS), as Mesa counts
    # its rasterizer threads in the worker
    from ssao.apps.batch import lp_num_threads

    assert [r["gl_threads"] for r in recs] == [lp_num_threads(2, environ={})] * 2, recs


def test_a_workers_llvmpipe_threads_are_the_users_lp_num_threads_where_set(cli, tmp_path):
    write_jobs(tmp_path / "jobs.jsonl", [{"scene": "room", "size": "32x24", "output": "a.png"}])
    r = run_cli("batch", tmp_path / "jobs.jsonl", "--out", tmp_path / "out", "--workers", "2",
                env={"LP_NUM_THREADS": "3"})
    assert r.returncode == 0, r.stderr
    assert [rec["gl_threads"] for rec in manifest(tmp_path / "out")] == [3]


def test_dask_local_cluster_with_two_workers_equals_the_local_run(local_run, cli, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    src, pairs = local_run
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH["SOURCE_DATE_EPOCH"])
    rc, out, err = cli("batch", src / "jobs.jsonl", "--out", tmp_path, "--scheduler", "local", "--workers", "2",
                       "--no-diffuse")
    assert rc == 0, err
    assert "2 rendered" in out
    for ours, _ in pairs:
        assert (tmp_path / ours).read_bytes() == (src / "batch" / ours).read_bytes(), ours
    assert sorted(r["key"] for r in manifest(tmp_path)) == sorted(r["key"] for r in manifest(src / "batch"))


def test_resume_redoes_only_what_is_missing_or_changed(cli, tmp_path):
    scene = tmp_path / "model.glb"
    shutil.copy(Path(__file__).parents[1] / "scenes" / "spheres.glb", scene)
    jobs = write_jobs(tmp_path / "jobs.jsonl", [
        {"scene": "nave", "size": SIZE, "output": "a.png"},
        {"scene": "nave", "size": SIZE, "output": "b.png", "orbit": [90, 0], "ao_out": "b_ao.png"},
        {"scene": str(scene), "size": SIZE, "output": "c.png"},
    ])
    out = tmp_path / "out"
    rc, text, err = cli("batch", jobs, "--out", out)
    assert rc == 0 and "3 rendered, 0 up to date" in text, err
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.png")}
    (out / "b_ao.png").unlink()  # one output of job 2
    rc, text, err = cli("batch", jobs, "--out", out)
    assert rc == 0 and "1 rendered, 2 up to date" in text, err
    after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.png")}
    assert after["a.png"] == before["a.png"] and after["c.png"] == before["c.png"]  # untouched
    assert after["b_ao.png"][2] == before["b_ao.png"][2]  # redone, the same image
    assert [r["line"] for r in manifest(out)] == [1, 2, 3, 2]  # appended
    rc, text, _ = cli("batch", jobs, "--out", out)
    assert "0 rendered, 3 up to date" in text
    assert [r["line"] for r in manifest(out)] == [1, 3, 2]  # compacted to the latest record of each job
    # the scene file's contents are part of the key: another scene at the same path is redone
    shutil.copy(Path(__file__).parents[1] / "scenes" / "room.glb", scene)
    rc, text, err = cli("batch", jobs, "--out", out)
    assert rc == 0 and "1 rendered, 2 up to date" in text, err
    assert (out / "c.png").read_bytes() != before["c.png"][2]
    # and back: the first record's key matches again, but c.png holds the other scene's image now
    shutil.copy(Path(__file__).parents[1] / "scenes" / "spheres.glb", scene)
    rc, text, err = cli("batch", jobs, "--out", out)
    assert rc == 0 and "1 rendered, 2 up to date" in text, err
    assert (out / "c.png").read_bytes() == before["c.png"][2]


def test_bad_jobs_are_recorded_and_the_others_go_on(cli, tmp_path):
    jobs = write_jobs(tmp_path / "jobs.jsonl", [
        {"scene": "nave", "size": SIZE, "output": "good1.png"},
        {"scene": str(tmp_path / "missing.glb"), "size": SIZE},
        {"scene": "nave", "size": SIZE, "output": "neg.png", "radius": -1},
        {"scene": "nave", "size": "100000x100000", "output": "huge.png"},
        {"scene": "room", "size": SIZE, "output": "sub/good2.png"},
        {"scene": "nave", "size": SIZE, "output": "zoom.png", "zoom": 0},
    ])
    out = tmp_path / "out"
    rc, text, err = cli("batch", jobs, "--out", out)
    assert rc == 1
    assert "2 rendered, 0 up to date, 4 failed" in text
    assert (out / "good1.png").is_file() and (out / "sub" / "good2.png").is_file()
    assert not (out / "neg.png").exists() and not (out / "huge.png").exists()
    recs = {r["line"]: r for r in manifest(out)}
    assert {n: r["status"] for n, r in recs.items()} == {1: "ok", 2: "failed", 3: "failed", 4: "failed", 5: "ok",
                                                         6: "failed"}
    assert "scene file not found" in recs[2]["error"]
    assert "radius must be in" in recs[3]["error"]
    assert "exceeds GL_MAX_TEXTURE_SIZE" in recs[4]["error"] or "GiB" in recs[4]["error"]  # from the worker
    assert "zoom must be a positive number" in recs[6]["error"]
    failed = [ln for ln in err.splitlines() if ln.startswith("failed: ")]
    assert len(failed) == 4 and all("\n" not in r["error"] for r in recs.values() if r["error"])
    assert [ln.split()[2] for ln in failed] == ["2", "3", "4", "6"]  # in the file's order
    assert not list(out.rglob(".*.tmp*"))


def test_a_crashed_worker_is_replaced_and_its_job_retried(cli, tmp_path, monkeypatch):
    from ssao.apps.batch import CRASH_HOOK

    jobs = write_jobs(tmp_path / "jobs.jsonl", [{"scene": "nave", "size": SIZE, "output": f"v{i}.png",
                                                 "orbit": [i * 90, 0]} for i in range(2)])
    monkeypatch.setenv(CRASH_HOOK, str(tmp_path / "crashed-once"))  # the first worker exits hard on its first job
    rc, text, err = cli("batch", jobs, "--out", tmp_path / "a", "--retries", "1")
    assert rc == 0, err
    assert sorted(r["attempts"] for r in manifest(tmp_path / "a")) == [1, 2]
    (tmp_path / "crashed-once").unlink()
    rc, text, err = cli("batch", jobs, "--out", tmp_path / "b", "--retries", "0")
    assert rc == 1 and "worker crashed (exit code 70) on 1 attempt" in err
    assert sorted(r["status"] for r in manifest(tmp_path / "b")) == ["failed", "ok"]


@pytest.mark.parametrize("where", [(), ("--scheduler", "local", "--workers", "2")], ids=["local", "dask-local"])
def test_ctrl_c_leaves_a_consistent_manifest(tmp_path, where):
    if where:
        pytest.importorskip("distributed")
    jobs = write_jobs(tmp_path / "jobs.jsonl", [{"scene": "nave", "size": "160x120", "output": f"v{i}.png",
                                                 "ao_out": f"v{i}_ao.exr", "orbit": [i * 15, 0]} for i in range(16)])
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "ssao", "batch", str(jobs), "--out", str(out), *where],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    oks = 0
    for line in proc.stderr:
        oks += " ok " in line
        if oks == 2:
            os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C does: to the client and every worker
            break
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "KeyboardInterrupt" not in err and "Traceback" not in err
    # ssao's own lines only: no worker's traceback, none of Dask's shutdown logging
    assert all(ln.startswith(("[", "interrupted: ", "error: interrupted", "starting a Dask LocalCluster"))
               for ln in err.splitlines()), err
    recs = manifest(out)
    assert 2 <= len(recs) < 16
    for r in recs:  # every recorded job has all its outputs; nothing half-written is left
        assert r["status"] == "ok" and all((out / p).is_file() for p in r["outputs"].values())
    assert not list(out.glob(".*.tmp*"))
    res = run_cli("batch", jobs, "--out", out)
    assert res.returncode == 0, res.stderr
    assert f"{16 - len(recs)} rendered, {len(recs)} up to date" in res.stdout


def test_ctrl_c_while_the_dask_local_cluster_starts(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    from ssao.apps.batch_dask import STALL_HOOK

    jobs = write_jobs(tmp_path / "jobs.jsonl", [{"scene": "nave", "size": SIZE, "output": "sub/v.png"}])
    env = {**os.environ, STALL_HOOK: "1"}  # the cluster's start-up never ends: Ctrl-C must end it
    proc = subprocess.Popen([sys.executable, "-m", "ssao", "batch", str(jobs), "--out", str(tmp_path / "out"),
                             "--scheduler", "local", "--workers", "2"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    first = proc.stderr.readline()
    assert first.startswith("starting a Dask LocalCluster of 2 workers"), first
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.splitlines() == ["interrupted before any job finished: nothing was written", "error: interrupted"]
    assert not (tmp_path / "out").exists()


def test_turntable_writes_and_runs_the_views(cli, tmp_path):
    rc, text, err = cli("batch", "--turntable", "2", "spheres", "--size", SIZE, "--orbit=10,20", "--out", tmp_path)
    assert rc == 0, err
    jobs = [json.loads(x) for x in (tmp_path / "turntable.jsonl").read_text().splitlines()]
    assert jobs == [{"scene": "spheres", "orbit": [10.0, 20.0], "output": "spheres/spheres_000.png", "size": SIZE},
                    {"scene": "spheres", "orbit": [190.0, 20.0], "output": "spheres/spheres_001.png", "size": SIZE}]
    a, b = ((tmp_path / "spheres" / f"spheres_00{i}.png").read_bytes() for i in range(2))
    assert a != b
    rc, text, err = cli("batch", "--turntable", "2", tmp_path / "nope.glb", "--out", tmp_path / "x")
    assert rc == 2 and "scene file not found" in err
    # a library of */scene.glb: each scene's views go to its own folder; so does a file named as
    # a bundled scene
    for name, src in (("chair", "spheres.glb"), ("table", "room.glb")):
        (tmp_path / "lib" / name).mkdir(parents=True)
        shutil.copy(Path(__file__).parents[1] / "scenes" / src, tmp_path / "lib" / name / "scene.glb")
    rc, text, err = cli("batch", "--turntable", "1", tmp_path / "lib/chair/scene.glb", tmp_path / "lib/table/scene.glb",
                        "spheres", "--size", SIZE, "--out", tmp_path / "lib_out")
    assert rc == 0, err
    assert sorted(p.relative_to(tmp_path / "lib_out").as_posix() for p in (tmp_path / "lib_out").rglob("*.png")) == \
        ["chair/scene/scene_000.png", "spheres/spheres_000.png", "table/scene/scene_000.png"]
    shutil.copy(Path(__file__).parents[1] / "scenes" / "room.glb", tmp_path / "lib" / "spheres.glb")
    rc, text, err = cli("batch", "--turntable", "1", "spheres", tmp_path / "lib/spheres.glb", "--size", SIZE,
                        "--out", tmp_path / "lib_out2")
    assert rc == 0, err
    assert sorted(p.relative_to(tmp_path / "lib_out2").as_posix() for p in (tmp_path / "lib_out2").rglob("*.png")) \
        == ["lib/spheres/spheres_000.png", "spheres/spheres_000.png"]


def test_a_dask_worker_loads_the_shipped_scene_files_and_caches_the_scene(tmp_path):
    """No shared filesystem: a worker loads a .gltf and its .bin from the bytes the client sent,
    at a path that does not exist on the worker; scenes are cached by path and content hash."""
    import argparse

    import numpy as np

    from ssao.apps.batch import WorkerState, digest, scene_files
    from ssao.errors import UserError
    from ssao.scene.gltf_writer import Mesh, Node, write_gltf
    from ssao.scene.scene import load_scene

    src = tmp_path / "client" / "model.gltf"
    src.parent.mkdir()
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]], np.uint32)
    write_gltf(src, [Node("n", mesh=Mesh("m", v, f))])
    files = scene_files(src)
    assert sorted(files) == ["model.bin", "model.gltf"]

    class Plan:  # what WorkerState.scene reads of a RenderPlan
        args = argparse.Namespace()
        scene_path = tmp_path / "not-on-this-worker" / "model.gltf"

    state = WorkerState({}, cache_size=1)
    scene = state.scene(Plan, digest(files), files)
    want = load_scene(src)
    assert [(n, p.tobytes(), i.tobytes()) for n, p, i in scene.meshes] == \
           [(n, p.tobytes(), i.tobytes()) for n, p, i in want.meshes]
    assert state.scene(Plan, digest(files), files) is scene  # cached
    with pytest.raises(UserError, match="changed while the batch ran"):
        state.scene(Plan, "0" * 64, files)
    moved = tmp_path / "client2" / "model.gltf"
    moved.parent.mkdir()
    write_gltf(moved, [Node("n", mesh=Mesh("m", v * 2, f))])
    other = scene_files(moved)
    bigger = state.scene(Plan, digest(other), other)  # same path, other contents: loaded anew
    assert bigger is not scene and np.array_equal(bigger.meshes[0][1], want.meshes[0][1] * 2)
    state.close()


def test_a_worker_without_gl_stops_the_batch_with_exit_2_and_records_nothing(cli, tmp_path):
    jobs = write_jobs(tmp_path / "jobs.jsonl", [{"scene": "nave", "size": SIZE}, {"scene": "missing.glb"}])
    rc, out, err = cli("batch", jobs, "--out", tmp_path / "out", "--device", "99")
    assert rc == 2 and err.startswith("error: cannot use EGL device 99"), err
    assert not (tmp_path / "out").exists()  # made with the first record


def test_a_scheduler_without_workers_is_exit_2_naming_dask_worker(cli, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import logging

    from distributed import LocalCluster

    from ssao.apps import batch_dask

    monkeypatch.setattr(batch_dask, "WORKER_WAIT_S", 0.5)
    jobs = write_jobs(tmp_path / "jobs.jsonl", [{"scene": "nave", "size": SIZE}])
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        rc, out, err = cli("batch", jobs, "--out", tmp_path / "out", "--scheduler", cluster.scheduler_address)
    assert rc == 2, err
    assert err.startswith("error: no Dask worker joined the scheduler") and "dask worker" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
