"""Validation of the container: the file, its GLB chunks and JSON, URIs and buffers; and
`Checker`, the typed field access every part of the reader uses. Each failure is a
UserError of one line that names the file and the item."""
from __future__ import annotations

import base64
import binascii
import json
import math
import stat
import struct
import urllib.parse
from pathlib import Path

from ...errors import UserError
from . import limits

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

def show(text, limit: int = 80) -> str:
    """A value for an error message: one line, bounded length."""
    s = repr(text)
    return s if len(s) <= limit else s[:limit - 3] + "..."


def nbytes(n: int) -> str:
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} bytes"


class Checker:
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
            self.fail(f"{what} must be a JSON object, got {show(value, 40)}")
        return value

    def array(self, parent: dict, key: str, what: str) -> list:
        value = parent.get(key, [])
        if not isinstance(value, list):
            self.fail(f"{what} must be an array, got {show(value, 40)}")
        return value

    def integer(self, parent: dict, key: str, what: str, lo: int = 0, hi: int | None = None,
                default=None, required: bool = False):
        if key not in parent:
            if required:
                self.fail(f"{what} is missing")
            return default
        v = parent[key]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"{what} must be an integer, got {show(v, 40)}")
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
            self.fail(f"{what} must be a finite number, got {show(v, 40)}")
        parent[key] = f
        return f


# --- container: GLB chunks, JSON ------------------------------------------------------------

def read_file(ck: Checker, path: Path) -> bytes:
    try:
        st = path.stat()
    except OSError as exc:
        ck.fail(f"cannot read the file ({exc.strerror})")
    if not stat.S_ISREG(st.st_mode):
        ck.fail("not a regular file")
    if st.st_size == 0:
        ck.fail("the file is empty")
    if st.st_size > limits.MAX_FILE_BYTES:
        ck.fail(f"the file is {nbytes(st.st_size)}, over the {nbytes(limits.MAX_FILE_BYTES)} limit")
    try:
        with open(path, "rb") as f:
            data = f.read(st.st_size + 1)  # (read(n) reserves n bytes up front)
    except OSError as exc:
        ck.fail(f"cannot read the file ({exc.strerror})")
    if len(data) > limits.MAX_FILE_BYTES:
        ck.fail(f"the file is over the {nbytes(limits.MAX_FILE_BYTES)} limit")
    return data


def split_glb(ck: Checker, data: bytes) -> tuple[bytes, bytes | None]:
    """The JSON chunk and the BIN chunk (or None) of a GLB."""
    if len(data) < 12:
        ck.fail(f"truncated GLB header ({len(data)} bytes, need 12)")
    magic, version, length = data[:4], *struct.unpack_from("<II", data, 4)
    if magic != GLB_MAGIC:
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
            if ctype != CHUNK_JSON:
                ck.fail(f"the first GLB chunk must be JSON (type 0x{ctype:08x})")
            json_chunk = body
        elif ctype == CHUNK_BIN:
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


def parse_json(ck: Checker, raw: bytes) -> dict:
    if len(raw) > limits.MAX_JSON_BYTES:
        ck.fail(f"the glTF JSON is {nbytes(len(raw))}, over the {nbytes(limits.MAX_JSON_BYTES)} limit")
    raw = raw.rstrip(b" \t\r\n\x00")  # GLB padding (some writers pad with NUL)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        ck.fail(f"not a glTF file (the JSON is not UTF-8: {exc.reason} at byte {exc.start})")
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        ck.fail(f"the glTF JSON is nested too deeply (limit {limits.MAX_JSON_DEPTH})")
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
        ck.fail(f"glTF version {show(version, 20)} is not supported (need 2.x)")
    return doc


def _check_depth(ck: Checker, doc) -> None:
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > limits.MAX_JSON_DEPTH:
            ck.fail(f"the glTF JSON is nested too deeply (limit {limits.MAX_JSON_DEPTH})")
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))


# --- buffers and URIs -----------------------------------------------------------------------

def resolve_uri(uri, folder: Path, what: str = "uri") -> Path:
    """The file a relative glTF URI names, if it stays inside `folder`; raises UserError
    (without the file name prefix) otherwise.  Data URIs are handled by the caller."""
    if not isinstance(uri, str) or not uri:
        raise UserError(f"{what} must be a non-empty string")
    if "\\" in uri or "\x00" in uri:
        raise UserError(f"{what} {show(uri)} has a backslash or NUL (use '/' separators)")
    try:
        parts = urllib.parse.urlsplit(uri)
    except ValueError:
        raise UserError(f"{what} {show(uri)} is not a valid URI") from None
    if parts.scheme:
        raise UserError(f"{what} {show(uri)}: URIs with a scheme ({parts.scheme}:) are not allowed; "
                        "only files beside the scene")
    if parts.netloc or parts.query or parts.fragment:
        raise UserError(f"{what} {show(uri)}: only a plain relative file path is allowed")
    rel = urllib.parse.unquote(parts.path)
    if "\\" in rel or "\x00" in rel:
        raise UserError(f"{what} {show(uri)} has a backslash or NUL (use '/' separators)")
    if rel.startswith("/"):
        raise UserError(f"{what} {show(uri)} is an absolute path; only files beside the scene are allowed")
    if ".." in rel.split("/"):
        raise UserError(f"{what} {show(uri)} leaves the scene's folder ('..')")
    root = folder.resolve()
    target = (root / rel).resolve()
    if target != root and root not in target.parents:
        raise UserError(f"{what} {show(uri)} leads outside the scene's folder (a symbolic link?)")
    return target


def data_uri(ck: Checker, uri: str, what: str) -> bytes:
    head, sep, payload = uri.partition(",")
    if not sep:
        ck.fail(f"{what}: malformed data URI (no ',')")
    if not head.lower().endswith(";base64"):
        ck.fail(f"{what}: only base64 data URIs are supported")
    if len(payload) // 4 * 3 > limits.MAX_DATA_URI_BYTES:
        ck.fail(f"{what}: the data URI holds about {nbytes(len(payload) // 4 * 3)}, "
                f"over the {nbytes(limits.MAX_DATA_URI_BYTES)} limit")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        ck.fail(f"{what}: the data URI is not valid base64")


def read_beside(ck: Checker, uri, what: str, length: int | None = None, limit: int | None = None) -> bytes:
    """The bytes of the file a relative URI names beside the scene (see resolve_uri): the
    first `length` bytes (the file must have them), or all of it up to `limit` bytes."""
    try:
        target = resolve_uri(uri, ck.folder, f"{what} uri")
    except UserError as exc:
        ck.fail(str(exc))
    try:
        st = target.stat()
    except OSError:
        ck.fail(f"{what}: file {show(uri)} not found beside the scene")
    if not stat.S_ISREG(st.st_mode):
        ck.fail(f"{what}: {show(uri)} is not a regular file")
    if length is not None and st.st_size < length:
        ck.fail(f"{what}: {show(uri)} has {st.st_size} bytes, the glTF declares {length}")
    if length is None and limit is not None and st.st_size > limit:
        ck.fail(f"{what}: {show(uri)} is {nbytes(st.st_size)}, over the {nbytes(limit)} limit")
    try:
        with open(target, "rb") as f:
            return f.read(length if length is not None else st.st_size)
    except OSError as exc:
        ck.fail(f"{what}: cannot read {show(uri)} ({exc.strerror})")


def load_buffer(ck: Checker, buf: dict, i: int, bin_chunk: bytes | None) -> bytes:
    what = f"buffer {i}"
    length = ck.integer(buf, "byteLength", f"{what} byteLength", lo=1, hi=limits.MAX_BUFFER_BYTES, required=True)
    if "uri" not in buf:
        if i != 0 or bin_chunk is None:
            ck.fail(f"{what} has no uri" + (" and the file has no BIN chunk" if i == 0 else ""))
        data = bin_chunk
        where = "the GLB BIN chunk"
    else:
        uri = buf["uri"]
        if isinstance(uri, str) and uri[:5].lower() == "data:":
            data = data_uri(ck, uri, what)
            where = "its data URI"
        else:
            data = read_beside(ck, uri, what, length=length)
            where = show(uri)
    if len(data) < length:
        ck.fail(f"{what} declares {length} bytes, {where} has {len(data)}")
    return data[:length]
