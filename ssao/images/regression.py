"""Image regression against stored references that travel between machines.

A reference folder holds 8-bit PNGs, `renderer.json` (the renderer that made them) and,
optionally, `spread.json` (how far honest renderers were measured to differ from them, per
case). A comparison runs in one of two modes:

* exact, on the renderer in renderer.json: no pixel may move by more than one 8-bit level,
  and at most 0.02 % of the pixels by one level (rounding flips);
* tolerance, anywhere else: each case gets the tolerance its measured spread needs, that of
  the measured renderer this one is (same GL_RENDERER and GL_VERSION), else the largest over
  every measured renderer.

Used by tests/test_regression.py and by the pytest plugin (ssao.apps.pytest_plugin) that other
projects use for their own scenes."""
from __future__ import annotations

import json
import math
import os
import platform
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import imagediff, io as images

LSB = 1.0 / 255.0
RENDERER_FILE = "renderer.json"
SPREAD_FILE = "spread.json"
# x86 features that change the code llvmpipe generates (its vector width, FMA, AVX-512's own
# reciprocal approximations): a software renderer is "the same" only on the same set.
_CPU_FLAGS = ("sse4_1", "sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512vl", "avx512bw", "avx512dq")


@dataclass(frozen=True)
class Tolerance:
    """idiff-style thresholds for one image: a pixel fails when its error is over `fail`; the
    image fails when more than `failpercent` % of its pixels fail or any error is over
    `hardfail`."""

    fail: float = 0.5 * LSB
    failpercent: float = 0.02
    hardfail: float = 1.5 * LSB

    def describe(self) -> str:
        return (f"pixels over {self.fail * 255:.3g}/255 at most {self.failpercent:g} %, none over "
                f"{self.hardfail * 255:.3g}/255")


# On the renderer that made the references: renders are deterministic there, so any pixel two
# levels off is a change; a few one-level flips (a value on a rounding edge) are allowed.
EXACT = Tolerance()
# Tolerance mode never allows less than this (one level anywhere, two on the allowed flips).
TOLERANCE_FLOOR = Tolerance(fail=1.5 * LSB, failpercent=0.02, hardfail=1.5 * LSB)


def quantize(ao) -> np.ndarray:
    """An image on the 8-bit levels of a stored PNG, as float32 HxWxC (level / 255 in float32,
    for renders and read-back references alike, so equal levels compare equal)."""
    a = np.asarray(ao, dtype=np.float64)
    if a.ndim == 2:
        a = a[:, :, np.newaxis]
    q = np.rint(np.clip(np.nan_to_num(a, nan=0.0), 0.0, 1.0) * 255.0).astype(np.float32)
    return q / np.float32(255.0)


def read_reference(path, channels: int = 1) -> np.ndarray:
    return quantize(images.read_image(path)[:, :, :channels])


def compare(image, reference, tol: Tolerance) -> imagediff.DiffResult:
    return imagediff.compare(image, reference, fail=tol.fail, warn=tol.fail,
                             failpercent=tol.failpercent, hardfail=tol.hardfail)


# --- the renderer ------------------------------------------------------------------------------

# GALLIUM_OVERRIDE_CPU_CAPS=X makes llvmpipe use the features up to X only (Mesa's
# util_cpu_detect): the features each value takes away, of those above.
_OVERRIDE_DROPS = {
    "nosse": _CPU_FLAGS, "sse": _CPU_FLAGS, "sse2": _CPU_FLAGS, "sse3": _CPU_FLAGS, "ssse3": _CPU_FLAGS,
    "sse4.1": tuple(f for f in _CPU_FLAGS if f not in ("sse4_1", "sse4_2")),
    "avx": tuple(f for f in _CPU_FLAGS if f.startswith("avx512")),
}


def cpu_flags() -> str:
    """The x86 features llvmpipe generates code for: those in /proc/cpuinfo, less what
    GALLIUM_OVERRIDE_CPU_CAPS takes away (so an old CPU and a newer one told to act as it
    read the same)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.machine()
    line = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    have = set(line.split(":", 1)[-1].split())
    have -= set(_OVERRIDE_DROPS.get(os.environ.get("GALLIUM_OVERRIDE_CPU_CAPS", ""), ()))
    return " ".join(f for f in _CPU_FLAGS if f in have)


def is_software(gl_renderer: str) -> bool:
    return any(k in gl_renderer.lower() for k in ("llvmpipe", "softpipe", "swrast", "lavapipe"))


def renderer_identity(ctx) -> dict:
    """What a reference was made on: GL_RENDERER and GL_VERSION, and for a software renderer
    the CPU features its code was generated for."""
    info = ctx.info
    ident = {"GL_RENDERER": info.get("GL_RENDERER", "?"), "GL_VERSION": info.get("GL_VERSION", "?")}
    if is_software(ident["GL_RENDERER"]):
        ident["cpu"] = cpu_flags()
    return ident


def read_json(path: Path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def describe_renderer(ident: dict | None) -> str:
    if not ident:
        return "an unknown renderer"
    text = f"{ident.get('GL_RENDERER')} / {ident.get('GL_VERSION')}"
    return text + (f" (CPU: {ident['cpu']})" if ident.get("cpu") else "")


def same_renderer(a: dict | None, b: dict | None) -> bool:
    """Whether two identities name the same renderer (a recorded identity without a `cpu`
    entry matches on the GL strings alone)."""
    if not a or not b:
        return False
    keys = ("GL_RENDERER", "GL_VERSION") + (("cpu",) if "cpu" in a and "cpu" in b else ())
    return all(a.get(k) == b.get(k) for k in keys)


# --- the spread: how far honest renderers were measured to differ ------------------------------

@dataclass(frozen=True)
class CaseSpread:
    """One renderer's measured difference from one reference, in 8-bit levels: the largest,
    the share of pixels off by more than one level (%), the share off at all (%), the mean."""

    max_levels: int = 0
    over_one_percent: float = 0.0
    differing_percent: float = 0.0
    mean_levels: float = 0.0

    @classmethod
    def measure(cls, image, reference) -> "CaseSpread":
        d = np.rint(np.abs(np.asarray(image, np.float64) - np.asarray(reference, np.float64)) * 255.0)
        d = d.max(axis=2) if d.ndim == 3 else d
        n = max(d.size, 1)
        return cls(int(d.max()) if d.size else 0, 100.0 * float(np.count_nonzero(d > 1)) / n,
                   100.0 * float(np.count_nonzero(d > 0)) / n, float(d.mean()) if d.size else 0.0)

    @classmethod
    def envelope(cls, spreads) -> "CaseSpread":
        spreads = list(spreads) or [cls()]
        return cls(max(s.max_levels for s in spreads), max(s.over_one_percent for s in spreads),
                   max(s.differing_percent for s in spreads), max(s.mean_levels for s in spreads))


def tolerance_from_spread(s: CaseSpread) -> Tolerance:
    """The tolerance that covers a measured spread with room: pixels more than one level off
    may be 1.5x the measured share of them (at least 0.02 %), and none may be off by more
    than 1.25x the measured largest plus half a level (at least 1.5 levels: a spread of
    rounding flips alone allows what exact mode does)."""
    failpercent = max(TOLERANCE_FLOOR.failpercent, 1.5 * s.over_one_percent)
    hardfail = max(TOLERANCE_FLOOR.hardfail, (1.25 * s.max_levels + 0.5) * LSB if s.max_levels > 1 else 0.0)
    return Tolerance(fail=TOLERANCE_FLOOR.fail, failpercent=round(failpercent, 4), hardfail=hardfail)


@dataclass
class SpreadTable:
    """reference_images/spread.json: per variant (a renderer measured) its identity and how it
    was run, and per case and variant its CaseSpread."""

    variants: dict        # name -> {"how": str, "renderer": identity}
    cases: dict           # case id -> {variant name -> CaseSpread}
    about: dict

    @classmethod
    def load(cls, path: Path) -> "SpreadTable | None":
        data = read_json(path)
        if not isinstance(data, dict) or "cases" not in data:
            return None
        cases = {cid: {v: CaseSpread(*vals) for v, vals in per.items()} for cid, per in data["cases"].items()}
        return cls(data.get("variants", {}), cases, data.get("about", {}))

    def to_json(self) -> str:
        cases = {cid: {v: [s.max_levels, round(s.over_one_percent, 4), round(s.differing_percent, 4),
                           round(s.mean_levels, 5)] for v, s in sorted(per.items())}
                 for cid, per in sorted(self.cases.items())}
        return json.dumps({"about": self.about, "variants": self.variants, "cases": cases}, indent=1) + "\n"

    def variants_for(self, ident: dict) -> list[str]:
        """The measured variants that are this renderer (same identity; run differently)."""
        return [name for name, v in self.variants.items() if same_renderer(v.get("renderer"), ident)]

    def spread_for(self, case_id: str, ident: dict) -> tuple[CaseSpread | None, str]:
        """(the spread to allow for a case on this renderer, where it comes from); None where
        the case was never measured. A renderer that was measured gets its own spread (the
        largest of its runs), any other the largest over every measured renderer."""
        per = self.cases.get(case_id)
        if not per:
            return None, "not measured"
        mine = [n for n in self.variants_for(ident) if n in per]
        if mine:
            return CaseSpread.envelope(per[n] for n in mine), f"measured on this renderer ({', '.join(mine)})"
        return CaseSpread.envelope(per.values()), f"the largest measured over {len(per)} renderer runs"


@dataclass(frozen=True)
class Judgement:
    """How a case is compared here: the mode, its tolerance and why."""

    mode: str          # "exact" or "tolerance"
    tolerance: Tolerance
    why: str

    def describe(self) -> str:
        return f"{self.mode} mode ({self.why}): {self.tolerance.describe()}"


def judge(case_id: str, recorded: dict | None, now: dict, spreads: SpreadTable | None,
          fallback: Tolerance | None = None, fallback_why: str = "the test's own tolerance") -> Judgement:
    """The mode and tolerance of a case: exact on the recorded renderer; elsewhere from the
    case's measured spread, else `fallback` (a caller's own), else the largest spread measured
    over all cases (a case never measured is judged as the worst measured one)."""
    if same_renderer(recorded, now):
        return Judgement("exact", EXACT, f"this is the renderer that made the references")
    if spreads is not None:
        s, where = spreads.spread_for(case_id, now)
        if s is not None:
            return Judgement("tolerance", tolerance_from_spread(s), f"spread {where}")
    if fallback is not None:
        return Judgement("tolerance", fallback, f"{fallback_why}; no spread measured for it")
    if spreads is not None and spreads.cases:
        env = CaseSpread.envelope(s for per in spreads.cases.values() for s in per.values())
        return Judgement("tolerance", tolerance_from_spread(env), "no spread measured for this case: the largest "
                                                                   "of every measured case")
    return Judgement("tolerance", TOLERANCE_FLOOR, "no spread measured: the floor of tolerance mode")


def tolerance_dict(t: Tolerance) -> dict:
    return asdict(t)


def finite(x: float) -> float | None:
    return x if math.isfinite(x) else None
