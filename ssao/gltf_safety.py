"""Checks a glTF 2.0 file (.gltf or .glb) from an untrusted source before anything of it
is used, and flattens it to world-space triangles (or a clean, self-contained GLB with
only the geometry).

What is checked (each failure is a UserError with one line naming the file and the item):

* size: the file, its JSON, every buffer and every ``data:`` URI have limits
  (MAX_FILE_BYTES, MAX_JSON_BYTES, MAX_BUFFER_BYTES, MAX_DATA_URI_BYTES); the JSON
  nesting depth is limited (MAX_JSON_DEPTH); NaN/Infinity tokens are refused.
* GLB container: magic, version 2, the header length against the file, each chunk's
  length against what is left, the JSON chunk first, at most one BIN chunk.
* URIs: a buffer is read only from a base64 ``data:`` URI or from a relative path that
  stays inside the scene's own folder after percent-decoding and resolving symlinks: no
  URL schemes (http, file, ...), no absolute paths, no ``..``, no backslashes, regular
  files only.  Image URIs are never resolved: textures are not used.
* sizes before allocation: every buffer's declared byteLength against the real bytes,
  every bufferView against its buffer, every accessor a mesh uses (offset, stride,
  count, element size) against its bufferView; component types and accessor types;
  the number of vertices and triangles the default scene would produce, instances
  included, against MAX_VERTICES / MAX_TRIANGLES; the number of nodes and primitives.
* content: index accessors are unsigned integers below the POSITION count, triangle
  lists come in threes, positions are finite (the message names the mesh).
* structure: every index (node, mesh, camera, accessor, bufferView, buffer, scene) is
  an integer in range; the node hierarchy is a forest (one parent each, roots have none,
  hence no cycles); transforms and camera parameters are finite numbers in range.
* an empty scene (no nodes, or no triangles at all) is a clear error.

`check_gltf` returns the validated JSON (for cameras) and the flattened scene: per mesh
node, its world-space float32 positions and uint32 triangles (one triangle list per mesh:
strips and fans converted, primitives merged). On request (`SafeGltf.glb`) the same scene
as a clean GLB that holds only that geometry and the node tree with its transforms: no
materials, images, extensions or extras, and no buffer with a URI, so a mesh library
reading it never touches the file system. `load_scene` uses the flattened scene directly:
reading a glTF file needs no mesh library (and no trimesh import, ~0.4 s).
"""
from __future__ import annotations

import base64
import binascii
import json
import math
import stat
import struct
import urllib.parse
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import UserError

MAX_FILE_BYTES = 1 << 30          # a .glb or .gltf file
MAX_JSON_BYTES = 64 << 20         # its JSON (a .gltf with data URIs counts them)
MAX_JSON_DEPTH = 64               # glTF itself needs about 8 levels
MAX_DATA_URI_BYTES = 64 << 20     # one decoded data: URI
MAX_BUFFER_BYTES = 1 << 30        # one buffer, and all buffers a scene reads
MAX_VERTICES = 20_000_000         # in the flattened scene, instances counted
MAX_TRIANGLES = 20_000_000
MAX_NODES = 100_000               # reachable from the default scene
MULTI_DOT_DEPTH = 8
MAX_PRIMITIVES = 100_000

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942

# componentType -> numpy dtype (little endian)
COMPONENT_TYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
INDEX_TYPES = (5121, 5123, 5125)
ACCESSOR_TYPES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# primitive modes: 0 points, 1 lines, 2 line loop, 3 line strip, 4 triangles, 5 strip, 6 fan
TRIANGLE_MODES = (4, 5, 6)


@dataclass
class SafeGltf:
    """A checked glTF file: its JSON document and its flattened geometry."""

    doc: dict
    meshes: list        # per mesh node: (node name, world-space float32 positions (N,3),
                        # uint32 triangles (M,3), mesh name)
    vertices: int       # in the flattened scene, instances counted
    triangles: int
    _make_glb: Callable[[], bytes] = field(default=None, repr=False)

    @cached_property
    def glb(self) -> bytes:
        """The same scene as a clean geometry-only GLB (built on first use)."""
        return self._make_glb()


def _show(text, limit: int = 80) -> str:
    """A value for an error message: one line, bounded length."""
    s = repr(text)
    return s if len(s) <= limit else s[:limit - 3] + "..."


def _bytes(n: int) -> str:
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} bytes"


class _Checker:
    """Validation state for one file; every error names the file."""

    def __init__(self, path: Path):
        self.path = path
        self.name = path.name
        self.folder = path.resolve().parent

    def fail(self, msg: str):
        raise UserError(f"{self.name}: {msg}")

    # --- typed field access -------------------------------------------------------------
    def obj(self, value, what: str) -> dict:
        if not isinstance(value, dict):
            self.fail(f"{what} must be a JSON object, got {_show(value, 40)}")
        return value

    def array(self, parent: dict, key: str, what: str) -> list:
        value = parent.get(key, [])
        if not isinstance(value, list):
            self.fail(f"{what} must be an array, got {_show(value, 40)}")
        return value

    def integer(self, parent: dict, key: str, what: str, lo: int = 0, hi: int | None = None,
                default=None, required: bool = False):
        if key not in parent:
            if required:
                self.fail(f"{what} is missing")
            return default
        v = parent[key]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"{what} must be an integer, got {_show(v, 40)}")
        if v < lo or (hi is not None and v > hi):
            rng = f"{lo}..{hi}" if hi is not None else f">= {lo}"
            self.fail(f"{what} is {v}, out of range ({rng})")
        return v

    def index(self, parent: dict, key: str, what: str, count: int, kind: str, required: bool = False):
        v = self.integer(parent, key, what, required=required)
        if v is not None and v >= count:
            self.fail(f"{what} is {v}, but the file has {count} {kind}")
        return v

    def numbers(self, parent: dict, key: str, n: int, what: str):
        if key not in parent:
            return None
        v = parent[key]
        if (not isinstance(v, list) or len(v) != n
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
            self.fail(f"{what} must be an array of {n} numbers")
        try:
            out = [float(x) for x in v]  # (an integer past 1e308 overflows)
        except OverflowError:
            out = [math.inf]
        if not all(math.isfinite(x) for x in out):
            self.fail(f"{what} has NaN or infinite values")
        parent[key] = out  # later readers (cameras, world matrices) see plain floats
        return out

    def number(self, parent: dict, key: str, what: str, default=None):
        if key not in parent:
            return default
        v = parent[key]
        try:
            f = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan
        except OverflowError:
            f = math.inf
        if not math.isfinite(f):
            self.fail(f"{what} must be a finite number, got {_show(v, 40)}")
        parent[key] = f
        return f


# --- container: GLB chunks, JSON ------------------------------------------------------------

def _read_file(ck: _Checker, path: Path) -> bytes:
    try:
        st = path.stat()
    except OSError as exc:
        ck.fail(f"cannot read the file ({exc.strerror})")
    if not stat.S_ISREG(st.st_mode):
        ck.fail("not a regular file")
    if st.st_size == 0:
        ck.fail("the file is empty")
    if st.st_size > MAX_FILE_BYTES:
        ck.fail(f"the file is {_bytes(st.st_size)}, over the {_bytes(MAX_FILE_BYTES)} limit")
    try:
        with open(path, "rb") as f:
            data = f.read(st.st_size + 1)  # (read(n) reserves n bytes up front)
    except OSError as exc:
        ck.fail(f"cannot read the file ({exc.strerror})")
    if len(data) > MAX_FILE_BYTES:
        ck.fail(f"the file is over the {_bytes(MAX_FILE_BYTES)} limit")
    return data


def _split_glb(ck: _Checker, data: bytes) -> tuple[bytes, bytes | None]:
    """The JSON chunk and the BIN chunk (or None) of a GLB."""
    if len(data) < 12:
        ck.fail(f"truncated GLB header ({len(data)} bytes, need 12)")
    magic, version, length = data[:4], *struct.unpack_from("<II", data, 4)
    if magic != _GLB_MAGIC:
        ck.fail("not a binary glTF file (bad magic)")
    if version != 2:
        ck.fail(f"GLB version {version} is not supported (need 2)")
    if length > len(data):
        ck.fail(f"truncated GLB: the header says {length} bytes, the file has {len(data)}")
    if length < 20:
        ck.fail(f"GLB length {length} leaves no room for the JSON chunk")
    offset, json_chunk, bin_chunk, n = 12, None, None, 0
    while offset < length:
        if offset + 8 > length:
            ck.fail(f"truncated GLB chunk header at byte {offset}")
        clen, ctype = struct.unpack_from("<II", data, offset)
        end = offset + 8 + clen
        if end > length:
            ck.fail(f"GLB chunk {n} at byte {offset} declares {clen} bytes, only {length - offset - 8} are left")
        body = data[offset + 8:end]
        if n == 0:
            if ctype != _CHUNK_JSON:
                ck.fail(f"the first GLB chunk must be JSON (type 0x{ctype:08x})")
            json_chunk = body
        elif ctype == _CHUNK_BIN:
            if bin_chunk is not None or n != 1:
                ck.fail(f"GLB chunk {n}: a BIN chunk must come second, and only once")
            bin_chunk = body
        # other chunk types are skipped, as the specification asks
        offset, n = end, n + 1
    if json_chunk is None:
        ck.fail("the GLB has no JSON chunk")
    return json_chunk, bin_chunk


def _reject_constant(token: str):
    raise ValueError(f"{token} is not valid JSON")


def _parse_json(ck: _Checker, raw: bytes) -> dict:
    if len(raw) > MAX_JSON_BYTES:
        ck.fail(f"the glTF JSON is {_bytes(len(raw))}, over the {_bytes(MAX_JSON_BYTES)} limit")
    raw = raw.rstrip(b" \t\r\n\x00")  # GLB padding (some writers pad with NUL)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        ck.fail(f"not a glTF file (the JSON is not UTF-8: {exc.reason} at byte {exc.start})")
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        ck.fail(f"the glTF JSON is nested too deeply (limit {MAX_JSON_DEPTH})")
    except ValueError as exc:  # JSONDecodeError, NaN/Infinity, ints of > 4300 digits
        ck.fail(f"not a glTF file (invalid JSON: {' '.join(str(exc).split())[:120]})")
    if not isinstance(doc, dict):
        ck.fail("not a glTF file (the JSON is not an object)")
    _check_depth(ck, doc)
    asset = doc.get("asset")
    if not isinstance(asset, dict) or "version" not in asset:
        ck.fail("not a glTF 2.0 file (no 'asset' with a 'version')")
    version = asset["version"]
    if not isinstance(version, str) or not version.startswith("2."):
        ck.fail(f"glTF version {_show(version, 20)} is not supported (need 2.x)")
    return doc


def _check_depth(ck: _Checker, doc) -> None:
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_JSON_DEPTH:
            ck.fail(f"the glTF JSON is nested too deeply (limit {MAX_JSON_DEPTH})")
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))


# --- buffers and URIs -----------------------------------------------------------------------

def resolve_uri(uri, folder: Path, what: str = "uri") -> Path:
    """The file a relative glTF URI names, if it stays inside `folder`; raises UserError
    (without the file name prefix) otherwise.  Data URIs are handled by the caller."""
    if not isinstance(uri, str) or not uri:
        raise UserError(f"{what} must be a non-empty string")
    if "\\" in uri or "\x00" in uri:
        raise UserError(f"{what} {_show(uri)} has a backslash or NUL (use '/' separators)")
    try:
        parts = urllib.parse.urlsplit(uri)
    except ValueError:
        raise UserError(f"{what} {_show(uri)} is not a valid URI") from None
    if parts.scheme:
        raise UserError(f"{what} {_show(uri)}: URIs with a scheme ({parts.scheme}:) are not allowed; "
                        "only files beside the scene")
    if parts.netloc or parts.query or parts.fragment:
        raise UserError(f"{what} {_show(uri)}: only a plain relative file path is allowed")
    rel = urllib.parse.unquote(parts.path)
    if "\\" in rel or "\x00" in rel:
        raise UserError(f"{what} {_show(uri)} has a backslash or NUL (use '/' separators)")
    if rel.startswith("/"):
        raise UserError(f"{what} {_show(uri)} is an absolute path; only files beside the scene are allowed")
    if ".." in rel.split("/"):
        raise UserError(f"{what} {_show(uri)} leaves the scene's folder ('..')")
    root = folder.resolve()
    target = (root / rel).resolve()
    if target != root and root not in target.parents:
        raise UserError(f"{what} {_show(uri)} leads outside the scene's folder (a symbolic link?)")
    return target


def _data_uri(ck: _Checker, uri: str, what: str) -> bytes:
    head, sep, payload = uri.partition(",")
    if not sep:
        ck.fail(f"{what}: malformed data URI (no ',')")
    if not head.lower().endswith(";base64"):
        ck.fail(f"{what}: only base64 data URIs are supported")
    if len(payload) // 4 * 3 > MAX_DATA_URI_BYTES:
        ck.fail(f"{what}: the data URI holds about {_bytes(len(payload) // 4 * 3)}, "
                f"over the {_bytes(MAX_DATA_URI_BYTES)} limit")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        ck.fail(f"{what}: the data URI is not valid base64")


def _load_buffer(ck: _Checker, buf: dict, i: int, bin_chunk: bytes | None) -> bytes:
    what = f"buffer {i}"
    length = ck.integer(buf, "byteLength", f"{what} byteLength", lo=1, hi=MAX_BUFFER_BYTES, required=True)
    if "uri" not in buf:
        if i != 0 or bin_chunk is None:
            ck.fail(f"{what} has no uri" + (" and the file has no BIN chunk" if i == 0 else ""))
        data = bin_chunk
        where = "the GLB BIN chunk"
    else:
        uri = buf["uri"]
        if isinstance(uri, str) and uri[:5].lower() == "data:":
            data = _data_uri(ck, uri, what)
            where = "its data URI"
        else:
            try:
                target = resolve_uri(uri, ck.folder, f"{what} uri")
            except UserError as exc:
                ck.fail(str(exc))
            try:
                st = target.stat()
            except OSError:
                ck.fail(f"{what}: file {_show(uri)} not found beside the scene")
            if not stat.S_ISREG(st.st_mode):
                ck.fail(f"{what}: {_show(uri)} is not a regular file")
            if st.st_size < length:
                ck.fail(f"{what}: {_show(uri)} has {st.st_size} bytes, the glTF declares {length}")
            try:
                with open(target, "rb") as f:
                    data = f.read(length)
            except OSError as exc:
                ck.fail(f"{what}: cannot read {_show(uri)} ({exc.strerror})")
            where = _show(uri)
    if len(data) < length:
        ck.fail(f"{what} declares {length} bytes, {where} has {len(data)}")
    return data[:length]


# --- the checker proper --------------------------------------------------------------------

def _primitive_triangles(mode: int, n: int) -> int:
    if mode == 4:
        return n // 3
    return max(0, n - 2) if mode in (5, 6) else 0


def _to_triangles(mode: int, idx: np.ndarray) -> np.ndarray:
    """Triangle list (M, 3) from a mode-4/5/6 index sequence (glTF 2.0, 3.7.2.1)."""
    if mode == 4:
        return idx.reshape(-1, 3)
    n = len(idx) - 2
    if n <= 0:
        return np.zeros((0, 3), dtype=idx.dtype)
    i = np.arange(n)
    if mode == 5:  # strip: {v_i, v_(i+1+i%2), v_(i+2-i%2)}
        return np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
    return np.stack([idx[i + 1], idx[i + 2], np.full(n, idx[0], dtype=idx.dtype)], axis=1)  # fan


class _Validator(_Checker):
    def __init__(self, path: Path, doc: dict, bin_chunk: bytes | None):
        super().__init__(path)
        self.doc = doc
        self.bin_chunk = bin_chunk
        d = doc
        self.buffers = [self.obj(b, f"buffer {i}") for i, b in enumerate(self.array(d, "buffers", "buffers"))]
        self.views = [self.obj(v, f"bufferView {i}") for i, v in enumerate(self.array(d, "bufferViews", "bufferViews"))]
        self.accessors = [self.obj(a, f"accessor {i}") for i, a in enumerate(self.array(d, "accessors", "accessors"))]
        self.meshes = [self.obj(m, f"mesh {i}") for i, m in enumerate(self.array(d, "meshes", "meshes"))]
        self.nodes = [self.obj(n, f"node {i}") for i, n in enumerate(self.array(d, "nodes", "nodes"))]
        self.cameras = [self.obj(c, f"camera {i}") for i, c in enumerate(self.array(d, "cameras", "cameras"))]
        self.scenes = [self.obj(s, f"scene {i}") for i, s in enumerate(self.array(d, "scenes", "scenes"))]
        self._buffer_data: dict[int, bytes] = {}
        self._checked_views: set[int] = set()

    # --- structure ---------------------------------------------------------------------
    def check_nodes(self) -> list[int]:
        """Check every node; returns the default scene's root nodes."""
        parent: dict[int, int] = {}
        for i, node in enumerate(self.nodes):
            what = f"node {i}"
            children = self.array(node, "children", f"{what} children")
            for k in range(len(children)):
                c = self.index({"c": children[k]}, "c", f"{what} child", len(self.nodes), "nodes")
                if c in parent:
                    self.fail(f"node {c} has two parents (nodes {parent[c]} and {i}); "
                              "glTF nodes form trees")
                if c == i:
                    self.fail(f"{what} is its own child")
                parent[c] = i
            self.index(node, "mesh", f"{what} mesh", len(self.meshes), "meshes")
            self.index(node, "camera", f"{what} camera", len(self.cameras), "cameras")
            self.numbers(node, "matrix", 16, f"{what} matrix")
            self.numbers(node, "translation", 3, f"{what} translation")
            self.numbers(node, "rotation", 4, f"{what} rotation")
            self.numbers(node, "scale", 3, f"{what} scale")
            if "matrix" in node and len(node["matrix"]) == 16:
                m = np.array(node["matrix"], dtype=float).reshape(4, 4).T
                if not np.allclose(m[3], (0.0, 0.0, 0.0, 1.0)):
                    self.fail(f"{what} matrix is not affine (last row must be 0 0 0 1)")
        if self.scenes:
            s = self.index(self.doc, "scene", "scene", len(self.scenes), "scenes", required=False)
            s = 0 if s is None else s
            roots_raw = self.array(self.scenes[s], "nodes", f"scene {s} nodes")
            roots = [self.index({"n": r}, "n", f"scene {s} node", len(self.nodes), "nodes") for r in roots_raw]
            if len(set(roots)) != len(roots):
                self.fail(f"scene {s} lists a root node twice")
            for r in roots:
                if r in parent:
                    self.fail(f"scene {s} root node {r} is also a child of node {parent[r]}")
        else:
            if "scene" in self.doc:
                self.fail("'scene' is given but the file has no scenes")
            roots = [i for i in range(len(self.nodes)) if i not in parent]  # a library: show it all
        for i, cam in enumerate(self.cameras):
            self.check_camera(i, cam)
        return roots

    def check_camera(self, i: int, cam: dict) -> None:
        what = f"camera {i}"
        kind = cam.get("type", "perspective")
        if kind not in ("perspective", "orthographic"):
            self.fail(f"{what} type must be 'perspective' or 'orthographic', got {_show(kind, 30)}")
        params = self.obj(cam.get(kind, {}), f"{what} {kind}")
        if kind == "perspective":
            yfov = self.number(params, "yfov", f"{what} yfov", default=math.radians(60))
            if not 0.0 < yfov < math.pi:
                self.fail(f"{what} yfov is {yfov}, out of range (0, pi) radians")
            self.number(params, "aspectRatio", f"{what} aspectRatio")
        else:
            for key in ("xmag", "ymag"):
                v = self.number(params, key, f"{what} {key}", default=1.0)
                if not v > 0.0:
                    self.fail(f"{what} {key} is {v}, must be > 0")
        self.number(params, "znear", f"{what} znear")
        self.number(params, "zfar", f"{what} zfar")

    # --- accessors ---------------------------------------------------------------------
    def buffer_data(self, b: int) -> bytes:
        if b not in self._buffer_data:
            data = _load_buffer(self, self.buffers[b], b, self.bin_chunk)
            total = sum(len(x) for x in self._buffer_data.values()) + len(data)
            if total > MAX_BUFFER_BYTES:
                self.fail(f"the buffers add up to {_bytes(total)}, over the {_bytes(MAX_BUFFER_BYTES)} limit")
            self._buffer_data[b] = data
        return self._buffer_data[b]

    def check_view(self, v: int) -> dict:
        view = self.views[v]
        if v not in self._checked_views:
            what = f"bufferView {v}"
            b = self.index(view, "buffer", f"{what} buffer", len(self.buffers), "buffers", required=True)
            blen = self.integer(self.buffers[b], "byteLength", f"buffer {b} byteLength", lo=1,
                                hi=MAX_BUFFER_BYTES, required=True)
            off = self.integer(view, "byteOffset", f"{what} byteOffset", default=0)
            length = self.integer(view, "byteLength", f"{what} byteLength", lo=1, required=True)
            if off + length > blen:
                self.fail(f"{what} spans bytes {off}..{off + length} of buffer {b}, which has {blen}")
            self.integer(view, "byteStride", f"{what} byteStride", lo=4, hi=252)
            if view.get("byteStride", 4) % 4:
                self.fail(f"{what} byteStride {view['byteStride']} is not a multiple of 4")
            self._checked_views.add(v)
        return view

    def check_accessor(self, a: int, what: str, need: tuple[tuple[int, ...], str, str]) -> tuple[str, int, int]:
        """Check accessor `a`: its types against `need` (allowed componentTypes, the type,
        a description), its extent against its bufferView; returns (dtype, components, count)."""
        acc = self.accessors[a]
        what = f"accessor {a} ({what})"
        ctype = self.integer(acc, "componentType", f"{what} componentType", required=True)
        if ctype not in COMPONENT_TYPES:
            self.fail(f"{what} componentType {ctype} is not one of {', '.join(map(str, COMPONENT_TYPES))}")
        kind = acc.get("type")
        if not isinstance(kind, str) or kind not in ACCESSOR_TYPES:
            self.fail(f"{what} type {_show(kind, 20)} is not one of {', '.join(ACCESSOR_TYPES)}")
        if ctype not in need[0] or kind != need[1]:
            self.fail(f"{what} must be {need[2]}, got {kind} of componentType {ctype}")
        count = self.integer(acc, "count", f"{what} count", lo=1, required=True)
        if "sparse" in acc:
            self.fail(f"{what} is sparse; sparse accessors are not supported")
        if "bufferView" not in acc:
            self.fail(f"{what} has no bufferView (zero-filled or extension-decoded data is not supported)")
        v = self.index(acc, "bufferView", f"{what} bufferView", len(self.views), "bufferViews")
        view = self.check_view(v)
        off = self.integer(acc, "byteOffset", f"{what} byteOffset", default=0)
        comps = ACCESSOR_TYPES[kind]
        elem = np.dtype(COMPONENT_TYPES[ctype]).itemsize * comps
        stride = view.get("byteStride", elem)
        if stride < elem:
            self.fail(f"{what}: bufferView {v} byteStride {stride} is smaller than the element ({elem} bytes)")
        need = off + stride * (count - 1) + elem
        if need > view["byteLength"]:
            self.fail(f"{what} needs {need} bytes ({count} x {kind} at stride {stride}, offset {off}), "
                      f"bufferView {v} has {view['byteLength']}")
        return COMPONENT_TYPES[ctype], comps, count

    def read_accessor(self, a: int) -> np.ndarray:
        """(count, components) array of accessor `a` (already checked)."""
        acc = self.accessors[a]
        view = self.views[acc["bufferView"]]
        dtype = np.dtype(COMPONENT_TYPES[acc["componentType"]])
        comps = ACCESSOR_TYPES[acc["type"]]
        count = acc["count"]
        elem = dtype.itemsize * comps
        stride = view.get("byteStride", elem)
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        data = self.buffer_data(view["buffer"])
        span = stride * (count - 1) + elem
        raw = np.frombuffer(data, dtype=np.uint8, count=span, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, elem), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, comps)

    # --- meshes ------------------------------------------------------------------------
    def mesh_primitives(self, m: int) -> list[tuple[int, int, int | None, int, int]]:
        """Triangle primitives of mesh m, checked:
        [(j, POSITION accessor, index accessor or None, mode, index or vertex count)]."""
        mesh = self.meshes[m]
        label = f"mesh {m}" + (f" {_show(mesh['name'], 40)}" if isinstance(mesh.get("name"), str) else "")
        prims = self.array(mesh, "primitives", f"{label} primitives")
        out = []
        for j, p in enumerate(prims):
            what = f"{label} primitive {j}"
            p = self.obj(p, what)
            mode = self.integer(p, "mode", f"{what} mode", lo=0, hi=6, default=4)
            attrs = self.obj(p.get("attributes"), f"{what} attributes")
            pa = self.index(attrs, "POSITION", f"{what} POSITION", len(self.accessors), "accessors",
                            required=True)
            ia = self.index(p, "indices", f"{what} indices", len(self.accessors), "accessors")
            if mode not in TRIANGLE_MODES:
                continue  # points and lines are not drawn
            _, _, n = self.check_accessor(pa, f"{what} POSITION", ((5126,), "VEC3", "VEC3 float (5126)"))
            if ia is not None:
                _, _, n = self.check_accessor(ia, f"{what} indices", (INDEX_TYPES, "SCALAR",
                                                                        "SCALAR unsigned byte, short or int"))
            if mode == 4 and n % 3:
                self.fail(f"{what}: {n} {'indices' if ia is not None else 'vertices'} "
                          "do not make whole triangles (not a multiple of 3)")
            out.append((j, pa, ia, mode, n))
        return out

    def run(self) -> SafeGltf:
        roots = self.check_nodes()
        # primitives of every mesh the default scene uses, and what the scene adds up to
        mesh_prims: dict[int, list] = {}
        verts = tris = nodes = 0
        stack = list(roots)
        while stack:
            i = stack.pop()
            nodes += 1
            if nodes > MAX_NODES:
                self.fail(f"the scene has more than {MAX_NODES} nodes")
            node = self.nodes[i]
            stack.extend(node.get("children", []))
            m = node.get("mesh")
            if m is None:
                continue
            if m not in mesh_prims:
                mesh_prims[m] = self.mesh_primitives(m)
                if sum(len(p) for p in mesh_prims.values()) > MAX_PRIMITIVES:
                    self.fail(f"the scene has more than {MAX_PRIMITIVES} primitives")
            for _, pa, _, mode, n in mesh_prims[m]:
                verts += self.accessors[pa]["count"]
                tris += _primitive_triangles(mode, n)
        if verts > MAX_VERTICES or tris > MAX_TRIANGLES:
            self.fail(f"the scene would have {verts:,} vertices and {tris:,} triangles (instances "
                      f"counted), over the limits of {MAX_VERTICES:,} and {MAX_TRIANGLES:,}")
        if tris == 0:
            if not self.nodes or not roots:
                self.fail("the scene is empty (no nodes)")
            if not mesh_prims:
                self.fail("the scene has no meshes")
            self.fail("the scene has no triangles to render (points and lines are not drawn)")
        arrays = self.all_mesh_arrays(mesh_prims)
        visits = self.world_matrices(roots)
        return SafeGltf(self.doc, self.flattened(visits, arrays), verts, tris,
                        lambda: self.clean_glb(visits, arrays))

    def all_mesh_arrays(self, mesh_prims: dict) -> dict:
        """mesh index -> (positions, triangles), or None for a mesh without triangles; read in
        mesh order, so that of several bad meshes the first is the one named."""
        return {m: self.mesh_arrays(m, mesh_prims[m]) for m in sorted(mesh_prims)}

    def flattened(self, visits, arrays: dict) -> list:
        """(node name, world-space float32 positions, uint32 triangles, mesh name) per mesh
        node, in the order of `visits` (the order trimesh loads the clean GLB in: the same
        scene either way). A node without a name is called after its mesh, a mesh without
        one mesh_<index>. Positions are transformed in float64, then rounded once."""
        out = []
        for i, world in visits:
            node = self.nodes[i]
            m = node.get("mesh")
            if arrays.get(m) is None:
                continue
            pos, tri = arrays[m]
            world_pos = pos.astype(np.float64) @ world[:3, :3].T + world[:3, 3]
            mesh_name = self.meshes[m].get("name")
            mesh_name = mesh_name if isinstance(mesh_name, str) and mesh_name else f"mesh_{m}"
            name = node["name"] if isinstance(node.get("name"), str) and node["name"] else mesh_name
            out.append((name, np.ascontiguousarray(world_pos, dtype=np.float32), tri, mesh_name))
        return out

    def mesh_arrays(self, m: int, prims) -> tuple[np.ndarray, np.ndarray] | None:
        """Mesh m's primitives merged: float32 positions (N,3) and uint32 triangles (M,3)."""
        mesh = self.meshes[m]
        label = _show(mesh["name"], 40) if isinstance(mesh.get("name"), str) else str(m)
        positions, triangles, base = [], [], 0
        for j, pa, ia, mode, _ in prims:
            pos = self.read_accessor(pa).astype(np.float32, copy=False)
            if not np.all(np.isfinite(pos)):
                bad = int(np.argmin(np.all(np.isfinite(pos), axis=1)))
                self.fail(f"mesh {label} primitive {j}: vertex {bad} has a NaN or infinite position")
            if ia is not None:
                idx = self.read_accessor(ia).reshape(-1).astype(np.uint32)
                top = int(idx.max())
                if top >= len(pos):
                    self.fail(f"mesh {label} primitive {j}: index {top} is out of range "
                              f"({len(pos)} vertices)")
            else:
                idx = np.arange(len(pos), dtype=np.uint32)
            tri = _to_triangles(mode, idx)
            if len(tri) == 0:
                continue
            positions.append(pos)
            triangles.append(tri.astype(np.uint32) + np.uint32(base))
            base += len(pos)
        if not triangles:
            return None
        return np.concatenate(positions), np.concatenate(triangles)

    def world_matrices(self, roots: list[int]) -> list[tuple[int, np.ndarray]]:
        """(node, world matrix) in the order trimesh's loader visits the tree (depth first,
        last child first), composed as trimesh composes them: each local matrix is
        matrix @ T @ R @ S; a root's is its world matrix; below the roots near-identity ones
        are skipped and a path of up to MULTI_DOT_DEPTH matrices is multiplied with multi_dot
        (so shallow scenes load bit for bit as they always did), a deeper one step by step
        from its parent's world matrix."""
        eye = np.eye(4)
        out = []
        stack = [(r, [], eye, 1) for r in roots]
        with np.errstate(all="ignore"):  # an overflow is reported below, not warned about
            while stack:
                i, chain, parent_world, depth = stack.pop()
                node = self.nodes[i]
                local = np.array(node["matrix"], dtype=np.float64).reshape((4, 4)).T if "matrix" in node else eye
                if "translation" in node:
                    local = np.dot(local, _translation_matrix(node["translation"]))
                if "rotation" in node:
                    local = np.dot(local, _quaternion_matrix(np.reshape(node["rotation"], 4)[[3, 0, 1, 2]]))
                if "scale" in node:
                    local = np.dot(local, np.diag(np.concatenate((node["scale"], [1.0]))))
                if chain is not None:
                    chain = chain + [local] if np.abs(local - eye).max() > 1e-8 else chain
                    if len(chain) > MULTI_DOT_DEPTH:
                        chain = None
                if depth == 1:
                    world = local  # a root's own matrix, unfiltered
                elif chain is None:
                    world = np.dot(parent_world, local)
                else:
                    world = eye if not chain else chain[0] if len(chain) == 1 else np.linalg.multi_dot(chain)
                if not np.all(np.isfinite(world)):
                    self.fail(f"node {i}: its world transform overflows (NaN or infinite)")
                out.append((i, world))
                stack.extend((c, chain, world, depth + 1) for c in node.get("children", []))
        return out

    def clean_glb(self, visits, arrays: dict) -> bytes:
        blob = bytearray()
        views, accessors, meshes, new_mesh = [], [], [], {}

        def add(arr: np.ndarray, ctype: int, kind: str) -> int:
            blob.extend(b"\0" * (-len(blob) % 4))
            data = np.ascontiguousarray(arr).tobytes()
            views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
            blob.extend(data)
            accessors.append({"bufferView": len(views) - 1, "componentType": ctype,
                              "count": int(arr.shape[0]), "type": kind})
            return len(accessors) - 1

        for m in sorted(arrays):
            if arrays[m] is None:
                continue
            pos, tri = arrays[m]
            prim = {"attributes": {"POSITION": add(pos.astype("<f4"), 5126, "VEC3")},
                    "indices": add(tri.reshape(-1).astype("<u4"), 5125, "SCALAR"), "mode": 4}
            entry = {"primitives": [prim]}
            name = self.meshes[m].get("name")
            if isinstance(name, str):
                entry["name"] = name
            new_mesh[m] = len(meshes)
            meshes.append(entry)
        # The node tree is flattened here: each mesh node becomes a root with its world
        # matrix.  trimesh multiplies the matrices of a node's whole path with multi_dot,
        # whose chain-order search is cubic in the depth: a deep chain of nodes would hang it.
        nodes = [{"name": n["name"]} if isinstance(n.get("name"), str) else {} for n in self.nodes]
        scene_roots = []
        for i, world in visits:
            m = self.nodes[i].get("mesh")
            if m in new_mesh:
                nodes[i]["mesh"] = new_mesh[m]
                nodes[i]["matrix"] = [float(x) for x in world.T.reshape(-1)]
                scene_roots.append(i)
        scene_roots.reverse()  # trimesh walks the roots last first: keep the file's draw order
        blob.extend(b"\0" * (-len(blob) % 4))
        doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": scene_roots}], "nodes": nodes,
               "meshes": meshes, "accessors": accessors, "bufferViews": views,
               "buffers": [{"byteLength": len(blob)}]}
        js = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
        js += b" " * (-len(js) % 4)
        body = struct.pack("<II", len(js), _CHUNK_JSON) + js + struct.pack("<II", len(blob), _CHUNK_BIN) + blob
        return _GLB_MAGIC + struct.pack("<II", 2, 12 + len(body)) + body


def _translation_matrix(t) -> np.ndarray:
    m = np.identity(4)
    m[:3, 3] = np.asarray(t, dtype=np.float64)[:3]
    return m


_QUAT_EPS = np.finfo(np.float64).eps * 4.0


def _quaternion_matrix(q) -> np.ndarray:
    """4x4 rotation of the quaternion q = (w, x, y, z) of any length (the usual formula, with
    q scaled by sqrt(2 / |q|^2) so that no division is left); identity below _QUAT_EPS.
    Rounded the way trimesh's is, which these scenes were loaded with before: the same
    world matrices to the bit."""
    q = np.array(q, dtype=np.float64)
    n = np.dot(q * q, np.ones(4))  # |q|^2 summed as trimesh sums it
    if n < _QUAT_EPS:
        return np.identity(4)
    w, x, y, z = q * math.sqrt(2.0 / n)
    m = np.identity(4)
    m[0, :3] = 1.0 - y * y - z * z, x * y - z * w, x * z + y * w
    m[1, :3] = x * y + z * w, 1.0 - x * x - z * z, y * z - x * w
    m[2, :3] = x * z - y * w, y * z + x * w, 1.0 - x * x - y * y
    return m


def check_gltf(path) -> SafeGltf:
    """Validate a .gltf/.glb file (and the buffers it references) without trusting any of
    it; returns its JSON and its flattened geometry (and, on request, a clean geometry-only
    GLB).  Raises UserError."""
    path = Path(path)
    ck = _Checker(path)
    data = _read_file(ck, path)
    if data[:4] == _GLB_MAGIC:
        raw, bin_chunk = _split_glb(ck, data)
    elif path.suffix.lower() == ".glb":
        ck.fail("not a binary glTF file (bad magic)")
    else:
        raw, bin_chunk = data, None
    doc = _parse_json(ck, raw)
    return _Validator(path, doc, bin_chunk).run()
