"""`ssao compare [SCENE...]`: every technique and quality against the ray-traced ground truth,
on one scene or across several, with candidates given as data."""
from __future__ import annotations

import json
import shlex
import sys

from .options import add_render_options, add_scene_index_option, camera_controls, settings_from_args

SIZE_DEFAULT = "400x300"


def builtin_summary() -> tuple[int, str]:
    """(how many, their labels) of the built-in candidates, for the help: from the table itself."""
    from ssao.evaluation.candidates import CANDIDATES

    return len(CANDIDATES), ", ".join(label for _, label, _ in CANDIDATES)


def register(sub) -> None:
    count, labels = builtin_summary()
    p = sub.add_parser(
        "compare", help="measure each technique against the ray-traced ground truth",
        description=f"Render the {count} built-in candidates ({labels}) and the ray-traced ground truth "
                    "(`ssao reference`), all at the same size and camera. Writes DIR/sheet.png (labelled tiles "
                    "and error heatmaps), DIR/metrics.md and DIR/metrics.json: MAE, RMSE, PSNR, SSIM and "
                    "Pearson correlation over surface pixels, raw and after the best affine fit a*x+b of "
                    "candidate to truth, with each technique's AO time. Render flags apply to every candidate. "
                    "With several scenes (or --eval-set) each gets DIR/SCENE/, and DIR/summary.md, "
                    "DIR/summary.json and DIR/pareto.png compare the candidates across scenes (per scene, mean "
                    "and worst). "
                    f"--candidate/--candidates replace the {count} built-in candidates. Truths are "
                    "cached on disk ($SSAO_CACHE_DIR/references, default ~/.cache/ssao/references).")
    p.add_argument("scenes", nargs="*", metavar="SCENE",
                   help="bundled scene names, named views (`ssao models`) or scene files (default: nave)")
    p.add_argument("-o", "--output-dir", default=None, metavar="DIR",
                   help="output folder (default: out/compare-SCENE, or out/compare with several scenes)")
    p.add_argument("--eval-set", action="store_true",
                   help="add the evaluation set of views (ssao/evaluation/views.toml: the bundled scenes and the real models)")
    p.add_argument("--candidate", action="append", default=[], metavar="SPEC",
                   help="a candidate: KEY:name=value,name=value (flat setting names, as in presets), or a preset "
                        ".toml file; repeatable")
    p.add_argument("--candidates", action="append", default=[], metavar="FILE",
                   help="a TOML file of candidates, one table [KEY] each (label = ..., flat settings, "
                        "or preset = FILE); repeatable")
    p.add_argument("--repeats", type=int, default=1, metavar="N",
                   help="timed renders per candidate and scene; the times are their medians (default: 1)")
    p.add_argument("--spp", type=int, default=256, metavar="N", help="ground-truth rays per pixel (default: 256)")
    p.add_argument("--weighting", choices=("cosine", "falloff"), default="cosine",
                   help="ground-truth weighting, see `ssao reference` (default: cosine)")
    p.add_argument("--ref-seed", type=int, default=0, metavar="N", help="ground-truth random seed (default: 0)")
    p.add_argument("--no-cache", dest="cache", action="store_false",
                   help="trace the truths again instead of reading (and writing) the disk cache")
    p.add_argument("--splice", default=None, metavar="MARKDOWN",
                   help="also put the summary tables into this file between <!-- quality-tables:begin --> "
                        "and <!-- quality-tables:end --> (QUALITY.md)")
    p.add_argument("--peer", action="append", default=[], metavar="JSON",
                   help="add rows measured outside ssao to the summary tables (not ranked, not plotted): the JSON "
                        "that docs/quality/eevee_ao.py score writes")
    p.add_argument("--no-warmup", dest="warmup", action="store_false",
                   help="time the first render of each technique (includes shader compiles)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print metrics.json (summary.json across scenes) on stdout too")
    add_render_options(p, size_default=SIZE_DEFAULT)
    add_scene_index_option(p)
    p.set_defaults(func=run)


def candidate_list(args) -> list:
    from ssao.evaluation import evaluate

    cands = []
    for path in args.candidates:
        cands += evaluate.load_candidates(path)
    cands += [evaluate.parse_candidate(t) for t in args.candidate]
    return evaluate.unique(cands) if cands else evaluate.builtin_candidates()


def check_args(args) -> None:
    from ssao.errors import UserError
    from ssao.evaluation.reference import MAX_SPP

    if args.technique is not None or args.quality is not None:
        raise UserError("compare renders every technique and quality; drop --technique/--quality "
                        "(or give candidates: --candidate KEY:technique=...,quality=...)")
    if args.ao is False:
        raise UserError("compare measures AO; drop --no-ao")
    if args.debug_view is not None:
        raise UserError("compare writes its own sheet; drop --debug-view")
    if not (1 <= args.spp <= MAX_SPP):
        raise UserError(f"--spp must be in [1, {MAX_SPP}], got {args.spp}")
    if not (0 <= args.ref_seed <= 2**32 - 1):
        raise UserError(f"--ref-seed must be in [0, {2**32 - 1}], got {args.ref_seed}")
    if not (1 <= args.repeats <= 100):
        raise UserError(f"--repeats must be in [1, 100], got {args.repeats}")


def scene_names(args, default: str | None = "nave") -> list:
    """The scenes of the command line, then the evaluation set's with --eval-set."""
    from ssao.errors import UserError
    from ssao.evaluation.views import evaluation_set

    names = list(args.scenes)
    if args.eval_set:
        names += [n for n in evaluation_set() if n not in names]
    if not names and default is None:
        raise UserError("give the scenes (or --eval-set)")
    names = names or [default]
    if len(set(names)) != len(names):
        raise UserError("a scene twice in the list: give each once")
    return names


def run(args) -> int:
    from pathlib import Path

    from ssao.evaluation import compare, evaluate
    from ssao.render.pipeline import Renderer
    from ssao.evaluation import views

    check_args(args)
    settings = settings_from_args(args, size_default=SIZE_DEFAULT)
    names = scene_names(args)
    cands = candidate_list(args)
    peers = [evaluate.load_peers(p) for p in args.peer]  # read before any work: a bad file is bad input
    multi = len(names) > 1
    label = names[0] if views.get(names[0]) else Path(names[0]).stem
    outdir = args.output_dir or str(Path("out") / ("compare" if multi else f"compare-{label}"))
    compare.check_output_dir(outdir)
    for n in names:
        sub = Path(outdir) / n if multi else Path(outdir)
        compare.check_output_dir(str(sub))
    compare.check_dependencies()
    if args.splice and not Path(args.splice).is_file():
        from ssao.errors import UserError

        raise UserError(f"--splice: no such file: {args.splice}")
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if not args.quiet else None
    argv = _argv_after("compare") or names
    command = "ssao compare " + " ".join(shlex.quote(a) for a in argv)
    renders = len(names) * len(cands) * (args.repeats + (1 if args.warmup else 0))
    for n in names:  # a missing scene is bad input before anything is said or traced
        views.scene_file(n)
    if log:
        each = (f"{1 + args.repeats} times (a warm-up, then {args.repeats} timed)" if args.warmup
                else f"{args.repeats} time(s)")
        log(f"compare: {len(cands)} candidates on {len(names)} view(s) at {settings.width}x{settings.height}, each "
            f"rendered {each}: {renders} renders, after the truths")
    truths = evaluate.load_truths(names, settings, spp=args.spp, weighting=args.weighting, ref_seed=args.ref_seed,
                                  camera_controls=camera_controls(args), scene_index=args.scene_index, progress=not args.quiet,
                                  use_cache=args.cache, log=log)
    written = []

    def on_scene(res):
        res.command = command
        sub = str(Path(outdir) / res.scene_name) if multi else outdir
        written.append(compare.write_outputs(res, sub))
        if not multi:
            on_scene.single = res

    from ssao.evaluation.progress import Progress

    with Renderer(backend=args.backend, device=args.device, glsl_dir=args.glsl_dir) as r, \
            Progress(len(names) * len(cands), "candidates rendered", unit="candidates",
                     enabled=not args.quiet) as bar:
        summary = evaluate.run(truths, cands, settings, renderer=r, repeats=args.repeats, warmup=args.warmup,
                               on_scene=on_scene, progress=bar)
    summary.command = command
    for peer in peers:
        summary.extra_rows.update(peer)
    custom = bool(args.candidate or args.candidates)
    paths = evaluate.write_summary(summary, outdir) if (multi or custom) else {}
    if multi:
        paths["views"] = str(Path(outdir) / "views.png")
        evaluate.views_sheet(truths, paths["views"])
    if args.splice:
        evaluate.splice(args.splice, evaluate.summary_markdown(summary, heading_level=4))
    if args.json:
        data = summary.to_json() if multi else compare.metrics_json(on_scene.single)
        print(json.dumps(data, indent=2, default=compare._json_default))
    else:
        print(evaluate.summary_markdown(summary) if multi else compare.metrics_markdown(on_scene.single))
        for w in written:
            for path in w.values():
                print(path)
        for path in paths.values():
            print(path)
    sys.stdout.flush()
    return 0


def _argv_after(name: str) -> list[str]:
    """The arguments after the subcommand on this process's command line (for the report);
    empty when called from Python with another command line."""
    argv = sys.argv[1:]
    return argv[argv.index(name) + 1:] if name in argv else []
