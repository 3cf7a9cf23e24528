"""`ssao watch [SCENE] -o OUT`: re-render whenever a shader, the scene or the preset changes."""
from __future__ import annotations

import sys

from .options import add_render_options, add_scene_argument, camera_controls, settings_from_args

SIZE_DEFAULT = "800x600"  # a live loop wants quick frames; --size overrides


def register(sub) -> None:
    p = sub.add_parser(
        "watch", help="re-render on every change to the shaders, the scene or the preset",
        description="Render once, then again whenever anything changes under the shader folder "
                    "(--glsl-dir, default the bundled glsl/), in the scene file (and a .gltf's buffers) or in "
                    "the preset. Each render prints its per-pass times and the output path. A compile error "
                    "is printed as FILE:LINE; the last good program and the last good image are kept. "
                    "Ctrl-C stops.")
    add_scene_argument(p)
    p.add_argument("-o", "--output", default=None, metavar="OUT",
                   help="image rewritten after each good render (default: the scene's name + .png in the current folder: nave.png, "
                        "chair.png for chair.glb)")
    p.add_argument("--max-renders", type=int, default=None, metavar="N",
                   help="stop after N render attempts, counting the first (for scripts and tests; default: never)")
    add_render_options(p, size_default=SIZE_DEFAULT)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from ssao.images import io as images
    from ssao.errors import UserError
    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.apps.reload import ChangeWatcher, LiveSession, scene_files, watch_loop
    from ssao.scene.scene import load_scene
    from ssao.render.settings import bundled_presets
    from ssao.evaluation.views import scene_file, view_placement

    if args.max_renders is not None and args.max_renders < 1:
        raise UserError(f"--max-renders must be at least 1, got {args.max_renders}")
    scene_path, label = scene_file(args.scene)  # a view name: its model (fetched once)
    output = args.output or f"{label}.png"
    images.check_output_path(output, inputs=[scene_path])
    scene_deps = scene_files(scene_path)
    watched = list(scene_deps)
    if args.preset:
        preset = Path(args.preset)
        if not preset.exists():
            bundled = bundled_presets()
            if args.preset not in bundled:
                raise UserError(f"preset not found: {args.preset} (bundled: {', '.join(bundled)})")
            preset = bundled[args.preset]
        watched.append(preset.resolve())
    controls = view_placement(args.scene, camera_controls(args))  # a view's camera, as `ssao render VIEW`

    def load():
        return scene_camera(load_scene(scene_path, args.scene_index), **controls)

    def settings():
        return settings_from_args(args, size_default=SIZE_DEFAULT)

    with Renderer(backend=args.backend, device=args.device, glsl_dir=args.glsl_dir) as renderer:
        glsl = Path(renderer.lib.root).resolve()
        session = LiveSession(renderer, output, load, settings, scene_files=scene_deps)
        try:
            with ChangeWatcher(glsl, watched, ignore=[output]) as watcher:
                from ssao.render.shaders import display_path

                names = [display_path(glsl) + "/"] + [display_path(f) for f in watched]
                print(f"watching {', '.join(names)} (Ctrl-C to stop)", flush=True)
                last = watch_loop(session, watcher, max_renders=args.max_renders)
        except KeyboardInterrupt:
            print("stopped", file=sys.stderr, flush=True)
            return 0
    return 0 if last.ok else 2
