"""glTF accessors as tools write them: every component type for POSITION (KHR_mesh_quantization),
normalized or not, dequantized through the node transform; byte strides; sparse accessors;
accessors without a bufferView; non-indexed primitives, strips and fans."""
from __future__ import annotations

import numpy as np
import pytest

from gltf_doc import Doc
from ssao.errors import UserError
from ssao.scene.gltf.accessors import dequantize
from ssao.scene.scene import load_scene

TRI = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint16)
# a unit square in the plane z = 0.25
SQUARE = np.array([[0, 0, 0.25], [1, 0, 0.25], [1, 1, 0.25], [0, 1, 0.25]], dtype=np.float64)


def _positions(scene) -> np.ndarray:
    return np.concatenate([p for _, p, _ in scene.meshes])


def test_dequantize_follows_the_spec():
    """glTF 2.0 3.11: f = max(c / 127, -1) for signed bytes, c / 255 for unsigned ..."""
    assert dequantize(np.array([[-128, -127, 0, 127]], np.int8), True).tolist() == [[-1.0, -1.0, 0.0, 1.0]]
    assert dequantize(np.array([[0, 255]], np.uint8), True).tolist() == [[0.0, 1.0]]
    assert dequantize(np.array([[-32768, 32767]], np.int16), True).tolist() == [[-1.0, 1.0]]
    np.testing.assert_allclose(dequantize(np.array([[1, 65535]], np.uint16), True), [[1 / 65535, 1.0]])
    assert dequantize(np.array([[-5, 7]], np.int16), False).tolist() == [[-5.0, 7.0]]


@pytest.mark.parametrize("dtype,normalized", [("i1", False), ("i1", True), ("u1", False), ("u1", True),
                                              ("i2", False), ("i2", True), ("u2", False), ("u2", True),
                                              ("f4", False)])
def test_quantized_positions_dequantize_through_the_node(tmp_path, dtype, normalized):
    """gltfpack's layout: integer positions and a node scale/offset that maps them back."""
    dt = np.dtype(dtype)
    steps = 100.0 if dt.kind != "f" else 1.0  # stored units per world unit (fits every type)
    q = (SQUARE * steps if dt.kind == "f" else np.round(SQUARE * steps)).astype(dt)
    top = float(np.iinfo(dt).max) if normalized else 1.0  # a normalized value is q / top
    doc = Doc()
    pa = doc.accessor(q, normalized=normalized)
    ia = doc.accessor(TRI.reshape(-1))
    doc.mesh([{"attributes": {"POSITION": pa}, "indices": ia}])
    doc.node(mesh=0, translation=[10.0, 0.0, 0.0], scale=[2.0 * top / steps] * 3)
    doc.use("KHR_mesh_quantization", required=dt.kind != "f")
    pos = _positions(load_scene(doc.write(tmp_path / "q.glb")))
    np.testing.assert_allclose(pos, SQUARE * 2.0 + [10.0, 0.0, 0.0], rtol=0, atol=1e-5)


def test_byte_strides_and_offsets(tmp_path):
    doc = Doc()
    pa = doc.accessor(SQUARE.astype("f4"), stride=20)
    ia = doc.accessor(TRI.reshape(-1))
    doc.mesh([{"attributes": {"POSITION": pa}, "indices": ia}])
    doc.node(mesh=0)
    np.testing.assert_array_equal(_positions(load_scene(doc.write(tmp_path / "s.glb"))), SQUARE.astype("f4"))


def test_sparse_accessor_over_a_base_and_over_zeros(tmp_path):
    base = SQUARE.astype("f4")
    doc = Doc()
    pa = doc.accessor(base)
    moved = np.array([[1, 0, 3.0], [1, 1, 3.0], [0, 1, 3.0]], dtype="f4")
    sparse = {"count": 3, "indices": {"bufferView": doc.view(np.array([1, 2, 3], "u2").tobytes()), "componentType": 5123},
              "values": {"bufferView": doc.view(moved.tobytes())}}
    doc.json["accessors"][pa]["sparse"] = sparse
    # the same edit of an accessor without a bufferView: zeros elsewhere
    doc.json["accessors"].append({"componentType": 5126, "count": 4, "type": "VEC3", "sparse": sparse})
    ia = doc.accessor(TRI.reshape(-1))
    doc.mesh([{"attributes": {"POSITION": pa}, "indices": ia}], "sparse")
    doc.mesh([{"attributes": {"POSITION": len(doc.json["accessors"]) - 2}, "indices": ia}], "zeros")
    doc.node(mesh=0)
    doc.node(mesh=1)
    scene = load_scene(doc.write(tmp_path / "sp.glb"))
    got = {n: p for n, p, _ in scene.meshes}
    want = base.copy()
    want[[1, 2, 3]] = moved
    np.testing.assert_array_equal(got["sparse"], want)
    zeros = np.zeros((4, 3), "f4")
    zeros[[1, 2, 3]] = moved
    np.testing.assert_array_equal(got["zeros"], zeros)


def test_sparse_indices_must_increase(tmp_path):
    doc = Doc()
    pa = doc.accessor(SQUARE.astype("f4"))
    doc.json["accessors"][pa]["sparse"] = {
        "count": 2, "indices": {"bufferView": doc.view(np.array([3, 1], "u2").tobytes()), "componentType": 5123},
        "values": {"bufferView": doc.view(np.zeros((2, 3), "f4").tobytes())}}
    doc.mesh([{"attributes": {"POSITION": pa}, "indices": doc.accessor(TRI.reshape(-1))}])
    doc.node(mesh=0)
    with pytest.raises(UserError, match="sparse indices must increase strictly"):
        load_scene(doc.write(tmp_path / "bad.glb"))


def test_non_indexed_strips_and_fans(tmp_path):
    """glTF 2.0 3.7.2.1: the same quad as a list, a strip and a fan, indexed or not."""
    doc = Doc()
    quad = SQUARE.astype("f4")
    lst = doc.accessor(quad[[0, 1, 2, 0, 2, 3]])
    strip = doc.accessor(quad[[0, 1, 3, 2]])
    fan = doc.accessor(quad)
    doc.mesh([{"attributes": {"POSITION": lst}}], "list")
    doc.mesh([{"attributes": {"POSITION": strip}, "mode": 5}], "strip")
    doc.mesh([{"attributes": {"POSITION": fan}, "mode": 6}], "fan")
    doc.mesh([{"attributes": {"POSITION": fan}, "mode": 6, "indices": doc.accessor(np.array([0, 1, 2, 3], "u1"))}],
             "fan_indexed")
    for m in range(4):
        doc.node(mesh=m)
    scene = load_scene(doc.write(tmp_path / "modes.gltf"))
    for name, pos, idx in scene.meshes:
        tri = pos[idx].astype(np.float64)
        area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum() / 2
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2]
        assert len(idx) == 2 and area == pytest.approx(1.0) and np.all(normals > 0), name


def test_quantized_normal_and_texcoord_formats_are_checked(tmp_path):
    doc = Doc()
    pa = doc.accessor(SQUARE.astype("f4"))
    bad = doc.accessor(np.zeros((4, 2), "u4"))
    doc.mesh([{"attributes": {"POSITION": pa, "TEXCOORD_0": bad}, "indices": doc.accessor(TRI.reshape(-1))}])
    doc.node(mesh=0)
    with pytest.raises(UserError, match=r"TEXCOORD_0\) must be VEC2 float \(5126\)"):
        load_scene(doc.write(tmp_path / "t.glb"))
