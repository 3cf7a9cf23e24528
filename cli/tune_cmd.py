"""`ssao tune SCENES... -o PRESET.toml`: search a technique's parameters against the cached
ray-traced truths and write the best point as a preset."""
from __future__ import annotations

import shlex
import sys

from .options import add_render_options, add_scene_index_option, camera_controls, settings_from_args

SIZE_DEFAULT = "640x480"


def register(sub) -> None:
    from ssao.evaluation.tune import DEFAULT_WORST_DROP, MIN_GAIN

    p = sub.add_parser(
        "tune", help="search a technique's parameters against the ray-traced truth, write a preset",
        description="Coordinate search over the parameters of --technique (the table in ssao/evaluation/tune_space.toml, "
                    "or --space FILE) from the settings the flags and --preset give, scored against the "
                    "cached ray-traced truth of each scene (as `ssao compare`). Objective: the mean affine "
                    f"Pearson r over the scenes; a step is only taken if it raises the mean by at least {MIN_GAIN:g} "
                    "and the worst scene's r stays at or above --worst-floor (default: the start's worst r "
                    f"minus {DEFAULT_WORST_DROP:g}). Prints every step's score; writes the best point as a preset TOML that "
                    "--preset reads. Deterministic.")
    p.add_argument("scenes", nargs="*", metavar="SCENE",
                   help="bundled scene names, named views (`ssao models`) or scene files")
    p.add_argument("-o", "--output", required=True, metavar="PRESET.toml", help="the preset to write")
    p.add_argument("--eval-set", action="store_true", help="add the evaluation set of views (ssao/evaluation/views.toml)")
    p.add_argument("--budget", type=int, default=40, metavar="N",
                   help="at most N evaluations (each renders every scene once) (default: %(default)s)")
    p.add_argument("--worst-floor", type=float, default=None, metavar="R",
                   help=f"the worst scene's r a step may not go below (default: the start's worst minus "
                        f"{DEFAULT_WORST_DROP:g})")
    p.add_argument("--space", default=None, metavar="FILE",
                   help="parameter table (default: the bundled ssao/evaluation/tune_space.toml)")
    p.add_argument("--spp", type=int, default=1024, metavar="N", help="ground-truth rays per pixel (default: 1024)")
    p.add_argument("--ref-seed", type=int, default=0, metavar="N", help="ground-truth random seed (default: 0)")
    p.add_argument("--no-cache", dest="cache", action="store_false", help="do not read or write the truth cache")
    p.add_argument("--quiet", action="store_true", help="no progress bar (the steps are still printed)")
    add_render_options(p, size_default=SIZE_DEFAULT)
    add_scene_index_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from ssao.evaluation import evaluate, tune
    from ssao.errors import UserError
    from ssao.images.io import write_text
    from ssao.render.pipeline import Renderer
    from ssao.evaluation.reference import MAX_SPP

    from .compare_cmd import scene_names

    names = scene_names(args, default=None)
    if not (1 <= args.budget <= 10000):
        raise UserError(f"--budget must be in [1, 10000], got {args.budget}")
    if not (1 <= args.spp <= MAX_SPP):
        raise UserError(f"--spp must be in [1, {MAX_SPP}], got {args.spp}")
    if args.worst_floor is not None and not (-1.0 <= args.worst_floor <= 1.0):
        raise UserError(f"--worst-floor must be in [-1, 1], got {args.worst_floor}")
    if args.ao is False or args.debug_view is not None:
        raise UserError("tune measures AO; drop --no-ao/--debug-view")
    if not str(args.output).endswith(".toml"):
        raise UserError(f"the preset must be a .toml file, got {args.output}")
    out = Path(args.output)
    if out.is_dir() or not out.parent.is_dir():
        raise UserError(f"cannot write the preset {out}: " + ("a folder" if out.is_dir() else "no such folder"))
    settings = settings_from_args(args, size_default=SIZE_DEFAULT)
    technique = settings.ao.technique
    if technique == "none":
        raise UserError("--technique none has nothing to tune")
    space = tune.load_space(technique, args.space)
    if technique == "hbao" and args.quality is not None:
        space = [p for p in space if p.name != "quality"]  # the user fixed it
    from ssao.render.settings import load_preset
    base = {"technique": technique}
    if args.preset:
        base.update({k: v for k, v in load_preset(args.preset).items() if k not in ("size", "width", "height")})
    from .options import _FLAT_FROM_ARGS
    base.update({k: getattr(args, k) for k in _FLAT_FROM_ARGS if getattr(args, k, None) is not None})
    start = {**base, **{p.name: tune.current_value(settings, p.name) for p in space}}
    from ssao.evaluation.progress import Progress

    log = (lambda m: print(m, file=sys.stderr, flush=True))
    from ssao.evaluation.views import scene_file

    for n in names:  # a missing scene is bad input before anything is said or traced
        scene_file(n)
    if not args.quiet:
        log(f"tune: {technique}'s {len(space)} parameter(s) on {len(names)} view(s) at {settings.width}x"
            f"{settings.height}: at most {args.budget} evaluations, each rendering the {len(names)} view(s) (up to "
            f"{args.budget * len(names)} renders), after the truths")
    truths = evaluate.load_truths(names, settings, spp=args.spp, ref_seed=args.ref_seed,
                                  camera_controls=camera_controls(args), scene_index=args.scene_index, progress=not args.quiet,
                                  use_cache=args.cache, log=None if args.quiet else log)
    with Renderer(backend=args.backend, device=args.device, glsl_dir=args.glsl_dir) as r, \
            Progress(args.budget, "evaluations (of the budget; the search may stop sooner)", unit="evaluations",
                     enabled=not args.quiet) as bar:
        tuner = tune.Tuner(truths, settings, r, log=bar.write, on_evaluation=lambda: bar.update(1))
        point, best, first, history = tune.search(tuner, start, space, budget=args.budget,
                                                  worst_floor=args.worst_floor)
    argv = sys.argv[1:]
    argv = argv[argv.index("tune") + 1:] if "tune" in argv else names
    comments = [
        f"Written by `ssao tune {' '.join(shlex.quote(a) for a in argv)}`.",
        f"Scenes: {', '.join(names)} at {settings.width}x{settings.height}, truth {args.spp} spp.",
        f"Start: mean r {first.mean:.4f}, worst {first.worst:.4f} ({first.worst_scene}).",
        f"Tuned: mean r {best.mean:.4f}, worst {best.worst:.4f} ({best.worst_scene}); "
        f"{tuner.evaluations} evaluations.",
        "Per scene: " + ", ".join(f"{k} {v:.3f}" for k, v in best.per_scene.items()) + ".",
    ]
    write_text(str(Path(args.output)), tune.preset_text(point, comments))
    print(f"mean r {first.mean:.4f} -> {best.mean:.4f}, worst {first.worst:.4f} -> {best.worst:.4f}; "
          f"wrote {args.output}")
    return 0
