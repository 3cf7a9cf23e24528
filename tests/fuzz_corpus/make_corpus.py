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
                     ``byteOffset``, a triangle strip, a fan and a non-indexed primitive.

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
if (_ROOT / "ssao" / "gltf_writer.py").is_file():  # run from a checkout
    sys.path.insert(0, str(_ROOT))

from ssao.gltf_writer import (  # noqa: E402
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


SEEDS = ("cube.glb", "tree.glb", "ortho.glb", "split.gltf", "embedded.gltf", "layouts.gltf")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else _HERE
    out.mkdir(parents=True, exist_ok=True)
    for write in (write_cube, write_tree, write_ortho, write_split, write_embedded, write_layouts):
        write(out)
    for name in SEEDS + ("split.bin",):
        print(f"{out / name}  {(out / name).stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
