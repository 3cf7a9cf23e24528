"""Render a glTF file's colour with pyrender (an independent renderer) in its own process,
lit as ssao's Scene3D lights it, as near as pyrender's shading model allows: ssao's light is
the whitepaper sample's, ambient 0.35 plus 0.65 Lambert from a direction fixed in eye space,
on the base colour. pyrender's metallic-roughness shader gets metallic 0 and roughness 1 (its
diffuse term is then (1 - F) c_diff / pi, c_diff = 0.96 base), ambient 0.35 and a directional
light along the same eye-space direction of intensity 0.65 pi / 0.96^2: a surface facing the
light gets 0.35 + 0.65 of its base colour in both at normal incidence. What remains is
pyrender's Fresnel and (white) specular terms and its output curve, pow 1/2.2 where ssao
encodes sRGB. Smooth normals: trimesh's reading of the file's NORMAL.

Usage: python pyrender_shade.py JOB (JSON: path, size, yfov, znear, zfar, pose, light_pose,
intensity, out); `render(path, size, out)` makes the job from ssao's camera for the file."""
import json
import math
import os
import subprocess
import sys

import numpy as np

LIGHT_EYE = np.array([0.35, 0.6, 0.7]) / np.linalg.norm([0.35, 0.6, 0.7])
INTENSITY = 0.65 * math.pi / 0.96 ** 2


def light_pose(camera_pose: np.ndarray) -> np.ndarray:
    """A pyrender directional light shines along its node's -z: the node's +z is the eye-space
    light direction, turned to world space by the camera's pose."""
    z = LIGHT_EYE
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    local = np.eye(4)
    local[:3, 0], local[:3, 1], local[:3, 2] = x, np.cross(z, x), z
    return np.asarray(camera_pose) @ local


def render(path, size, out) -> np.ndarray:
    """pyrender's RGBA8 render of `path` (a file or a bundled scene) at `size` with the camera
    `ssao render` uses, saved to `out` (.npy) and returned."""
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene, resolve_scene_path

    path = resolve_scene_path(str(path))
    _, cam = scene_camera(load_scene(path))
    job = {"path": str(path), "size": list(size), "yfov": cam.yfov, "znear": cam.znear, "zfar": cam.zfar,
           "pose": cam.pose.tolist(), "light_pose": light_pose(cam.pose).tolist(), "intensity": INTENSITY,
           "out": str(out)}
    subprocess.run([sys.executable, __file__, json.dumps(job)], check=True,
                   env=dict(os.environ, PYOPENGL_PLATFORM="egl"))
    return np.load(out)


def difference(ours, theirs_rgba8: np.ndarray) -> tuple[dict, np.ndarray]:
    """How ssao's RGBA PNG `ours` (over a transparent background) and pyrender's RGBA8 image
    differ over the pixels either draws, both over black: the mean |difference| in 8-bit
    levels of the two images and its 95th percentile, the mean in linear light (each decoded
    with its own curve: sRGB, and pyrender's 2.2 power); and a sheet: ssao | pyrender |
    |difference| x 4."""
    from ssao.images import io as images
    from ssao.images.color import srgb_to_linear

    theirs = theirs_rgba8.astype(np.float32) / 255.0
    mine = images.read_image(ours)
    drawn = (mine[..., 3] > 0.5) | (theirs[..., 3] > 0.5)
    mine_rgb = mine[..., :3] * mine[..., 3:]
    theirs_rgb = theirs[..., :3]
    diff8 = np.abs(np.rint(mine_rgb * 255) - np.rint(theirs_rgb * 255))
    lin = np.abs(srgb_to_linear(mine[..., :3]) * mine[..., 3:] - theirs_rgb.astype(np.float64) ** 2.2)
    row = {"pixels": int(drawn.sum()), "mean_8bit": float(diff8[drawn].mean()), "mean_linear": float(lin[drawn].mean()),
           "p95_8bit": float(np.percentile(diff8[drawn].max(-1), 95)),
           "mean_ssao_8bit": float((mine_rgb * 255)[drawn].mean()),
           "mean_pyrender_8bit": float((theirs_rgb * 255)[drawn].mean())}
    return row, np.concatenate([mine_rgb, theirs_rgb, np.clip(diff8 / 255.0 * 4, 0, 1)], axis=1)


def main():
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pyrender
    import trimesh

    job = json.loads(sys.argv[1])
    tm = trimesh.load(job["path"], force="scene", process=False)
    scene = pyrender.Scene(ambient_light=[0.35, 0.35, 0.35], bg_color=[0.0, 0.0, 0.0, 0.0])
    for node in tm.graph.nodes_geometry:
        transform, geom = tm.graph[node]
        mesh = pyrender.Mesh.from_trimesh(tm.geometry[geom], smooth=True)
        for p in mesh.primitives:
            m = p.material
            p.material = pyrender.MetallicRoughnessMaterial(
                baseColorFactor=m.baseColorFactor, baseColorTexture=m.baseColorTexture,
                metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True)
        scene.add(mesh, pose=transform)
    w, h = job["size"]
    cam = pyrender.PerspectiveCamera(yfov=job["yfov"], znear=job["znear"], zfar=job["zfar"], aspectRatio=w / h)
    scene.add(cam, pose=np.array(job["pose"]))
    # (floats: pyrender reads integer colours as 0..255)
    light = pyrender.DirectionalLight(color=[1.0, 1.0, 1.0], intensity=float(job["intensity"]))
    scene.add(light, pose=np.array(job["light_pose"]))
    r = pyrender.OffscreenRenderer(w, h)
    try:
        color, _ = r.render(scene, flags=pyrender.RenderFlags.SKIP_CULL_FACES | pyrender.RenderFlags.RGBA)
    finally:
        r.delete()
    np.save(job["out"], color)


if __name__ == "__main__":
    main()
