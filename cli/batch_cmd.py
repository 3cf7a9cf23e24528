"""`ssao batch JOBS --out DIR`: many renders from a jobs file, resumable, locally or on Dask."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .options import add_render_options

DESCRIPTION = """\
Render every job of JOBS, a JSON Lines file with one render a line, e.g.
  {"scene": "nave", "output": "nave.png", "size": "320x240", "orbit": [30, 10], "half_res": true}
The keys are `ssao render`'s long flag names with _ for - (`ssao batch --list-keys`), and
each value means what the flag means: a string or number as the flag's text, a list for the
comma-separated flags (orbit, translate), true/false for on/off flags (half_res, blur, ao,
diffuse). Relative outputs land under --out (folders are made); the default output is the
scene's name + .png (nave.png, chair.png for chair.glb); scenes are bundled names or paths
from the current folder, as for `ssao render`. Render flags given to `ssao batch` itself
apply to every job, and a key on a line replaces them. With --turntable N, the positional
arguments are scenes: the jobs for N views around each (SCENE/SCENE_000.png...) are written
to DIR/turntable.jsonl and run.

Each worker keeps one GL context, compiles each program once and keeps the last few scenes
in memory. DIR/manifest.jsonl records every job: its key (the job, the scene files' sha256
and the ssao version), status, outputs, timings and error. A rerun skips the jobs whose key
matches and whose outputs exist, and renders the rest; Ctrl-C leaves the manifest and the
outputs consistent (a job is recorded once all its outputs are written, atomically).

Exit codes: 0 all jobs succeeded; 1 some failed (each failure is recorded with its error and
listed on stderr; the others go on); 2 the jobs file is unreadable or invalid (not JSON,
unknown keys, two jobs writing one file) or the batch's own flags are bad; 130 interrupted."""

WORKERS_HELP = ("local worker processes, each with its own GL context (with --scheduler local: the "
                "LocalCluster's workers). llvmpipe's threads are shared out: each worker gets "
                "LP_NUM_THREADS = max(1, cores // N), unless LP_NUM_THREADS is set, which every worker "
                "then inherits (default: 1)")


def register(sub) -> None:
    p = sub.add_parser("batch", help="render a jobs file (JSON Lines) or turntables, resumably, locally or on Dask",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="*", metavar="JOBS",
                   help="the jobs file (- reads stdin); with --turntable, the scenes")
    p.add_argument("--out", metavar="DIR", help="output folder: relative outputs and manifest.jsonl (required)")
    p.add_argument("--turntable", type=int, default=None, metavar="N",
                   help="write and run the jobs for N views around each scene (yaw steps of 360/N degrees "
                        "added to --orbit)")
    p.add_argument("--workers", type=int, default=1, metavar="N", help=WORKERS_HELP)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:PORT of a running `dask scheduler`, or `local` to "
                        "start a LocalCluster of --workers processes. This process sends each scene's files "
                        "to the cluster once, and the images come back to it to be written: no shared "
                        "filesystem is needed (workers need ssao installed). Start workers with "
                        "`dask worker ADDRESS --nthreads 1` and set LP_NUM_THREADS in their environment "
                        "(needs the dask extra: pip install 'ssao[dask]')")
    p.add_argument("--retries", type=int, default=1, metavar="N",
                   help="times a job goes again after its worker crashed (default: 1); errors in a job "
                        "itself are not retried")
    p.add_argument("--scene-cache", type=int, default=None, metavar="N",
                   help="scenes each worker keeps loaded (default: 4)")
    p.add_argument("--list-keys", action="store_true", help="print the keys a job may have and exit")
    before = len(p._actions)
    add_render_options(p)
    # Render flags here are every job's defaults: only those given count.
    gl = {id(a) for g in p._action_groups if g.title == "GL" for a in g._group_actions}
    defaults = [a for a in p._actions[before:] if id(a) not in gl]
    for a in defaults:
        a.default = argparse.SUPPRESS
    p.set_defaults(func=run, _job_defaults=sorted({a.dest for a in defaults}))


def job_defaults(args) -> dict:
    from .jobs import jsonable

    return {d: jsonable(getattr(args, d)) for d in args._job_defaults if hasattr(args, d)}


def turntable(scenes, n: int, defaults: dict) -> list[dict]:
    """N jobs a scene: yaw 360 i / N degrees added to the default orbit, SCENE/SCENE_iii.png
    (FOLDER/SCENE/SCENE_iii.png for scenes of one name in several folders)."""
    from ssao.scene.scene import bundled_scenes, resolve_scene_path

    yaw0, pitch0 = defaults.get("orbit", (0.0, 0.0))
    rest = {k: v for k, v in defaults.items() if k != "orbit"}
    paths = [resolve_scene_path(s) for s in scenes]  # a scene missing from the command line is bad input
    bundled = [Path(s).suffix == "" and not Path(s).exists() and s in bundled_scenes() for s in scenes]
    # Files of one name in several folders (a library of */scene.gltf, or a file named as a
    # bundled scene) each get the folders that tell them apart: chair/scene/scene_000.png.
    stems = [p.stem for p in paths]
    repeats = [p.resolve() for p, b in zip(paths, bundled) if not b and stems.count(p.stem) > 1]
    common = Path(os.path.commonpath([p.parent for p in repeats])) if repeats else None
    if repeats and any(p.parent == common for p in repeats):
        common = common.parent  # keep a folder name above the file's: x/nave/nave_000.png
    jobs = []
    for s, path, b in zip(scenes, paths, bundled):
        ref = s if b else os.path.abspath(s)
        stem = path.stem
        folder = path.resolve().with_suffix("").relative_to(common).as_posix() \
            if not b and stems.count(stem) > 1 else stem
        for i in range(n):
            jobs.append({"scene": ref, "orbit": [yaw0 + 360.0 * i / n, pitch0],
                         "output": f"{folder}/{stem}_{i:03d}.png", **rest})
    return jobs


def plan_jobs(lines, out: Path, defaults: dict, gl: dict):
    """Validate each line as `ssao render` validates its flags: a list of ssao.apps.batch.Job.
    Makes nothing on disk: a file found invalid here leaves no trace."""
    from ssao.apps import batch
    from ssao.errors import UserError
    from ssao.render.settings import bundled_presets

    from .jobs import JobsFileError, Schema, render_parser
    from .render_cmd import plan

    schema = Schema.from_parser(render_parser())
    extra_all = {"glsl_sha256": batch.folder_digest(gl["glsl_dir"])} if gl.get("glsl_dir") else {}
    digests: dict = {}
    for where, _, job in lines:  # the whole file's keys first
        schema.check_keys(job, where)
    jobs, owner = [], {}
    for where, line, job in lines:
        spec = {**defaults, **job}
        extra = dict(extra_all)
        the_plan = error = sha = None
        try:  # relative outputs land under --out: their folders are made when the job's outputs are written
            the_plan = plan(schema.parse(spec), out_dir=out, make_folders=True)
            path = the_plan.scene_path.resolve()
            if path not in digests:
                digests[path] = batch.digest(batch.scene_files(path))
            sha = digests[path]
            preset = spec.get("preset")
            if isinstance(preset, str):
                p = Path(preset) if Path(preset).exists() else bundled_presets().get(preset)
                extra["preset_sha256"] = batch.file_digest(p) if p else None
        except UserError as exc:
            the_plan, error = None, (str(exc).splitlines() or [type(exc).__name__])[0]
        except OSError as exc:
            the_plan, error = None, f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")
        if the_plan is not None:
            for p in the_plan.paths.values():
                real = os.path.realpath(p)
                if real in owner:
                    raise JobsFileError(f"{where}: output {p} is also written by {owner[real]}")
                owner[real] = where
        jobs.append(batch.Job(line, spec, the_plan, error, batch.job_key(spec, sha, extra), sha))
    return jobs


def run(args) -> int:
    from ssao.apps import batch
    from ssao.images import io as images
    from ssao.errors import UserError

    from .jobs import Schema, read_jobs, render_parser

    if args.list_keys:
        s = Schema.from_parser(render_parser())
        print("\n".join(s.keys()))
        return 0
    if not args.out:
        raise UserError("ssao batch needs --out DIR")
    if getattr(args, "background", None) is not None:  # the whole batch's: refused before any job
        from ssao.images.color import parse_background

        parse_background(args.background)
    for flag, value, lo in (("--workers", args.workers, 1), ("--retries", args.retries, 0),
                            ("--turntable", args.turntable, 1), ("--scene-cache", args.scene_cache, 1)):
        if value is not None and value < lo:
            raise UserError(f"{flag} must be at least {lo}, got {value}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out is not a folder: {out}")
    try:  # made when the first job is recorded: bad input leaves no trace
        images.check_folder_creatable(out)
    except UserError as exc:
        raise UserError(f"--out: {exc}") from None
    gl = {"backend": args.backend, "device": args.device,
          "glsl_dir": os.path.abspath(args.glsl_dir) if args.glsl_dir and not args.scheduler else args.glsl_dir}
    if gl["glsl_dir"] and not args.scheduler and not os.path.isdir(gl["glsl_dir"]):
        raise UserError(f"--glsl-dir is not a folder: {args.glsl_dir}")
    defaults = job_defaults(args)
    if args.turntable is not None:
        if not args.inputs:
            raise UserError("--turntable N needs at least one scene")
        specs = turntable(args.inputs, args.turntable, defaults)
        jobs_file = out / "turntable.jsonl"
        import json

        extra_files = {jobs_file.name: "".join(json.dumps(j) + "\n" for j in specs)}  # written with the manifest
        lines = [(f"{jobs_file} line {n}", n, j) for n, j in enumerate(specs, 1)]
        defaults = {}  # already in each job
    else:
        extra_files = {}
        if len(args.inputs) != 1:
            raise UserError("ssao batch takes one jobs file (or --turntable N SCENE...)")
        name = "<stdin>" if args.inputs[0] == "-" else args.inputs[0]
        lines = [(f"{name} line {n}", n, j) for n, j in read_jobs(args.inputs[0])]
    jobs = plan_jobs(lines, out, defaults, gl)
    try:
        summary = batch.run_batch(jobs, out, workers=args.workers, scheduler=args.scheduler, retries=args.retries,
                                  gl=gl, cache_size=args.scene_cache or batch.SCENE_CACHE, extra_files=extra_files,
                                  quiet_shutdown=True)
    except KeyboardInterrupt:
        if (out / batch.MANIFEST).exists():
            print(f"interrupted: {out / batch.MANIFEST} records every job finished; rerun to do the rest",
                  file=sys.stderr)
        else:
            print("interrupted before any job finished: nothing was written", file=sys.stderr)
        raise
    for label, error in summary.failed:
        print(f"failed: {label}: {error}", file=sys.stderr)
    rate = f" ({summary.rendered / summary.seconds:.2f} jobs/s)" if summary.rendered and summary.seconds else ""
    print(f"{summary.total} jobs: {summary.rendered} rendered, {summary.skipped} up to date, "
          f"{len(summary.failed)} failed; {summary.seconds:.1f} s{rate}; manifest {out / batch.MANIFEST}")
    return summary.exit_code
