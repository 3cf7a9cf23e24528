"""Ambient occlusion on pyrender's depth output.

Renders one of our bundled scenes (or any glTF) with pyrender, takes its depth image, and
applies ssao.ambient_occlusion with the pyrender camera's own projection matrix.

    PYOPENGL_PLATFORM=egl python examples/pyrender_ao.py --scene room --out ao.png
"""
import argparse
import os
import sys

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")  # headless pyrender

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
import trimesh  # noqa: E402

import ssao  # noqa: E402
from ssao.images.io import write_image  # noqa: E402
from ssao.render.pipeline import scene_camera  # noqa: E402
from ssao.scene.scene import resolve_scene_path  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="room", help="bundled scene name or .glb path")
    p.add_argument("--size", default="320x240")
    p.add_argument("--out", required=True, help="AO image (png)")
    p.add_argument("--npy", help="also save the AO as .npy")
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))

    # Our camera framing, so the result can be compared with ssao.Renderer's.
    scene, cam = scene_camera(ssao.load_scene(args.scene))
    path = resolve_scene_path(args.scene)

    tm = trimesh.load(path, force="scene", process=False)
    pr_scene = pyrender.Scene()
    for node in tm.graph.nodes_geometry:
        transform, geom = tm.graph[node]
        pr_scene.add(pyrender.Mesh.from_trimesh(tm.geometry[geom], smooth=False), pose=transform)
    pr_cam = pyrender.PerspectiveCamera(yfov=cam.yfov, znear=cam.znear, zfar=cam.zfar, aspectRatio=w / h)
    pr_scene.add(pr_cam, pose=cam.pose)
    r = pyrender.OffscreenRenderer(w, h)
    try:
        depth = r.render(pr_scene, flags=pyrender.RenderFlags.DEPTH_ONLY)  # linear eye depth, 0 = background
    finally:
        r.delete()

    ao = ssao.ambient_occlusion(depth, projection=pr_cam.get_projection_matrix(w, h),
                                radius=0.05 * scene.diagonal)  # the Renderer's default radius
    ssao.release()
    write_image(args.out, np.repeat(ao[..., None], 3, -1))
    if args.npy:
        np.save(args.npy, ao)
    print(f"wrote {args.out}: {w}x{h}, mean AO {ao[depth > 0].mean():.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
