"""A plain pyrender render of a scene, for `ssao render`'s end-to-end comparison
(examples/bench_e2e.py): trimesh loads the file, pyrender draws it headless with its default
lighting (a directional light at the camera, flat shading as our Scene3D), and Pillow writes
the PNG. The camera is ssao's framing of the scene, so both draw the same view: given as
numbers (`--camera`, what examples/bench_e2e.py passes, so that the timed run imports no ssao
code), or computed here with ssao.

    PYOPENGL_PLATFORM=egl python examples/pyrender_plain.py --scene room --size 1600x1200 --out out/plain.png
"""
import argparse
import json
import os
import sys

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")  # headless pyrender

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
import trimesh  # noqa: E402
from PIL import Image  # noqa: E402


def ssao_camera(scene: str) -> dict:
    """ssao's framing of a bundled scene (or .glb path) and its file, as plain numbers."""
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene, resolve_scene_path

    _, cam = scene_camera(load_scene(scene))
    return {"file": str(resolve_scene_path(scene)), "pose": np.asarray(cam.pose).tolist(), "yfov": cam.yfov,
            "znear": cam.znear, "zfar": cam.zfar}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="room", help="bundled scene name or .glb path")
    p.add_argument("--size", default="1600x1200")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--camera", help="ssao_camera(scene) as JSON (file, pose, yfov, znear, zfar); default: computed here")
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    cam = json.loads(args.camera) if args.camera else ssao_camera(args.scene)  # both render the same view
    pose = np.array(cam["pose"])
    tm = trimesh.load(cam["file"], force="scene", process=False)
    scene = pyrender.Scene(ambient_light=(0.3, 0.3, 0.3))
    for node in tm.graph.nodes_geometry:
        transform, geom = tm.graph[node]
        scene.add(pyrender.Mesh.from_trimesh(tm.geometry[geom], smooth=False), pose=transform)
    scene.add(pyrender.PerspectiveCamera(yfov=cam["yfov"], znear=cam["znear"], zfar=cam["zfar"], aspectRatio=w / h),
              pose=pose)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=pose)
    r = pyrender.OffscreenRenderer(w, h)
    try:
        color, _ = r.render(scene)
    finally:
        r.delete()
    Image.fromarray(np.ascontiguousarray(color)).save(args.out)
    print(f"wrote {args.out}: {w}x{h}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
