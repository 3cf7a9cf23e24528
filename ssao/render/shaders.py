"""Shader sources: #include preprocessor with #line markers, program specs, and a library
that compiles them, maps driver errors back to file:line, and keeps the last good program."""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*(//.*)?$')
_INCLUDE_ANY = re.compile(r"^\s*#\s*include\b")
_ONCE = re.compile(r"^\s*#\s*pragma\s+once\s*(//.*)?$")
_VERSION = re.compile(r"^\s*#\s*version\b")
_DEFINE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Lines shown per failed program: Mesa lists every overload of a builtin it could not match.
MAX_ERROR_LINES = 12


def default_glsl_dir() -> Path:
    """The bundled shaders: ssao/glsl in a wheel, the repository's glsl/ in a checkout."""
    here = Path(__file__).resolve().parents[1]  # ssao/, above this room
    for cand in (here / "glsl", here.parent / "glsl"):
        if (cand / "common").is_dir():
            return cand
    raise UserError(f"bundled shaders not found next to {here}")


class ShaderSourceError(UserError):
    """A missing or circular #include, or a compile/link error mapped to file:line."""


def display_path(p: str | Path) -> str:
    """A path a developer can open: relative to the working folder when under it, else absolute."""
    p = Path(os.path.abspath(p))
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return str(p)


@dataclass
class Source:
    """Preprocessed GLSL text plus the table that maps #line numbers back to files.

    File i (0 = the top file) is source-string number i, and its lines are numbered
    ``i * stride + L``: Mesa (22.x) often reports the source-string number of an earlier
    string, but its line numbers are exact, so the line alone names file and line."""

    text: str
    files: list[str] = field(default_factory=list)
    stride: int = 10000

    def resolve(self, index: int, line: int) -> tuple[str, int]:
        """(file, line in that file) for a driver-reported source index and line; the index
        is ignored (see above)."""
        k, local = divmod(int(line), self.stride)
        if 0 <= k < len(self.files):
            return self.files[k], local
        return f"<source {index}>", int(line)

    def location(self, index: int, line: int) -> str:
        name, local = self.resolve(index, line)
        return f"{name}:{local}"


def preprocess(path: str | Path, root: str | Path, defines: dict | None = None) -> Source:
    """Expand ``#include "x"`` (relative to the including file, then to `root`) recursively.

    Each file gets a source-string number and ``#line`` markers (see Source for the
    numbering). ``#pragma once`` skips a file already included. Defines are injected right
    after ``#version``. A missing, unreadable or circular include raises ShaderSourceError
    naming the including file and line.
    """
    root = Path(root)
    path = Path(path)
    files: list[str] = []
    once: set[Path] = set()
    texts: dict[Path, list[str]] = {}
    defines = dict(defines or {})
    for k in defines:
        if not _DEFINE_NAME.match(str(k)):
            raise ShaderSourceError(f"bad define name {k!r} for {display_path(path)}")

    def read(p: Path, where: str) -> list[str]:
        if p not in texts:
            try:
                texts[p] = p.read_text().splitlines()
            except (OSError, UnicodeDecodeError) as exc:
                reason = getattr(exc, "strerror", None) or str(exc)
                raise ShaderSourceError(f"{where}cannot read shader {display_path(p)}: {reason}") from None
        return texts[p]

    # First pass: the file list and the longest file, so the stride is known before any output.
    def scan(p: Path, stack: tuple[Path, ...], where: str) -> None:
        if p in stack:
            chain = " -> ".join(display_path(s) for s in stack + (p,))
            raise ShaderSourceError(f"{where}circular #include: {chain}")
        lines = read(p, where)
        name = display_path(p)
        if name not in files:
            files.append(name)
        for no, line in enumerate(lines, start=1):
            here = f"{name}:{no}: "
            if _INCLUDE_ANY.match(line):
                scan(_resolve_include(line, p, root, here), stack + (p,), here)

    scan(path.resolve(), (), "")
    longest = max(len(t) for t in texts.values()) + 2
    stride = 10 ** max(4, len(str(longest)))
    out: list[str] = []

    def emit_line(idx: int, no: int) -> str:
        return f"#line {idx * stride + no} {idx}"

    def expand(p: Path, top: bool) -> None:
        lines = texts[p]
        idx = files.index(display_path(p))
        if not top:
            out.append(emit_line(idx, 1))
        version_seen = not top
        for no, line in enumerate(lines, start=1):
            if _ONCE.match(line):
                once.add(p)
                out.append("")  # keep the line count
                continue
            if _INCLUDE_ANY.match(line):
                inc = _resolve_include(line, p, root, "")
                if inc in once:
                    out.append("")
                    continue
                expand(inc, False)
                out.append(emit_line(idx, no + 1))
                continue
            out.append(line)
            if not version_seen and _VERSION.match(line):
                version_seen = True
                for k, v in sorted(defines.items()):
                    out.append(f"#define {k} {v}")
                out.append(emit_line(idx, no + 1))
        if top and not version_seen:
            raise ShaderSourceError(f"{display_path(p)}:1: no #version line")

    expand(path.resolve(), True)
    return Source("\n".join(out) + "\n", files, stride)


def _resolve_include(line: str, including: Path, root: Path, where: str) -> Path:
    m = _INCLUDE.match(line)
    if not m:
        raise ShaderSourceError(f'{where}malformed #include: {line.strip()} (use #include "path")')
    rel = m.group(1)
    for base in (including.parent, root):
        cand = base / rel
        if cand.is_file():
            return cand.resolve()
    looked = ", ".join(dict.fromkeys(display_path(b) for b in (including.parent, root)))
    raise ShaderSourceError(f'{where}#include "{rel}" not found (looked in {looked})')


# Mesa: "0:12(5): error: ..."; NVIDIA: "0(12) : error C1008: ..."; AMD: "ERROR: 0:12: ..."
_MESA = re.compile(r"^(\d+):(\d+)\(\d+\):\s*(.*)$")
_NV = re.compile(r"^(\d+)\((\d+)\)\s*:\s*(.*)$")
_AMD = re.compile(r"^(ERROR|WARNING):\s*(\d+):(\d+):\s*(.*)$", re.IGNORECASE)
_NOISE = {"GLSL Compiler failed", "GLSL Linker failed", "vertex_shader", "fragment_shader",
          "geometry_shader", "compute_shader", "Program"}


def map_errors(message: str, source: Source, max_lines: int = MAX_ERROR_LINES) -> str:
    """Rewrite driver log lines to ``glsl/file.frag:LINE: message`` (the real file and line,
    through includes); drop moderngl's headers; keep at most `max_lines` lines."""
    mapped = []
    for raw in str(message).splitlines():
        line = raw.strip()
        if not line or set(line) <= set("=") or line in _NOISE:
            continue
        m = _MESA.match(line) or _NV.match(line)
        if m:
            mapped.append(f"{source.location(int(m.group(1)), int(m.group(2)))}: {m.group(3)}")
            continue
        m = _AMD.match(line)
        if m:
            mapped.append(f"{source.location(int(m.group(2)), int(m.group(3)))}: {m.group(1).lower()}: {m.group(4)}")
            continue
        mapped.append(line)
    mapped = _collapse_candidates(mapped)
    if len(mapped) > max_lines:
        mapped = mapped[:max_lines] + [f"... {len(mapped) - max_lines} more line(s)"]
    return "\n".join(mapped)


_CANDIDATE = re.compile(r"^\S+:\d+: (error|warning):\s{2,}")


def _collapse_candidates(lines: list[str], keep: int = 2) -> list[str]:
    """Shorten Mesa's indented list of builtin overloads ("candidates are:") to `keep` lines."""
    out, run = [], 0
    for line in lines + [""]:
        if _CANDIDATE.match(line):
            run += 1
            if run <= keep:
                out.append(line)
            continue
        if run > keep:
            out.append(f"    ... {run - keep} more candidate(s)")
        run = 0
        out.append(line)
    return out[:-1]


@dataclass(frozen=True)
class ProgramSpec:
    """Files + defines: the cache key and the reload recipe of one program."""

    vertex: str | None = None
    fragment: str | None = None
    compute: str | None = None
    defines: tuple[tuple[str, str], ...] = ()

    @staticmethod
    def make(vertex=None, fragment=None, compute=None, **defines) -> "ProgramSpec":
        return ProgramSpec(vertex, fragment, compute, tuple(sorted((k, str(v)) for k, v in defines.items())))

    @property
    def stages(self) -> dict[str, str]:
        return {s: f for s in ("vertex", "fragment", "compute") if (f := getattr(self, s))}

    def describe(self) -> str:
        return " + ".join(self.stages.values())


class ShaderLibrary:
    """Compiles ProgramSpecs from a shader folder and caches them. `reload()` recompiles the
    programs whose sources changed and swaps each in only once it compiled and linked, so a
    typo never replaces a working program."""

    def __init__(self, ctx, glsl_dir: str | Path | None = None) -> None:
        self.ctx = ctx
        self.root = Path(glsl_dir) if glsl_dir else default_glsl_dir()
        if not self.root.is_dir():
            raise UserError(f"shader folder not found: {self.root}")
        self._programs: dict[ProgramSpec, object] = {}
        self._texts: dict[ProgramSpec, str] = {}
        # (spec, name) -> the source text in which that name was found declared but optimized
        # away: set_uniforms searches each text once, not every frame (1 ms of a 640x480 frame)
        self._declared: dict[tuple, str] = {}
        self._quads: dict[ProgramSpec, object] = {}
        self.last_error: str | None = None
        self.reloaded: list[ProgramSpec] = []  # specs whose program the last reload() replaced

    def _sources(self, spec: ProgramSpec) -> dict[str, Source]:
        defs = dict(spec.defines)
        return {stage: preprocess(self.root / f, self.root, defs) for stage, f in spec.stages.items()}

    @staticmethod
    def _joined(srcs: dict[str, Source]) -> str:
        return "\n".join(s.text for s in srcs.values())

    def _compile(self, spec: ProgramSpec, srcs: dict[str, Source] | None = None):
        srcs = srcs if srcs is not None else self._sources(spec)
        try:
            if "compute" in srcs:
                prog = self.ctx.compute_shader(srcs["compute"].text)
            else:
                prog = self.ctx.program(vertex_shader=srcs["vertex"].text, fragment_shader=srcs["fragment"].text)
        except Exception as exc:  # moderngl raises a plain Error carrying the driver log
            raise ShaderSourceError(self._explain(spec, srcs, str(exc))) from None
        self._texts[spec] = self._joined(srcs)
        return prog

    def _explain(self, spec: ProgramSpec, srcs: dict[str, Source], text: str) -> str:
        """The driver log mapped to file:line with the failing stage's include table."""
        if "Linker failed" in text:
            names = " + ".join(display_path(self.root / f) for f in spec.stages.values())
            body = map_errors(text, next(iter(srcs.values())))
            return f"{names}: link error: {body}" if body else f"{names}: link failed"
        stage = next((s for s in srcs if f"{s}_shader" in text), next(iter(srcs)))
        body = map_errors(text, srcs[stage])
        return body or f"{display_path(self.root / spec.stages[stage])}: compile failed"

    def get(self, spec: ProgramSpec):
        """The program for `spec`, compiled on first use (ShaderSourceError if it fails)."""
        prog = self._programs.get(spec)
        if prog is None:
            prog = self._compile(spec)
            self._programs[spec] = prog
        return prog

    def set_uniforms(self, spec: ProgramSpec, values: dict) -> object:
        """Set uniforms by name. A name the program's source never declares is an error
        (a misspelling must fail loudly); one the compiler optimized away is skipped."""
        prog = self.get(spec)
        text = self._texts[spec]
        for name, value in values.items():
            if name in prog:
                prog[name].value = value
            elif self._declared.get((spec, name)) is not text:
                if re.search(r"\buniform\b[^;]*\b" + re.escape(name) + r"\b", text) is None:
                    raise KeyError(f"uniform {name!r} is not declared in {spec.fragment or spec.compute}")
                self._declared[(spec, name)] = text
        return prog

    def fullscreen(self, spec: ProgramSpec):
        """A vertex array with no buffers for the gl_VertexID fullscreen triangle."""
        vao = self._quads.get(spec)
        prog = self.get(spec)
        if vao is None or vao.program is not prog:
            if vao is not None:
                vao.release()
            vao = self.ctx.vertex_array(prog, [])
            self._quads[spec] = vao
        return vao

    def reload(self, force: bool = False) -> list[str]:
        """Recompile every cached program whose preprocessed source changed (all with `force`).

        A program is replaced only after its successor compiled and linked; on failure the
        old one stays in use. Returns the error texts (also joined in `last_error`); the
        replaced specs are in `reloaded`."""
        errors, self.reloaded = [], []
        for spec, old in list(self._programs.items()):
            try:
                srcs = self._sources(spec)
                if not force and self._joined(srcs) == self._texts.get(spec):
                    continue
                new = self._compile(spec, srcs)
            except ShaderSourceError as exc:
                errors.append(str(exc))
                continue
            vao = self._quads.pop(spec, None)
            if vao is not None:
                vao.release()
            old.release()
            self._programs[spec] = new
            self.reloaded.append(spec)
        # Two programs sharing a broken include report the same lines once.
        errors = list(dict.fromkeys(errors))
        self.last_error = "\n".join(errors) or None
        return errors

    def release(self) -> None:
        """Release every program and vertex array this library made."""
        for vao in self._quads.values():
            vao.release()
        self._quads.clear()
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()
        self._texts.clear()
        self._declared.clear()
