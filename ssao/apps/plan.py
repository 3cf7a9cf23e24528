"""A render as the command line's options describe it, for every app that takes them
(`ssao render`, `ssao batch`'s jobs, `ssao view`, `ssao watch`): settings and camera controls
from parsed options, the validated plan of one render, and rendering it.

The parsers live in ssao.cli; what the apps need of parsed options lives here, so no room
imports the command line.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from ..render.settings import RenderSettings

AOV_FLAGS = ("ao", "depth", "normal", "color", "baked_ao")


_FLAT_FROM_ARGS = ("msaa", "edge_threshold", "diffuse", "cull_back_faces", "background", "normal_maps", "baked_ao", "debug_view", "guard_band", "technique", "ao", "quality", "radius",
                   "radius_scale", "angle_bias", "directions", "steps", "rays_per_dir", "attenuation", "contrast",
                   "seed", "sample_power", "half_res", "blur_radius", "blur_sharpness", "blur_res", "blur", "falloff_range",
                   "thin_occluder_compensation", "thickness", "thickness_fraction", "adaptive_thickness", "blur_mode",
                   "blur_normal_power", "depth_layers")


def settings_from_args(args, *, size_default: str = "1600x1200") -> RenderSettings:
    """Defaults < preset < flags."""
    from ssao.render.settings import apply_flat, load_preset

    flat = {"size": size_default}
    if getattr(args, "preset", None):
        flat.update(load_preset(args.preset))
    for name in _FLAT_FROM_ARGS:
        v = getattr(args, name, None)
        if v is not None:
            flat[name] = v
    if getattr(args, "size", None):
        flat["size"] = args.size
    return apply_flat(RenderSettings(), flat)


def camera_controls(args) -> dict:
    out = {"orbit": tuple(args.orbit), "zoom": args.zoom, "fovy": args.fovy, "translate": tuple(args.translate)}
    eye, target = getattr(args, "eye", None), getattr(args, "target", None)
    if (eye is None) != (target is None):
        from ssao.errors import UserError

        raise UserError("--eye and --target go together")
    if eye is not None:
        out["eye"], out["target"] = tuple(eye), tuple(target)
    return out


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
    from ssao.images import io as images
    from ssao.evaluation.views import scene_file, view_placement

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
    from ssao.render.pipeline import scene_camera

    return scene_camera(scene, **plan.camera)


def render_plan(renderer, plan: RenderPlan, scene, camera):
    """Render a plan's frame of `scene` and `camera` (from place_camera); returns the Frame and
    the images to write, as (path, array) pairs."""
    from ssao.images.outputs import aov, main_image

    # The picture alone where nothing else is written (the frame's other read-backs cost
    # a tenth of a second at 1600x1200).
    only_picture = not plan.aovs and not plan.settings.debug_view
    frame = renderer.render(scene, camera, plan.settings, bent_normals="bent_normal" in plan.aovs,
                            baked_ao_out="baked_ao" in plan.aovs, read_back="color" if only_picture else True)
    return frame, [(plan.output, main_image(frame, plan.settings, plan.output))] + [
        (p, aov(frame, k, p, plan.settings)) for k, p in plan.aovs.items()]


def check_bent_normals(settings) -> None:
    """Bent normals come from the slice engines only; a clear error before any GL work."""
    from ssao.errors import UserError
    from ssao.render.settings import SLICE_TECHNIQUES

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
