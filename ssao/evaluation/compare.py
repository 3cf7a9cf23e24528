"""`ssao compare`: render every technique and quality and the ray-traced ground truth of one
view at the same size, then measure each against the truth (ssao.images.metrics) and draw a
labelled contact sheet with error heatmaps."""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError
from .reference import ReferenceResult, reference_for
from .candidates import CANDIDATES  # noqa: F401  (the table, re-exported)
NON_AO_PASSES = ("scene3d", "scene3d_ao", "resolve", "composite")  # an AO time is everything else (AO, blur, edges...)
DEPTH_TOLERANCE = 1e-3   # relative: "the same surface"
HEATMAP_MAX = 0.5        # |candidate - truth| shown from 0 (black) to this (white-yellow)
STDERR_MAX = 0.1


@dataclass
class Candidate:
    key: str
    label: str
    ao: np.ndarray
    depth: np.ndarray
    scene_color: np.ndarray
    ao_ms: float           # every pass but scene3d/resolve/composite: AO + blur, GPU ms
                           # (wall ms where the driver has no timer)
    frame_ms: float        # every pass
    timings: dict
    metrics: dict = field(default_factory=dict)
    radius: float = 0.0


@dataclass
class CompareResult:
    scene_name: str
    size: tuple[int, int]
    radius: float
    truth: ReferenceResult
    candidates: list[Candidate]
    mask: np.ndarray
    depth_check: dict
    settings_summary: dict
    command: str = ""


def depth_agreement(gl_depth: np.ndarray, rt_depth: np.ndarray, tol: float = DEPTH_TOLERANCE) -> dict:
    """How well the two renderers' surfaces agree: background mismatches and pixels whose
    relative depth difference exceeds tol."""
    fg_gl, fg_rt = gl_depth > 0, rt_depth > 0
    both = fg_gl & fg_rt
    rel = np.zeros(gl_depth.shape)
    rel[both] = np.abs(gl_depth[both].astype(np.float64) - rt_depth[both]) / rt_depth[both]
    bad = (fg_gl != fg_rt) | (rel > tol)
    return {"tolerance": tol, "max_rel": float(rel.max()) if both.any() else 0.0,
            "background_mismatch": int((fg_gl != fg_rt).sum()), "over_tolerance": int(bad.sum()),
            "pixels": int(gl_depth.size), "bad_mask": bad}


def render_candidate(r, scene, camera, settings, key: str, label: str, overrides: dict, *, warmup: bool = True,
                     repeats: int = 1) -> Candidate:
    """Render one candidate (flat setting overrides on `settings`); with warmup, once untimed
    first. Its times are the medians over `repeats` timed renders."""
    st = settings.with_overrides(**overrides)
    if warmup:
        r.render(scene, camera, st)
    frames, walls = [], []
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        frames.append(r.render(scene, camera, st))
        walls.append((time.perf_counter() - t0) * 1e3)
    f = frames[-1]
    ao_ms = float(np.median([sum(v for k, v in g.timings.items() if k not in NON_AO_PASSES) for g in frames]))
    frame_ms = float(np.median([sum(g.timings.values()) or w for g, w in zip(frames, walls)]))
    timings = {k: float(np.median([g.timings.get(k, 0.0) for g in frames])) for k in f.timings}
    c = Candidate(key, label, f.ao, f.depth, f.scene_color, ao_ms, frame_ms, timings)
    c.radius = f.radius
    return c


def run_compare(scene, camera, settings, *, spp: int = 256, weighting: str = "cosine", ref_seed: int = 0,
                renderer=None, backend: str = "auto", device=None, glsl_dir=None, progress: bool = False,
                warmup: bool = True, candidates=CANDIDATES, truth: ReferenceResult | None = None,
                repeats: int = 1, use_cache: bool = False, on_candidate=None) -> CompareResult:
    """Render each candidate (`candidates`: (key, label, flat overrides) over `settings`,
    CANDIDATES by default) and the ground truth. `scene` and `camera` come from
    `pipeline.scene_camera`. With warmup, each candidate is rendered once before the timed
    render(s) so shader compiles and JIT do not count. A given `truth` is used as is;
    otherwise it is traced (with the occlusion breakdown), through the disk cache
    (ssao.evaluation.refcache) when `use_cache`. `on_candidate()` is called after each candidate's renders."""
    from ..render.pipeline import Renderer

    rendered = []
    own = renderer is None
    r = Renderer(backend=backend, device=device, glsl_dir=glsl_dir) if own else renderer
    try:
        for key, label, over in candidates:
            rendered.append(render_candidate(r, scene, camera, settings, key, label, over, warmup=warmup,
                                             repeats=repeats))
            if on_candidate is not None:
                on_candidate()
    finally:
        if own:
            r.release()
    radius = rendered[0].radius
    if truth is None:
        if use_cache:
            from .refcache import cached_reference_for

            truth, _ = cached_reference_for(scene, camera, settings, spp=spp, weighting=weighting, seed=ref_seed,
                                            progress=progress, breakdown=True)
        else:
            truth = reference_for(scene, camera, settings, spp=spp, weighting=weighting, seed=ref_seed,
                                  progress=progress, breakdown=True)
    gl_depth = rendered[0].depth
    check = depth_agreement(gl_depth, truth.depth)
    mask = (gl_depth > 0) & truth.foreground
    if not mask.any():
        raise UserError("nothing of the scene is visible from this camera: no pixels to compare")
    from ..images import metrics

    for c in rendered:
        c.metrics = metrics.compare(c.ao, truth.ao, mask)
    summary = {"technique_overrides": {k: o for k, _, o in candidates}, "directions": settings.ao.directions,
               "steps": settings.ao.steps, "angle_bias": settings.hbao.angle_bias,
               "attenuation": settings.ao.attenuation, "contrast": settings.ao.contrast,
               "blur": settings.blur.enabled, "blur_radius": settings.blur.kernel_radius,
               "blur_sharpness": settings.blur.depth_sharpness, "blur_res": settings.blur.resolution,
               "blur_mode": settings.blur.mode, "blur_normal_power": settings.blur.normal_power,
               "half_res": settings.ao.half_res, "guard_band": settings.guard_band,
               "depth_layers": settings.ao.depth_layers,
               "msaa": settings.msaa.mode, "rays_per_dir": settings.raymarch.rays_per_dir,
               "falloff_range": settings.gtao.falloff_range, "thickness": settings.gtao.thickness,
               "adaptive_thickness": settings.gtao.adaptive_thickness}
    return CompareResult(scene.name or "scene", settings.size, radius, truth, rendered, mask, check, summary)


# --- reports ----------------------------------------------------------------------------

def metrics_json(res: CompareResult) -> dict:
    """The metrics table as plain data."""
    t = res.truth
    dc = {k: v for k, v in res.depth_check.items() if k != "bad_mask"}
    return {
        "scene": res.scene_name, "size": list(res.size), "radius": res.radius, "command": res.command,
        "pixels_compared": int(res.mask.sum()),
        "reference": {"weighting": t.weighting, "spp": t.spp, "seed": t.seed, "attenuation": t.attenuation,
                      "noise_mean_se": t.noise, "noise_rms_se": t.noise_rms, "seconds": t.seconds,
                      "occlusion_shares": t.occlusion_shares()},
        "depth_check": dc,
        "settings": res.settings_summary,
        "techniques": {c.key: {"label": c.label, "ao_ms": c.ao_ms, "frame_ms": c.frame_ms, "timings_ms": c.timings,
                               **c.metrics} for c in res.candidates},
    }


def _f(v, nd=3):
    return f"{v:.{nd}f}"


def metrics_markdown(res: CompareResult) -> str:
    """A markdown report: header facts and one row per technique, raw and after the affine fit."""
    t = res.truth
    dc = res.depth_check
    lines = [
        f"### {res.scene_name} ({res.size[0]}x{res.size[1]})",
        "",
        f"Ground truth: {t.weighting}-weighted ray-traced AO, {t.spp} spp, R = {res.radius:.4g}; "
        f"Monte Carlo noise: mean per-pixel standard error {t.noise:.4f} (RMS {t.noise_rms:.4f}, "
        f"the RMSE floor of a perfect candidate); {t.seconds:.1f} s.",
        f"Pixels compared: {int(res.mask.sum())}. Depth check (GL vs ray tracer, relative {dc['tolerance']:g}): "
        f"{dc['over_tolerance']} pixels over, max {dc['max_rel']:.2g}.",
    ]
    shares = t.occlusion_shares()
    if shares:
        lines.append(f"Where the truth's occluders are: {shares['visible'] * 100:.0f}% in the depth buffer, "
                     f"{shares['hidden'] * 100:.0f}% hidden behind the visible surface, "
                     f"{shares['offscreen'] * 100:.0f}% off-screen (screen-space AO cannot see the last two).")
    if res.command:
        lines += ["", f"Command: `{res.command}`"]
    lines += [
        "",
        "| technique | AO ms | r | RMSE | MAE | PSNR | SSIM | fit a | fit b | RMSE fit | MAE fit | PSNR fit | SSIM fit |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in res.candidates:
        m, fit = c.metrics["raw"], c.metrics["fit"]
        lines.append(
            f"| {c.label} | {c.ao_ms:.1f} | {_f(m['pearson'])} | {_f(m['rmse'])} | {_f(m['mae'])} | "
            f"{_f(m['psnr'], 2)} | {_f(m['ssim'])} | {_f(c.metrics['a'])} | {_f(c.metrics['b'])} | "
            f"{_f(fit['rmse'])} | {_f(fit['mae'])} | {_f(fit['psnr'], 2)} | {_f(fit['ssim'])} |")
    lines.append("")
    return "\n".join(lines)


def _matplotlib():
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise UserError("the contact sheet needs matplotlib: pip install 'ssao[plot]'") from None
    return matplotlib, Figure, FigureCanvasAgg


def check_dependencies() -> None:
    """Fail early (before any rendering) when a needed optional package is missing."""
    _matplotlib()
    from .reference import _embree

    _embree()


def contact_sheet(res: CompareResult) -> np.ndarray:
    """(H, W, 3) uint8 sheet. Top row: colour, ground truth, then each technique's AO.
    Bottom row: depth check, the truth's standard error, then |technique - truth| heatmaps."""
    matplotlib, Figure, FigureCanvasAgg = _matplotlib()
    w, h = res.size
    cols = 2 + len(res.candidates)
    dpi = 100
    # Layout in inches: tiles at native pixel size (at least 240 px wide), a title band
    # above each, a colour bar below.
    tile_w = max(w, 240) / dpi
    tile_h = tile_w * h / w
    gap, title_h, bar_h = 0.06, 0.24, 0.62
    fig_w = cols * tile_w + (cols + 1) * gap
    fig_h = 2 * (title_h + tile_h) + gap + bar_h
    fig = Figure(figsize=(fig_w, fig_h), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    heat = matplotlib.colormaps["inferno"].with_extremes(bad=(0.35, 0.55, 0.75))
    fs = 9 if w >= 320 else 7

    def tile(r, c, img, title, **kw):
        x = gap + c * (tile_w + gap)
        y = fig_h - (r + 1) * (title_h + tile_h)
        ax = fig.add_axes([x / fig_w, y / fig_h, tile_w / fig_w, tile_h / fig_h])
        im = ax.imshow(img, interpolation="nearest", aspect="auto", **kw)
        ax.set_title(title, fontsize=fs, pad=3)
        ax.set_xticks([])
        ax.set_yticks([])
        return im

    def masked(a):
        return np.where(res.mask, a, np.nan)

    t = res.truth
    tile(0, 0, np.clip(res.candidates[0].scene_color, 0, 1), "colour")
    tile(0, 1, t.ao, f"ground truth ({t.weighting}, {t.spp} spp)", cmap="gray", vmin=0, vmax=1)
    dc = res.depth_check
    tile(1, 0, _depth_check_image(res.candidates[0].depth, dc["bad_mask"]),
         f"depth mismatch > {dc['tolerance']:g} (red): {dc['over_tolerance']} px")
    tile(1, 1, masked(t.stderr), f"truth std. error (0-{STDERR_MAX:g}), mean {t.noise:.3f}",
         cmap=heat, vmin=0, vmax=STDERR_MAX)
    im = None
    for i, c in enumerate(res.candidates):
        m = c.metrics["raw"]
        # No timings on the sheet: it stays bit-identical from run to run (they are in the tables).
        tile(0, 2 + i, c.ao, c.label, cmap="gray", vmin=0, vmax=1)
        im = tile(1, 2 + i, masked(np.abs(c.ao.astype(np.float64) - t.ao)),
                  f"|error|  r={m['pearson']:.3f}  RMSE={m['rmse']:.3f}", cmap=heat, vmin=0, vmax=HEATMAP_MAX)
    cax = fig.add_axes([0.3, (bar_h - 0.2) / fig_h, 0.4, 0.13 / fig_h])
    cb = fig.colorbar(im, cax=cax, orientation="horizontal")
    cb.ax.tick_params(labelsize=fs - 1)
    cb.set_label(f"|AO - ground truth|, 0 to {HEATMAP_MAX:g} (blue: background)", fontsize=fs - 1)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])


def _depth_check_image(depth: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """The GL depth, dimmed, with the pixels that fail the depth check in red (grown by
    one pixel so single pixels show)."""
    from ..images.outputs import depth_display

    g = 0.15 + 0.6 * depth_display(depth)
    img = np.repeat(g[..., None], 3, axis=2)
    grown = bad.copy()
    grown[1:] |= bad[:-1]
    grown[:-1] |= bad[1:]
    grown[:, 1:] |= grown[:, :-1].copy()
    grown[:, :-1] |= grown[:, 1:].copy()
    img[grown] = (1.0, 0.1, 0.1)
    return img


def check_output_dir(outdir: str) -> None:
    """The output folder may exist (as a folder) or not yet: it is created when writing."""
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise UserError(f"output path exists and is not a folder: {outdir}")


def write_outputs(res: CompareResult, outdir: str) -> dict:
    """Write sheet.png, metrics.md and metrics.json into outdir (created if needed);
    returns {name: path}."""
    from ..images.io import write_image, write_text

    check_output_dir(outdir)
    sheet = contact_sheet(res)
    try:
        os.makedirs(outdir, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create output folder {outdir}: {exc.strerror}") from None
    paths = {k: os.path.join(outdir, n) for k, n in
             (("sheet", "sheet.png"), ("markdown", "metrics.md"), ("json", "metrics.json"))}
    write_image(paths["sheet"], sheet)
    write_text(paths["markdown"], metrics_markdown(res))
    write_text(paths["json"], json.dumps(metrics_json(res), indent=2, allow_nan=False,
                                                 default=_json_default) + "\n")
    return paths


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        v = o.item()
        return v if not (isinstance(v, float) and not math.isfinite(v)) else None
    raise TypeError(type(o).__name__)
