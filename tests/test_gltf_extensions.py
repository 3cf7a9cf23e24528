"""glTF extensions: EXT_meshopt_compression (meshoptimizer), KHR_draco_mesh_compression (DracoPy),
EXT_mesh_gpu_instancing, the scene index, unknown extensions; a missing decoder or a decoded
size over the limits is a one-line error before anything is allocated."""
from __future__ import annotations

import json
import math
import sys
import tracemalloc

import numpy as np
import pytest

from conftest import assert_gltf_reads_as_trimesh_reads_it, run_cli
from gltf_doc import Doc
from ssao.errors import UserError
from ssao.scene.scene import load_scene

BOX = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], np.float32)
BOX_F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [3, 6, 2], [3, 7, 6],
                  [0, 4, 7], [0, 7, 3], [1, 2, 6], [1, 6, 5]], np.uint32)


def box_doc(**node) -> Doc:
    doc = Doc()
    doc.mesh([{"attributes": {"POSITION": doc.accessor(BOX)}, "indices": doc.accessor(BOX_F.reshape(-1).astype("u2"))}],
             "box")
    doc.node(mesh=0, **node)
    return doc


def peak_while(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


# --- EXT_meshopt_compression -------------------------------------------------------------------

def meshopt_doc(fallback_data: bool = False, count: int | None = None, **ext) -> Doc:
    """The box with positions (ATTRIBUTES) and indices (TRIANGLES) compressed by meshoptimizer's
    encoder into buffer 0; the views point into buffer 1, a fallback placeholder, or (with
    `fallback_data`) a real buffer holding the uncompressed data."""
    import base64

    import meshoptimizer

    doc = Doc()
    views = doc.json["bufferViews"]
    enc_v = doc.view(bytes(meshoptimizer.encode_vertex_buffer(BOX, len(BOX), 12)))
    enc_i = doc.view(bytes(meshoptimizer.encode_index_buffer(BOX_F.reshape(-1), BOX_F.size, 4)))
    raw = BOX.tobytes() + BOX_F.astype("<u4").tobytes()
    for k, (src, n, stride, mode, length, off) in enumerate(((enc_v, len(BOX), 12, "ATTRIBUTES", 96, 0),
                                                             (enc_i, BOX_F.size, 4, "TRIANGLES", 144, 96))):
        e = {"buffer": 0, "byteOffset": views[src]["byteOffset"], "byteLength": views[src]["byteLength"],
             "byteStride": stride, "count": count if (count and k == 0) else n, "mode": mode, **ext}
        v = {"buffer": 1, "byteOffset": off, "byteLength": length, "extensions": {"EXT_meshopt_compression": e}}
        if mode == "ATTRIBUTES":
            v["byteStride"] = 12
        views.append(v)
    n = len(views)
    doc.json["accessors"] += [{"bufferView": n - 2, "componentType": 5126, "count": 8, "type": "VEC3"},
                              {"bufferView": n - 1, "componentType": 5125, "count": 36, "type": "SCALAR"}]
    doc.mesh([{"attributes": {"POSITION": 0}, "indices": 1}], "box")
    doc.node(mesh=0)
    doc.use("EXT_meshopt_compression", required=not fallback_data)
    fb = {"byteLength": len(raw), "extensions": {"EXT_meshopt_compression": {"fallback": True}}}
    if fallback_data:
        fb = {"byteLength": len(raw), "uri": "data:application/octet-stream;base64," + base64.b64encode(raw).decode()}
    doc.extra_buffers = [fb]
    return doc


def rotated(tri) -> list:
    """Triangles with their smallest index first, winding kept."""
    return [tuple(np.roll(t, -int(np.argmin(t)))) for t in np.asarray(tri).tolist()]


def test_meshopt_views_decode(tmp_path):
    path = meshopt_doc().write(tmp_path / "mo.glb")
    scene = load_scene(path)
    (_, pos, idx), = scene.meshes
    np.testing.assert_array_equal(pos, BOX)
    assert rotated(idx) == rotated(BOX_F)  # the index codec may rotate a triangle's vertices
    assert_gltf_reads_as_trimesh_reads_it(path, scene.meshes)


def test_meshopt_missing_decoder(tmp_path, monkeypatch):
    path = meshopt_doc().write(tmp_path / "mo.glb")
    ok = meshopt_doc(fallback_data=True).write(tmp_path / "fb.glb")
    monkeypatch.setitem(sys.modules, "meshoptimizer", None)
    with pytest.raises(UserError, match=r"EXT_meshopt_compression needs the Python package meshoptimizer, which "
                                        r"is not installed: pip install 'ssao\[compression\]'"):
        load_scene(path)
    # optional use, with an uncompressed copy: read that instead
    (_, pos, idx), = load_scene(ok).meshes
    np.testing.assert_array_equal(pos, BOX)


def test_meshopt_claiming_a_billion_vertices_is_refused_before_allocating(tmp_path):
    path = meshopt_doc(count=10**9).write(tmp_path / "huge.glb")
    msg = []
    peak = peak_while(lambda: msg.append(pytest.raises(UserError, load_scene, path).value))
    assert "would decode to 11.2 GiB (1,000,000,000 x 12 bytes)" in str(msg[0]) and peak < 20 << 20


@pytest.mark.parametrize("ext,fragment", [
    ({"filter": "QUATERNION"}, "the QUATERNION filter needs byteStride 8, got 12"),
    ({"filter": "SPIRAL"}, "filter 'SPIRAL' is not one of"),
    ({"mode": "LINES"}, "mode 'LINES' is not one of"),
    ({"byteLength": 10**6}, "spans bytes"),
])
def test_meshopt_parameters_are_checked(tmp_path, ext, fragment):
    path = meshopt_doc(**ext).write(tmp_path / "bad.glb")
    with pytest.raises(UserError, match=fragment):
        load_scene(path)


def test_meshopt_corrupt_stream_is_a_user_error(tmp_path):
    doc = meshopt_doc()
    doc.blob[0:16] = b"\xff" * 16  # the vertex stream's header
    with pytest.raises(UserError, match="the compressed data does not decode"):
        load_scene(doc.write(tmp_path / "corrupt.glb"))


# --- KHR_draco_mesh_compression ----------------------------------------------------------------

def draco_doc(blob: bytes, n_points: int, n_indices: int) -> Doc:
    doc = Doc()
    v = doc.view(blob)
    doc.json["accessors"] += [{"componentType": 5126, "count": n_points, "type": "VEC3"},
                              {"componentType": 5125, "count": n_indices, "type": "SCALAR"}]
    doc.mesh([{"attributes": {"POSITION": 0}, "indices": 1, "extensions": {
        "KHR_draco_mesh_compression": {"bufferView": v, "attributes": {"POSITION": 0}}}}], "box")
    doc.node(mesh=0)
    doc.use("KHR_draco_mesh_compression", required=True)
    return doc


def test_draco_primitive_decodes(tmp_path):
    import DracoPy

    blob = DracoPy.encode(BOX, BOX_F, quantization_bits=16, preserve_order=True)
    scene = load_scene(draco_doc(blob, 8, 36).write(tmp_path / "d.glb"))
    (_, pos, idx), = scene.meshes
    # Draco's 16-bit quantization of the unit box: within 1/65535 of a unit
    np.testing.assert_allclose(pos[idx], BOX[BOX_F], atol=2e-5)


def test_draco_missing_decoder(tmp_path, monkeypatch):
    import DracoPy

    blob = DracoPy.encode(BOX, BOX_F, preserve_order=True)
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    with pytest.raises(UserError, match=r"KHR_draco_mesh_compression needs the Python package DracoPy, which is "
                                        r"not installed: pip install 'ssao\[compression\]'"):
        load_scene(draco_doc(blob, 8, 36).write(tmp_path / "d.glb"))


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        out.append((n & 0x7F) | (0x80 if n > 0x7F else 0))
        n >>= 7
        if not n:
            return bytes(out)


def test_draco_header_claiming_a_billion_vertices_is_refused_before_decoding(tmp_path):
    # Draco 2.2, triangle mesh, edgebreaker: traversal type, then vertices and faces
    blob = b"DRACO\x02\x02\x01\x01\x00\x00" + b"\x00" + _varint(10**9) + _varint(10**9) + b"\x00" * 16
    path = draco_doc(blob, 8, 36).write(tmp_path / "huge.glb")
    err = []
    peak = peak_while(lambda: err.append(pytest.raises(UserError, load_scene, path).value))
    assert "the Draco data holds 1,000,000,000 triangles, the indices accessor 36" in str(err[0])
    assert peak < 20 << 20
    # without an indices accessor, the vertices are held against POSITION's count
    doc = draco_doc(blob, 8, 36)
    del doc.json["meshes"][0]["primitives"][0]["indices"]
    with pytest.raises(UserError, match="claims 1,000,000,000 triangles and 1,000,000,000 vertices"):
        load_scene(doc.write(tmp_path / "huge2.glb"))


def test_draco_header_with_metadata_is_parsed():
    """A metadata block (one attribute's and the geometry's, with a sub-metadata) is skipped."""
    from pathlib import Path

    from ssao.scene.gltf.ext.draco import header_counts
    from ssao.scene.gltf.validation import Checker

    def meta(entries, subs=()):
        out = _varint(len(entries))
        for k, v in entries:
            out += bytes([len(k)]) + k + _varint(len(v)) + v
        out += _varint(len(subs))
        for name, body in subs:
            out += bytes([len(name)]) + name + body
        return out

    geometry = meta([(b"name", b"box")], [(b"sub", meta([(b"k", b"vv")]))])
    block = _varint(1) + _varint(0) + meta([(b"a", b"1")]) + geometry
    blob = b"DRACO\x02\x02\x01\x00\x00\x80" + block + _varint(12) + _varint(8)
    assert header_counts(Checker(Path("x.glb")), blob, "x") == (12, 8)


# --- EXT_mesh_gpu_instancing -----------------------------------------------------------------

def test_gpu_instances_are_placed_by_translation_rotation_scale(tmp_path):
    doc = box_doc()
    t = np.array([[0, 0, 0], [5, 0, 0], [0, 5, 0]], np.float32)
    q = np.array([[0, 0, 0, 1], [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)], [0, 0, 0, 1]])
    q16 = np.round(q * 32767).astype(np.int16)  # KHR_mesh_quantization: normalized shorts
    s = np.array([[1, 1, 1], [1, 1, 1], [2, 2, 2]], np.float32)
    attrs = {"TRANSLATION": doc.accessor(t), "ROTATION": doc.accessor(q16, normalized=True), "SCALE": doc.accessor(s)}
    doc.json["nodes"][0].update(translation=[0.0, 0.0, -3.0],
                                extensions={"EXT_mesh_gpu_instancing": {"attributes": attrs}})
    doc.use("EXT_mesh_gpu_instancing", "KHR_mesh_quantization", required=True)
    path = doc.write(tmp_path / "inst.glb")
    scene = load_scene(path)
    got = [p for _, p, _ in scene.meshes]
    assert len(got) == 3
    np.testing.assert_allclose(got[0], BOX + [0, 0, -3], atol=1e-6)
    turned = BOX @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], np.float32).T  # 90 degrees about z
    np.testing.assert_allclose(got[1], turned + [5, 0, -3], atol=1e-4)
    np.testing.assert_allclose(got[2], BOX * 2 + [0, 5, -3], atol=1e-6)
    assert_gltf_reads_as_trimesh_reads_it(path, scene.meshes)


def test_instance_counts_meet_the_limits(tmp_path, monkeypatch):
    from ssao.scene.gltf import limits

    doc = box_doc()
    attrs = {"TRANSLATION": doc.accessor(np.zeros((50, 3), np.float32))}
    doc.json["nodes"][0]["extensions"] = {"EXT_mesh_gpu_instancing": {"attributes": attrs}}
    path = doc.write(tmp_path / "many.glb")
    monkeypatch.setattr(limits, "MAX_TRIANGLES", 500)
    with pytest.raises(UserError, match="would have 400 vertices and 600 triangles"):
        load_scene(path)
    monkeypatch.setattr(limits, "MAX_INSTANCES", 10)
    with pytest.raises(UserError, match="has 50 instances, over the 10 limit"):
        load_scene(path)


# --- scenes and extensions ---------------------------------------------------------------------

def two_scene_doc() -> Doc:
    doc = box_doc()
    doc.node(root=False, mesh=0, translation=[10.0, 0.0, 0.0])
    doc.json["scenes"].append({"nodes": [1]})
    doc.json["scene"] = 1
    return doc


def test_scene_index_picks_a_scene(tmp_path):
    path = two_scene_doc().write(tmp_path / "two.glb")
    assert load_scene(path).bounds[0, 0] == 10.0  # the file's default scene: 1
    assert load_scene(path, 0).bounds[0, 0] == 0.0
    with pytest.raises(UserError, match="scene index 2 is out of range: the file has 2 scenes"):
        load_scene(path, 2)
    r = run_cli("render", path, "--scene-index", "5", "--size", "32x24", "-o", tmp_path / "o.png")
    assert r.returncode == 2 and r.stderr.startswith("error: two.glb: scene index 5 is out of range")
    r = run_cli("render", path, "--scene-index", "0", "--size", "32x24", "-o", tmp_path / "o.png")
    assert r.returncode == 0, r.stderr


def test_unknown_extensions(tmp_path):
    doc = box_doc()
    doc.use("EXT_future_geometry")
    ok = doc.write(tmp_path / "optional.glb")
    assert load_scene(ok).triangle_count == 12
    doc.use("EXT_future_geometry", required=True)
    bad = doc.write(tmp_path / "required.glb")
    with pytest.raises(UserError, match="requires the extension 'EXT_future_geometry', which ssao does not support"):
        load_scene(bad)
    r = run_cli("info", ok, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["extensions"] == [{"name": "EXT_future_geometry", "required": False, "ssao": "unknown, ignored"}]
    assert info["triangles"] == 12 and info["meshes"] == 1
    r = run_cli("info", bad)
    assert r.returncode == 2 and "EXT_future_geometry" in r.stderr and len(r.stderr.strip().splitlines()) == 1
