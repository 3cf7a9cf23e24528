"""The glTF writer and the bundled procedural scenes (no GL needed)."""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ssao.scene.gltf_writer import (Mesh, Node, OrthographicCamera, PerspectiveCamera, Primitive,
                              look_at, write_gltf)

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
NAMES = ["nave", "room", "spheres", "thin"]


# --- helpers (independent of the writer) ---------------------------------------------

def read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A and jlen % 4 == 0
    doc = json.loads(data[20:20 + jlen])
    binary = b""
    if 20 + jlen < len(data):
        blen, btype = struct.unpack_from("<II", data, 20 + jlen)
        assert btype == 0x004E4942 and blen % 4 == 0
        binary = data[28 + jlen:28 + jlen + blen]
    return doc, binary


def quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def trs(t=(0, 0, 0), q=(0, 0, 0, 1), s=(1, 1, 1)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(q) @ np.diag(s)
    m[:3, 3] = t
    return m


def node_local(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=float).reshape(4, 4).T  # column-major
    return trs(node.get("translation", (0, 0, 0)), node.get("rotation", (0, 0, 0, 1)),
               node.get("scale", (1, 1, 1)))


def world_matrices(doc: dict) -> dict[int, np.ndarray]:
    out = {}

    def walk(i, parent):
        out[i] = parent @ node_local(doc["nodes"][i])
        for c in doc["nodes"][i].get("children", []):
            walk(c, out[i])

    for r in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        walk(r, np.eye(4))
    return out


def accessor_array(doc: dict, binary: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3}[acc["type"]]
    start = view["byteOffset"] + acc.get("byteOffset", 0)
    arr = np.frombuffer(binary, dtype=dtype, count=acc["count"] * width, offset=start)
    return arr.reshape(acc["count"], width) if width > 1 else arr


def tetra(offset=(0.0, 0.0, 0.0)):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32) + offset
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return v, f


def camera_pose(doc: dict):
    cams = [i for i, n in enumerate(doc["nodes"]) if "camera" in n]
    assert len(cams) == 1
    m = world_matrices(doc)[cams[0]]
    return m, doc["cameras"][doc["nodes"][cams[0]]["camera"]]


# --- bundled scenes ------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_bundled_scene_loads(name):
    path = SCENES_DIR / f"{name}.glb"
    assert path.stat().st_size < 2 * 1024 * 1024
    scene = trimesh.load(path, force="scene")
    assert len(scene.geometry) >= 2 and len(scene.graph.nodes_geometry) >= 3
    doc, _ = read_glb(path)
    m, cam = camera_pose(doc)
    assert cam["type"] == "perspective" and 0.5 < cam["perspective"]["yfov"] < 1.6
    # the camera looks at the scene (its centre is inside the view cone) and is rigid
    to_centre = scene.bounds.mean(axis=0) - m[:3, 3]
    forward = m[:3, :3] @ [0.0, 0.0, -1.0]
    assert forward @ to_centre > math.cos(cam["perspective"]["yfov"]) * np.linalg.norm(to_centre)
    assert np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-6)
    assert m[1, 1] > 0.8  # +Y stays roughly up


@pytest.mark.parametrize("name", NAMES)
def test_bundled_geometry_is_closed_and_outward(name):
    scene = trimesh.load(SCENES_DIR / f"{name}.glb", force="scene")
    for gname, geom in scene.geometry.items():
        merged = trimesh.Trimesh(geom.vertices, geom.faces, process=True)  # ignore normals
        for part in merged.split(only_watertight=False):
            assert part.is_watertight, gname
            assert part.is_winding_consistent, gname
            assert part.volume > 0, gname


def test_bundled_files_exercise_the_format():
    index_types, two_prims, matrix, rot, scale = set(), False, False, False, False
    for name in NAMES:
        doc, binary = read_glb(SCENES_DIR / f"{name}.glb")
        assert doc["asset"]["version"] == "2.0"
        for view in doc["bufferViews"]:
            assert view["byteOffset"] % 4 == 0 and view["target"] in (34962, 34963)
        for mesh in doc["meshes"]:
            two_prims |= len(mesh["primitives"]) >= 2
            for prim in mesh["primitives"]:
                pos_acc = doc["accessors"][prim["attributes"]["POSITION"]]
                pos = accessor_array(doc, binary, prim["attributes"]["POSITION"])
                assert pos_acc["min"] == [float(x) for x in pos.min(axis=0)]
                assert pos_acc["max"] == [float(x) for x in pos.max(axis=0)]
                assert doc["bufferViews"][pos_acc["bufferView"]]["target"] == 34962
                idx_acc = doc["accessors"][prim["indices"]]
                assert doc["bufferViews"][idx_acc["bufferView"]]["target"] == 34963
                index_types.add(idx_acc["componentType"])
                idx = accessor_array(doc, binary, prim["indices"])
                assert idx.max() < len(pos) and len(idx) % 3 == 0
        for node in doc["nodes"]:
            matrix |= "matrix" in node
            rot |= "rotation" in node and "mesh" in node
            scale |= "scale" in node
    assert index_types == {5121, 5123, 5125}
    assert two_prims and matrix and rot and scale


def test_make_scenes_reproduces_bundled_files(tmp_path):
    subprocess.run([sys.executable, str(SCENES_DIR / "make_scenes.py"), str(tmp_path)],
                   check=True, capture_output=True, timeout=60)
    for name in NAMES:
        assert (tmp_path / f"{name}.glb").read_bytes() == (SCENES_DIR / f"{name}.glb").read_bytes(), name


def _segment_hits(origin, end, tris, eps=1e-7) -> np.ndarray:
    """Parameters t in (0, 1) where the segment origin->end crosses triangles (M,3,3)."""
    d = end - origin
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tris[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    qv = np.cross(s, e1)
    v = (qv @ d) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)
    return t[hit]


def test_room_reference_points_are_visible():
    sys.path.insert(0, str(SCENES_DIR))
    try:
        import make_scenes
    finally:
        sys.path.remove(str(SCENES_DIR))
    doc, _ = read_glb(SCENES_DIR / "room.glb")
    assert doc["scenes"][0]["extras"] == {"corner": list(make_scenes.ROOM_CORNER),
                                          "open_floor": list(make_scenes.ROOM_OPEN_FLOOR)}
    m, cam = camera_pose(doc)
    eye = m[:3, 3]
    tan = math.tan(cam["perspective"]["yfov"] / 2)
    scene = trimesh.load(SCENES_DIR / "room.glb", force="scene")
    tris = np.vstack([trimesh.transform_points(scene.geometry[g].vertices, scene.graph[n][0])
                      [scene.geometry[g].faces] for n in scene.graph.nodes_geometry
                      for g in [scene.graph[n][1]]])
    for point in (make_scenes.ROOM_CORNER, make_scenes.ROOM_OPEN_FLOOR):
        local = np.linalg.inv(m) @ np.r_[point, 1.0]
        assert local[2] < 0  # in front of the camera
        ndc = local[:2] / (-local[2] * tan)
        assert abs(ndc[1]) < 0.8 and abs(ndc[0]) < 0.8, (point, ndc)  # inside for aspect >= 1
        t = _segment_hits(eye, np.asarray(point, float), tris)
        assert not np.any(t < 0.999), f"{point} is hidden from the camera"


# --- the writer ----------------------------------------------------------------------

def test_round_trip_node_transforms(tmp_path):
    v, f = tetra()
    mesh = Mesh("tet", v, f)
    q_parent = (0.0, math.sin(math.radians(30)), 0.0, math.cos(math.radians(30)))  # 60 deg about Y
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    q_child = (*(axis * math.sin(math.radians(20))), math.cos(math.radians(20)))
    matrix = np.array([[0, -2, 0, 5], [1, 0, 0, 0], [0, 0, 3, -1], [0, 0, 0, 1]], dtype=float)
    child = Node("child", mesh=mesh, translation=(0.5, 0, 0), rotation=q_child, scale=(1, 2, 0.5))
    parent = Node("parent", children=[child], translation=(1, 2, 3), rotation=q_parent,
                  scale=(2, 2, 2))
    mnode = Node("mnode", mesh=mesh, matrix=matrix)
    path = tmp_path / "t.glb"
    write_gltf(path, [parent, mnode])

    doc, _ = read_glb(path)
    assert doc["nodes"][2]["matrix"] == [float(x) for x in matrix.T.reshape(-1)]
    assert len(doc["meshes"]) == 1  # shared mesh written once

    expected = {
        "child": trs((1, 2, 3), q_parent, (2, 2, 2)) @ trs((0.5, 0, 0), q_child, (1, 2, 0.5)),
        "mnode": matrix,
    }
    scene = trimesh.load(path, force="scene", process=False)
    for name, mat in expected.items():
        transform, gname = scene.graph[name]
        got = trimesh.transform_points(scene.geometry[gname].vertices, transform)
        want = (mat @ np.c_[v, np.ones(len(v))].T).T[:, :3]
        np.testing.assert_allclose(got, want, atol=1e-5)
    np.testing.assert_allclose(expected["mnode"] @ [1, 0, 0, 1], [5, 1, -1, 1])


def test_index_types_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    meshes, faces = [], {}
    for kind, n in (("u8", 40), ("u16", 300), ("u32", 70000)):
        v = rng.random((n, 3), dtype=np.float32)
        f = rng.integers(0, n, size=(50, 3))
        f[0] = (0, 1, n - 1)
        faces[kind] = f
        meshes.append(Node(kind, mesh=Mesh(kind, v, f, index_type=kind if kind != "u16" else None)))
    path = tmp_path / "idx.glb"
    write_gltf(path, meshes)
    doc, binary = read_glb(path)
    types = {m["name"]: doc["accessors"][m["primitives"][0]["indices"]]["componentType"]
             for m in doc["meshes"]}
    assert types == {"u8": 5121, "u16": 5123, "u32": 5125}
    scene = trimesh.load(path, force="scene", process=False)
    for kind, f in faces.items():
        gname = scene.graph[kind][1]
        np.testing.assert_array_equal(scene.geometry[gname].faces, f)


def test_index_type_auto_and_limits():
    v, f = tetra()
    assert Primitive(np.zeros((255, 3)), f).index_type == "u8"
    assert Primitive(np.zeros((256, 3)), f).index_type == "u16"
    assert Primitive(np.zeros((65535, 3)), f).index_type == "u16"
    assert Primitive(np.zeros((65536, 3)), f).index_type == "u32"  # 65535 is reserved
    with pytest.raises(ValueError):
        Primitive(np.zeros((300, 3)), [[0, 1, 299]], index_type="u8")
    with pytest.raises(ValueError):
        Primitive(v, [[0, 1, 4]])
    with pytest.raises(ValueError):
        Node("n", translation=(0, 0, 0), matrix=np.eye(4))


def test_gltf_plus_bin_variant_and_two_primitives(tmp_path):
    v1, f1 = tetra()
    v2, f2 = tetra((3.0, 0.0, 0.0))
    mesh = Mesh("two", primitives=[Primitive(v1, f1, color=(1, 0, 0)),
                                   Primitive(v2, f2, normals=np.tile((0, 1, 0), (4, 1)),
                                             color=(0, 0, 1, 1))])
    cam = Node("cam", camera=OrthographicCamera(2, 1, 0.1, 10), translation=(0, 0, 5))
    path = tmp_path / "scene.gltf"
    write_gltf(path, [Node("n", mesh=mesh), cam])
    doc = json.loads(path.read_text())
    assert doc["buffers"][0]["uri"] == "scene.bin"
    assert (tmp_path / "scene.bin").stat().st_size == doc["buffers"][0]["byteLength"]
    assert len(doc["materials"]) == 2 and doc["cameras"][0]["type"] == "orthographic"
    scene = trimesh.load(path, force="scene", process=False)
    verts = sorted((tuple(np.round(g.vertices.min(axis=0), 6)) for g in scene.geometry.values()))
    assert verts == [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0)]
    assert sum(len(g.faces) for g in scene.geometry.values()) == 8


def test_output_is_deterministic(tmp_path):
    def build():
        v, f = tetra()
        cam = PerspectiveCamera(yfov=1.0, znear=0.1, zfar=50.0, aspect_ratio=1.5)
        return [Node("a", mesh=Mesh("m", v, f, color=(0.5, 0.5, 0.5)), scale=(1, 2, 3)),
                Node("c", camera=cam, translation=(0, 1, 4), rotation=look_at((0, 1, 4), (0, 0, 0)))]
    write_gltf(tmp_path / "a.glb", build())
    write_gltf(tmp_path / "b.glb", build())
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()


@pytest.mark.parametrize("eye,target", [((0, 1, 4), (0, 0, 0)), ((3, 2, -1), (-2, 0.5, 4)),
                                        ((0, 0, 0), (0, 0, 5)), ((1, 1, 1), (1.001, -5, 1))])
def test_look_at_points_minus_z_at_target(eye, target):
    r = quat_to_matrix(look_at(eye, target))
    forward = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    np.testing.assert_allclose(r @ [0, 0, -1], forward, atol=1e-9)
    assert (r @ [1, 0, 0])[1] == pytest.approx(0, abs=1e-9)  # no roll
    assert (r @ [0, 1, 0])[1] > 0


# --- reading glTF without trimesh ------------------------------------------------------

GLTF_FILES = sorted(SCENES_DIR.glob("*.glb")) + sorted(
    p for p in (Path(__file__).resolve().parent / "fuzz_corpus").glob("*.gl*"))


@pytest.mark.parametrize("path", GLTF_FILES, ids=lambda p: p.name)
def test_gltf_reader_gives_the_scene_trimesh_gives(path):
    from conftest import assert_gltf_reads_as_trimesh_reads_it
    from ssao.scene.scene import load_scene

    assert_gltf_reads_as_trimesh_reads_it(path, load_scene(path).meshes)


def test_loading_a_gltf_scene_imports_no_trimesh():
    code = ("import sys; from ssao.scene.scene import load_scene; load_scene('nave'); "
            "print(sorted(m for m in ('trimesh', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_quaternion_matrix_is_trimeshs_to_the_bit():
    from trimesh import transformations as tf

    from ssao.scene.gltf.nodes import quaternion_matrix as _quaternion_matrix

    rng = np.random.default_rng(5)
    qs = [rng.normal(size=4) * 10.0 ** rng.uniform(-8, 8) for _ in range(2000)]
    qs += [np.zeros(4), np.array([1.0, 0, 0, 0]), np.array([0.5, 0.5, 0.5, 0.5]), np.array([1e-9, 0, 0, 0]),
           np.array([np.nan, 0, 0, 1.0]), np.array([np.inf, 0, 0, 1.0]), np.array([1e300, 1e300, 0, 0])]
    with np.errstate(all="ignore"):
        for q in qs:
            assert _quaternion_matrix(q).tobytes() == tf.quaternion_matrix(q).tobytes(), q
