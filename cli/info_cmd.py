"""`ssao info`: what the GL driver offers; `ssao info SCENE`: what a scene holds and what ssao
does with it."""
from __future__ import annotations

import json

from .options import add_scene_index_option


def register(sub) -> None:
    p = sub.add_parser("info", help="print the GL renderer and its capabilities, or describe a scene",
                       description="Without SCENE: print renderer, GL version, max samples, max texture size, "
                                   "and whether timer queries and compute shaders exist. With SCENE: its meshes, "
                                   "triangles, instances, materials, textures, cameras and extensions (used and "
                                   "required), and what ssao will do with each; no GL needed.")
    p.add_argument("scene", nargs="?", default=None,
                   help="a bundled scene name or a .gltf/.glb/.obj/.ply/.stl path to describe")
    add_scene_index_option(p)
    p.add_argument("--backend", choices=("auto", "egl", "osmesa"), default="auto",
                   help="GL platform (default: auto = EGL, then OSMesa)")
    p.add_argument("--device", type=int, default=None, metavar="N", help="EGL device index (default: first)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.scene is not None:
        from ssao.scene.info import describe, format_text

        info = describe(args.scene, args.scene_index)
        print(json.dumps(info, indent=2) if args.json else format_text(info))
        return 0
    from ssao.render.context import capabilities, create_context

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
