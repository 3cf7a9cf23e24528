"""`ssao reference [SCENE] -o GT.exr`: ground-truth AO by ray tracing the scene's triangles."""
from __future__ import annotations

import json
import sys

from .options import add_camera_options, add_scene_argument, camera_controls


def register(sub) -> None:
    p = sub.add_parser(
        "reference", help="ray-traced ground-truth AO of a scene (CPU, Embree)",
        description="Ambient occlusion by tracing rays against the scene's triangles (Embree via embreex): the "
                    "same camera and pixel centres as `ssao render`, hemisphere rays of length R around the "
                    "geometric normal. Writes the AO (1 = unoccluded) and the linear eye depth it saw, so you "
                    "can check both renderers saw the same surface. Prints the Monte Carlo noise.")
    add_scene_argument(p)
    p.add_argument("-o", "--output", default=None, metavar="OUT",
                   help="AO image: .exr (float), .tif (16-bit) or .png (8-bit) (default: the scene's name + "
                        "_reference.exr: nave_reference.exr)")
    p.add_argument("--depth-out", default=None, metavar="PATH",
                   help="linear eye depth, 0 = background (raw in EXR, scaled to [0,1] in PNG/TIFF) "
                        "(default: OUT's stem + _depth + OUT's extension, next to OUT)")
    p.add_argument("--stderr-out", default=None, metavar="PATH",
                   help="also write each pixel's Monte Carlo standard error")
    p.add_argument("--spp", type=int, default=64, metavar="N", help="hemisphere rays per pixel (default: 64)")
    p.add_argument("--weighting", choices=("cosine", "falloff"), default="cosine",
                   help="cosine: cosine-weighted binary visibility (the standard ground truth); falloff: HBAO's "
                        "integral, occlusion scaled by 1 - W0 d^2/R^2 over solid angle (default: cosine)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default: 0)")
    p.add_argument("--breakdown", action="store_true",
                   help="also report which share of the occlusion comes from occluders off-screen or hidden "
                        "behind the visible surface (invisible to screen-space AO)")
    p.add_argument("--no-cache", dest="cache", action="store_false",
                   help="trace again instead of reading (and writing) the reference cache "
                        "($SSAO_CACHE_DIR/references, default ~/.cache/ssao/references)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    g = p.add_argument_group("view and radius (as for `ssao render`)")
    g.add_argument("--size", default=None, metavar="WxH", help="image size (default: 1600x1200)")
    g.add_argument("--radius", type=float, default=None, metavar="R",
                   help="AO radius in world units (default: radius scale x 5%% of the scene's bounding-box diagonal)")
    g.add_argument("--radius-scale", type=float, default=None, metavar="S", help="multiplier on the radius (default: 1)")
    g.add_argument("--attenuation", type=float, default=None, metavar="W0",
                   help="W0 of the falloff weighting, 0..1 (default: 1)")
    # default: RenderSettings.cull_back_faces (tests/test_materials.py keeps the two in step)
    g.add_argument("--cull-back-faces", dest="cull_back_faces", action="store_true", default=True,
                   help="rays pass through back faces of single-sided materials, as `ssao render` culls them "
                        "(default; alpha cut-outs are always seen through)")
    g.add_argument("--no-cull-back-faces", dest="cull_back_faces", action="store_false",
                   help="every face stops rays, as `ssao render --no-cull-back-faces` draws them")
    add_camera_options(g)
    p.set_defaults(func=run)


def default_depth_path(output: str) -> str:
    """OUT's stem + _depth + OUT's extension, in OUT's folder."""
    from pathlib import Path

    p = Path(output)
    return str(p.with_name(f"{p.stem}_depth{p.suffix}"))


def run(args) -> int:
    from ssao.images import io as images
    from ssao.render.constants import ao_radius
    from ssao.errors import UserError
    from ssao.images.outputs import depth_display
    from ssao.evaluation.reference import MAX_SPP, _embree
    from ssao.evaluation.refcache import cache_path, cached_reference, plan_text
    from ssao.evaluation.views import open_scene, scene_file
    from ssao.render.settings import RenderSettings, apply_flat

    if not (1 <= args.spp <= MAX_SPP):
        raise UserError(f"--spp must be in [1, {MAX_SPP}], got {args.spp}")
    if not (0 <= args.seed <= 2**32 - 1):
        raise UserError(f"--seed must be in [0, {2**32 - 1}], got {args.seed}")
    flat = {"size": args.size or "1600x1200"}
    for k in ("radius", "radius_scale", "attenuation"):
        if getattr(args, k) is not None:
            flat[k] = getattr(args, k)
    settings = apply_flat(RenderSettings(), flat)
    scene_path, label = scene_file(args.scene)
    output = args.output or f"{label}_reference.exr"
    depth_out = args.depth_out or default_depth_path(output)
    outs = {"output": output, "depth": depth_out}
    if args.stderr_out:
        outs["stderr"] = args.stderr_out
    images.check_output_paths(outs.values(), inputs=[scene_path])
    _embree()
    scene, camera, _ = open_scene(args.scene, scene_index=args.scene_index, **camera_controls(args))
    w, h = settings.size
    kw = dict(radius=ao_radius(settings.ao, scene.diagonal), spp=args.spp, weighting=args.weighting,
              attenuation=settings.ao.attenuation, seed=args.seed, breakdown=args.breakdown,
              cull_back_faces=args.cull_back_faces)
    if not args.quiet:  # what it will do and about how long, or that the cache has it
        hit = args.cache and cache_path(scene, camera, w, h, **kw).is_file()
        print(f"reference {label}: " + plan_text(1, 0 if hit else 1, w, h, spp=args.spp, breakdown=args.breakdown,
                                                 use_cache=args.cache), file=sys.stderr, flush=True)
    res, cached = cached_reference(scene, camera, w, h, progress=not args.quiet, use_cache=args.cache, **kw)

    def is_float(path):
        return str(path).lower().endswith(".exr")

    images.write_image(output, res.ao)
    images.write_image(depth_out, res.depth if is_float(depth_out) else depth_display(res.depth))
    if args.stderr_out:
        images.write_image(args.stderr_out, res.stderr)
    fg = int(res.foreground.sum())
    summary = {"outputs": outs, "size": [w, h], "spp": res.spp, "weighting": res.weighting, "seed": res.seed,
               "radius": res.radius, "attenuation": res.attenuation, "surface_pixels": fg,
               "noise_mean_se": res.noise, "noise_rms_se": res.noise_rms, "seconds": res.seconds,
               "from_cache": cached, "cull_back_faces": args.cull_back_faces}
    if args.breakdown:
        summary["occlusion_shares"] = res.occlusion_shares()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"noise: mean per-pixel standard error {res.noise:.5f} (RMS {res.noise_rms:.5f}) over {fg} surface "
              f"pixels, {res.spp} spp, {res.weighting}; {res.seconds:.1f} s" + (" (from the cache)" if cached else ""))
        if args.breakdown:
            sh = res.occlusion_shares()
            print(f"occluders: {sh['visible'] * 100:.1f}% in the depth buffer, {sh['hidden'] * 100:.1f}% hidden, "
                  f"{sh['offscreen'] * 100:.1f}% off-screen")
        for path in outs.values():
            print(path)
    sys.stdout.flush()
    return 0
