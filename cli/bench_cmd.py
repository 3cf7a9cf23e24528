"""`ssao bench`: the whitepaper's performance table on this device (ssao/apps/bench.py)."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser(
        "bench", help="reproduce the whitepaper's fps table, with per-pass times and the fetch limit",
        description="Render the whitepaper's 18 configurations (Full/Half-Res AO x NoAA/4xAA x 6x6, 8x8, "
                    "8x8 NoBlur, 12x6, 16x8, 16x8 NoBlur directions x steps), plus a row of half-res AO "
                    "with the whitepaper's full-res blur (our half-res default blurs at the AO's "
                    "resolution; 24 in all), and print the median ms per "
                    "frame and fps as a markdown table, a per-pass breakdown, and the HBAO pass against "
                    "its fetch-limit kernel (the same depth fetches with trivial arithmetic). On llvmpipe "
                    "at 1600x1200 the default run takes a few minutes.")
    p.add_argument("--technique", default="hbao", choices=("hbao", "gtao", "bitmask"),
                   help="hbao: the whitepaper's tables (default); gtao or bitmask: that engine's quality levels "
                        "(full res, NoAA; the default level also at half res and 4xAA) beside the whitepaper-default "
                        "HBAO frame (16x8, full res, NoAA) in the same rounds, with each AO pass against its "
                        "fetch-limit kernel and issue 18's cost target (ids: TECHNIQUE-QUALITY[-half|-4xaa], "
                        "noaa-full-16x8)")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="also time this preset's frame (a bundled name such as accurate, or a TOML path; "
                        "repeatable) beside the whitepaper-default HBAO frame, with the ratio of the two "
                        "(issue 18's rule: a preset may be the default at <= 1.5x) (id: preset-NAME)")
    p.add_argument("--scene", default="nave",
                   help="bundled scene name or a scene file (default: nave, the Sibenik-like view)")
    p.add_argument("--size", default="1600x1200", metavar="WxH", help="frame size (default: 1600x1200)")
    p.add_argument("--frames", type=int, default=5, metavar="N",
                   help="measured frames per configuration; each figure is their median (default: 5)")
    p.add_argument("--warmup", type=int, default=1, metavar="N",
                   help="unmeasured frames per configuration first (shader compilation, caches) (default: 1)")
    p.add_argument("--configs", default=None, metavar="PATTERNS",
                   help="only configurations whose id matches one of these comma-separated patterns, "
                        "e.g. 'noaa-*-8x8' (ids: {noaa,4xaa}-{full,half}-DxS[-noblur|-fullblur]; default: all 24)")
    p.add_argument("--json", default=None, metavar="PATH",
                   help="also write the results: one record per configuration (msaa, half_res, directions, "
                        "steps, blur, blur_res, frame_ms, passes, fetch_limit_ms, ...)")
    p.add_argument("--plot", default=None, metavar="PNG", help="also write a bar chart (matplotlib)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    g = p.add_argument_group("GL")
    g.add_argument("--backend", choices=("auto", "egl", "osmesa"), default="auto",
                   help="GL platform (default: auto = EGL, then OSMesa)")
    g.add_argument("--device", type=int, default=None, metavar="N", help="EGL device index (default: first)")
    g.add_argument("--glsl-dir", default=None, metavar="DIR", help="load shaders from DIR instead of the bundled ones")
    p.set_defaults(func=run)


def run(args) -> int:
    from ssao.apps import bench

    if args.json:
        bench.check_output(args.json, "json")
    if args.plot:
        bench.check_output(args.plot, "plot")
    progress = None if args.quiet else bench.Progress(sys.stderr)  # the plan, then a bar with the ETA
    result = bench.run_bench(args.scene, args.size, frames=args.frames, warmup=args.warmup,
                             configs=args.configs, backend=args.backend, device=args.device,
                             glsl_dir=args.glsl_dir, progress=progress, technique=args.technique,
                             presets=tuple(args.preset))
    result["command"] = "ssao " + " ".join(sys.argv[1:]) if sys.argv[1:] else "ssao bench"
    if args.json:
        bench.write_json(args.json, result)
    if args.plot:
        bench.plot(args.plot, result)
    print(bench.markdown(result))
    return 0
