"""The evaluation across scenes: every candidate (a technique with its settings, given as
data: flat setting overrides, inline or from preset files) on every view, scored against the
cached ray-traced truth (ssao.evaluation.refcache). A summary per scene with the mean and the worst
scene, and the quality-versus-cost plot with its Pareto front. `ssao compare` (several
scenes or candidates), `ssao tune` and `make quality` use it."""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError

# The summary's metrics: (key in the per-candidate data, column title, better: +1 higher, -1 lower).
SUMMARY_METRICS = (
    ("r", "affine Pearson r", +1),
    ("rmse", "RMSE (raw)", -1),
    ("rmse_fit", "RMSE after the affine fit", -1),
    ("ssim", "SSIM (raw)", +1),
    ("ao_ms", "AO ms (AO + blur passes)", -1),
)


@dataclass(frozen=True)
class CandidateSpec:
    """A candidate: a key (no spaces), a label for tables and flat setting overrides."""

    key: str
    label: str
    overrides: dict = field(default_factory=dict)

    def as_tuple(self) -> tuple:
        return (self.key, self.label, dict(self.overrides))


def builtin_candidates() -> list[CandidateSpec]:
    """The candidates of a plain `ssao compare`: ssao.evaluation.compare.CANDIDATES (HBAO's levels, the
    ray-march, and GTAO's and the bitmask's levels)."""
    from .compare import CANDIDATES

    return [CandidateSpec(k, label, dict(o)) for k, label, o in CANDIDATES]


def _check_overrides(where: str, flat: dict) -> dict:
    from ..render.settings import RenderSettings, apply_flat

    flat = {k.replace("-", "_"): v for k, v in flat.items()}
    for k in ("size", "width", "height"):
        if k in flat:
            raise UserError(f"{where}: a candidate cannot set {k}; the evaluation sets the size")
    try:
        apply_flat(RenderSettings(), flat)
    except UserError as exc:
        raise UserError(f"{where}: {exc}") from None
    return flat


def _value(text: str):
    """A flag value as TOML reads it (numbers, true/false, quoted strings), else the bare text."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_candidate(text: str) -> CandidateSpec:
    """`KEY:name=value,name=value` (flat setting names, as in presets), or a preset file path
    (the key is the file's stem)."""
    from ..render.settings import load_preset

    if ":" not in text and (text.endswith(".toml") or Path(text).exists()):
        flat = load_preset(text)
        key = Path(text).stem
        return CandidateSpec(key, key, _check_overrides(f"candidate {text}", flat))
    key, _, rest = text.partition(":")
    key = key.strip()
    if not key or any(ch.isspace() for ch in key) or "/" in key:
        raise UserError(f"candidate {text!r}: give KEY:name=value,... or a preset .toml file")
    flat = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise UserError(f"candidate {text!r}: {item!r} is not name=value")
        flat[name.strip()] = _value(value.strip())
    return CandidateSpec(key, key, _check_overrides(f"candidate {key}", flat))


def load_candidates(path: str | os.PathLike) -> list[CandidateSpec]:
    """Candidates from a TOML file: one table per candidate, `[KEY]` with an optional `label`
    and flat setting names (`technique = "hbao"`, `blur = false`...); or `preset = "FILE"`
    (relative to the file) for a preset's settings, which the table's own keys override."""
    import tomllib

    from ..render.settings import load_preset

    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"cannot read candidates {p}: {exc}") from None
    out = []
    for key, table in data.items():
        if not isinstance(table, dict):
            raise UserError(f"candidates {p.name}: {key} must be a table [{key}] of settings")
        table = dict(table)
        label = str(table.pop("label", key))
        flat = {}
        if "preset" in table:
            pre = Path(str(table.pop("preset")))
            flat.update(load_preset(str(pre if pre.is_absolute() or not (p.parent / pre).exists() else p.parent / pre)))
        flat.update(table)
        out.append(CandidateSpec(key, label, _check_overrides(f"candidates {p.name} [{key}]", flat)))
    if not out:
        raise UserError(f"candidates {p.name}: no candidates")
    return out


def unique(cands: list[CandidateSpec]) -> list[CandidateSpec]:
    keys = [c.key for c in cands]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise UserError(f"candidate key(s) given twice: {', '.join(dup)}")
    return cands


# --- one scene ------------------------------------------------------------------------------

@dataclass
class SceneTruth:
    """A view loaded and its (cached) truth."""

    name: str
    scene: object
    camera: object
    truth: object
    from_cache: bool


def load_truths(names, settings, *, spp: int, weighting: str = "cosine", ref_seed: int = 0, camera_controls=None,
                progress: bool = False, use_cache: bool = True, log=None, scene_index=None) -> list[SceneTruth]:
    """Open each view (`views.open_scene`; `scene_index` picks a glTF file's scene) and get its
    truth for `settings` (size, radius). `log` first gets one line: how many truths the cache
    has, how many are traced and about how long that takes; `progress` shows a bar with an ETA
    for each trace."""
    from .refcache import cached_reference_for, is_cached_for, plan_text
    from .views import open_scene

    opened = [(name, *open_scene(name, scene_index=scene_index, **(camera_controls or {}))[:2]) for name in names]
    kw = {"spp": spp, "weighting": weighting, "seed": ref_seed, "breakdown": True}
    todo = [name for name, scene, cam in opened if not (use_cache and is_cached_for(scene, cam, settings, **kw))]
    if log:
        log(plan_text(len(opened), len(todo), settings.width, settings.height, spp=spp, breakdown=True,
                      use_cache=use_cache))
    out = []
    for name, scene, cam in opened:
        label = f"truth {todo.index(name) + 1}/{len(todo)} {name}" if name in todo else name
        truth, hit = cached_reference_for(scene, cam, settings, progress=progress, use_cache=use_cache, label=label,
                                          **kw)
        out.append(SceneTruth(name, scene, cam, truth, hit))
    return out


def scene_row(cand) -> dict:
    """The summary's numbers of one candidate on one scene."""
    m = cand.metrics
    return {"r": m["raw"]["pearson"], "rmse": m["raw"]["rmse"], "rmse_fit": m["fit"]["rmse"],
            "ssim": m["raw"]["ssim"], "ssim_fit": m["fit"]["ssim"], "a": m["a"], "b": m["b"],
            "ao_ms": cand.ao_ms, "frame_ms": cand.frame_ms}


def noise_ceiling(truth, mask) -> float:
    """The Pearson r a perfect candidate would reach against this Monte Carlo truth: the
    estimate is the exact AO plus independent noise of the per-pixel variance stderr^2, so
    r_max = sqrt(1 - mean(stderr^2) / var(truth)) over the compared pixels."""
    t = truth.ao[mask].astype(np.float64)
    v = float(t.var())
    nv = float(np.mean(np.square(truth.stderr[mask].astype(np.float64))))
    return math.sqrt(max(0.0, 1.0 - nv / v)) if v > 0 else 0.0


# --- across scenes --------------------------------------------------------------------------

def aggregate(per_scene: dict) -> dict:
    """{candidate: {metric: {"mean", "worst"}}} from {scene: {candidate: row}}."""
    out = {}
    scenes = list(per_scene)
    cands = list(per_scene[scenes[0]]) if scenes else []
    for c in cands:
        agg = {}
        for key, _, better in SUMMARY_METRICS + (("frame_ms", "", -1),):
            vals = [per_scene[s][c][key] for s in scenes]
            agg[key] = {"mean": float(np.mean(vals)),
                        "worst": float(min(vals) if better > 0 else max(vals))}
        out[c] = agg
    return out


def pareto_front(points: dict) -> list[str]:
    """Keys of the (cost, quality) points that no other point beats on both (lower cost and
    higher quality, one of them strictly), ordered by cost."""
    keys = sorted(points, key=lambda k: (points[k][0], -points[k][1]))
    front, best = [], -math.inf
    for k in keys:
        if points[k][1] > best:
            front.append(k)
            best = points[k][1]
    return front


@dataclass
class Summary:
    scenes: list
    candidates: list                 # CandidateSpec, in order
    per_scene: dict                  # scene -> candidate key -> scene_row
    scene_info: dict                 # scene -> {radius, spp, noise_rms, ceiling, pixels, ...}
    size: tuple
    command: str = ""
    extra_rows: dict = field(default_factory=dict)   # label -> scene -> row (e.g. peers), not ranked

    def aggregate(self) -> dict:
        return aggregate(self.per_scene)

    def to_json(self) -> dict:
        return {"size": list(self.size), "command": self.command, "scenes": self.scenes,
                "candidates": {c.key: {"label": c.label, "overrides": c.overrides} for c in self.candidates},
                "scene_info": self.scene_info, "per_scene": self.per_scene, "aggregate": self.aggregate(),
                "pareto_front": self.front()}

    def front(self) -> list[str]:
        agg = self.aggregate()
        return pareto_front({k: (agg[k]["ao_ms"]["mean"], agg[k]["r"]["mean"]) for k in agg})


def summary_markdown(s: Summary, *, heading_level: int = 3) -> str:
    """Tables: one per metric, a row per candidate, a column per scene, then mean and worst."""
    h = "#" * heading_level
    labels = {c.key: c.label for c in s.candidates}
    agg = s.aggregate()
    front = set(s.front())
    lines = [f"Size {s.size[0]}x{s.size[1]}; each truth is cosine-weighted ray-traced AO at the scenes' radii "
             f"(below). Bold: the best candidate per column. `*`: on the Pareto front of mean r against "
             f"mean AO ms (no candidate is both faster and better)."]
    if s.command:
        lines += ["", f"Command: `{s.command}`"]
    lines += ["", "| scene | R | spp | truth noise RMS | r ceiling | pixels |", "|---|---:|---:|---:|---:|---:|"]
    for sc in s.scenes:
        i = s.scene_info[sc]
        lines.append(f"| {sc} | {i['radius']:.4g} | {i['spp']} | {i['noise_rms']:.4f} | {i['ceiling']:.4f} | "
                     f"{i['pixels']} |")
    for key, title, better in SUMMARY_METRICS:
        nd = 1 if key.endswith("ms") else 3
        lines += ["", f"{h} {title}", "",
                  "| candidate | " + " | ".join(s.scenes) + " | mean | worst |",
                  "|---|" + "---:|" * (len(s.scenes) + 2)]
        cols = {sc: [s.per_scene[sc][c.key][key] for c in s.candidates] for sc in s.scenes}
        best = {sc: (max(v) if better > 0 else min(v)) for sc, v in cols.items()}
        means = [agg[c.key][key]["mean"] for c in s.candidates]
        worsts = [agg[c.key][key]["worst"] for c in s.candidates]
        bm, bw = (max(means), max(worsts)) if better > 0 else (min(means), min(worsts))
        for c in s.candidates:
            cells = []
            for sc in s.scenes:
                v = s.per_scene[sc][c.key][key]
                cells.append(f"**{v:.{nd}f}**" if v == best[sc] and len(s.candidates) > 1 else f"{v:.{nd}f}")
            m, w = agg[c.key][key]["mean"], agg[c.key][key]["worst"]
            cells.append(f"**{m:.{nd}f}**" if m == bm and len(s.candidates) > 1 else f"{m:.{nd}f}")
            cells.append(f"**{w:.{nd}f}**" if w == bw and len(s.candidates) > 1 else f"{w:.{nd}f}")
            mark = " *" if c.key in front else ""
            lines.append(f"| {labels[c.key]}{mark} | " + " | ".join(cells) + " |")
        for label, rows in s.extra_rows.items():
            if all(key in rows.get(sc, {}) for sc in s.scenes):
                vals = [rows[sc][key] for sc in s.scenes]
                w = min(vals) if better > 0 else max(vals)
                lines.append(f"| {label} | " + " | ".join(f"{v:.{nd}f}" for v in vals) +
                             f" | {np.mean(vals):.{nd}f} | {w:.{nd}f} |")
    lines.append("")
    return "\n".join(lines)


def pareto_plot(s: Summary, path: str | os.PathLike) -> None:
    """Mean affine Pearson r (and the worst scene's, hollow) against mean AO ms, log x, with
    the Pareto front of the means drawn as a step line."""
    from .compare import _matplotlib
    from ..images.io import write_image

    _, Figure, FigureCanvasAgg = _matplotlib()
    agg = s.aggregate()
    labels = {c.key: c.label for c in s.candidates}
    fig = Figure(figsize=(10.0, 5.6), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.07, 0.10, 0.56, 0.83])
    front = s.front()
    xs = {k: agg[k]["ao_ms"]["mean"] for k in agg}
    ys = {k: agg[k]["r"]["mean"] for k in agg}
    ws = {k: agg[k]["r"]["worst"] for k in agg}
    import matplotlib

    colours = matplotlib.colormaps["tab20"].colors
    for i, k in enumerate(agg):  # 20 colours x 4 markers: every candidate its own
        col, mark = colours[i % 20], "osD^"[(i // 20) % 4 if len(agg) > 20 else i % 4]
        ax.scatter([xs[k]], [ys[k]], s=40, color=col, marker=mark, zorder=3, label=labels[k])
        ax.scatter([xs[k]], [ws[k]], s=40, facecolors="none", edgecolors=col, marker=mark, zorder=3)
        ax.plot([xs[k], xs[k]], [ws[k], ys[k]], color=col, lw=0.8, alpha=0.6)
    fx = [xs[k] for k in front]
    fy = [ys[k] for k in front]
    if len(front) > 1:
        ax.step(fx, fy, where="post", color="black", lw=1.0, ls="--", zorder=2, label="Pareto front (mean)")
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(f"mean AO ms (AO + blur passes) at {s.size[0]}x{s.size[1]}, llvmpipe")
    ax.set_ylabel("affine Pearson r (filled: mean, hollow: worst scene)")
    ax.set_title(f"quality against cost on {len(s.scenes)} scenes", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, frameon=False)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    write_image(str(path), np.ascontiguousarray(rgba[..., :3]))


def write_summary(s: Summary, outdir: str | os.PathLike) -> dict:
    """DIR/summary.md, DIR/summary.json and DIR/pareto.png; returns {name: path}."""
    from .compare import _json_default
    from ..images.io import write_text

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"summary": out / "summary.md", "summary_json": out / "summary.json", "pareto": out / "pareto.png"}
    write_text(str(paths["summary"]), summary_markdown(s))
    write_text(str(paths["summary_json"]), json.dumps(s.to_json(), indent=1, allow_nan=False,
                                                      default=_json_default) + "\n")
    pareto_plot(s, paths["pareto"])
    return {k: str(v) for k, v in paths.items()}


def splice(markdown_path: str | os.PathLike, text: str, tag: str = "quality-tables") -> None:
    """Replace what lies between `<!-- TAG:begin -->` and `<!-- TAG:end -->` in a markdown
    file (QUALITY.md) with `text`."""
    from ..images.io import write_text

    p = Path(markdown_path)
    doc = p.read_text()
    begin, end = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
    if begin not in doc or end not in doc:
        raise UserError(f"{p}: no {begin} ... {end} markers to replace between")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    write_text(str(p), f"{head}{begin}\n{text.strip()}\n{end}{tail}")


def run(truths: list, candidates: list, settings, *, renderer, repeats: int = 1, warmup: bool = True,
        on_scene=None, log=None, progress=None) -> Summary:
    """Render every candidate on every scene (truths from `load_truths`) and score it. Each
    scene's `compare.CompareResult` goes to `on_scene` (to write its sheet and tables) and is
    then dropped, so memory does not grow with the number of scenes. `progress`
    (`ssao.evaluation.progress.Progress`) advances by one for each candidate rendered on a scene."""
    from .compare import run_compare

    per_scene, info = {}, {}
    for t in truths:
        if log:
            log(f"{t.name}: rendering {len(candidates)} candidate(s)")
        res = run_compare(t.scene, t.camera, settings, renderer=renderer, candidates=[c.as_tuple() for c in candidates],
                          truth=t.truth, warmup=warmup, repeats=repeats,
                          on_candidate=(lambda: progress.update(1)) if progress is not None else None)
        res.scene_name = t.name
        per_scene[t.name] = {c.key: scene_row(c) for c in res.candidates}
        info[t.name] = {"radius": res.radius, "spp": t.truth.spp, "noise_rms": t.truth.noise_rms,
                        "ceiling": noise_ceiling(t.truth, res.mask), "pixels": int(res.mask.sum()),
                        "occlusion_shares": t.truth.occlusion_shares(), "truth_seconds": t.truth.seconds}
        if on_scene:
            on_scene(res)
    return Summary([t.name for t in truths], list(candidates), per_scene, info, tuple(settings.size))


def load_peers(path: str | os.PathLike) -> dict:
    """Rows measured outside ssao (a peer renderer, scored by its own script against the same
    truths): JSON {"rows": {label: {scene: {"r", "rmse", "ssim", ...}}}, "labels": {key: label}}."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot read peer scores {p}: {exc}") from None
    rows, labels = data.get("rows"), data.get("labels", {})
    if not isinstance(rows, dict):
        raise UserError(f"peer scores {p}: no rows")
    return {labels.get(k, k): v for k, v in rows.items()}


def views_sheet(truths: list, path: str | os.PathLike, columns: int = 3) -> None:
    """The truth AO of each scene, labelled, in a grid (QUALITY.md's picture of the views);
    background blue."""
    from .compare import _matplotlib
    from ..images.io import write_image

    matplotlib, Figure, FigureCanvasAgg = _matplotlib()
    gray = matplotlib.colormaps["gray"].with_extremes(bad=(0.35, 0.55, 0.75))
    rows = math.ceil(len(truths) / columns)
    h, w = truths[0].truth.ao.shape
    tile_w = 2.6
    tile_h = tile_w * h / w
    fig = Figure(figsize=(columns * tile_w, rows * (tile_h + 0.22)), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    for i, t in enumerate(truths):
        r, c = divmod(i, columns)
        ax = fig.add_axes([c / columns, 1 - (r + 1) / rows, 1 / columns, tile_h / (tile_h + 0.22) / rows])
        ax.imshow(np.where(t.truth.foreground, t.truth.ao, np.nan), cmap=gray, vmin=0, vmax=1,
                  interpolation="antialiased")
        ax.set_title(t.name, fontsize=8, pad=2)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.canvas.draw()
    write_image(str(path), np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]))
