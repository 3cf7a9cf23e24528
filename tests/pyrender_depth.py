"""Render a scene's depth with pyrender (an independent renderer) in its own process.

Usage: python pyrender_depth.py SCENE.glb W H OUT.npy YFOV ZNEAR ZFAR POSE(16 comma-separated, row-major)"""
import os
import sys

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
import trimesh  # noqa: E402


def main():
    path, w, h, out, yfov, znear, zfar, pose = sys.argv[1:9]
    w, h = int(w), int(h)
    pose = np.array([float(v) for v in pose.split(",")]).reshape(4, 4)
    tm = trimesh.load(path, force="scene", process=False)
    # Geometry only: from_trimesh_scene would also bring the file's camera along as the main one.
    scene = pyrender.Scene()
    for node in tm.graph.nodes_geometry:
        transform, geom = tm.graph[node]
        scene.add(pyrender.Mesh.from_trimesh(tm.geometry[geom], smooth=False), pose=transform)
    cam = pyrender.PerspectiveCamera(yfov=float(yfov), znear=float(znear), zfar=float(zfar), aspectRatio=w / h)
    scene.add(cam, pose=pose)
    r = pyrender.OffscreenRenderer(w, h)
    try:
        depth = r.render(scene, flags=pyrender.RenderFlags.DEPTH_ONLY)
    finally:
        r.delete()
    np.save(out, depth.astype(np.float32))


if __name__ == "__main__":
    main()
