"""`ssao info`: what the GL driver offers."""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("info", help="print the GL renderer and its capabilities",
                       description="Print renderer, GL version, max samples, max texture size, and whether "
                                   "timer queries and compute shaders exist.")
    p.add_argument("--backend", choices=("auto", "egl", "osmesa"), default="auto",
                   help="GL platform (default: auto = EGL, then OSMesa)")
    p.add_argument("--device", type=int, default=None, metavar="N", help="EGL device index (default: first)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ssao.context import capabilities, create_context

    ctx = create_context(args.backend, args.device)
    try:
        caps = capabilities(ctx)
    finally:
        ctx.release()
    if args.json:
        print(json.dumps(caps, indent=2))
    else:
        width = max(len(k) for k in caps)
        for k, v in caps.items():
            print(f"{k:<{width}}  {'yes' if v is True else 'no' if v is False else v}")
    return 0
