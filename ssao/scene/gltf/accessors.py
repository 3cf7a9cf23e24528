"""Buffer views and accessors: every component type glTF allows, normalized or not
(KHR_mesh_quantization), byte strides, sparse accessors and accessors without a bufferView.
Every extent is checked against the bytes that exist before anything is allocated."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import limits
from .validation import Checker, load_buffer, nbytes, show

# componentType -> numpy dtype (little endian)
COMPONENT_TYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
COMPONENT_NAMES = {5120: "byte", 5121: "unsigned byte", 5122: "short", 5123: "unsigned short",
                   5125: "unsigned int", 5126: "float"}
INDEX_TYPES = (5121, 5123, 5125)
ACCESSOR_TYPES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

# (componentType, normalized) pairs allowed per vertex attribute: glTF 2.0 (3.7.2.1) and
# KHR_mesh_quantization's table, which widens POSITION, NORMAL, TANGENT and TEXCOORD_n; and a
# description for error messages.
FLOAT = {(5126, False)}
QUANTIZED = {(c, n) for c in (5120, 5121, 5122, 5123) for n in (False, True)}
SIGNED_NORMALIZED = {(5120, True), (5122, True)}
_Q = "or (KHR_mesh_quantization) byte, unsigned byte, short or unsigned short, normalized or not"
ATTRIBUTE_FORMATS = {
    "POSITION": (("VEC3",), FLOAT | QUANTIZED, f"VEC3 float (5126), {_Q}"),
    "NORMAL": (("VEC3",), FLOAT | SIGNED_NORMALIZED, "VEC3 float (5126) or normalized byte or short"),
    "TANGENT": (("VEC4",), FLOAT | SIGNED_NORMALIZED, "VEC4 float (5126) or normalized byte or short"),
    "TEXCOORD": (("VEC2",), FLOAT | QUANTIZED, f"VEC2 float (5126), {_Q}"),
    "COLOR": (("VEC3", "VEC4"), FLOAT | {(5121, True), (5123, True)},
              "VEC3 or VEC4 float (5126), or normalized unsigned byte or short"),
}
INDEX_FORMAT = (("SCALAR",), {(c, False) for c in INDEX_TYPES}, "SCALAR unsigned byte, short or int")


def attribute_format(semantic: str):
    """The allowed (types, formats) of an attribute semantic, or None for one ssao does not read."""
    base = semantic.split("_", 1)[0] if semantic.startswith(("TEXCOORD_", "COLOR_")) else semantic
    return ATTRIBUTE_FORMATS.get(base)


def dequantize(raw: np.ndarray, normalized: bool) -> np.ndarray:
    """float32 values of raw components: normalized integers as glTF 2.0 (3.11) maps them
    (c / max, and at least -1 for signed types), others as they are."""
    if raw.dtype == np.float32:
        return raw
    if not normalized:
        return raw.astype(np.float32)
    top = float(np.iinfo(raw.dtype).max)
    out = raw.astype(np.float32) / np.float32(top)
    if np.issubdtype(raw.dtype, np.signedinteger):
        np.maximum(out, np.float32(-1.0), out=out)
    return out


@dataclass(frozen=True)
class Format:
    """What an accessor holds: numpy dtype, components per element, count, normalized."""

    dtype: np.dtype
    comps: int
    count: int
    normalized: bool
    component_type: int


class Views:
    """Buffers and bufferViews of one file, their bytes loaded on first use. `decoders` maps a
    bufferView extension name to fn(views, view index, extension object) -> (bytes, stride):
    meshopt's compressed views are read through it."""

    def __init__(self, ck: Checker, doc: dict, bin_chunk: bytes | None):
        self.ck = ck
        self.bin_chunk = bin_chunk
        self.buffers = [ck.obj(b, f"buffer {i}") for i, b in enumerate(ck.array(doc, "buffers", "buffers"))]
        self.views = [ck.obj(v, f"bufferView {i}") for i, v in enumerate(ck.array(doc, "bufferViews", "bufferViews"))]
        self._data: dict[int, bytes] = {}
        self._checked: set[int] = set()
        self._decoded: dict[int, tuple[bytes, int | None]] = {}
        self.decoded_bytes = 0
        self.decoders: dict[str, Callable] = {}

    def buffer_data(self, b: int) -> bytes:
        if b not in self._data:
            data = load_buffer(self.ck, self.buffers[b], b, self.bin_chunk)
            total = sum(len(x) for x in self._data.values()) + len(data)
            if total > limits.MAX_BUFFER_BYTES:
                self.ck.fail(f"the buffers add up to {nbytes(total)}, over the {nbytes(limits.MAX_BUFFER_BYTES)} limit")
            self._data[b] = data
        return self._data[b]

    def buffer_length(self, b: int) -> int:
        return self.ck.integer(self.buffers[b], "byteLength", f"buffer {b} byteLength", lo=1,
                               hi=limits.MAX_BUFFER_BYTES, required=True)

    def check_view(self, v: int) -> dict:
        view = self.views[v]
        if v not in self._checked:
            ck, what = self.ck, f"bufferView {v}"
            b = ck.index(view, "buffer", f"{what} buffer", len(self.buffers), "buffers", required=True)
            blen = self.buffer_length(b)
            off = ck.integer(view, "byteOffset", f"{what} byteOffset", default=0)
            length = ck.integer(view, "byteLength", f"{what} byteLength", lo=1, required=True)
            if off + length > blen:
                ck.fail(f"{what} spans bytes {off}..{off + length} of buffer {b}, which has {blen}")
            ck.integer(view, "byteStride", f"{what} byteStride", lo=4, hi=252)
            if view.get("byteStride", 4) % 4:
                ck.fail(f"{what} byteStride {view['byteStride']} is not a multiple of 4")
            self._checked.add(v)
        return view

    def data(self, v: int) -> tuple[bytes, int, int | None]:
        """(bytes, offset of the view in them, byteStride or None) of checked view v."""
        view = self.views[v]
        for name, ext in (view.get("extensions") or {}).items() if isinstance(view.get("extensions"), dict) else ():
            decode = self.decoders.get(name)
            if decode is not None:
                if v not in self._decoded:
                    self._decoded[v] = decode(self, v, ext)
                data, stride = self._decoded[v]
                return data, 0, stride
        return self.buffer_data(view["buffer"]), view.get("byteOffset", 0), view.get("byteStride")

    def reserve_decoded(self, n: int, what: str) -> None:
        """Count n more decoded bytes against MAX_DECODED_BYTES, before they are allocated."""
        self.decoded_bytes += n
        if self.decoded_bytes > limits.MAX_DECODED_BYTES:
            self.ck.fail(f"{what}: decoding would take the scene to {nbytes(self.decoded_bytes)} of decoded "
                         f"data, over the {nbytes(limits.MAX_DECODED_BYTES)} limit")


class Accessors:
    """Checks and reads the accessors of one file."""

    def __init__(self, ck: Checker, doc: dict, views: Views):
        self.ck = ck
        self.views = views
        self.items = [ck.obj(a, f"accessor {i}") for i, a in enumerate(ck.array(doc, "accessors", "accessors"))]

    def format(self, a: int, what: str, kinds, formats, text: str, need_data: bool = True) -> Format:
        """Check accessor `a` (its type against `kinds`, its (componentType, normalized)
        against `formats`, its extent against its bufferView and sparse storage); `need_data`
        False for accessors an extension fills (Draco). Returns its Format."""
        ck, acc = self.ck, self.items[a]
        what = f"accessor {a} ({what})"
        ctype = ck.integer(acc, "componentType", f"{what} componentType", required=True)
        if ctype not in COMPONENT_TYPES:
            ck.fail(f"{what} componentType {ctype} is not one of {', '.join(map(str, COMPONENT_TYPES))}")
        kind = acc.get("type")
        if not isinstance(kind, str) or kind not in ACCESSOR_TYPES:
            ck.fail(f"{what} type {show(kind, 20)} is not one of {', '.join(ACCESSOR_TYPES)}")
        normalized = acc.get("normalized", False)
        if not isinstance(normalized, bool):
            ck.fail(f"{what} normalized must be true or false, got {show(normalized, 20)}")
        if kind not in kinds or (ctype, normalized) not in formats:
            got = f"{'normalized ' if normalized else ''}{kind} of componentType {ctype}"
            ck.fail(f"{what} must be {text}, got {got}")
        count = ck.integer(acc, "count", f"{what} count", lo=1, required=True)
        comps = ACCESSOR_TYPES[kind]
        dtype = np.dtype(COMPONENT_TYPES[ctype])
        elem = dtype.itemsize * comps
        if "bufferView" in acc and need_data:
            v = ck.index(acc, "bufferView", f"{what} bufferView", len(self.views.views), "bufferViews")
            view = self.views.check_view(v)
            off = ck.integer(acc, "byteOffset", f"{what} byteOffset", default=0)
            stride = view.get("byteStride", elem)
            if stride < elem:
                ck.fail(f"{what}: bufferView {v} byteStride {stride} is smaller than the element ({elem} bytes)")
            need = off + stride * (count - 1) + elem
            if need > view["byteLength"]:
                ck.fail(f"{what} needs {need} bytes ({count} x {kind} at stride {stride}, offset {off}), "
                        f"bufferView {v} has {view['byteLength']}")
        elif count * elem > limits.MAX_BUFFER_BYTES:  # zeros (and sparse values), or an extension's data
            ck.fail(f"{what}: {count:,} x {kind} is {nbytes(count * elem)}, over the "
                    f"{nbytes(limits.MAX_BUFFER_BYTES)} limit")
        if "sparse" in acc and need_data:
            self._check_sparse(acc, what, count, elem)
        return Format(dtype, comps, count, normalized, ctype)

    def _check_sparse(self, acc: dict, what: str, count: int, elem: int) -> None:
        ck = self.ck
        sp = ck.obj(acc["sparse"], f"{what} sparse")
        n = ck.integer(sp, "count", f"{what} sparse count", lo=1, hi=count, required=True)
        for part, size in (("indices", None), ("values", elem)):
            obj = ck.obj(sp.get(part), f"{what} sparse {part}")
            v = ck.index(obj, "bufferView", f"{what} sparse {part} bufferView", len(self.views.views),
                         "bufferViews", required=True)
            view = self.views.check_view(v)
            off = ck.integer(obj, "byteOffset", f"{what} sparse {part} byteOffset", default=0)
            if size is None:
                it = ck.integer(obj, "componentType", f"{what} sparse indices componentType", required=True)
                if it not in INDEX_TYPES:
                    ck.fail(f"{what} sparse indices componentType {it} is not 5121, 5123 or 5125")
                size = np.dtype(COMPONENT_TYPES[it]).itemsize
            if off + n * size > view["byteLength"]:
                ck.fail(f"{what} sparse {part} need {off + n * size} bytes, bufferView {v} has "
                        f"{view['byteLength']}")

    def _strided(self, v: int, off: int, count: int, dtype: np.dtype, comps: int) -> np.ndarray:
        data, base, stride = self.views.data(v)
        elem = dtype.itemsize * comps
        stride = stride or elem
        span = stride * (count - 1) + elem
        raw = np.frombuffer(data, dtype=np.uint8, count=span, offset=base + off)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, elem), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, comps)

    def read(self, a: int) -> np.ndarray:
        """(count, components) array of checked accessor `a` in its own component type."""
        acc = self.items[a]
        dtype = np.dtype(COMPONENT_TYPES[acc["componentType"]])
        comps = ACCESSOR_TYPES[acc["type"]]
        count = acc["count"]
        if "bufferView" in acc:
            out = self._strided(acc["bufferView"], acc.get("byteOffset", 0), count, dtype, comps)
        else:
            out = np.zeros((count, comps), dtype=dtype)  # glTF 2.0 3.6.2.3: zeros, then sparse
        if "sparse" in acc:
            out = self._apply_sparse(a, acc, out)
        return out

    def _apply_sparse(self, a: int, acc: dict, out: np.ndarray) -> np.ndarray:
        sp = acc["sparse"]
        n = sp["count"]
        ind, val = sp["indices"], sp["values"]
        idt = np.dtype(COMPONENT_TYPES[ind["componentType"]])
        where = self._strided(ind["bufferView"], ind.get("byteOffset", 0), n, idt, 1).reshape(-1).astype(np.int64)
        if np.any(where >= len(out)) or np.any(np.diff(where) <= 0):
            self.ck.fail(f"accessor {a} sparse indices must increase strictly and stay below its count "
                         f"({len(out)})")
        values = self._strided(val["bufferView"], val.get("byteOffset", 0), n, out.dtype, out.shape[1])
        out = np.array(out, copy=True)
        out[where] = values
        return out

    def read_float(self, a: int) -> np.ndarray:
        """Checked accessor `a` as float32, dequantized."""
        return dequantize(self.read(a), self.items[a].get("normalized", False))
