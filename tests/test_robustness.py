"""Hostile input: glTF safety, limits and parameter ranges, atomic outputs, signals, error
reporting on every command, a missing GL driver, and the committed fuzz regressions.

Most checks run in-process (the loader, `ssao.cli.main.main`); a few run the real
command in a subprocess where what reaches file descriptor 2 or a signal matters."""
from __future__ import annotations

import base64
import json
import os
import signal
import struct
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from ssao.scene.gltf import limits, read_gltf
from ssao.scene.gltf.meshes import to_triangles
from ssao.errors import DriverError, UserError
from ssao.scene.gltf_writer import Mesh, Node, write_gltf
from ssao.scene.scene import load_scene

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "fuzz_corpus"
REGRESSIONS = HERE / "fuzz_regressions"
BOX_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
                 dtype=np.float32)
BOX_F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [3, 6, 2], [3, 7, 6],
                  [0, 4, 7], [0, 7, 3], [1, 2, 6], [1, 6, 5]])


# --- helpers -------------------------------------------------------------------------------

def read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    jlen = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jlen])
    blen = struct.unpack_from("<I", data, 20 + jlen)[0]
    return doc, data[28 + jlen:28 + jlen + blen]


def write_glb(path: Path, doc: dict, binary: bytes | None) -> Path:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    if binary is not None:
        binary += b"\0" * (-len(binary) % 4)
        body += struct.pack("<II", len(binary), 0x004E4942) + binary
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return path


def edited(tmp_path: Path, seed: str, edit=None, edit_bin=None) -> Path:
    """A copy of a corpus seed in tmp_path/scene/, its JSON passed through edit(doc) and its
    binary buffer through edit_bin(bytearray, doc)."""
    folder = tmp_path / "scene"
    folder.mkdir(exist_ok=True)
    (folder / "split.bin").write_bytes((CORPUS / "split.bin").read_bytes())
    out = folder / seed
    if seed.endswith(".glb"):
        doc, binary = read_glb(CORPUS / seed)
    else:
        doc = json.loads((CORPUS / seed).read_text())
        uri = doc["buffers"][0]["uri"]
        binary = base64.b64decode(uri.split(",", 1)[1]) if uri.startswith("data:") else (CORPUS / uri).read_bytes()
    if edit_bin is not None:
        buf = bytearray(binary)
        edit_bin(buf, doc)
        binary = bytes(buf)
        if not seed.endswith(".glb"):
            uri = doc["buffers"][0]["uri"]
            if uri.startswith("data:"):
                doc["buffers"][0]["uri"] = uri.split(",", 1)[0] + "," + base64.b64encode(binary).decode()
            else:
                (folder / uri).write_bytes(binary)
    if edit is not None:
        edit(doc)
    if seed.endswith(".glb"):
        return write_glb(out, doc, binary)
    out.write_text(json.dumps(doc))
    return out


def load_error(path) -> str:
    with pytest.raises(UserError) as info:
        load_scene(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.strip()
    return msg


class Opens:
    """Paths opened in this process while recording (a permanent, idle-when-off audit hook)."""

    on = False
    paths: list[str] = []

    @classmethod
    def hook(cls, event, args):
        if cls.on and event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
            cls.paths.append(os.fsdecode(args[0]))


sys.addaudithook(Opens.hook)


@pytest.fixture
def opened():
    Opens.paths, Opens.on = [], True
    yield Opens.paths
    Opens.on = False


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def run_ssao(*args, cwd=None, timeout=60, env=None):
    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "ssao", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=e)


# --- 1. glTF safety: URIs -----------------------------------------------------------------

HOSTILE_URIS = [
    ("../secret.bin", "leaves the scene's folder"),
    ("sub/../../secret.bin", "leaves the scene's folder"),
    ("%2E%2E/secret.bin", "leaves the scene's folder"),
    ("@ABS@", "absolute path"),
    ("file://@ABS@", "scheme (file:)"),
    ("http://127.0.0.1:9/secret.bin", "scheme (http:)"),
    ("https://example.invalid/secret.bin", "scheme (https:)"),
    ("C:/secret.bin", "scheme (c:)"),
    ("..\\secret.bin", "backslash"),
    ("//server/share/secret.bin", "plain relative file path"),
    ("secret.bin?x=1", "plain relative file path"),
    ("", "non-empty string"),
]


@pytest.mark.parametrize("uri,fragment", HOSTILE_URIS)
def test_buffer_uri_must_stay_in_the_scene_folder(tmp_path, opened, uri, fragment):
    secret = tmp_path / "secret.bin"
    secret.write_bytes((CORPUS / "split.bin").read_bytes())  # a valid buffer, were it read
    uri = uri.replace("@ABS@", str(secret))
    path = edited(tmp_path, "split.gltf", lambda d: d["buffers"][0].update(uri=uri))
    opened.clear()
    msg = load_error(path)
    assert msg.startswith("split.gltf: buffer 0") and fragment in msg, msg
    assert not [p for p in opened if "secret" in os.path.basename(p)], opened


def test_symlink_out_of_the_folder_is_refused(tmp_path, opened):
    secret = tmp_path / "secret.bin"
    secret.write_bytes((CORPUS / "split.bin").read_bytes())
    path = edited(tmp_path, "split.gltf", lambda d: d["buffers"][0].update(uri="link.bin"))
    (path.parent / "link.bin").symlink_to(secret)
    opened.clear()
    assert "leads outside the scene's folder" in load_error(path)
    assert str(secret) not in [os.path.realpath(p) for p in opened]


def test_fifo_buffer_is_refused_without_hanging(tmp_path):
    path = edited(tmp_path, "split.gltf", lambda d: d["buffers"][0].update(uri="pipe.bin"))
    os.mkfifo(path.parent / "pipe.bin")
    t0 = time.monotonic()
    assert "not a regular file" in load_error(path)
    assert time.monotonic() - t0 < 5


def test_relative_uris_in_subfolders_and_percent_encoding_load(tmp_path):
    path = edited(tmp_path, "split.gltf", lambda d: d["buffers"][0].update(uri="sub%20dir/the%20data.bin"))
    (path.parent / "sub dir").mkdir()
    (path.parent / "split.bin").rename(path.parent / "sub dir" / "the data.bin")
    assert load_scene(path).triangle_count == 12


def test_missing_buffer_file(tmp_path):
    path = edited(tmp_path, "split.gltf", lambda d: d["buffers"][0].update(uri="gone.bin"))
    assert "'gone.bin' not found beside the scene" in load_error(path)


def test_image_uris_follow_the_buffer_rules(tmp_path, opened):
    """Textures are read, but a hostile image URI is refused by name and never opened; the
    clean GLB holds only geometry."""
    secret = tmp_path / "secret.png"
    secret.write_bytes(b"\x89PNG not really")

    def add_texture(uri):
        def edit(d):
            d["images"] = [{"uri": uri}]
            d["textures"] = [{"source": 0}]
            d["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
            d["meshes"][0]["primitives"][0]["material"] = 0
            d["extensionsUsed"] = ["KHR_texture_transform"]
        return edit

    for uri, fragment in ((str(secret), "image 0 uri"), ("../secret.png", "leaves the scene's folder"),
                          ("file:///etc/passwd", "URIs with a scheme")):
        path = edited(tmp_path, "cube.glb", add_texture(uri))
        opened.clear()
        assert fragment in load_error(path)
        assert not [p for p in opened if "secret" in p or "passwd" in p]
    path = edited(tmp_path, "cube.glb")
    safe = read_gltf(path)
    clean = json.loads(safe.glb[20:20 + struct.unpack_from("<I", safe.glb, 12)[0]])
    assert not {"images", "textures", "materials", "extensionsUsed", "cameras"} & set(clean)
    assert all("uri" not in b for b in clean["buffers"])


def test_obj_references_are_not_followed(tmp_path, opened):
    (tmp_path / "secret.mtl").write_text("newmtl m\nKd 1 0 0\nmap_Kd secret.png\n")
    folder = tmp_path / "scene"
    folder.mkdir()
    obj = folder / "tri.obj"
    obj.write_text(f"mtllib ../secret.mtl\nmtllib {tmp_path / 'secret.mtl'}\nusemtl m\n"
                   "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    opened.clear()
    assert load_scene(obj).triangle_count == 1
    # by name: a bare "secret" substring also matched Python's own secrets module, which the
    # first load of a process imports (the test failed when its file ran alone, in file order)
    assert not [p for p in opened if Path(p).name in ("secret.mtl", "secret.png")]



@pytest.mark.parametrize("w,h,says", [(20000, 100, "20000x100 pixels, over the limits"),
                                      (70000, 70000, "claims more pixels than the limits allow")])
def test_obj_texture_over_the_size_limit_is_refused_from_its_header(tmp_path, capsys, w, h, says):
    """An OBJ's map_Kd whose PNG header is over the texture limits (one side over 16384; or
    70000 x 70000, a 19 GB decode, over Pillow's own limit too) is refused before trimesh
    decodes it: its material is left out with a warning, the geometry loads."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))
    (tmp_path / "huge.png").write_bytes(png)
    (tmp_path / "m.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd huge.png\n")
    obj = tmp_path / "tri.obj"
    obj.write_text("mtllib m.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    assert load_scene(obj).triangle_count == 1
    err = capsys.readouterr().err
    assert "huge.png" in err and says in err, err

# --- 1. glTF safety: data URIs, sizes, indices, values -----------------------------------------

def test_data_uri_size_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_DATA_URI_BYTES", 100)
    msg = load_error(CORPUS / "embedded.gltf")
    assert "data URI holds about" in msg and "over the 100 bytes limit" in msg


@pytest.mark.parametrize("uri,fragment", [
    ("data:application/octet-stream;base64,!!!!", "not valid base64"),
    ("data:application/octet-stream,plain", "only base64 data URIs"),
    ("data:application/octet-stream;base64", "malformed data URI"),
])
def test_bad_data_uris(tmp_path, uri, fragment):
    path = edited(tmp_path, "split.gltf", lambda d: d["buffers"][0].update(uri=uri))
    assert fragment in load_error(path)


def test_declared_buffer_longer_than_the_file(tmp_path):
    path = edited(tmp_path, "split.gltf")
    (path.parent / "split.bin").write_bytes((CORPUS / "split.bin").read_bytes()[:100])
    assert "'split.bin' has 100 bytes, the glTF declares 132" in load_error(path)


def test_declared_buffer_longer_than_the_bin_chunk(tmp_path):
    path = edited(tmp_path, "cube.glb", lambda d: d["buffers"][0].update(byteLength=10**6))
    assert "buffer 0 declares 1000000 bytes, the GLB BIN chunk has" in load_error(path)


def test_buffer_view_outside_its_buffer(tmp_path):
    path = edited(tmp_path, "cube.glb", lambda d: d["bufferViews"][0].update(byteLength=2**31))
    assert "bufferView 0 spans bytes 0..2147483648 of buffer 0" in load_error(path)


@pytest.mark.parametrize("count", [9, 2**31 - 1, 10**15])
def test_accessor_counts_checked_before_allocation(tmp_path, count):
    path = edited(tmp_path, "cube.glb", lambda d: d["accessors"][0].update(count=count))
    tracemalloc.start()
    try:
        msg = load_error(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert f"needs {12 * (count - 1) + 12} bytes ({count} x VEC3 at stride 12, offset 0), bufferView 0 has 96" in msg
    assert peak < 20 << 20, f"{peak} bytes allocated before refusing"


def test_accessor_stride_and_types(tmp_path):
    def narrow(d):
        d["bufferViews"][0]["byteStride"] = 8
    assert "byteStride 8 is smaller than the element (12 bytes)" in load_error(edited(tmp_path, "cube.glb", narrow))
    msg = load_error(edited(tmp_path, "cube.glb", lambda d: d["accessors"][0].update(componentType=5124)))
    assert "componentType 5124 is not one of" in msg
    msg = load_error(edited(tmp_path, "cube.glb", lambda d: d["accessors"][0].update(type="VEC2")))
    assert "POSITION) must be VEC3 float (5126), or (KHR_mesh_quantization) byte" in msg
    assert msg.endswith("got VEC2 of componentType 5126")
    msg = load_error(edited(tmp_path, "cube.glb", lambda d: d["accessors"][0].update(componentType=5125)))
    assert msg.endswith("got VEC3 of componentType 5125")
    msg = load_error(edited(tmp_path, "cube.glb", lambda d: d["accessors"][1].update(componentType=5126)))
    assert "indices) must be SCALAR unsigned byte, short or int, got SCALAR of componentType 5126" in msg


def test_bad_sparse_and_bufferless_accessors(tmp_path):
    def sparse(d):
        d["accessors"][0]["sparse"] = {"count": 1}
    assert "sparse indices must be a JSON object" in load_error(edited(tmp_path, "cube.glb", sparse))

    def huge_zeros(d):
        d["accessors"][0].pop("bufferView")
        d["accessors"][0]["count"] = 10**9
    assert "1,000,000,000 x VEC3 is 11.2 GiB, over the 1.0 GiB limit" in load_error(edited(tmp_path, "cube.glb", huge_zeros))


def _index_view(doc):
    acc = doc["meshes"][0]["primitives"][0]["indices"]
    view = doc["bufferViews"][doc["accessors"][acc]["bufferView"]]
    return view.get("byteOffset", 0)


def test_index_out_of_range(tmp_path):
    def bad_index(buf, doc):
        buf[_index_view(doc) + 4] = 200  # cube.glb has u8 indices and 8 vertices
    msg = load_error(edited(tmp_path, "cube.glb", edit_bin=bad_index))
    assert msg == "cube.glb: mesh 'cube' primitive 0: index 200 is out of range (8 vertices)"


def test_triangle_list_not_a_multiple_of_three(tmp_path):
    path = edited(tmp_path, "cube.glb", lambda d: d["accessors"][1].update(count=35))
    assert "35 indices do not make whole triangles" in load_error(path)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_positions_name_the_mesh(tmp_path, value):
    def poison(buf, doc):
        view = doc["bufferViews"][doc["accessors"][0]["bufferView"]]
        struct.pack_into("<f", buf, view.get("byteOffset", 0) + 12 * 3 + 4, value)
    msg = load_error(edited(tmp_path, "cube.glb", edit_bin=poison))
    assert msg == "cube.glb: mesh 'cube' primitive 0: vertex 3 has a NaN or infinite position"


def test_huge_coordinates_and_transforms(tmp_path):
    def far(buf, doc):
        view = doc["bufferViews"][doc["accessors"][0]["bufferView"]]
        struct.pack_into("<f", buf, view.get("byteOffset", 0), 3e38)
    assert "beyond +-1e+18" in load_error(edited(tmp_path, "cube.glb", edit_bin=far))
    msg = load_error(edited(tmp_path, "cube.glb", lambda d: d["nodes"][0].update(scale=[1e300, 1, 1])))
    assert "NaN or infinite vertex positions" in msg or "beyond" in msg
    assert "matrix is not affine" in load_error(
        edited(tmp_path, "cube.glb", lambda d: d["nodes"][0].update(matrix=[1.0] * 16)))


# --- 1. glTF safety: scene structure ------------------------------------------------------------

@pytest.mark.parametrize("edit,fragment", [
    (lambda d: d.update(nodes=[], scenes=[{"nodes": []}]), "the scene is empty (no nodes)"),
    (lambda d: d["scenes"][0].update(nodes=[]), "the scene is empty (no nodes)"),
    (lambda d: [n.pop("mesh", None) for n in d["nodes"]], "the scene has no meshes"),
    (lambda d: d["meshes"][0]["primitives"][0].update(mode=0), "no triangles to render (points and lines"),
    (lambda d: d["meshes"][0]["primitives"][0].update(mode=1), "no triangles to render (points and lines"),
])
def test_empty_scenes(tmp_path, edit, fragment):
    assert fragment in load_error(edited(tmp_path, "cube.glb", edit))


def test_all_degenerate_triangles_is_an_empty_scene(tmp_path):
    def collapse(buf, doc):
        start = _index_view(doc)
        buf[start:start + 36] = bytes(36)
    assert load_error(edited(tmp_path, "cube.glb", edit_bin=collapse)) == (
        "scene cube.glb has no triangles to render (all 12 triangles are degenerate)")


def test_scene_without_scenes_shows_every_root(tmp_path):
    path = edited(tmp_path, "tree.glb", lambda d: (d.pop("scenes"), d.pop("scene")))
    assert load_scene(path).triangle_count == 27


@pytest.mark.parametrize("edit,fragment", [
    (lambda d: d["nodes"][0].update(children=[2]), "node 2 has two parents (nodes 0 and 1)"),
    (lambda d: d["nodes"][2].update(children=[0]), "root node 0 is also a child of node 2"),
    (lambda d: d["nodes"][0].update(children=[0]), "node 0 is its own child"),
    (lambda d: d["nodes"][0].update(mesh=7), "node 0 mesh is 7, but the file has 2 meshes"),
    (lambda d: d["nodes"][0].update(mesh=-1), "node 0 mesh is -1, out of range"),
    (lambda d: d["nodes"][0].update(mesh=1.0), "node 0 mesh must be an integer, got 1.0"),
    (lambda d: d["nodes"][0].update(mesh=True), "node 0 mesh must be an integer, got True"),
    (lambda d: d.update(scene=3), "scene is 3, but the file has 1 scenes"),
    (lambda d: d["scenes"][0].update(nodes=[0, 0]), "lists a root node twice"),
    (lambda d: d["nodes"][1].update(rotation=[0, 0, 1]), "node 1 rotation must be an array of 4 numbers"),
    (lambda d: d["nodes"][1].update(translation=["1", 0, 0]), "translation must be an array of 3 numbers"),
    (lambda d: d["accessors"][0].update(type=[]), "type [] is not one of"),
    (lambda d: d.update(asset={"version": "1.0"}), "glTF version '1.0' is not supported"),
    (lambda d: d.pop("asset"), "not a glTF 2.0 file"),
])
def test_structure_checks(tmp_path, edit, fragment):
    assert fragment in load_error(edited(tmp_path, "tree.glb", edit))


@pytest.mark.parametrize("edit,fragment", [
    (lambda d: d["cameras"][0]["perspective"].update(yfov=0), "camera 0 yfov is 0.0, out of range"),
    (lambda d: d["cameras"][0]["perspective"].update(yfov=4), "camera 0 yfov is 4.0, out of range"),
    (lambda d: d["cameras"][0].update(type="fisheye"), "camera 0 type must be"),
    (lambda d: d["cameras"][0].update(type="orthographic", orthographic={"ymag": 0, "xmag": 1}),
     "camera 0 ymag is 0.0, must be > 0"),
    (lambda d: d["nodes"][1].update(scale=[0, 0, 0]), "camera node 'camera' has a degenerate transform"),
])
def test_camera_checks(tmp_path, edit, fragment):
    assert fragment in load_error(edited(tmp_path, "cube.glb", edit))


def test_json_depth_tokens_and_size(tmp_path, monkeypatch):
    deep = json.loads("[" * 100 + "]" * 100)
    assert "nested too deeply (limit 64)" in load_error(edited(tmp_path, "cube.glb", lambda d: d.update(extras=deep)))
    path = tmp_path / "deeper.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "extras": ' + "[" * 100000 + "]" * 100000 + "}")
    assert "nested too deeply" in load_error(path)
    path.write_text('{"asset": {"version": "2.0"}, "extras": NaN}')
    assert "NaN is not valid JSON" in load_error(path)
    path.write_text('{"asset": {"version": "2.0"}, "extras": ' + "9" * 5000 + "}")
    assert "invalid JSON" in load_error(path)
    monkeypatch.setattr(limits, "MAX_JSON_BYTES", 500)
    assert "over the 500 bytes limit" in load_error(CORPUS / "split.gltf")


def test_scene_size_limits_count_instances(monkeypatch):
    # tree.glb: a 12-triangle crate used by two nodes + a 3-triangle ground = 27
    monkeypatch.setattr(limits, "MAX_TRIANGLES", 26)
    msg = load_error(CORPUS / "tree.glb")
    assert "would have 24 vertices and 27 triangles (instances counted)" in msg and "26" in msg
    monkeypatch.setattr(limits, "MAX_TRIANGLES", 27)
    monkeypatch.setattr(limits, "MAX_VERTICES", 10)
    assert "over the limits of 10 and 27" in load_error(CORPUS / "tree.glb")
    monkeypatch.setattr(limits, "MAX_NODES", 2)
    assert "more than 2 nodes" in load_error(CORPUS / "tree.glb")


def test_file_size_limit(monkeypatch):
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", 1000)
    assert load_error(CORPUS / "tree.glb") == "tree.glb: the file is 2.6 KiB, over the 1000 bytes limit"


@pytest.mark.parametrize("mutate,fragment", [
    (lambda b: b"glTX" + b[4:], "not a binary glTF file (bad magic)"),
    (lambda b: b[:4] + struct.pack("<I", 1) + b[8:], "GLB version 1 is not supported"),
    (lambda b: b[:500], "truncated GLB: the header says"),
    (lambda b: b[:8] + struct.pack("<I", 16) + b[12:], "leaves no room for the JSON chunk"),
    (lambda b: b[:16] + struct.pack("<I", 0x004E4942) + b[20:], "the first GLB chunk must be JSON"),
    (lambda b: b[:12] + struct.pack("<I", 10**6) + b[16:], "GLB chunk 0 at byte 12 declares 1000000 bytes"),
    (lambda b: b[:8], "truncated GLB header"),
    (lambda b: b"", "the file is empty"),
])
def test_glb_container_checks(tmp_path, mutate, fragment):
    path = tmp_path / "bad.glb"
    path.write_bytes(mutate((CORPUS / "cube.glb").read_bytes()))
    assert fragment in load_error(path)


def test_second_bin_chunk_is_refused(tmp_path):
    doc, binary = read_glb(CORPUS / "cube.glb")
    path = write_glb(tmp_path / "two.glb", doc, binary)
    data = path.read_bytes()
    extra = struct.pack("<II", 4, 0x004E4942) + b"\0" * 4
    path.write_bytes(data[:8] + struct.pack("<I", len(data) + len(extra)) + data[12:] + extra)
    assert "a BIN chunk must come second, and only once" in load_error(path)


def test_deep_node_chains_load(tmp_path):
    """A 3000-deep chain of nodes (trimesh alone needs hours: multi_dot's chain-order search
    is cubic in the path length) loads, with each node offset from its parent."""
    doc, binary = read_glb(CORPUS / "cube.glb")
    n = 3000
    doc["nodes"] = [{"mesh": 0, "translation": [2.0, 0.0, 0.0], **({"children": [i + 1]} if i + 1 < n else {})}
                    for i in range(n)]
    doc["scenes"] = [{"nodes": [0]}]
    del doc["cameras"]
    path = write_glb(tmp_path / "chain.glb", doc, binary)

    def hung(signum, frame):
        raise TimeoutError("loading a deep node chain hung")

    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(60)
    try:
        scene = load_scene(path)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert scene.triangle_count == 12 * n
    xs = sorted(float(p[:, 0].min()) for _, p, _ in scene.meshes)
    assert np.allclose(np.diff(xs), 2.0)


def test_strips_fans_and_non_indexed_primitives():
    scene = load_scene(CORPUS / "layouts.gltf")
    tris = {name: len(idx) for name, _, idx in scene.meshes}
    assert tris == {"interleaved": 12, "strip": 6, "loose": 5 + 2}


def test_strip_winding_follows_the_spec(tmp_path):
    """glTF 3.7.2.1: strip triangle i is (v_i, v_(i+1+i%2), v_(i+2-i%2))."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0]], dtype=np.float32)
    seq = np.arange(5)
    tris = to_triangles(5, seq)
    assert tris.tolist() == [[0, 1, 2], [1, 3, 2], [2, 3, 4]]
    assert to_triangles(6, seq).tolist() == [[1, 2, 0], [2, 3, 0], [3, 4, 0]]
    # every strip triangle keeps the first one's orientation
    normals = [np.cross(pos[b] - pos[a], pos[c] - pos[a])[2] for a, b, c in tris]
    assert all(n > 0 for n in normals)


def test_degenerate_triangles_are_dropped_on_load(tmp_path):
    v = np.concatenate([BOX_V, [[5, 5, 5], [6, 6, 6], [7, 7, 7]]]).astype(np.float32)  # collinear extras
    f = np.concatenate([BOX_F, [[0, 0, 1], [8, 9, 10], [3, 3, 3]]])
    write_gltf(tmp_path / "d.glb", [Node("box", mesh=Mesh("box", v, f))])
    scene = load_scene(tmp_path / "d.glb")
    assert scene.triangle_count == 12


@pytest.mark.parametrize("case", sorted(p.name for p in REGRESSIONS.iterdir() if p.is_dir()))
def test_fuzz_regressions(case):
    """Every crash fuzzing found, replayed: now a one-line UserError."""
    folder = REGRESSIONS / case
    info = dict(line.split(": ", 1) for line in (folder / "CASE.txt").read_text().splitlines() if ": " in line)
    scene_file = next(p for p in folder.iterdir() if p.suffix in (".glb", ".gltf"))
    msg = load_error(scene_file)
    assert info["expect"] in msg, (msg, info)


# --- 2. limits and parameter ranges ---------------------------------------------------------------

PARAMETERS = [  # flag, bad value, message fragment (the documented range)
    ("--directions", "0", "directions must be in [1, 32], got 0"),
    ("--directions", "33", "directions must be in [1, 32], got 33"),
    ("--steps", "0", "steps must be in [1, 64], got 0"),
    ("--steps", "65", "steps must be in [1, 64], got 65"),
    ("--radius", "0", "radius must be in (0, "),
    ("--radius", "-1", "radius must be in (0, "),
    ("--radius", "nan", "radius must be a finite number"),
    ("--radius-scale", "0", "radius_scale must be in (0, "),
    ("--angle-bias", "-1", "angle_bias must be in [0, 60], got -1.0"),
    ("--angle-bias", "61", "angle_bias must be in [0, 60], got 61.0"),
    ("--blur-radius", "-1", "blur_radius must be in [0, 32], got -1"),
    ("--blur-radius", "33", "blur_radius must be in [0, 32], got 33"),
    ("--blur-sharpness", "-1", "blur_sharpness must be in [0, "),
    ("--rays-per-dir", "0", "rays_per_dir must be in [1, 32], got 0"),
    ("--rays-per-dir", "33", "rays_per_dir must be in [1, 32], got 33"),
    ("--attenuation", "1.5", "attenuation must be in [0, 1], got 1.5"),
    ("--contrast", "-0.1", "contrast must be in [0, 10], got -0.1"),
    ("--contrast", "11", "contrast must be in [0, 10], got 11.0"),
    ("--seed", "-1", "seed must be in [0, 4294967295], got -1"),
    ("--edge-threshold", "inf", "edge_threshold must be a finite number"),
    ("--size", "0x0", "size must be at least 1x1"),
    ("--size", "32", "size must look like WIDTHxHEIGHT"),
    ("--size", "2000000x10", "width must be in [1, 1048576]"),
    ("--zoom", "0", "--zoom must be a positive number"),
    ("--fovy", "180", "--fovy must be in (0, 180) degrees"),
    ("--orbit", "nan,0", "expected finite numbers"),
    ("--translate", "inf,0,0", "expected finite numbers"),
    ("--translate", "1e30,0,0", "out of the renderer's float32 range"),
    ("--msaa", "3", "invalid choice"),
    ("--quality", "best", "invalid choice"),
    ("--quality", "normal", "quality must be one of low, medium, high, ultra for gtao and bitmask, got 'normal'"),
    ("--directions", "17", "directions must be in [1, 16] for gtao and bitmask"),  # the default bitmask's slices
    ("--sample-power", "0.5", "sample_power must be in [1, 4], got 0.5"),
    ("--falloff-range", "1.5", "falloff_range must be in [0, 1], got 1.5"),
    ("--thin-occluder-compensation", "-1", "thin_occluder_compensation must be in [0, 10], got -1.0"),
    ("--thickness", "0", "thickness must be in (0, 1000000000.0], got 0.0"),
]


# As PARAMETERS, for a technique other than the default
TECHNIQUE_PARAMETERS = [  # technique, flag, bad value, message fragment
    ("hbao", "--quality", "ultra", "quality must be one of low, normal, high for hbao, got 'ultra'"),  # the slices'
    ("gtao", "--quality", "normal", "quality must be one of low, medium, high, ultra for gtao and bitmask"),
]


def _refused_before_gl(cli, monkeypatch, tmp_path, args, fragment):
    import ssao.render.context

    def no_gl(*a, **k):
        raise AssertionError("GL context created before the parameters were checked")

    monkeypatch.setattr(ssao.render.context, "create_context", no_gl)
    rc, out, err = cli("render", "spheres", "-o", tmp_path / "x.png", *args)
    line = one_error_line(err)
    assert rc == 2 and fragment in line, line
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("flag,value,fragment", PARAMETERS)
def test_every_parameter_range_is_checked_before_gl(cli, monkeypatch, tmp_path, flag, value, fragment):
    _refused_before_gl(cli, monkeypatch, tmp_path, [f"{flag}={value}"], fragment)


@pytest.mark.parametrize("technique,flag,value,fragment", TECHNIQUE_PARAMETERS)
def test_each_techniques_parameter_range_is_checked_before_gl(cli, monkeypatch, tmp_path, technique, flag, value,
                                                             fragment):
    _refused_before_gl(cli, monkeypatch, tmp_path, ["--technique", technique, f"{flag}={value}"], fragment)


@pytest.mark.parametrize("text,fragment", [
    ("directions = 'many'", "directions must be an integer, got 'many'"),
    ("directions = inf", "directions must be an integer, got inf"),
    ("steps = 8.0", "steps must be an integer, got 8.0"),
    ("size = 5", "size must be 'WIDTHxHEIGHT' or (width, height)"),
    ("size = [1, 2, 3]", "size must be 'WIDTHxHEIGHT' or (width, height)"),
    ("blur = 'yes'", "blur must be true or false"),
    ("half_res = 1", "half_res must be true or false"),
    ("blur_res = 'half'", "blur_res must be one of ao, full, got 'half'"),
    ("radius = nan", "radius must be a finite number"),
    ("bogus = 1", "unknown setting(s) bogus"),
    ("[hbao]\nangle_bias = 10", "use flat keys"),
    ("directions = ", "cannot read preset"),
])
def test_hostile_presets(cli, tmp_path, text, fragment):
    preset = tmp_path / "p.toml"
    preset.write_text(text + "\n")
    rc, _, err = cli("render", "spheres", "-o", tmp_path / "x.png", "--preset", preset)
    assert rc == 2 and fragment in one_error_line(err)


def test_size_beyond_max_texture_size(renderer):
    from dataclasses import replace

    from ssao.render import pipeline
    from ssao.scene.scene import from_arrays
    from ssao.render.settings import RenderSettings

    scene = from_arrays(BOX_V, BOX_F)
    mts = renderer.max_texture_size
    before = dict(renderer._targets)
    with pytest.raises(UserError) as info:
        renderer.render(scene, settings=RenderSettings(width=mts + 1, height=16))
    assert str(info.value) == f"size {mts + 1}x16 exceeds GL_MAX_TEXTURE_SIZE {mts} of this driver"
    assert renderer._targets == before  # refused before allocating anything
    # a size that fits but for the (default) guard band: the message says so, and how to fit
    fits = RenderSettings(width=mts - 8, height=16)
    w, h = pipeline.render_size(fits)
    assert fits.guard_band == 0.3 and w > mts
    with pytest.raises(UserError) as info:
        renderer.check(fits)
    assert str(info.value) == (f"size {mts - 8}x16 with the guard band 0.3: {w}x{h} exceeds GL_MAX_TEXTURE_SIZE "
                               f"{mts} of this driver (use a smaller --guard-band, or 0)")
    assert renderer.check(replace(fits, guard_band=0.0)) == 1


def test_size_beyond_memory_budget(renderer, monkeypatch):
    from dataclasses import replace

    from ssao.render import pipeline
    from ssao.scene.scene import from_arrays
    from ssao.render.settings import RenderSettings

    monkeypatch.setattr(pipeline, "MEMORY_BUDGET_BYTES", 1 << 20)
    need = pipeline.estimate_bytes(1000, 1000, 1)
    with pytest.raises(UserError) as info:
        renderer.render(from_arrays(BOX_V, BOX_F), settings=RenderSettings(width=1000, height=1000))
    assert f"size 1000x1000 at 1 samples needs about {need / 2**30:.1f} GiB" in str(info.value)
    assert "budget" in str(info.value) and "guard band" not in str(info.value)
    # a budget the size fits but for the (default) guard band: the message says so
    monkeypatch.setattr(pipeline, "MEMORY_BUDGET_BYTES", need + 1)
    s = RenderSettings(width=1000, height=1000)
    w, h = pipeline.render_size(s)
    with pytest.raises(UserError) as info:
        renderer.check(s)
    assert str(info.value).startswith(f"size 1000x1000 with the guard band 0.3: {w}x{h} at 1 samples needs about ")
    assert str(info.value).endswith("budget (use a smaller --guard-band, or 0)")
    assert renderer.check(replace(s, guard_band=0.0)) == 1


def test_unsupported_msaa(renderer):
    from ssao.scene.scene import from_arrays
    from ssao.render.settings import MSAA_MODES, RenderSettings

    mode = next((m for m, n in MSAA_MODES.items() if n not in renderer.supported_samples()), None)
    if mode is None:
        pytest.skip("this driver supports every MSAA mode")
    with pytest.raises(UserError) as info:
        renderer.render(from_arrays(BOX_V, BOX_F), settings=RenderSettings(width=32, height=24).with_overrides(msaa=mode))
    assert f"needs {MSAA_MODES[mode]} colour samples; this driver supports" in str(info.value)


def test_degenerate_triangles_do_not_break_normals_or_ao(renderer, tmp_path):
    """Zero-area triangles (dropped by the loader; drawn as given through from_arrays) change
    nothing: the frames are bit-identical to the clean scene's, and finite."""
    from ssao.scene.camera import look_at as cam_look_at, Camera
    from ssao.scene.scene import from_arrays
    from ssao.render.settings import RenderSettings

    floor_v = np.array([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], dtype=np.float32)
    v = np.concatenate([BOX_V - np.float32([0.5, 0, 0.5]), floor_v])
    f = np.concatenate([BOX_F, [[8, 10, 9], [8, 11, 10]]])
    junk_v = np.concatenate([v, [[0.2, 0.3, 0.7], [0.2, 0.3, 0.7], [0.4, 0.5, 0.6], [0.0, 0.1, 0.2]]])
    n = len(v)
    junk_f = np.concatenate([f, [[0, 0, 1], [n, n + 1, n + 2], [n + 2, n + 2, n + 2], [0, 1, 1],
                                 [n + 3, n + 3, 5]]])
    cam = Camera(pose=cam_look_at((2.5, 2.0, 3.0), (0.0, 0.4, 0.0)))
    settings = RenderSettings(width=96, height=72)
    from ssao.render.pipeline import scene_camera

    frames = []
    for scene in (from_arrays(v, f), from_arrays(junk_v, junk_f)):
        s, c = scene_camera(scene, cam)
        frames.append(renderer.render(s, c, settings))
    write_gltf(tmp_path / "junk.glb", [Node("junk", mesh=Mesh("junk", junk_v, junk_f))])
    s, c = scene_camera(load_scene(tmp_path / "junk.glb"), cam)
    frames.append(renderer.render(s, c, settings))
    for fr in frames:
        for a in (fr.color, fr.depth, fr.normal, fr.ao):
            assert np.all(np.isfinite(a))
        assert fr.ao.min() >= 0 and fr.ao.max() <= 1
    for fr in frames[1:]:
        for key in ("color", "depth", "normal", "ao"):
            assert np.array_equal(getattr(frames[0], key), getattr(fr, key)), key


# --- 3. atomic outputs -------------------------------------------------------------------------

def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


@pytest.fixture(scope="module")
def msaa_unsupported(renderer):
    """An MSAA mode this driver cannot do (8q on llvmpipe, whose maximum is 4)."""
    from ssao.render.settings import MSAA_MODES

    mode = next((m for m, n in MSAA_MODES.items() if n not in renderer.supported_samples()), None)
    if mode is None:
        pytest.skip("this driver supports every MSAA mode")
    return mode


@pytest.mark.parametrize("args", [
    ("missing.glb",),
    ("@BAD@",),
    ("spheres", "--directions", "99"),
    ("spheres", "--size", "20000x100"),
    ("spheres", "--size", "32x24", "--msaa", "@MSAA@"),
])
def test_failed_render_leaves_existing_output_untouched(cli, tmp_path, request, args):
    if "@MSAA@" in args:
        mode = request.getfixturevalue("msaa_unsupported")
        args = tuple(mode if a == "@MSAA@" else a for a in args)
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF" + b"\xff" * 40)
    out = tmp_path / "out.png"
    out.write_bytes(b"previous image")
    aov = tmp_path / "ao.exr"
    rc, _, err = cli("render", *[str(bad) if a == "@BAD@" else a for a in args], "-o", out, "--ao-out", aov)
    assert rc == 2, err
    one_error_line(err)
    assert out.read_bytes() == b"previous image"
    assert not aov.exists()
    assert leftovers(tmp_path) == []


def test_output_equal_to_input_is_refused(cli, tmp_path):
    scene = tmp_path / "scene.glb"
    scene.write_bytes((CORPUS / "cube.glb").read_bytes())
    (tmp_path / "same.png").symlink_to(scene)
    rc, _, err = cli("render", scene, "-o", tmp_path / "same.png")
    assert rc == 2 and "would overwrite input" in one_error_line(err)
    assert scene.read_bytes() == (CORPUS / "cube.glb").read_bytes()
    # diff: the diff image may not be one of the images compared
    from ssao.images.io import write_image

    a, b = tmp_path / "a.png", tmp_path / "b.png"
    write_image(a, np.zeros((4, 4, 3), np.float32))
    write_image(b, np.ones((4, 4, 3), np.float32))
    before = a.read_bytes()
    rc, _, err = cli("diff", a, b, "--diff-image", a)
    assert rc == 3 and "overwrite" in one_error_line(err)
    assert a.read_bytes() == before


def test_write_failure_midway_keeps_the_old_file(tmp_path, monkeypatch):
    from ssao.images import io as images

    out = tmp_path / "out.png"
    out.write_bytes(b"previous image")

    def half_write(tmp, *a, **k):
        Path(tmp).write_bytes(b"\x89PNG half")
        raise UserError("cannot write image: disk full")

    monkeypatch.setattr(images, "_write_oiio", half_write)
    with pytest.raises(UserError):
        images.write_image(out, np.zeros((8, 8, 3), np.float32))
    assert out.read_bytes() == b"previous image" and leftovers(tmp_path) == []

    def interrupted(tmp, *a, **k):
        Path(tmp).write_bytes(b"\x89PNG half")
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the temporary file is half written
        time.sleep(1)

    monkeypatch.setattr(images, "_write_oiio", interrupted)
    with pytest.raises(KeyboardInterrupt):
        images.write_image(out, np.zeros((8, 8, 3), np.float32))
    assert out.read_bytes() == b"previous image" and leftovers(tmp_path) == []


def _gl_loaded(pid: int) -> bool:
    """Whether the process has mapped a GL platform library (its context is being made)."""
    try:
        with open(f"/proc/{pid}/maps") as f:
            return any("libEGL" in line or "libOSMesa" in line for line in f)
    except OSError:
        return False


def _rendering(pid: int) -> bool:
    """Whether llvmpipe's rasterizer threads run in the process: its context is made and the
    frame's passes are being drawn."""
    try:
        return any(Path(t, "comm").read_text().startswith("llvmpipe-") for t in Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_mid_render_leaves_no_partial_file(tmp_path, sig):
    out = tmp_path / "big.png"
    out.write_bytes(b"previous image")
    proc = subprocess.Popen([sys.executable, "-m", "ssao", "render", "nave", "-o", str(out), "--size", "1600x1200",
                             "--msaa", "4", "--directions", "16", "--steps", "16"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # once llvmpipe's threads run, the scene is loaded and the render is under way (a
    # 1600x1200 frame with MSAA 4 takes seconds more)
    deadline = time.monotonic() + 60
    while not (_gl_loaded(proc.pid) and _rendering(proc.pid)) and proc.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # finished first: then the file is whole
        from ssao.images.io import read_image

        assert read_image(out).shape == (1200, 1600, 3)
    else:
        assert proc.returncode in (130, -sig), (proc.returncode, err)
        assert out.read_bytes() == b"previous image"
        if proc.returncode == 130:
            assert one_error_line(err) == "error: interrupted"
    assert leftovers(tmp_path) == []


# --- 4. errors on every command ----------------------------------------------------------------

@pytest.mark.parametrize("args,code,fragment", [
    (("render", "missing.glb", "-o", "x.png"), 2, "scene file not found: missing.glb"),
    (("render", "@NOTGLTF@", "-o", "x.png"), 2, "not a glTF file"),
    (("render", "nosuchscene", "-o", "x.png"), 2, "no bundled scene named 'nosuchscene'"),
    (("render", "spheres", "-o", "x.txt"), 2, "unsupported output image format .txt"),
    (("render", "spheres", "-o", "/nonexistent-dir/x.png"), 2, "output folder does not exist"),
    (("render", "spheres", "-o", "x.png", "--size", "20000x100"), 2, "exceeds GL_MAX_TEXTURE_SIZE"),
    (("render", "spheres", "-o", "x.png", "--glsl-dir", "/nonexistent-dir"), 2, "shader folder not found"),
    (("info", "--backend", "vulkan"), 2, "invalid choice: 'vulkan'"),
    (("info", "--device", "99"), 2, "EGL device"),
    (("scenes", "--bogus"), 2, "unrecognized arguments: --bogus"),
    (("diff", "missing-a.png", "missing-b.png"), 3, "no such image file: missing-a.png"),
    (("diff", "@NOTGLTF@", "@NOTGLTF@"), 3, "cannot read image"),
    (("bogus",), 2, "invalid choice: 'bogus'"),
])
def test_bad_input_is_one_error_line(tmp_path, args, code, fragment):
    notgltf = tmp_path / "notgltf.gltf"
    notgltf.write_text("this is not JSON")
    args = [str(notgltf) if a == "@NOTGLTF@" else a for a in args]
    r = run_ssao(*args, cwd=tmp_path)
    line = one_error_line(r.stderr)
    assert r.returncode == code and fragment in line, (r.returncode, r.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notgltf.gltf"]  # nothing written


def test_unsupported_msaa_on_the_command_line(tmp_path, msaa_unsupported):
    from ssao.render.settings import MSAA_MODES

    r = run_ssao("render", "spheres", "-o", "x.png", "--size", "32x24", "--msaa", msaa_unsupported, cwd=tmp_path)
    line = one_error_line(r.stderr)
    assert r.returncode == 2 and f"needs {MSAA_MODES[msaa_unsupported]} colour samples" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["watch", "reference", "compare"])
def test_optional_commands_refuse_a_missing_scene(cli, tmp_path, command):
    import importlib.util

    if importlib.util.find_spec(f"ssao.cli.{command}_cmd") is None:
        pytest.skip(f"no `ssao {command}` in this build")
    rc, _, err = cli(command, str(tmp_path / "missing.glb"))
    assert rc == 2 and "missing.glb" in one_error_line(err)


def test_internal_error_exits_1_and_debug_shows_the_traceback(cli, tmp_path, monkeypatch):
    from ssao.render import pipeline

    def boom(*a, **k):
        raise RuntimeError("simulated bug\nsecond line")

    monkeypatch.setattr(pipeline.Renderer, "render", boom)
    rc, _, err = cli("render", "spheres", "-o", tmp_path / "x.png", "--size", "32x24")
    assert rc == 1
    assert one_error_line(err) == ("error: internal error: RuntimeError: simulated bug "
                                   "(rerun with --debug for the traceback)")
    rc, _, err = cli("--debug", "render", "spheres", "-o", tmp_path / "x.png", "--size", "32x24")
    assert rc == 1 and "Traceback (most recent call last)" in err and "RuntimeError: simulated bug" in err
    assert not (tmp_path / "x.png").exists()


@pytest.fixture
def no_gl_driver(monkeypatch):
    """Neither libEGL nor libOSMesa can be loaded."""
    import ctypes
    import ctypes.util

    import moderngl

    def no_egl(*a, **k):
        raise Exception("libEGL.so.1: cannot open shared object file: No such file or directory")

    def no_lib(name, *a, **k):
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_context", no_egl)
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    monkeypatch.setattr(ctypes, "CDLL", no_lib)
    monkeypatch.delenv("SSAO_GL_BACKEND", raising=False)


@pytest.mark.parametrize("backend,packages", [
    ("auto", ("libegl1", "libgl1-mesa-dri", "libosmesa6")),
    ("egl", ("libegl1", "libgl1-mesa-dri")),
    ("osmesa", ("libosmesa6",)),
])
def test_missing_gl_driver_names_the_package(no_gl_driver, cli, tmp_path, backend, packages):
    from ssao.render.context import create_context

    with pytest.raises(DriverError) as info:
        create_context(backend)
    for pkg in packages:
        assert f"{pkg}" in str(info.value)
    for args in (("info", "--backend", backend),
                 ("render", "spheres", "-o", tmp_path / "x.png", "--size", "32x24", "--backend", backend)):
        rc, _, err = cli(*args)
        line = one_error_line(err)
        assert rc == 2 and "install" in line and packages[0] in line, line
    assert not (tmp_path / "x.png").exists()
