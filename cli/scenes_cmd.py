"""`ssao scenes`: the bundled scenes."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("scenes", help="list the bundled scenes", description="List the bundled scenes: "
                       "name (usable as `ssao render NAME`), triangles, file.")
    p.set_defaults(func=run)


def run(args) -> int:
    from ssao.scene.scene import bundled_scenes, load_scene

    for name, path in bundled_scenes().items():
        scene = load_scene(path)
        print(f"{name:<10} {scene.triangle_count:>7} triangles  {path}")
    return 0
