"""Fuzzing: mutated glTF files from the seed corpus must give a scene or a clear error.

Seeds are the tiny valid scenes in tests/fuzz_corpus/ (regenerate them with
tests/fuzz_corpus/make_corpus.py).  hypothesis picks a seed and one to three mutations:
JSON edits (a value replaced by an interesting one, a key deleted, a number nudged, an
array entry duplicated), edits of the binary buffer (NaN, Inf, huge floats, 0xFF index
bytes) and raw byte edits of the file itself (bit flips, 32-bit overwrites of headers and
lengths, truncation, insertion).

* The loader runs in-process (fast): every case must return a Scene with finite positions
  and in-range indices, or raise UserError; nothing else, within 10 s, and no file
  outside the scene's own folder may be opened (checked with an audit hook).
* A smaller number of cases run the whole `ssao render` at 32x24 in a subprocess: exit
  code 0 or 2, no traceback, one `error:` line on failure, nothing written but the output.

SSAO_FUZZ_EXAMPLES sets the number of loader cases (default 200; `make fuzz` runs 5000),
SSAO_FUZZ_CLI_EXAMPLES the subprocess cases (default: a twentieth, at least 20).  The
default run is derandomized so `make test` sees the same cases every time; `make fuzz`
explores fresh ones.  A case that breaks the loader is saved to tests/_fuzz_failures/;
once fixed, move it to tests/fuzz_regressions/ (test_robustness.py replays them).
"""
from __future__ import annotations

import base64
import contextlib
import copy
import hashlib
import json
import os
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import assert_gltf_reads_as_trimesh_reads_it
from ssao.errors import UserError

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "fuzz_corpus"
FAILURES = HERE / "_fuzz_failures"
SEEDS = sorted(p.name for p in CORPUS.iterdir() if p.suffix in (".glb", ".gltf"))
SIDE_FILES = sorted(p.name for p in CORPUS.iterdir() if p.suffix == ".bin")

EXAMPLES = int(os.environ.get("SSAO_FUZZ_EXAMPLES", "200"))
CLI_EXAMPLES = int(os.environ.get("SSAO_FUZZ_CLI_EXAMPLES", str(max(20, EXAMPLES // 20))))
LIMIT_S = 10.0
RANDOM = EXAMPLES > 200 or bool(os.environ.get("SSAO_FUZZ_RANDOM"))

SECRET = b"secret bytes outside the scene folder\n" * 4

# --- interesting values ----------------------------------------------------------------

INTS = [-1, 0, 1, 2, 3, 4, 5, 6, 7, 255, 256, 65535, 65536, 2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**53,
        2**64, 10**30]
FLOATS = [-0.0, 0.5, -1.5, 1e-45, 3.4e38, 1e39, 1e308, float("inf"), float("-inf"), float("nan")]
STRINGS = ["", "x", "SCALAR", "VEC2", "VEC3", "MAT4", "perspective", "orthographic",
           "../secret.bin", "sub/../../secret.bin", "%2E%2E/secret.bin", "@SECRET_ABS@",
           "file://@SECRET_ABS@", "http://127.0.0.1:9/x.bin", "https://example.invalid/a.bin",
           "C:\\Windows\\win.ini", "\\\\server\\share\\x.bin", "split.bin", "missing.bin", ".",
           "data:application/octet-stream;base64,!!!!", "data:,plain", "data:application/octet-stream;base64,AAAA",
           "data:application/gltf-buffer;base64," + "A" * 4000, "\u00e9\u4e2d\U0001f600", "/dev/zero"]
OTHERS = [None, True, False, [], {}, [0] * 17, [1.0, 2.0], {"uri": "../secret.bin"}, "DEEP"]
VALUES = INTS + FLOATS + STRINGS + OTHERS
INT32 = [0, 1, 2, 3, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF, 0xFFFF, 0x10000, 0x46546C67, 0x4E4F534A, 0x004E4942, 20, 12]
F32 = [float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38, 1e-45, 0.0, 1e20]


class _DeepList:
    """Serialised as `depth` nested arrays (too deep to build as Python objects)."""

    def __init__(self, depth):
        self.depth = depth


# --- glTF containers -------------------------------------------------------------------

def split_glb(data: bytes) -> tuple[dict, bytes | None]:
    jlen = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jlen])
    binary = None
    if 20 + jlen + 8 <= len(data):
        blen = struct.unpack_from("<I", data, 20 + jlen)[0]
        binary = data[28 + jlen:28 + jlen + blen]
    return doc, binary


def dump_json(doc) -> bytes:
    text = json.dumps(doc, separators=(",", ":"), allow_nan=True, default=_deep_placeholder)
    # _DeepList objects were written as a marker string: expand to real nesting
    while '"@DEEP:' in text:
        start = text.index('"@DEEP:')
        end = text.index('"', start + 1)
        depth = int(text[start + 7:end])
        text = text[:start] + "[" * depth + "]" * depth + text[end + 1:]
    return text.encode("utf-8")


def _deep_placeholder(obj):
    if isinstance(obj, _DeepList):
        return f"@DEEP:{obj.depth}"
    raise TypeError(type(obj))


def join_glb(doc, binary: bytes | None) -> bytes:
    js = dump_json(doc)
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if binary is not None:
        binary = binary + b"\0" * (-len(binary) % 4)
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


def json_paths(doc) -> list[tuple[object, object]]:
    """(container, key) for every value in the document, breadth first."""
    out, todo = [], [doc]
    while todo:
        node = todo.pop(0)
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for k, v in items:
            out.append((node, k))
            if isinstance(v, (dict, list)):
                todo.append(v)
    return out


# --- mutations -------------------------------------------------------------------------

json_op = st.tuples(st.just("json"), st.integers(0, 10**6),
                    st.sampled_from(["replace", "replace", "replace", "delete", "tweak", "dup"]),
                    st.integers(0, len(VALUES) - 1))
bin_op = st.tuples(st.just("bin"), st.integers(0, 10**6), st.sampled_from(["f32", "u8", "u16", "u32", "zero"]),
                   st.integers(0, 63))
byte_op = st.tuples(st.just("bytes"), st.integers(0, 10**6),
                    st.sampled_from(["flip", "set32", "set32", "truncate", "insert", "delete", "dup"]),
                    st.integers(0, 255))
uri_op = st.tuples(st.just("uri"), st.integers(0, 10**6), st.sampled_from(["buffer", "image"]),
                   st.integers(0, len(STRINGS) - 1))
special_op = st.tuples(st.just("special"), st.just(0),
                       st.sampled_from(["no_nodes", "no_scenes", "all_degenerate", "nan_positions",
                                        "huge_count", "mesh_cycle", "no_buffers", "strip_to_zero",
                                        "meshopt_billion", "draco_billion", "image_bomb", "instances_billion"]),
                       st.just(0))
mutations = st.lists(st.one_of(json_op, json_op, bin_op, byte_op, byte_op, uri_op, special_op), min_size=1,
                     max_size=3)


class Case:
    """A seed plus mutations, materialised as files in a folder."""

    def __init__(self, seed: str, ops: list):
        self.seed, self.ops = seed, ops

    def __repr__(self):
        return f"Case({self.seed!r}, {self.ops!r})"

    def build(self, folder: Path, secret_path: Path) -> Path:
        files = {n: (CORPUS / n).read_bytes() for n in [self.seed, *SIDE_FILES]}
        main = files[self.seed]
        is_glb = self.seed.endswith(".glb")
        if is_glb:
            doc, binary = split_glb(main)
        else:
            doc, binary = json.loads(main), None
            uri = doc.get("buffers", [{}])[0].get("uri", "")
            if uri.startswith("data:"):
                binary = base64.b64decode(uri.split(",", 1)[1])
            elif uri in files:
                binary = files[uri]
        structured = [op for op in self.ops if op[0] != "bytes"]
        if structured:
            binary = self._apply_bin([op for op in structured if op[0] == "bin"], binary)
            if not is_glb and binary is not None:
                uri = doc["buffers"][0].get("uri", "")
                if uri.startswith("data:"):
                    doc["buffers"][0]["uri"] = uri.split(",", 1)[0] + "," + base64.b64encode(binary).decode()
                else:
                    files[uri] = binary
            for op in structured:
                if op[0] == "json":
                    self._apply_json(doc, op, secret_path)
                elif op[0] == "uri":
                    self._apply_uri(doc, op, secret_path)
                elif op[0] == "special":
                    try:
                        binary = self._apply_special(doc, op[2], binary)
                    except (TypeError, KeyError, IndexError, ValueError, AttributeError):
                        pass  # an earlier mutation broke what this one edits
            main = join_glb(doc, binary) if is_glb else dump_json(doc)
        for op in self.ops:
            if op[0] == "bytes":
                main = self._apply_bytes(main, op)
        files[self.seed] = main
        for name, data in files.items():
            (folder / name).write_bytes(data)
        return folder / self.seed

    @staticmethod
    def _apply_json(doc, op, secret_path):
        _, where, action, vi = op
        paths = json_paths(doc)
        if not paths:
            return
        container, key = paths[where % len(paths)]
        value = copy.deepcopy(VALUES[vi])  # never share a mutable value between cases
        if isinstance(value, str):
            value = value.replace("@SECRET_ABS@", str(secret_path))
        if value == "DEEP":
            value = _DeepList(5000)
        old = container[key]
        if action == "replace":
            container[key] = value
        elif action == "delete":
            container.pop(key)
        elif action == "tweak" and isinstance(old, (int, float)) and not isinstance(old, bool):
            container[key] = [old + 1, old - 1, old * 2**20, -old, old + 2**31][vi % 5]
        elif action == "dup" and isinstance(container, list):
            container.insert(key, copy.deepcopy(old))
        else:
            container[key] = value

    @staticmethod
    def _apply_uri(doc, op, secret_path):
        """Point a buffer (or an image) at a hostile URI."""
        _, where, target, vi = op
        uri = STRINGS[vi].replace("@SECRET_ABS@", str(secret_path))
        if target == "buffer":
            buffers = doc.get("buffers")
            if isinstance(buffers, list) and buffers and isinstance(buffers[where % len(buffers)], dict):
                buffers[where % len(buffers)]["uri"] = uri
        else:
            doc["images"] = [{"uri": uri}]
            doc["textures"] = [{"source": 0}]
            doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
            for m in doc.get("meshes", []) if isinstance(doc.get("meshes"), list) else []:
                for p in m.get("primitives", []) if isinstance(m, dict) and isinstance(m.get("primitives"), list) else []:
                    if isinstance(p, dict):
                        p["material"] = 0

    @staticmethod
    def _apply_bin(ops, binary):
        if binary is None or not ops:
            return binary
        buf = bytearray(binary)
        for _, where, kind, vi in ops:
            if kind == "f32":
                off = (where % max(1, len(buf) // 4)) * 4
                buf[off:off + 4] = struct.pack("<f", F32[vi % len(F32)])
            elif kind == "u8":
                buf[where % len(buf)] = 0xFF - (vi % 3)
            elif kind == "u16":
                off = (where % max(1, len(buf) // 2)) * 2
                buf[off:off + 2] = struct.pack("<H", 0xFFFF - (vi % 3))
            elif kind == "u32":
                off = (where % max(1, len(buf) // 4)) * 4
                buf[off:off + 4] = struct.pack("<I", INT32[vi % len(INT32)])
            else:
                off = where % len(buf)
                buf[off:off + 64] = bytes(len(buf[off:off + 64]))
        return bytes(buf)

    @staticmethod
    def _apply_special(doc, kind, binary):
        if kind == "no_nodes":
            doc["nodes"] = []
            for s in doc.get("scenes", []):
                s["nodes"] = []
        elif kind == "no_scenes":
            doc.pop("scenes", None)
            doc.pop("scene", None)
        elif kind == "all_degenerate" and binary is not None:
            # every index accessor's bytes set to zero: all triangles collapse to one vertex
            buf = bytearray(binary)
            for acc in doc.get("accessors", []):
                if acc.get("type") == "SCALAR" and "bufferView" in acc:
                    view = doc["bufferViews"][acc["bufferView"]]
                    start = view.get("byteOffset", 0)
                    buf[start:start + view["byteLength"]] = bytes(view["byteLength"])
            binary = bytes(buf)
        elif kind == "nan_positions" and binary is not None:
            buf = bytearray(binary)
            for acc in doc.get("accessors", []):
                if acc.get("type") == "VEC3" and "bufferView" in acc:
                    view = doc["bufferViews"][acc["bufferView"]]
                    off = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
                    buf[off:off + 4] = struct.pack("<f", float("nan"))
                    break
            binary = bytes(buf)
        elif kind == "huge_count":
            for acc in doc.get("accessors", []):
                acc["count"] = 2**31 - 1
                acc.pop("bufferView", None)
        elif kind == "mesh_cycle" and len(doc.get("nodes", [])) >= 2:
            doc["nodes"][0]["children"] = [1]
            doc["nodes"][1]["children"] = [0]
        elif kind == "no_buffers":
            doc.pop("buffers", None)
        elif kind == "strip_to_zero":
            for m in doc.get("meshes", []):
                for p in m.get("primitives", []):
                    p["mode"] = 5
        elif kind == "meshopt_billion":  # a compressed view that claims 10^9 elements
            for v in doc.get("bufferViews", []):
                ext = v.get("extensions", {}).get("EXT_meshopt_compression")
                if ext:
                    ext["count"] = 10**9
                    v["byteLength"] = 10**9 * ext.get("byteStride", 4)
        elif kind == "draco_billion" and binary is not None:  # a Draco header that claims 10^9 faces
            buf = bytearray(binary)
            at = buf.find(b"DRACO")
            if at >= 0:
                billion = b"\x80\x94\xeb\xdc\x03"  # 10^9 as Draco's varint
                # edgebreaker, no flags, traversal 0, then the vertex and face counts
                buf[at + 8:at + 22] = b"\x01\x00\x00\x00" + billion + billion
            binary = bytes(buf)
        elif kind == "image_bomb" and binary is not None:  # a PNG header that claims 50000 x 50000
            buf = bytearray(binary)
            at = buf.find(b"IHDR")
            if at >= 0:
                buf[at + 4:at + 12] = struct.pack(">II", 50000, 50000)
            binary = bytes(buf)
        elif kind == "instances_billion":
            for n in doc.get("nodes", []):
                ext = n.get("extensions", {}).get("EXT_mesh_gpu_instancing")
                if ext:
                    for a in ext.get("attributes", {}).values():
                        doc["accessors"][a]["count"] = 10**9
        return binary

    @staticmethod
    def _apply_bytes(data: bytes, op) -> bytes:
        _, where, action, arg = op
        if not data:
            return data
        pos = where % len(data)
        if action == "flip":
            b = bytearray(data)
            b[pos] ^= 1 << (arg % 8)
            return bytes(b)
        if action == "set32":
            pos = min(pos - pos % 4, max(0, len(data) - 4))
            return data[:pos] + struct.pack("<I", INT32[arg % len(INT32)]) + data[pos + 4:]
        if action == "truncate":
            return data[:pos]
        if action == "insert":
            return data[:pos] + bytes([arg]) * (1 + arg % 7) + data[pos:]
        if action == "delete":
            return data[:pos] + data[pos + 1 + arg % 16:]
        return data[:pos] + data[pos:pos + 1 + arg] + data[pos:]


cases = st.builds(Case, st.sampled_from(SEEDS), mutations)


# --- guards ----------------------------------------------------------------------------

class _Opens:
    """Records the files opened in this process while `active` (an audit hook)."""

    active = False
    paths: list[str] = []
    installed = False

    @classmethod
    def install(cls):
        if not cls.installed:
            sys.addaudithook(cls._hook)
            cls.installed = True

    @classmethod
    def _hook(cls, event, args):
        if cls.active and event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
            p = args[0]
            cls.paths.append(os.fsdecode(p) if not isinstance(p, str) else p)


def _allowed_roots(folder: Path) -> list[str]:
    import ssao

    roots = {sys.prefix, sys.base_prefix, sys.exec_prefix, str(Path(ssao.__file__).resolve().parent),
             str(folder.resolve())}
    return [os.path.realpath(r) for r in roots]


def _package_metadata(path: str) -> bool:
    """Installed-package metadata (entry points), read by importlib.metadata on first use."""
    return any(part.endswith((".egg-info", ".dist-info")) for part in Path(path).parts)


class _Timeout(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise _Timeout in this (main) thread after `seconds`: a hang fails the case."""

    def on_alarm(signum, frame):
        raise _Timeout(f"took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def memory_limit(extra_bytes: int = 3 << 30):
    """Cap the address space at the current size + extra_bytes, so a runaway allocation is
    a MemoryError (a failed case) instead of the OOM killer."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as f:
        vm = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    cap = vm + extra_bytes
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def save_failure(path: Path, case: Case, exc: BaseException) -> Path:
    """Keep the files of a failing case for a regression test."""
    digest = hashlib.sha1(path.read_bytes()).hexdigest()[:10]
    dest = FAILURES / f"{path.stem}-{digest}"
    dest.mkdir(parents=True, exist_ok=True)
    for f in path.parent.iterdir():
        if f.is_file():
            shutil.copy(f, dest / f.name)
    (dest / "CASE.txt").write_text(f"{case!r}\n{type(exc).__name__}: {exc}\n")
    return dest


def check_scene(scene) -> None:
    assert scene.meshes, "a loaded scene must have meshes"
    for name, pos, idx in scene.meshes:
        assert pos.dtype == np.float32 and pos.ndim == 2 and pos.shape[1] == 3, name
        assert idx.dtype == np.uint32 and idx.ndim == 2 and idx.shape[1] == 3, name
        assert np.all(np.isfinite(pos)), name
        assert len(idx) > 0 and int(idx.max()) < len(pos), name
    assert np.all(np.isfinite(scene.bounds))


@contextlib.contextmanager
def case_files(case: Case, prefix: str):
    """A temp root holding a decoy `secret.bin` and the case built into `root/scene`;
    yields (root, folder, scene path)."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        root = Path(tmp)
        (root / "secret.bin").write_bytes(SECRET)
        folder = root / "scene"
        folder.mkdir()
        yield root, folder, case.build(folder, root / "secret.bin")


def load_case(case: Case):
    """Build the case's files and load them in-process with all guards; returns the
    outcome ('ok' or the UserError text)."""
    from ssao.scene.scene import load_scene

    _Opens.install()
    with case_files(case, "ssao-fuzz-") as (root, folder, path):
        allowed = _allowed_roots(folder)
        _Opens.paths = []
        outcome = "ok"
        try:
            with time_limit(LIMIT_S), memory_limit():
                _Opens.active = True
                try:
                    scene = load_scene(path)
                except UserError as exc:
                    outcome = str(exc)
                    scene = None
            _Opens.active = False
            assert "\n" not in outcome, f"error message must be one line: {outcome!r}"
            assert outcome.strip(), "error message must not be empty"
            if scene is not None:
                check_scene(scene)
                # The flattening load_scene does itself equals trimesh's of the clean GLB.
                assert_gltf_reads_as_trimesh_reads_it(path, scene.meshes)
            # files that exist and lie outside the allowed folders (a failed open reads nothing;
            # the import system also "opens" placeholder sys.path entries)
            outside = [p for p in _Opens.paths if os.path.isfile(p) and not _package_metadata(p)
                       and not any(os.path.realpath(p).startswith(r + os.sep) for r in allowed)]
            assert not outside, f"opened files outside the scene folder: {outside}"
        except BaseException as exc:
            _Opens.active = False
            if not isinstance(exc, KeyboardInterrupt):
                where = save_failure(path, case, exc)
                raise AssertionError(f"{case!r} broke the loader ({type(exc).__name__}: {exc}); "
                                     f"files kept in {where}") from exc
            raise
        return outcome


def _settings(n):
    return settings(max_examples=n, deadline=LIMIT_S * 1000, database=None, derandomize=not RANDOM,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much], print_blob=True)


def test_seeds_load():
    """The corpus itself is valid."""
    for name in SEEDS:
        assert load_case(Case(name, [])) == "ok", name


@_settings(EXAMPLES)
@given(cases)
def test_fuzz_loader(case):
    load_case(case)


@_settings(CLI_EXAMPLES)
@given(cases)
def test_fuzz_render_cli(case):
    with case_files(case, "ssao-fuzz-cli-") as (root, folder, path):
        before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
        out = root / "out.png"
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        try:
            r = subprocess.run([sys.executable, "-m", "ssao", "render", str(path), "-o", str(out), "--size", "32x24",
                                "--directions", "4", "--steps", "2"], cwd=root, capture_output=True, text=True,
                               timeout=LIMIT_S, env=env)
        except subprocess.TimeoutExpired:
            save_failure(path, case, TimeoutError("ssao render hung"))
            raise AssertionError(f"{case!r}: ssao render took more than {LIMIT_S} s") from None
        msg = f"{case!r}: rc={r.returncode}\nstdout={r.stdout}\nstderr={r.stderr}"
        if r.returncode not in (0, 2) or "Traceback" in r.stderr:
            save_failure(path, case, RuntimeError(r.stderr[-500:]))
        assert "Traceback" not in r.stderr, msg
        assert r.returncode in (0, 2), msg
        after = {p for p in root.rglob("*") if p.is_file()}
        new = after - set(before)
        if r.returncode == 0:
            assert new == {out}, msg
            from ssao.images.io import read_image

            assert read_image(out).shape == (24, 32, 3)
        else:
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), msg
            assert new == set(), msg
        for p, data in before.items():
            assert p.read_bytes() == data, f"{case!r} changed {p}"
