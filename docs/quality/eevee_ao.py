"""Blender EEVEE's ambient-occlusion render pass on the evaluation views, scored against the
same ray-traced truth as ssao's candidates (the peer measurement of QUALITY.md).

Three steps, two interpreters (Blender is the `bpy` module from PyPI, which needs its own
Python 3.11 environment; nothing of Blender is in this repository):

  .venv/bin/python docs/quality/eevee_ao.py prepare OUT [VIEW...]    # ssao: scene + camera per view
  BPY_PYTHON docs/quality/eevee_ao.py render OUT                      # bpy: EEVEE AO pass -> EXR
  .venv/bin/python docs/quality/eevee_ao.py score OUT [--spp N] [-o eevee.json]

`prepare` writes OUT/VIEW.glb (the triangles ssao renders, flattened) and OUT/VIEW.json: the
camera ssao uses for the view (world-from-camera pose, vertical field of view, the clip
planes from ssao's bounds fit), the size and ssao's radius R. `render` imports each .glb
with Blender's glTF importer (which turns glTF's +Y up into Blender's +Z up; the camera
pose gets the same turn), sets flat shading (the geometric normal, as ssao and the truth
use), the camera (vertical sensor fit, the same field of view and clip planes) and renders
EEVEE with everything at Blender's defaults but the AO pass switched on: once with the
default AO distance (`view_layer.eevee.ambient_occlusion_distance`, 10 units) and once
with the distance set to ssao's R. The AO pass and the Z pass go through the compositor
into the red and green channels of OUT/VIEW_VARIANT.exr.
`score` reads the AO pass and compares it with the cached truth (ssao.evaluation.refcache) over the
pixels that are surface for the truth and for Blender's Z pass, with ssao.images.metrics."""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

SIZE = (640, 480)
VARIANTS = ("default", "R")


def prepare(out: Path, names: list[str]) -> None:
    from ssao.render.constants import ao_radius
    from ssao.scene.gltf_writer import Mesh, Node, write_gltf
    from ssao.render.settings import RenderSettings
    from ssao.evaluation.views import evaluation_set, open_scene

    out.mkdir(parents=True, exist_ok=True)
    settings = RenderSettings(width=SIZE[0], height=SIZE[1])
    for name in names or evaluation_set():
        scene, cam, _ = open_scene(name)
        write_gltf(out / f"{name}.glb", [Node(n, mesh=Mesh(n, positions=p, indices=i)) for n, p, i in scene.meshes],
                   binary=True)
        info = {"view": name, "size": list(SIZE), "pose": cam.pose.tolist(), "yfov": cam.yfov,
                "znear": cam.znear, "zfar": cam.zfar, "radius": ao_radius(settings.ao, scene.diagonal),
                "kind": cam.kind}
        if cam.kind != "perspective":
            raise SystemExit(f"{name}: only perspective cameras are set up in Blender here")
        (out / f"{name}.json").write_text(json.dumps(info, indent=1) + "\n")
        print(f"prepared {name}", flush=True)


def render(out: Path) -> None:
    import bpy
    from mathutils import Matrix

    # Every view at distance R first (the like-for-like measurement: the truth's R), then
    # Blender's default distance.
    for variant in ("R", "default"):
        for spec in sorted(out.glob("*.json")):
            info = json.loads(spec.read_text())
            if "view" not in info:
                continue
            name = info["view"]
            exr = out / f"{name}_{variant}.exr"
            if exr.exists():
                continue
            bpy.ops.wm.read_factory_settings(use_empty=True)
            bpy.ops.import_scene.gltf(filepath=str(out / f"{name}.glb"))
            for ob in list(bpy.data.objects):
                if ob.type == "CAMERA":
                    bpy.data.objects.remove(ob)
                elif ob.type == "MESH":
                    ob.data.polygons.foreach_set("use_smooth", [False] * len(ob.data.polygons))
            sc = bpy.context.scene
            cam_data = bpy.data.cameras.new("cam")
            cam_data.sensor_fit = "VERTICAL"
            cam_data.angle = info["yfov"]
            cam_data.clip_start, cam_data.clip_end = info["znear"], info["zfar"]
            cam = bpy.data.objects.new("cam", cam_data)
            sc.collection.objects.link(cam)
            # glTF (+Y up) to Blender (+Z up), as the importer turns the meshes: x, y, z -> x, -z, y.
            turn = Matrix(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
            cam.matrix_world = turn @ Matrix(info["pose"])
            sc.camera = cam
            sc.render.engine = "BLENDER_EEVEE"
            sc.render.resolution_x, sc.render.resolution_y = info["size"]
            sc.render.resolution_percentage = 100
            vl = sc.view_layers[0]
            vl.use_pass_ambient_occlusion = True
            vl.use_pass_z = True
            if variant == "R":
                vl.eevee.ambient_occlusion_distance = info["radius"]
            # The AO pass (and the Z pass, to check the camera) through the compositor into
            # the red and green channels of a float EXR: Blender 5 writes only the combined
            # pass to a multilayer file from here.
            tree = bpy.data.node_groups.new("ao-out", "CompositorNodeTree")
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
            layers = tree.nodes.new("CompositorNodeRLayers")
            comb = tree.nodes.new("CompositorNodeCombineColor")
            group_out = tree.nodes.new("NodeGroupOutput")
            tree.links.new(layers.outputs["Ambient Occlusion"], comb.inputs["Red"])
            tree.links.new(layers.outputs["Depth"], comb.inputs["Green"])
            tree.links.new(comb.outputs[0], group_out.inputs[0])
            sc.compositing_node_group = tree
            sc.render.use_compositing = True
            ims = sc.render.image_settings
            ims.file_format = "OPEN_EXR"
            ims.color_depth = "32"
            ims.color_mode = "RGBA"
            sc.render.filepath = str(exr)
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            secs = time.perf_counter() - t0
            info.setdefault("seconds", {})[variant] = secs
            info.setdefault("ao_distance", {})[variant] = vl.eevee.ambient_occlusion_distance
            info["blender"] = bpy.app.version_string
            info["taa_render_samples"] = sc.eevee.taa_render_samples
            spec.write_text(json.dumps(info, indent=1) + "\n")
            print(f"{name} {variant}: {secs:.1f} s (AO distance {vl.eevee.ambient_occlusion_distance:g})", flush=True)


def score(out: Path, spp: int, json_out: Path | None) -> dict:
    import numpy as np

    from ssao.images import metrics
    from ssao.evaluation.evaluate import noise_ceiling
    from ssao.images.io import read_image
    from ssao.evaluation.refcache import cached_reference_for
    from ssao.render.settings import RenderSettings
    from ssao.evaluation.views import open_scene

    settings = RenderSettings(width=SIZE[0], height=SIZE[1])
    rows = {v: {} for v in VARIANTS}
    for spec in sorted(out.glob("*.json")):
        info = json.loads(spec.read_text())
        if "view" not in info:
            continue
        name = info["view"]
        scene, cam, _ = open_scene(name)
        truth, _ = cached_reference_for(scene, cam, settings, spp=spp, breakdown=True)
        for variant in VARIANTS:
            exr = out / f"{name}_{variant}.exr"
            if not exr.exists():
                continue
            px = read_image(str(exr))
            ao, z = px[..., 0], px[..., 1]
            fg_b = np.isfinite(z) & (z > 0) & (z < info["zfar"] * (1 - 1e-5))  # background: the far plane
            mask = fg_b & truth.foreground
            rel = np.abs(z[mask] - truth.depth[mask]) / truth.depth[mask]
            m = metrics.compare(ao, truth.ao, mask)
            rows[variant][name] = {
                "r": m["raw"]["pearson"], "rmse": m["raw"]["rmse"], "rmse_fit": m["fit"]["rmse"],
                "ssim": m["raw"]["ssim"], "ssim_fit": m["fit"]["ssim"], "a": m["a"], "b": m["b"],
                # A whole EEVEE frame (64 TAA samples, shader compiles included), not an AO pass
                # time: kept out of the summary's AO ms table.
                "frame_ms": info.get("seconds", {}).get(variant, float("nan")) * 1e3,
                "ao_distance": info.get("ao_distance", {}).get(variant), "radius": info["radius"],
                "pixels": int(mask.sum()), "depth_rel_median": float(np.median(rel)),
                "depth_rel_p99": float(np.quantile(rel, 0.99)), "ceiling": noise_ceiling(truth, mask),
                "blender": info.get("blender")}
            print(f"{name:18s} {variant:8s} r {m['raw']['pearson']:.3f}  RMSE {m['raw']['rmse']:.3f}  "
                  f"SSIM {m['raw']['ssim']:.3f}  depth rel. median {np.median(rel):.1e}  "
                  f"{info.get('seconds', {}).get(variant, float('nan')):.0f} s", flush=True)
    version = next((r["blender"] for v in rows.values() for r in v.values() if r.get("blender")), "?")
    labels = {"default": f"Blender EEVEE {version}, default AO pass (distance 10) (peer)",
              "R": f"Blender EEVEE {version}, AO pass at distance R (peer)"}
    data = {"size": list(SIZE), "spp": spp, "labels": labels, "rows": rows}
    if json_out:
        json_out.write_text(json.dumps(data, indent=1, allow_nan=True) + "\n")
    return data


def main(argv: list[str]) -> int:
    if len(argv) < 2 or argv[0] not in ("prepare", "render", "score"):
        print(__doc__)
        return 2
    out = Path(argv[1])
    if argv[0] == "prepare":
        prepare(out, argv[2:])
    elif argv[0] == "render":
        render(out)
    else:
        spp = int(argv[argv.index("--spp") + 1]) if "--spp" in argv else 1024
        js = Path(argv[argv.index("-o") + 1]) if "-o" in argv else None
        score(out, spp, js)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
