"""`ssao render [SCENE] -o OUT`."""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from ssao.settings import RenderSettings

from .options import add_render_options, add_scene_argument, camera_controls, settings_from_args

AOV_FLAGS = ("ao", "depth", "normal", "color", "baked_ao")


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


@dataclass(frozen=True, eq=False)
class RenderPlan:
    """One validated render: what `ssao render` checks before any GL work. `ssao batch` makes
    one per jobs-file line with the same function (plan), so a line means what the flags mean."""

    args: argparse.Namespace
    settings: RenderSettings
    scene_path: Path
    output: str
    aovs: dict  # AOV kind ("ao", "depth"...) -> path, in AOV_FLAGS order
    camera: dict

    @property
    def paths(self) -> dict:
        """Every output by its flag's name with `_`: output, ao_out, depth_out..."""
        return {"output": self.output, **{f"{k}_out": p for k, p in self.aovs.items()}}


def plan(args, *, out_dir=None, make_folders: bool = False) -> RenderPlan:
    """Validate the flags (settings, scene path, output paths) without GL. `out_dir`: the folder
    relative outputs (and the default output, the scene's name + .png) land in; default the current one.
    `make_folders`: output folders under `out_dir` may be missing (the caller makes them
    once everything is valid, as `ssao batch` does); nothing is made here."""
    from ssao import images
    from ssao.views import scene_file, view_placement

    def place(path):
        return str(Path(out_dir) / path) if out_dir is not None else str(path)

    settings = settings_from_args(args)
    scene_path, label = scene_file(args.scene)  # a view name: its model (fetched once)
    output = place(args.output or f"{label}.png")
    aovs = {k: place(getattr(args, f"{k}_out")) for k in AOV_FLAGS if getattr(args, f"{k}_out")}
    if getattr(args, "bent_normal_out", None):
        check_bent_normals(settings)
        aovs["bent_normal"] = place(args.bent_normal_out)
    images.check_output_paths([output, *aovs.values()], inputs=[scene_path],
                              creatable_under=out_dir if make_folders else None)
    return RenderPlan(args, settings, scene_path, output, aovs, view_placement(args.scene, camera_controls(args)))


def scene_load_kwargs(args) -> dict:
    """load_scene's keyword arguments that come from flags (`ssao batch` caches scenes by file,
    content and these)."""
    return {"scene_index": getattr(args, "scene_index", None)}


def place_camera(plan: RenderPlan, scene):
    """The scene moved and the camera placed as the flags say (checked here, before any GL)."""
    from ssao.pipeline import scene_camera

    return scene_camera(scene, **plan.camera)


def render_plan(renderer, plan: RenderPlan, scene, camera):
    """Render a plan's frame of `scene` and `camera` (from place_camera); returns the Frame and
    the images to write, as (path, array) pairs."""
    from ssao.outputs import aov, main_image

    # The picture alone where nothing else is written (the frame's other read-backs cost
    # a tenth of a second at 1600x1200).
    only_picture = not plan.aovs and not plan.settings.debug_view
    frame = renderer.render(scene, camera, plan.settings, bent_normals="bent_normal" in plan.aovs,
                            baked_ao_out="baked_ao" in plan.aovs, read_back="color" if only_picture else True)
    return frame, [(plan.output, main_image(frame, plan.settings, plan.output))] + [
        (p, aov(frame, k, p, plan.settings)) for k, p in plan.aovs.items()]


def run(args) -> int:
    from ssao import images
    from ssao.pipeline import Renderer
    from ssao.scene import load_scene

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


def check_bent_normals(settings) -> None:
    """Bent normals come from the slice engines only; a clear error before any GL work."""
    from ssao.errors import UserError
    from ssao.settings import SLICE_TECHNIQUES

    ao = settings.ao
    if ao.technique not in SLICE_TECHNIQUES:
        raise UserError(f"--bent-normal-out needs --technique {' or '.join(SLICE_TECHNIQUES)}, not {ao.technique}")
    if not ao.enabled:
        raise UserError("--bent-normal-out needs AO: drop --no-ao")


def print_timings(timings: dict, file=sys.stdout) -> None:
    total = sum(timings.values())
    print(f"{'pass':<12} {'ms':>9}", file=file)
    for name, ms in timings.items():
        print(f"{name:<12} {ms:>9.3f}", file=file)
    print(f"{'total':<12} {total:>9.3f}", file=file)
