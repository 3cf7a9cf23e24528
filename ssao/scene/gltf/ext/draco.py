"""KHR_draco_mesh_compression: primitives whose geometry is a Draco bitstream (gltf-transform
draco, Blender's exporter), decoded by DracoPy (pip extra [compression]).

Draco's decoder allocates what the bitstream's header claims. So before it runs, the header is
read here (the face and vertex counts of the sequential and edgebreaker codecs, Draco
bitstream 1.x to 2.2) and checked against the glTF accessors and the limits: a buffer that
claims 10^9 vertices is refused without allocating anything."""
from __future__ import annotations

import struct

import numpy as np

from .. import limits
from ..accessors import dequantize
from ..validation import Checker, show
from . import missing_decoder

NAME = "KHR_draco_mesh_compression"


class _Bits:
    """A bounded little-endian reader of a Draco header."""

    def __init__(self, ck: Checker, data: bytes, what: str):
        self.ck, self.data, self.pos, self.what = ck, data, 0, what

    def take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            self.ck.fail(f"{self.what}: the Draco data is truncated (header at byte {self.pos})")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u8(self) -> int:
        return self.take(1)[0]

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def varint(self) -> int:
        value = shift = 0
        for _ in range(5):  # Draco's varUI32: at most 5 bytes
            b = self.u8()
            value |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return value
        self.ck.fail(f"{self.what}: the Draco data has a malformed number in its header")

    def skip_metadata(self) -> None:
        """Draco's metadata block: each attribute's metadata, then the geometry's."""
        for _ in range(self.varint()):
            self.varint()  # the attribute's unique id
            self._skip_tree()
        self._skip_tree()

    def _skip_tree(self) -> None:
        """One metadata tree, written depth first: [name] entries (u8-sized key, varint-sized
        value), then the number of sub-metadata that follow. Iterative, as Draco reads it."""
        pending = [False]  # True: a sub-metadata, which starts with its name
        while pending:
            if pending.pop():
                self.take(self.u8())
            for _ in range(self.varint()):
                self.take(self.u8())
                self.take(self.varint())
            subs = self.varint()
            if subs > len(self.data) - self.pos:
                self.ck.fail(f"{self.what}: the Draco metadata is malformed")
            pending.extend([True] * subs)


def header_counts(ck: Checker, data: bytes, what: str) -> tuple[int, int]:
    """(faces, vertices) a Draco mesh bitstream declares (for edgebreaker the encoded
    vertices, which attribute seams may multiply up to 3 x faces)."""
    r = _Bits(ck, data, what)
    if r.take(5) != b"DRACO":
        ck.fail(f"{what}: not Draco data (no DRACO magic)")
    major, minor = r.u8(), r.u8()
    version = (major, minor)
    if not (1, 0) <= version <= (2, 2):
        ck.fail(f"{what}: Draco bitstream version {major}.{minor} is not supported (1.0 to 2.2)")
    kind, method = r.u8(), r.u8()
    flags = r.u16()
    if kind != 1:
        ck.fail(f"{what}: the Draco data is a point cloud, not a triangle mesh")
    if flags & 0x8000 and version >= (1, 3):
        r.skip_metadata()
    old = version < (2, 2)
    if method == 0:  # sequential
        faces = r.u32() if old else r.varint()
        verts = r.u32() if old else r.varint()
    elif method == 1:  # edgebreaker
        r.u8()  # traversal decoder type
        if old:
            r.u32()  # new vertices (bitstreams before 2.2)
        verts = r.u32() if version < (2, 0) else r.varint()
        faces = r.u32() if version < (2, 0) else r.varint()
    else:
        ck.fail(f"{what}: unknown Draco encoding method {method}")
    return faces, verts


def _decoder():
    try:
        import DracoPy
    except ImportError:
        return None
    return DracoPy


def check(ck: Checker, prim: dict, what: str, n_views: int, n_accessors: int) -> dict:
    """The primitive's checked extension object: its bufferView and attribute ids."""
    ext = ck.obj(prim["extensions"][NAME], f"{what} {NAME}")
    ck.index(ext, "bufferView", f"{what} {NAME} bufferView", n_views, "bufferViews", required=True)
    attrs = ck.obj(ext.get("attributes"), f"{what} {NAME} attributes")
    for sem in attrs:
        ck.integer(attrs, sem, f"{what} {NAME} attribute {show(sem, 30)}", hi=255, required=True)
    if "POSITION" not in attrs:
        ck.fail(f"{what} {NAME} has no POSITION attribute")
    return ext


def decode(ck: Checker, views, accessors, prim: dict, ext: dict, what: str,
           semantics: list[str]) -> tuple[dict, np.ndarray]:
    """Decode a checked Draco primitive: {semantic: float32 (count, comps)} for `semantics`
    (those the extension holds) and the uint32 triangle indices (M*3,)."""
    view_index = ext["bufferView"]
    view = views.check_view(view_index)
    data, base, _ = views.data(view_index)
    blob = bytes(data[base:base + view["byteLength"]])
    faces, verts = header_counts(ck, blob, f"{what} {NAME}")
    pos_acc = accessors.items[prim["attributes"]["POSITION"]]
    n_points = pos_acc["count"]
    if "indices" in prim and accessors.items[prim["indices"]]["count"] != 3 * faces:
        ck.fail(f"{what}: the Draco data holds {faces:,} triangles, the indices accessor "
                f"{accessors.items[prim['indices']]['count']:,} indices")
    if faces > limits.MAX_TRIANGLES or verts > n_points or verts > 3 * max(faces, 1):
        ck.fail(f"{what}: the Draco data claims {faces:,} triangles and {verts:,} vertices; the "
                f"accessors have {n_points:,} vertices (limit {limits.MAX_TRIANGLES:,} triangles)")
    lib = _decoder()
    if lib is None:
        missing_decoder(ck, NAME, "DracoPy")
    views.reserve_decoded(faces * 12 + n_points * 4 * 16, what)
    try:
        mesh = lib.decode(blob)
    except Exception as exc:  # DracoPy raises ValueError, FileTypeException, ...
        ck.fail(f"{what}: the Draco data does not decode ({type(exc).__name__}: "
                f"{' '.join(str(exc).split())[:80]})")
    tri = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1)
    if len(tri) != 3 * faces or (len(tri) and (tri.min() < 0 or tri.max() >= n_points)):
        ck.fail(f"{what}: the decoded Draco mesh does not match its accessors")
    out = {}
    for sem in semantics:
        acc = accessors.items[prim["attributes"][sem]]
        att = mesh.get_attribute_by_unique_id(ext["attributes"][sem])
        arr = None if att is None else np.asarray(att["data"])
        comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}.get(acc["type"], 0)
        if arr is None or arr.size != acc["count"] * comps:
            ck.fail(f"{what}: the Draco data has no {sem} attribute of {acc['count']} x {acc['type']}")
        arr = arr.reshape(acc["count"], comps)
        if acc["componentType"] != 5126:
            dtype = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32}
            arr = dequantize(arr.astype(dtype[acc["componentType"]]), acc.get("normalized", False))
        out[sem] = np.ascontiguousarray(arr, dtype=np.float32)
    return out, tri.astype(np.uint32)
