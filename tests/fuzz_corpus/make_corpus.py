"""Write the fuzzing seed corpus: a few tiny, valid glTF 2.0 scenes.

Usage::

    python tests/fuzz_corpus/make_corpus.py [OUTDIR]     # default: this file's folder

The files are small on purpose (a few hundred bytes to a few kB) so that a mutation
lands on structure (headers, JSON fields, indices) more often than on padding.  Between
them they use every layout the loader and its validator must handle:

* ``cube.glb``       one mesh, u8 indices, a perspective camera;
* ``tree.glb``       a node hierarchy (TRS and matrix), a mesh used by two nodes, a mesh
                     of two primitives with normals, u16 and u32 indices;
* ``ortho.glb``      an orthographic camera above a plane and a box;
* ``split.gltf``     JSON + ``split.bin`` (an external, relative buffer uri);
* ``embedded.gltf``  the buffer as a base64 ``data:`` uri;
* ``layouts.gltf``   hand-built: interleaved vertices (``byteStride``), accessor
                     ``byteOffset``, a triangle strip, a fan and a non-indexed primitive;
* ``meshopt.glb``    EXT_meshopt_compression: quantized positions (ATTRIBUTES), octahedral
                     normals, TRIANGLES indices, a fallback buffer (meshoptimizer's encoder);
* ``draco.glb``      KHR_draco_mesh_compression (DracoPy's encoder), with a texcoord;
* ``instanced.glb``  EXT_mesh_gpu_instancing with normalized-short rotations, KHR_mesh_quantization
                     short positions;
* ``textured.glb``   a PNG base colour texture (alphaMode MASK, a sampler, KHR_texture_transform),
                     COLOR_0 as normalized bytes, a sparse accessor;
* ``normal_mapped.glb`` a curved patch with NORMAL, a normalTexture (scale) and an
                     occlusionTexture (strength, texCoord 1 as normalized shorts): one primitive
                     without TANGENT (MikkTSpace's computed), one with it as normalized shorts,
                     the second material unlit.

Output is deterministic (byte-identical from run to run).
"""
from __future__ import annotations

import base64
import json
import math
import sys
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
_ROOT = _HERE.parent.parent
if (_ROOT / "ssao" / "scene" / "gltf_writer.py").is_file():  # run from a checkout
    sys.path.insert(0, str(_ROOT))

from ssao.scene.gltf_writer import (  # noqa: E402
    Mesh, Node, OrthographicCamera, PerspectiveCamera, Primitive, build_gltf, look_at, write_gltf)


def box(lo, hi):
    """An axis-aligned box: 8 vertices, 12 outward counter-clockwise triangles."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=np.float32)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [3, 6, 2], [3, 7, 6], [0, 4, 7], [0, 7, 3], [1, 2, 6], [1, 6, 5]], dtype=np.int64)
    return v, f


def plane(half, y=0.0):
    v = np.array([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]], dtype=np.float32)
    return v, np.array([[0, 2, 1], [0, 3, 2]])


def camera_node(eye, target, cam):
    return Node("camera", camera=cam, translation=eye, rotation=look_at(eye, target))


def write_cube(out: Path):
    v, f = box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))
    cam = PerspectiveCamera(yfov=math.radians(50), znear=0.05, zfar=50.0)
    write_gltf(out / "cube.glb", [Node("cube", mesh=Mesh("cube", v, f, index_type="u8")),
                                  camera_node((2.0, 1.5, 2.5), (0.0, 0.4, 0.0), cam)])


def tree_roots():
    v, f = box((-0.3, 0.0, -0.3), (0.3, 0.6, 0.3))
    pv, pf = plane(2.0)
    crate = Mesh("crate", v, f, index_type="u16")
    normals = np.tile(np.array([[0.0, 1.0, 0.0]], dtype=np.float32), (4, 1))
    ground = Mesh("ground", primitives=[
        Primitive(pv, pf, index_type="u32", normals=normals, color=(0.5, 0.5, 0.5)),
        Primitive(pv + np.float32([0.0, 0.01, 0.0]), pf[:1], index_type="u16")])
    stack = Node("stack", translation=(0.5, 0.0, 0.0), rotation=(0.0, math.sin(0.3), 0.0, math.cos(0.3)),
                 scale=(1.0, 1.5, 1.0), children=[
                     Node("crate_a", mesh=crate),
                     Node("crate_b", mesh=crate, matrix=[[1, 0, 0, 0], [0, 1, 0, 0.6], [0, 0, 1, 0], [0, 0, 0, 1]])])
    cam = PerspectiveCamera(yfov=math.radians(60), znear=0.05)
    return [Node("ground", mesh=ground), stack, camera_node((0.0, 2.0, 4.0), (0.0, 0.3, 0.0), cam)]


def write_tree(out: Path):
    write_gltf(out / "tree.glb", tree_roots())


def write_ortho(out: Path):
    pv, pf = plane(1.5)
    v, f = box((-0.4, 0.0, -0.4), (0.4, 0.8, 0.4))
    cam = OrthographicCamera(xmag=2.0, ymag=1.5, znear=0.01, zfar=20.0)
    write_gltf(out / "ortho.glb", [Node("floor", mesh=Mesh("floor", pv, pf)), Node("box", mesh=Mesh("box", v, f)),
                                   camera_node((0.0, 5.0, 0.01), (0.0, 0.0, 0.0), cam)])


def write_split(out: Path):
    v, f = box((0.0, 0.0, 0.0), (1.0, 0.5, 2.0))
    write_gltf(out / "split.gltf", [Node("slab", mesh=Mesh("slab", v, f))])


def write_embedded(out: Path):
    doc, data = build_gltf(tree_roots()[:2])
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    (out / "embedded.gltf").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def write_layouts(out: Path):
    """Layouts the writer never produces, built by hand."""
    blob = bytearray()

    def add(data: bytes) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        off = len(blob)
        blob.extend(data)
        return off

    views, accessors, meshes = [], [], []

    def view(data: bytes, stride=None) -> int:
        v = {"buffer": 0, "byteOffset": add(data), "byteLength": len(data)}
        if stride:
            v["byteStride"] = stride
        views.append(v)
        return len(views) - 1

    def accessor(view_index, ctype, kind, count, offset=0, lo=None, hi=None) -> int:
        a = {"bufferView": view_index, "componentType": ctype, "type": kind, "count": count}
        if offset:
            a["byteOffset"] = offset
        if lo is not None:
            a["min"], a["max"] = [float(x) for x in lo], [float(x) for x in hi]
        accessors.append(a)
        return len(accessors) - 1

    # interleaved position + normal, 24-byte stride; normals start 12 bytes in
    v, f = box((-1.5, 0.0, -0.25), (-0.5, 0.5, 0.25))
    inter = np.concatenate([v, np.tile(np.float32([[0, 1, 0]]), (len(v), 1))], axis=1).astype("<f4")
    iv = view(inter.tobytes(), stride=24)
    pos = accessor(iv, 5126, "VEC3", len(v), 0, v.min(0), v.max(0))
    nrm = accessor(iv, 5126, "VEC3", len(v), 12)
    idx = accessor(view(f.astype("<u2").tobytes()), 5123, "SCALAR", f.size)
    meshes.append({"name": "interleaved", "primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm},
                                                          "indices": idx}]})
    # a triangle strip (mode 5) over a 2x4 grid, u8 indices at an accessor offset
    gx, gz = np.meshgrid(np.linspace(0.0, 1.0, 4), np.float32([0.0, 0.5]))
    grid = np.stack([gx.ravel(), np.zeros(8), gz.ravel()], axis=1).astype("<f4")
    gv = accessor(view(grid.tobytes()), 5126, "VEC3", 8, 0, grid.min(0), grid.max(0))
    strip = np.array([255, 255, 0, 4, 1, 5, 2, 6, 3, 7], dtype=np.uint8)  # two pad bytes first
    sv = accessor(view(strip.tobytes()), 5121, "SCALAR", 8, 2)
    meshes.append({"name": "strip", "primitives": [{"attributes": {"POSITION": gv}, "indices": sv, "mode": 5}]})
    # a fan (mode 6) with no indices, and plain non-indexed triangles
    ang = np.linspace(0.0, math.pi, 6)
    fan = np.concatenate([[[0.0, 0.0, 0.0]], np.stack([np.cos(ang), np.full(6, 0.3), np.sin(ang)], axis=1)])
    fan = (fan * 0.5 + np.array([0.0, 0.0, 1.0])).astype("<f4")
    fv = accessor(view(fan.tobytes()), 5126, "VEC3", len(fan), 0, fan.min(0), fan.max(0))
    tri = np.array([[1.0, 0, 1.0], [1.5, 0, 1.0], [1.25, 0.5, 1.0], [1.0, 0, 1.5], [1.5, 0, 1.5], [1.25, 0.5, 1.5]],
                   dtype="<f4")
    tv = accessor(view(tri.tobytes()), 5126, "VEC3", 6, 0, tri.min(0), tri.max(0))
    meshes.append({"name": "loose", "primitives": [{"attributes": {"POSITION": fv}, "mode": 6},
                                                   {"attributes": {"POSITION": tv}}]})
    blob.extend(b"\0" * (-len(blob) % 4))
    doc = {
        "asset": {"version": "2.0", "generator": "tests/fuzz_corpus/make_corpus.py"},
        "scene": 0, "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [{"name": "interleaved", "mesh": 0}, {"name": "strip", "mesh": 1, "translation": [0, 0, -1]},
                  {"name": "loose", "mesh": 2}],
        "meshes": meshes, "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/gltf-buffer;base64," + base64.b64encode(bytes(blob)).decode("ascii")}],
    }
    (out / "layouts.gltf").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


class _Glb:
    """A hand-built GLB: bufferViews in one BIN chunk, accessors, JSON fields."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0", "generator": "tests/fuzz_corpus/make_corpus.py"},
                    "bufferViews": [], "accessors": []}

    def view(self, data: bytes, **extra) -> int:
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data), **extra})
        self.blob.extend(data)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, arr: np.ndarray | None, ctype: int, kind: str, count: int | None = None, view=None,
                 **extra) -> int:
        a = {"componentType": ctype, "type": kind, "count": count if count is not None else len(arr), **extra}
        if view is not None:
            a["bufferView"] = view
        elif arr is not None:
            a["bufferView"] = self.view(np.ascontiguousarray(arr).tobytes())
        self.doc["accessors"].append(a)
        return len(self.doc["accessors"]) - 1

    def write(self, path: Path, extra_buffers=()) -> None:
        import struct

        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.doc["buffers"] = [{"byteLength": len(self.blob)}, *extra_buffers]
        js = json.dumps(self.doc, separators=(",", ":")).encode()
        js += b" " * (-len(js) % 4)
        body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(self.blob), 0x004E4942) + self.blob
        path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)


def _scene(g: _Glb, nodes: list) -> None:
    cam = {"type": "perspective", "perspective": {"yfov": 0.9, "znear": 0.05}}
    g.doc.update(scene=0, scenes=[{"nodes": list(range(len(nodes) + 1))}], cameras=[cam],
                 nodes=nodes + [{"camera": 0, "translation": [0.0, 1.0, 4.0]}])


def write_meshopt(out: Path):
    import meshoptimizer

    v, f = box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))
    q = np.round((v + [0.5, 0.0, 0.5]) * 1000).astype("<u2")  # quantized to millimetres
    q4 = np.concatenate([q, np.zeros((len(q), 1), "<u2")], axis=1)  # 8-byte vertices
    n = np.zeros((len(v), 4), np.int8)
    n[:, 1] = 127  # octahedral-encoded +Y (x, y = 0, 127 after the filter's encoding: up)
    n[:, 3] = 127
    g = _Glb()
    raw = bytearray()
    fallback = []
    for data, count, stride, mode, extra in (
            (q4, len(v), 8, "ATTRIBUTES", {}), (n, len(v), 4, "ATTRIBUTES", {"filter": "OCTAHEDRAL"}),
            (f.reshape(-1).astype("<u2"), f.size, 2, "TRIANGLES", {})):
        if mode == "TRIANGLES":
            enc = bytes(meshoptimizer.encode_index_buffer(data.astype(np.uint32), count, 2))
        else:
            enc = bytes(meshoptimizer.encode_vertex_buffer(np.ascontiguousarray(data), count, stride))
        src = g.view(enc)
        raw.extend(b"\0" * (-len(raw) % 4))
        ext = {"buffer": 0, "byteOffset": g.doc["bufferViews"][src]["byteOffset"], "byteLength": len(enc),
               "byteStride": stride, "count": count, "mode": mode, **extra}
        view = {"buffer": 1, "byteOffset": len(raw), "byteLength": count * stride,
                "extensions": {"EXT_meshopt_compression": ext}}
        if mode == "ATTRIBUTES":
            view["byteStride"] = stride
        raw.extend(b"\0" * (count * stride))
        g.doc["bufferViews"].append(view)
        fallback.append(len(g.doc["bufferViews"]) - 1)
    pos = g.accessor(None, 5123, "VEC3", len(v), view=fallback[0], min=[0, 0, 0], max=[1000, 1000, 1000])
    nrm = g.accessor(None, 5120, "VEC3", len(v), view=fallback[1], normalized=True)
    idx = g.accessor(None, 5123, "SCALAR", f.size, view=fallback[2])
    g.doc["meshes"] = [{"name": "box", "primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx}]}]
    _scene(g, [{"name": "box", "mesh": 0, "translation": [-0.5, 0.0, -0.5], "scale": [0.001] * 3}])
    g.doc["extensionsUsed"] = g.doc["extensionsRequired"] = ["EXT_meshopt_compression", "KHR_mesh_quantization"]
    g.write(out / "meshopt.glb", [{"byteLength": len(raw), "extensions": {"EXT_meshopt_compression": {"fallback": True}}}])


def write_draco(out: Path):
    import DracoPy

    v, f = box((-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))
    uv = (v[:, [0, 2]] + 0.5).astype(np.float64)  # (DracoPy wants float64 texture coordinates)
    blob = DracoPy.encode(v, f.astype(np.uint32), quantization_bits=12, preserve_order=True, tex_coord=uv)
    mesh = DracoPy.decode(blob)
    ids = {a["attribute_type"]: a["unique_id"] for a in mesh.attributes}  # 0 position, 3 tex coord
    g = _Glb()
    view = g.view(blob)
    pos = g.accessor(None, 5126, "VEC3", len(mesh.points), min=[-0.5, 0, -0.5], max=[0.5, 1, 0.5])
    tex = g.accessor(None, 5126, "VEC2", len(mesh.points))
    idx = g.accessor(None, 5123, "SCALAR", int(np.asarray(mesh.faces).size))
    g.doc["meshes"] = [{"name": "box", "primitives": [{"attributes": {"POSITION": pos, "TEXCOORD_0": tex}, "indices": idx,
                                                       "extensions": {"KHR_draco_mesh_compression": {
                                                           "bufferView": view,
                                                           "attributes": {"POSITION": ids[0], "TEXCOORD_0": ids[3]}}}}]}]
    _scene(g, [{"name": "box", "mesh": 0}])
    g.doc["extensionsUsed"] = g.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    g.write(out / "draco.glb")


def write_instanced(out: Path):
    v, f = box((-0.2, 0.0, -0.2), (0.2, 0.4, 0.2))
    g = _Glb()
    q = np.round(v * 32767).astype("<i2")  # normalized shorts: the positions themselves
    q = np.concatenate([q, np.zeros((len(q), 1), "<i2")], axis=1)  # an 8-byte stride
    pos = g.accessor(None, 5122, "VEC3", len(v), view=g.view(q.tobytes(), byteStride=8), normalized=True,
                     min=q[:, :3].min(0).tolist(), max=q[:, :3].max(0).tolist())  # (stored values)
    idx = g.accessor(f.reshape(-1).astype("<u1"), 5121, "SCALAR")
    t = np.array([[-1, 0, 0], [0, 0, 0], [1, 0, 0]], "<f4")
    ang = np.array([0.0, 0.4, 0.8])
    rot = np.round(np.stack([np.zeros(3), np.sin(ang / 2), np.zeros(3), np.cos(ang / 2)], axis=1) * 32767).astype("<i2")
    s = np.array([[1, 1, 1], [1, 1.5, 1], [0.5, 0.5, 0.5]], "<f4")
    inst = {"TRANSLATION": g.accessor(t, 5126, "VEC3"), "ROTATION": g.accessor(rot, 5122, "VEC4", normalized=True),
            "SCALE": g.accessor(s, 5126, "VEC3")}
    pv, pf = plane(2.0)
    floor = g.accessor(pv, 5126, "VEC3", min=pv.min(0).tolist(), max=pv.max(0).tolist())
    fidx = g.accessor(pf.reshape(-1).astype("<u1"), 5121, "SCALAR")
    g.doc["meshes"] = [{"name": "crate", "primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]},
                       {"name": "floor", "primitives": [{"attributes": {"POSITION": floor}, "indices": fidx}]}]
    _scene(g, [{"name": "crates", "mesh": 0, "extensions": {"EXT_mesh_gpu_instancing": {"attributes": inst}}},
               {"name": "floor", "mesh": 1}])
    g.doc["extensionsUsed"] = g.doc["extensionsRequired"] = ["EXT_mesh_gpu_instancing", "KHR_mesh_quantization"]
    g.write(out / "instanced.glb")


def write_textured(out: Path):
    import io

    from PIL import Image

    pv, pf = plane(1.0)
    g = _Glb()
    cells = np.zeros((4, 4, 4), np.uint8)
    cells[..., 0], cells[..., 1], cells[..., 3] = 200, 120, 255
    cells[1::2, ::2, 3] = 0  # holes for alphaMode MASK
    png = io.BytesIO()
    Image.fromarray(cells).save(png, format="PNG")
    wall = (pv[:, [0, 2, 1]] + [0, 1.0, 0]).astype("<f4")  # the plane turned upright
    pos = g.accessor(wall, 5126, "VEC3", min=wall.min(0).tolist(), max=wall.max(0).tolist())
    uv = np.array([[0, 255, 0, 0], [255, 255, 0, 0], [255, 0, 0, 0], [0, 0, 0, 0]], "<u1")  # 4-byte aligned
    uv = g.accessor(None, 5121, "VEC2", 4, view=g.view(uv.tobytes(), byteStride=4), normalized=True)
    col = g.accessor(np.array([[255, 255, 255, 255], [255, 128, 128, 255]] * 2, "<u1"), 5121, "VEC4", normalized=True)
    idx = g.accessor(pf.reshape(-1).astype("<u1"), 5121, "SCALAR")
    # a sparse accessor: the floor, with one corner lifted
    floor = g.accessor(pv, 5126, "VEC3", min=pv.min(0).tolist(), max=[1.0, 0.2, 1.0])
    g.doc["accessors"][floor]["sparse"] = {
        "count": 1, "indices": {"bufferView": g.view(np.array([2], "<u1").tobytes()), "componentType": 5121},
        "values": {"bufferView": g.view(np.array([[1.0, 0.2, 1.0]], "<f4").tobytes())}}
    fidx = g.accessor(pf.reshape(-1).astype("<u1"), 5121, "SCALAR")
    g.doc["images"] = [{"bufferView": g.view(png.getvalue()), "mimeType": "image/png"}]
    g.doc["samplers"] = [{"magFilter": 9728, "minFilter": 9986, "wrapS": 33648, "wrapT": 33071}]
    g.doc["textures"] = [{"source": 0, "sampler": 0}]
    g.doc["materials"] = [{"alphaMode": "MASK", "alphaCutoff": 0.4, "doubleSided": True, "pbrMetallicRoughness": {
        "baseColorFactor": [1.0, 1.0, 0.8, 1.0], "baseColorTexture": {
            "index": 0, "extensions": {"KHR_texture_transform": {"offset": [0.5, 0.0], "scale": [2.0, 1.0]}}}}},
        {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.6, 0.7, 1.0]}}]
    g.doc["meshes"] = [{"name": "grille", "primitives": [{"attributes": {"POSITION": pos, "TEXCOORD_0": uv, "COLOR_0": col},
                                                          "indices": idx, "material": 0}]},
                       {"name": "floor", "primitives": [{"attributes": {"POSITION": floor}, "indices": fidx,
                                                         "material": 1}]}]
    _scene(g, [{"name": "grille", "mesh": 0}, {"name": "floor", "mesh": 1}])
    g.doc["extensionsUsed"] = ["KHR_texture_transform", "KHR_mesh_quantization"]
    g.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    g.write(out / "textured.glb")


def write_normal_mapped(out: Path):
    import io

    from PIL import Image

    g = _Glb()

    def png(rgba) -> int:
        buf = io.BytesIO()
        Image.fromarray(np.asarray(rgba, np.uint8)).save(buf, format="PNG")
        g.doc.setdefault("images", []).append({"bufferView": g.view(buf.getvalue()), "mimeType": "image/png"})
        g.doc.setdefault("textures", []).append({"source": len(g.doc["images"]) - 1})
        return len(g.doc["textures"]) - 1

    # a 3 x 3 patch bent into a cylinder's quarter, smooth normals, uvs with the right half mirrored
    a, y = np.meshgrid(np.linspace(0.0, math.pi / 2, 3), np.float32([0.0, 0.5, 1.0]))
    pos = np.stack([np.cos(a), y, np.sin(a)], -1).reshape(-1, 3).astype("<f4")
    nrm = np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], -1).reshape(-1, 3).astype("<f4")
    u = np.array([0.0, 1.0, 0.0])[np.tile(np.arange(3), 3)]
    uv = np.stack([u, y.reshape(-1)], -1).astype("<f4")
    uv1 = np.rint(np.stack([np.tile([0, 0.5, 1.0], 3), y.reshape(-1)], -1) * 65535).astype("<u2")
    idx = np.array([[0, 3, 1], [1, 3, 4], [1, 4, 2], [2, 4, 5], [3, 6, 4], [4, 6, 7], [4, 7, 5], [5, 7, 8]], "<u1")
    tan = np.rint(np.tile([0.0, 1.0, 0.0, -1.0], (9, 1)) * 32767).astype("<i2")
    acc = {"POSITION": g.accessor(pos, 5126, "VEC3", min=pos.min(0).tolist(), max=pos.max(0).tolist()),
           "NORMAL": g.accessor(nrm, 5126, "VEC3"), "TEXCOORD_0": g.accessor(uv, 5126, "VEC2"),
           "TEXCOORD_1": g.accessor(uv1, 5123, "VEC2", normalized=True)}
    tangents = g.accessor(tan, 5122, "VEC4", normalized=True)
    first, second = g.accessor(idx[:4].reshape(-1), 5121, "SCALAR"), g.accessor(idx[4:].reshape(-1), 5121, "SCALAR")
    bumps = np.full((2, 2, 4), 255, np.uint8)
    bumps[..., :3] = [[[200, 128, 220], [128, 200, 220]], [[56, 128, 220], [128, 56, 220]]]
    occ = np.full((2, 2, 4), 255, np.uint8)
    occ[0, 0, :3] = 40
    g.doc["materials"] = [
        {"normalTexture": {"index": png(bumps), "scale": 0.8},
         "occlusionTexture": {"index": png(occ), "texCoord": 1, "strength": 0.5}},
        {"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.4, 0.2, 1.0]}, "normalTexture": {"index": 0},
         "extensions": {"KHR_materials_unlit": {}}}]
    g.doc["meshes"] = [{"name": "patch", "primitives": [
        {"attributes": acc, "indices": first, "material": 0},
        {"attributes": {**acc, "TANGENT": tangents}, "indices": second, "material": 1}]}]
    _scene(g, [{"name": "patch", "mesh": 0}])
    g.doc["extensionsUsed"] = ["KHR_materials_unlit", "KHR_mesh_quantization"]
    g.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    g.write(out / "normal_mapped.glb")


SEEDS = ("cube.glb", "tree.glb", "ortho.glb", "split.gltf", "embedded.gltf", "layouts.gltf", "meshopt.glb",
         "draco.glb", "instanced.glb", "textured.glb", "normal_mapped.glb")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else _HERE
    out.mkdir(parents=True, exist_ok=True)
    for write in (write_cube, write_tree, write_ortho, write_split, write_embedded, write_layouts, write_meshopt,
                  write_draco, write_instanced, write_textured, write_normal_mapped):
        write(out)
    for name in SEEDS + ("split.bin",):
        print(f"{out / name}  {(out / name).stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
