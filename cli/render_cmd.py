"""`ssao render [SCENE] -o OUT`."""
from __future__ import annotations

import json
import sys

from ssao.apps.plan import (AOV_FLAGS, RenderPlan, camera_controls, check_bent_normals, place_camera,  # noqa: F401
                            plan, print_timings, render_plan, scene_load_kwargs, settings_from_args)

from .options import add_render_options, add_scene_argument


def register(sub) -> None:
    p = sub.add_parser("render", help="render a scene with ambient occlusion",
                       description="Render a glTF scene (or OBJ/PLY/STL) with horizon-based ambient occlusion. "
                                   "Outputs: .png (8-bit), .exr (float), .tif (16-bit), written atomically.")
    add_scene_argument(p)
    p.add_argument("-o", "--output", default=None, metavar="OUT",
                   help="output image (default: the scene's name + .png in the current folder: nave.png, chair.png for chair.glb)")
    for k in AOV_FLAGS:
        what = {"ao": "final screen-space AO buffer, 1 = unoccluded (float in EXR, 8-bit in PNG)",
                "depth": "linear eye depth (raw in EXR, 0 = background; scaled to [0,1] in PNG)",
                "normal": "eye-space normals of the triangles, the AO's input (raw in EXR; n*0.5+0.5 in PNG)",
                "color": "Scene3D colour before the screen-space AO, over the background (linear in EXR, sRGB "
                         "otherwise)",
                "baked_ao": "contribution of the materials' occlusion textures, 1 = unoccluded (1 where a "
                            "surface has none, and on the background; float in EXR, 8-bit in PNG)"}[k]
        p.add_argument(f"--{k.replace('_', '-')}-out", default=None, metavar="PATH", help=f"also write the {what}")
    p.add_argument("--bent-normal-out", default=None, metavar="PATH",
                   help="also write the bent normals of --technique gtao or bitmask: the unit mean unoccluded "
                        "direction, cosine-weighted, in GL eye space (+z toward the camera, like --normal-out: raw "
                        "in EXR, n*0.5+0.5 in PNG), unblurred, 0 on background")
    p.add_argument("--timings", action="store_true",
                   help="print per-pass GPU times (one cold frame: on llvmpipe the first draw of each pass "
                        "includes its shader compilation; `ssao bench` times warm frames)")
    p.add_argument("--json", action="store_true", help="print a JSON summary (outputs, timings, camera) on stdout")
    add_render_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ssao.images import io as images
    from ssao.render.pipeline import Renderer
    from ssao.scene.scene import load_scene

    job = plan(args)
    scene, camera = place_camera(job, load_scene(job.scene_path, **scene_load_kwargs(args)))
    note = baked_ao_note(job, scene)
    if note:
        print(f"warning: {note}", file=sys.stderr)
    with Renderer(backend=args.backend, device=args.device, glsl_dir=args.glsl_dir) as renderer:
        frame, items = render_plan(renderer, job, scene, camera)
    # All outputs land together or not at all.
    images.write_images(items)
    if args.json:
        print(json.dumps({
            "outputs": {"output": job.output, **job.aovs}, "size": list(job.settings.size),
            "timings_ms": frame.timings,
            "radius": frame.radius, "camera": {"kind": camera.kind, "pose": camera.pose.tolist(),
                                               "znear": camera.znear, "zfar": camera.zfar},
        }, indent=2))
    else:
        if args.timings:
            print_timings(frame.timings)
        print(job.output)
    return 0


def baked_ao_note(plan: RenderPlan, scene) -> str | None:
    """Why --baked-ao-out will be 1 everywhere, if it will (no occlusion texture, or --no-baked-ao)."""
    if "baked_ao" not in plan.aovs:
        return None
    if not plan.settings.baked_ao:
        return "--baked-ao-out with --no-baked-ao: the occlusion textures are off, the image is 1 everywhere"
    if not any(m.occlusion is not None for m in scene.materials):
        return f"{plan.scene_path.name} has no occlusion texture: --baked-ao-out is 1 everywhere"
    return None


