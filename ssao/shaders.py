"""Shader sources: #include preprocessor with #line markers, program specs, and a library
that compiles them, maps driver errors back to file:line, and keeps the last good program."""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .errors import UserError

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
_VERSION = re.compile(r"^\s*#\s*version\b")


def default_glsl_dir() -> Path:
    """The bundled shaders: ssao/glsl in a wheel, the repository's glsl/ in a checkout."""
    here = Path(__file__).resolve().parent
    for cand in (here / "glsl", here.parent / "glsl"):
        if (cand / "common").is_dir():
            return cand
    raise UserError(f"bundled shaders not found next to {here}")


class ShaderSourceError(UserError):
    """A missing or circular #include, or a compile/link error mapped to file:line."""


@dataclass
class Source:
    """Preprocessed GLSL text plus the table that maps #line source numbers to files."""

    text: str
    files: list[str] = field(default_factory=list)

    def location(self, index: int, line: int) -> str:
        name = self.files[index] if 0 <= index < len(self.files) else f"<source {index}>"
        return f"{name}:{line}"


def preprocess(path: str | Path, root: str | Path, defines: dict | None = None) -> Source:
    """Expand #include "x" (relative to the including file, then to `root`) recursively.

    Every file gets a source-string number; `#line L N` markers keep driver messages
    mappable. Defines are injected right after #version.
    """
    root = Path(root)
    files: list[str] = []
    out: list[str] = []

    def name_of(p: Path) -> str:
        try:
            return str(Path(root.name) / p.resolve().relative_to(root.resolve()))
        except ValueError:
            return str(p)

    def index_of(p: Path) -> int:
        n = name_of(p)
        if n not in files:
            files.append(n)
        return files.index(n)

    def expand(p: Path, stack: tuple[Path, ...], top: bool) -> None:
        rp = p.resolve()
        if rp in stack:
            chain = " -> ".join(name_of(s) for s in stack + (rp,))
            raise ShaderSourceError(f"circular #include: {chain}")
        try:
            lines = rp.read_text().splitlines()
        except OSError:
            raise ShaderSourceError(f"cannot read shader {name_of(p)}") from None
        idx = index_of(rp)
        if not top:
            out.append(f"#line 1 {idx}")
        for no, line in enumerate(lines, start=1):
            m = _INCLUDE.match(line)
            if m:
                inc = (rp.parent / m.group(1))
                if not inc.is_file():
                    inc = root / m.group(1)
                if not inc.is_file():
                    raise ShaderSourceError(f"{name_of(rp)}:{no}: #include \"{m.group(1)}\" not found")
                expand(inc, stack + (rp,), False)
                out.append(f"#line {no + 1} {idx}")
                continue
            out.append(line)
            if top and _VERSION.match(line):
                for k, v in sorted((defines or {}).items()):
                    out.append(f"#define {k} {v}")
                out.append(f"#line {no + 1} {idx}")

    expand(Path(path), (), True)
    if not out or not _VERSION.match(out[0]):
        raise ShaderSourceError(f"{name_of(Path(path))}:1: the first line must be #version")
    return Source("\n".join(out) + "\n", files)


# Mesa: "0:12(5): error: ..."; NVIDIA: "0(12) : error C1008: ..."
_MESA = re.compile(r"^(\d+):(\d+)\(\d+\):\s*(.*)$")
_NV = re.compile(r"^(\d+)\((\d+)\)\s*:\s*(.*)$")


def map_errors(message: str, source: Source) -> str:
    """Rewrite driver error lines to `glsl/file.frag:LINE: message`."""
    mapped = []
    for line in str(message).splitlines():
        m = _MESA.match(line.strip()) or _NV.match(line.strip())
        if m:
            mapped.append(f"{source.location(int(m.group(1)), int(m.group(2)))}: {m.group(3)}")
        elif line.strip() and not set(line.strip()) <= set("="):
            mapped.append(line.strip())
    return "\n".join(l for l in mapped if l and l not in ("GLSL Compiler failed", "vertex_shader", "fragment_shader", "compute_shader"))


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


class ShaderLibrary:
    """Compiles ProgramSpecs from a shader folder; caches; on reload keeps the last good program."""

    def __init__(self, ctx, glsl_dir: str | Path | None = None) -> None:
        self.ctx = ctx
        self.root = Path(glsl_dir) if glsl_dir else default_glsl_dir()
        if not self.root.is_dir():
            raise UserError(f"shader folder not found: {self.root}")
        self._programs: dict[ProgramSpec, object] = {}
        self._texts: dict[ProgramSpec, str] = {}
        self._quads: dict[ProgramSpec, object] = {}
        self.last_error: str | None = None

    def _sources(self, spec: ProgramSpec) -> dict[str, Source]:
        defs = dict(spec.defines)
        out = {}
        for stage in ("vertex", "fragment", "compute"):
            f = getattr(spec, stage)
            if f:
                out[stage] = preprocess(self.root / f, self.root, defs)
        return out

    def _compile(self, spec: ProgramSpec):
        srcs = self._sources(spec)
        try:
            if "compute" in srcs:
                prog = self.ctx.compute_shader(srcs["compute"].text)
            else:
                prog = self.ctx.program(vertex_shader=srcs["vertex"].text, fragment_shader=srcs["fragment"].text)
            self._texts[spec] = "\n".join(s.text for s in srcs.values())
            return prog
        except Exception as exc:  # moderngl raises plain Error with the driver log
            text = str(exc)
            # Which stage failed is named in moderngl's message; map with that stage's table.
            order = ["compute"] if "compute" in srcs else (
                ["fragment", "vertex"] if "fragment_shader" in text else ["vertex", "fragment"])
            mapped = map_errors(text, srcs[order[0]])
            raise ShaderSourceError(mapped or text) from None

    def get(self, spec: ProgramSpec):
        """The program for `spec`, compiled on first use."""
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
            elif re.search(r"\buniform\b[^;]*\b" + re.escape(name) + r"\b", text) is None:
                raise KeyError(f"uniform {name!r} is not declared in {spec.fragment or spec.compute}")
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

    def reload(self) -> list[str]:
        """Recompile every cached program. A failure keeps the old program; returns error texts."""
        errors = []
        for spec, old in list(self._programs.items()):
            try:
                new = self._compile(spec)
            except ShaderSourceError as exc:
                errors.append(str(exc))
                continue
            old.release()
            self._programs[spec] = new
        self.last_error = "\n".join(errors) or None
        return errors

    def release(self) -> None:
        for vao in self._quads.values():
            vao.release()
        self._quads.clear()
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()
