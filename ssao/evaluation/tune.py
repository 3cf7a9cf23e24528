"""`ssao tune`: a deterministic coordinate search over a technique's parameters against the
cached ray-traced truths of several scenes, writing the best point as a preset.

Objective: the mean affine Pearson r over the scenes. Guard: a step is only taken if the
worst scene's r stays at or above the floor (by default the starting point's worst r minus
0.01), so that the mean cannot be bought by giving up one scene. A step must raise the mean
by at least MIN_GAIN.

Search: parameters in the order of the space table (ssao/evaluation/tune_space.toml, data: other engines
add their tables). For each parameter the neighbours are tried in order (float/int: value +
step, then - step, clamped to the range; choice: every other value; bool: the other one); a
taken step is followed by further steps in the same direction while they help. After a
pass that finds nothing, float and int steps are halved (ints down to 1); the search ends
when no step can shrink further, or after `budget` evaluations."""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError

MIN_GAIN = 5e-4
DEFAULT_WORST_DROP = 0.01
PARAM_TYPES = ("float", "int", "choice", "bool")


@dataclass(frozen=True)
class Param:
    name: str
    type: str
    min: float | None = None
    max: float | None = None
    step: float | None = None
    values: tuple = ()


def space_path() -> Path:
    return Path(__file__).resolve().parent / "tune_space.toml"


def load_space(technique: str, path: str | None = None) -> list[Param]:
    """The parameter table of a technique, checked."""
    import tomllib

    from ..render.settings import FLAT_NAMES

    p = Path(path) if path else space_path()
    try:
        data = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"cannot read the parameter space {p}: {exc}") from None
    if technique not in data:
        raise UserError(f"no parameters for technique {technique!r} in {p.name} (have: {', '.join(data)})")
    out = []
    for name, spec in data[technique].items():
        where = f"{p.name} [{technique}] {name}"
        if name not in FLAT_NAMES or name in ("technique", "width", "height"):
            raise UserError(f"{where}: not a setting name")
        if not isinstance(spec, dict) or spec.get("type") not in PARAM_TYPES:
            raise UserError(f"{where}: needs type = one of {', '.join(PARAM_TYPES)}")
        t = spec["type"]
        if t in ("float", "int"):
            try:
                lo, hi, step = (spec[k] for k in ("min", "max", "step"))
            except KeyError as exc:
                raise UserError(f"{where}: a {t} needs min, max and step ({exc.args[0]} missing)") from None
            nums = (lo, hi, step)
            if t == "int" and not all(isinstance(v, int) and not isinstance(v, bool) for v in nums):
                raise UserError(f"{where}: min, max and step of an int must be integers")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in nums) \
                    or not lo < hi or not step > 0:
                raise UserError(f"{where}: needs finite min < max and step > 0")
            out.append(Param(name, t, lo, hi, step))
        elif t == "choice":
            vals = spec.get("values")
            if not isinstance(vals, list) or len(vals) < 2:
                raise UserError(f"{where}: a choice needs values = [at least two]")
            out.append(Param(name, t, values=tuple(vals)))
        else:
            out.append(Param(name, t))
    if not out:
        raise UserError(f"{p.name} [{technique}]: no parameters")
    return out


def current_value(settings, name: str):
    """The value of a flat setting in a RenderSettings, as its technique renders it."""
    from ..render.settings import flat_value

    return flat_value(settings, name)


def neighbours(p: Param, value, step):
    """The values to try next to `value`, in order."""
    if p.type == "bool":
        return [not value]
    if p.type == "choice":
        return [v for v in p.values if v != value]
    out = []
    for sign in (+1, -1):
        v = value + sign * step
        v = min(max(v, p.min), p.max)
        if p.type == "int":
            v = int(round(v))
        else:
            v = round(float(v), 6)
        if v != value and v not in out:
            out.append(v)
    return out


@dataclass
class Score:
    mean: float
    worst: float
    worst_scene: str
    per_scene: dict
    ao_ms: float


class Tuner:
    """Scores flat-setting points on fixed scenes and truths; remembers every point scored."""

    def __init__(self, truths, settings, renderer, log=None, on_evaluation=None):
        self.truths, self.settings, self.renderer = truths, settings, renderer
        self.log = log or (lambda m: print(m, file=sys.stderr))
        self.on_evaluation = on_evaluation   # called after each new point is scored (progress)
        self.memo: dict = {}
        self.evaluations = 0

    def score(self, point: dict) -> Score:
        from . import evaluate

        key = tuple(sorted(point.items()))
        if key in self.memo:
            return self.memo[key]
        cand = evaluate.CandidateSpec("point", "point", dict(point))
        s = evaluate.run(self.truths, [cand], self.settings, renderer=self.renderer, warmup=False)
        rs = {sc: s.per_scene[sc]["point"]["r"] for sc in s.scenes}
        worst_scene = min(rs, key=rs.get)
        ms = sum(s.per_scene[sc]["point"]["ao_ms"] for sc in s.scenes) / len(s.scenes)
        res = Score(sum(rs.values()) / len(rs), rs[worst_scene], worst_scene, rs, ms)
        self.memo[key] = res
        self.evaluations += 1
        if self.on_evaluation is not None:
            self.on_evaluation()
        return res


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def search(tuner: Tuner, start: dict, space: list[Param], *, budget: int, worst_floor: float | None = None):
    """Coordinate search from `start` (flat settings incl. technique). Returns (best point,
    its Score, start Score, the log of steps as dicts)."""
    point = dict(start)
    best = tuner.score(point)
    first = best
    floor = first.worst - DEFAULT_WORST_DROP if worst_floor is None else worst_floor
    tuner.log(f"start: mean r {best.mean:.4f}, worst {best.worst:.4f} ({best.worst_scene}); "
              f"floor for the worst scene {floor:.4f}")
    steps = {p.name: p.step for p in space if p.type in ("float", "int")}
    history = [{"step": 0, "change": "start", "mean": best.mean, "worst": best.worst, "accepted": True}]
    n = 0

    def try_value(p, v):
        nonlocal point, best, n
        trial = dict(point)
        trial[p.name] = v
        s = tuner.score(trial)
        n += 1
        ok = s.mean >= best.mean + MIN_GAIN and s.worst >= floor
        why = "taken" if ok else ("worst scene below the floor" if s.worst < floor else "no gain")
        tuner.log(f"step {n:3d}: {p.name} {_fmt(point[p.name])} -> {_fmt(v)}: mean r {s.mean:.4f} "
                  f"(worst {s.worst:.4f} {s.worst_scene}) [{why}]")
        history.append({"step": n, "change": f"{p.name}={_fmt(v)}", "mean": s.mean, "worst": s.worst,
                        "ao_ms": s.ao_ms, "accepted": ok})
        if ok:
            point, best = trial, s
        return ok

    while tuner.evaluations < budget:
        improved = False
        for p in space:
            for v in neighbours(p, point[p.name], steps.get(p.name)):
                if tuner.evaluations >= budget:
                    break
                old = point[p.name]
                if not try_value(p, v):
                    continue
                improved = True
                if p.type in ("float", "int"):  # keep going the same way while it helps
                    direction = 1 if v > old else -1
                    while tuner.evaluations < budget:
                        nxt = min(max(point[p.name] + direction * steps[p.name], p.min), p.max)
                        nxt = int(round(nxt)) if p.type == "int" else round(float(nxt), 6)
                        if nxt == point[p.name] or not try_value(p, nxt):
                            break
                break
        if not improved:
            shrunk = False
            for p in space:
                if p.type == "float" and steps[p.name] > (p.max - p.min) / 64:
                    steps[p.name] /= 2.0
                    shrunk = True
                elif p.type == "int" and steps[p.name] > 1:
                    steps[p.name] = max(1, steps[p.name] // 2)
                    shrunk = True
            if not shrunk:
                break
            tuner.log("no step helped: halving the steps (" +
                      ", ".join(f"{k} {_fmt(v)}" for k, v in steps.items()) + ")")
    return point, best, first, history



def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise UserError(f"cannot write {v!r} to a preset")


def preset_text(point: dict, comments: list[str]) -> str:
    """A preset TOML (flat keys, as ssao/render/presets/*.toml) with leading comment lines."""
    lines = [f"# {c}" if c else "#" for c in comments]
    lines += [f"{k} = {_toml_value(v)}" for k, v in point.items()]
    return "\n".join(lines) + "\n"
