"""glTF written the way other tools write it: Blender's exporter layout (interleaved-free
separate buffer views, NORMAL and TEXCOORD_0 attributes, materials, extensions, extras,
a camera with aspectRatio, a parent node with a child, .gltf + .bin and .glb)."""
from __future__ import annotations

import json
import math
import struct

import numpy as np

from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings


def _cube():
    """24 vertices (4 per face, as Blender exports flat-shaded cubes), normals, uvs, 36 u16 indices."""
    pos, nrm, uv, idx = [], [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append(n + a * u + b * v)
                nrm.append(n)
                uv.append(((a + 1) / 2, (b + 1) / 2))
            quad = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
            idx += [[base + i for i in t] for t in quad]
    return (np.array(pos, np.float32), np.array(nrm, np.float32), np.array(uv, np.float32),
            np.array(idx, np.uint16))


def _blender_style_doc(bin_uri):
    pos, nrm, uv, idx = _cube()
    # Blender (Z up) exports with the Y-up conversion folded into node rotations.
    floor = np.array([[-8, 0, -8], [8, 0, -8], [8, 0, 8], [-8, 0, 8]], np.float32)
    floor_idx = np.array([[0, 2, 1], [0, 3, 2]], np.uint16)
    blobs, views, accessors = [], [], []

    def add(arr, comp, typ, target, minmax=False):
        off = sum(len(b) for b in blobs)
        data = arr.tobytes()
        blobs.append(data + b"\0" * (-len(data) % 4))
        views.append({"buffer": 0, "byteLength": len(data), "byteOffset": off, "target": target})
        acc = {"bufferView": len(views) - 1, "componentType": comp, "count": int(arr.shape[0] if arr.ndim > 1 else arr.size),
               "type": typ}
        if minmax:
            acc["min"], acc["max"] = arr.min(axis=0).tolist(), arr.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    a_pos = add(pos, 5126, "VEC3", 34962, True)
    a_nrm = add(nrm, 5126, "VEC3", 34962)
    a_uv = add(uv, 5126, "VEC2", 34962)
    a_idx = add(idx.reshape(-1), 5123, "SCALAR", 34963)
    a_fpos = add(floor, 5126, "VEC3", 34962, True)
    a_fidx = add(floor_idx.reshape(-1), 5123, "SCALAR", 34963)
    blob = b"".join(blobs)
    doc = {
        "asset": {"generator": "Khronos glTF Blender I/O v3.6.28", "version": "2.0"},
        "extensionsUsed": ["KHR_materials_specular", "KHR_materials_ior"],
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": [0, 2, 3]}],
        "nodes": [
            {"name": "Empty", "children": [1], "translation": [0.0, 1.0, 0.0], "extras": {"prop": 1}},
            {"name": "Cube", "mesh": 0, "rotation": [0.0, math.sin(math.pi / 8), 0.0, math.cos(math.pi / 8)],
             "scale": [0.5, 1.0, 0.5]},
            {"name": "Plane", "mesh": 1},
            {"name": "Camera", "camera": 0, "translation": [0.0, 2.0, 6.0],
             "rotation": [-math.sin(math.radians(10)), 0.0, 0.0, math.cos(math.radians(10))]},
        ],
        "cameras": [{"name": "Camera", "type": "perspective",
                     "perspective": {"aspectRatio": 1.7777777, "yfov": 0.6911112, "zfar": 100, "znear": 0.1}}],
        "materials": [{"doubleSided": True, "name": "Material",
                       "extensions": {"KHR_materials_specular": {"specularColorFactor": [1, 1, 1]},
                                      "KHR_materials_ior": {"ior": 1.45}},
                       "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0,
                                                "roughnessFactor": 0.5}}],
        "meshes": [
            {"name": "Cube", "primitives": [{"attributes": {"POSITION": a_pos, "NORMAL": a_nrm, "TEXCOORD_0": a_uv},
                                             "indices": a_idx, "material": 0}]},
            {"name": "Plane", "primitives": [{"attributes": {"POSITION": a_fpos}, "indices": a_fidx, "material": 0}]},
        ],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)} | ({"uri": bin_uri} if bin_uri else {})],
    }
    return doc, blob


def _write_gltf(folder):
    doc, blob = _blender_style_doc("scene.bin")
    (folder / "scene.bin").write_bytes(blob)
    path = folder / "scene.gltf"
    path.write_text(json.dumps(doc, indent=2))
    return path


def _write_glb(folder):
    doc, blob = _blender_style_doc(None)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
    path = folder / "scene.glb"
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return path


def _check(scene):
    pos = np.concatenate([p for _, p, _ in scene.meshes])
    cube = next(p for n, p, _ in scene.meshes if "Cube" in n)
    # Child of a node at y = 1: the [-1, 1] cube scaled by (0.5, 1, 0.5) spans y 0..2; turned
    # 45 deg about Y, its corners (+-0.5, +-0.5) reach |x| = sqrt(0.5).
    np.testing.assert_allclose([cube[:, 1].min(), cube[:, 1].max()], [0.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(np.abs(cube[:, 0]).max(), math.sqrt(0.5), atol=1e-6)
    assert pos[:, 0].min() == -8 and sum(len(i) for _, _, i in scene.meshes) == 14
    assert scene.camera is not None and abs(scene.camera.yfov - 0.6911112) < 1e-6
    np.testing.assert_allclose(scene.camera.pose[:3, 3], [0, 2, 6], atol=1e-6)


def test_blender_style_gltf_and_glb_load_and_render(tmp_path, renderer):
    for writer in (_write_gltf, _write_glb):
        folder = tmp_path / writer.__name__
        folder.mkdir()
        scene = load_scene(writer(folder))
        _check(scene)
        scene, cam = scene_camera(scene)
        f = renderer.render(scene, cam, RenderSettings(width=120, height=90))
        assert (f.depth > 0).mean() > 0.5
        # The cube sits on the floor: its contact line is occluded, the open floor is not.
        assert f.ao.min() < 0.7 and np.percentile(f.ao[f.depth > 0], 50) > 0.95
