"""`ssao bench`: the whitepaper's performance table (Bavoil & Sainz 2008, "Performance": the
Sibenik view at 1600x1200, fps for 6x6 .. 16x8 directions x steps, full- and half-res AO,
with and without 4xAA and blur), reproduced on this device, with a per-pass breakdown and the
HBAO pass measured against its fetch-limit kernel in the same run.

Timing. A frame is `Renderer.render(..., read_back=False)` followed by glFinish, timed by the
wall clock; its per-pass times are the pipeline's own (`Frame.timings`). The AO pass and its
fetch-limit kernel (glsl/fetchlimit.frag: the same texel reads, trivial arithmetic) are then
run back to back on copies of that frame's depth and normal buffers, with the same program
the pipeline uses, and timed by one PassTimer: GL_TIME_ELAPSED queries on a GPU; on a
software renderer (llvmpipe), whose "GPU" is the CPU and whose timer queries report only part
of a draw, wall clock around glFinish, plus the process CPU time, which a busy machine
disturbs far less. Each figure is the median over the measured frames, after warm-up frames
that also pay for shader compilation."""
from __future__ import annotations

import fnmatch
import os
import platform
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError

# The whitepaper's three tables: (title, msaa mode, [(directions, steps, blur)]); rows are
# full- and half-res AO, and a third row: half-res AO with the whitepaper's full-res blur
# (our half-res default blurs at the AO's resolution), for the blurred columns.
TABLES = (
    ("4xAA", "4", ((6, 6, True), (8, 8, True), (8, 8, False))),
    ("NoAA", "1", ((6, 6, True), (8, 8, True), (8, 8, False))),
    ("NoAA", "1", ((12, 6, True), (16, 8, True), (16, 8, False))),
)
ROWS = ((False, "ao", "Full-Res AO"), (True, "ao", "Half-Res AO"),
        (True, "full", "Half-Res AO, full-res blur"))

# The whitepaper's fps on a GeForce GTX 280 at 1600x1200 (table, row, column); its Half-Res AO
# blurs at full resolution, so it sits beside our "Half-Res AO, full-res blur" row.
WHITEPAPER_FPS = (
    ((31, 24, 28), (69, 62, 109)),
    ((41, 29, 31), (135, 112, 158)),
    ((28, 20, 21), (105, 79, 99)),
)

# Issue 8's targets, checked on the NoAA 8x8 configurations.
TARGET_AO_OVER_LIMIT = 1.5
TARGET_HALF_SPEEDUP = 3.5
TARGET_BLUR_SHARE = 0.30
# A slice engine's frame at its default quality against the whitepaper-default HBAO frame
# (HBAO normal, 16 x 8, full res, NoAA, blurred), measured in the same rounds: issue 18's 1.2x
# for gtao, issue 21's 1.0x for the bitmask (the default frame at the whitepaper's price).
TARGET_FRAME_OVER_HBAO = {"gtao": 1.2, "bitmask": 1.0}
# Issue 21's: each slice engine's AO pass over its fetch-limit kernel, and the half-res
# default frame's speed-up over the full-res one.
TARGET_SLICE_OVER_LIMIT = {"gtao": 1.5, "bitmask": 1.6}
TARGET_SLICE_HALF_SPEEDUP = 3.5
# And the rule for the default: a tuned preset is the default if its frame costs at most this.
TARGET_DEFAULT_OVER_HBAO = 1.5
BASELINE_ID = "noaa-full-16x8"
TECHNIQUES = ("hbao", "gtao", "bitmask")

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "swiftshader", "lavapipe")
# Pipeline order of the pass names in Frame.timings, for table columns; others follow.
PASS_ORDER = ("scene3d", "scene3d_ao", "resolve", "thickness", "hbao", "gtao", "bitmask", "raymarch", "edges",
              "blur_x", "blur_y", "blur_x_ss", "blur_y_ss", "composite")
AO_PASSES = ("hbao", "gtao", "bitmask")
# What each column of the per-pass table measures (printed under it). A pass column and the
# "AO pass" column time the same draw (tests/test_bench.py checks that it is the same draw:
# the same output), one inside the frame and one alone after it.
COLUMNS = (
    "**Pass columns** (scene3d ... composite): each pass inside the measured frames, by the pipeline's own "
    "timer (`Frame.timings`: a GL_TIME_ELAPSED query around the pass; on llvmpipe, where a draw's query can be "
    "invalid, the wall clock around it); the median over the frames. The AO pass's column (hbao, gtao, "
    "bitmask) is its draw at the size the passes run at (the guard band's) over the viewport the cropped "
    "image reads, with the second depth layer where there is one.",
    "**frame**: `Renderer.render(..., read_back=False)` and glFinish, by the wall clock; the median.",
    "**AO pass**: that same AO draw run again alone after each frame, on copies of the frame's inputs (its "
    "depth, normals, second layer and march depth at the render size, the widened camera, the same "
    "viewport), by the bench's timer (GL query on a GPU; wall clock around glFinish on a software "
    "renderer); the median. It differs from the pass column by the frame's overhead and the noise alone.",
    "**fetch limit**: glsl/fetchlimit.frag on the same inputs and viewport: the texels the AO pass reads "
    "(tests/test_bench.py counts them equal), summed; the median.",
    "**AO / limit**: the median of the per-round ratios of the two (CPU: of their process CPU times).",
)


@dataclass(frozen=True)
class BenchConfig:
    """One cell of the whitepaper's tables."""

    table: str        # "4xAA" or "NoAA"
    msaa: str         # MSAA mode ("1" or "4")
    half_res: bool
    directions: int
    steps: int
    blur: bool
    blur_res: str = "ao"  # "full": the whitepaper's full-res blur of a half-res AO
    technique: str = "hbao"
    quality: str | None = None  # a slice engine's level (its slices x steps are directions x steps)
    preset: str | None = None  # a preset's frame (--preset), as `ssao render --preset` renders it

    @property
    def column(self) -> str:
        if self.preset is not None:
            return f"preset {self.preset}"
        if self.technique != "hbao":
            return f"{self.quality} {self.directions}x{self.steps}"
        return f"{self.directions}x{self.steps}" + ("" if self.blur else " NoBlur")

    @property
    def row(self) -> str:
        if self.technique != "hbao" or self.preset is not None:
            return ("Half-Res AO" if self.half_res else "Full-Res AO") + (", 4xAA" if self.msaa != "1" else "")
        return next(name for half, res, name in ROWS if half == self.half_res and res == self.blur_res)

    @property
    def id(self) -> str:
        """A name for --configs patterns, e.g. noaa-half-8x8-noblur, noaa-half-8x8-fullblur;
        a slice engine's: gtao-high, gtao-high-half, bitmask-medium-4xaa; a preset's:
        preset-NAME."""
        if self.preset is not None:
            return f"preset-{Path(self.preset).stem}"
        if self.technique != "hbao":
            return (f"{self.technique}-{self.quality}" + ("-half" if self.half_res else "")
                    + ("-4xaa" if self.msaa != "1" else ""))
        return (f"{self.table.lower()}-{'half' if self.half_res else 'full'}-{self.directions}x{self.steps}"
                + ("" if self.blur else "-noblur") + ("-fullblur" if self.blur_res == "full" else ""))

    def settings(self, size):
        """The RenderSettings this configuration renders: the whitepaper's tables and their
        baseline on the whitepaper preset (the SDK's settings, as the whitepaper measured), a
        slice engine's levels on ssao's defaults (its default level is then the default
        frame), a preset as `ssao render --preset` reads it."""
        from ..render.settings import RenderSettings, apply_flat, load_preset, whitepaper_settings

        if self.preset is not None:
            return apply_flat(RenderSettings(), load_preset(self.preset)).with_overrides(size=size)
        base = whitepaper_settings() if self.technique == "hbao" else RenderSettings()
        return base.with_overrides(size=size, **self.overrides())

    def overrides(self) -> dict:
        if self.technique != "hbao":  # the level's slices x steps, not explicit ones
            return {"technique": self.technique, "quality": self.quality, "msaa": self.msaa,
                    "half_res": self.half_res, "blur": self.blur, "blur_res": self.blur_res}
        return {"msaa": self.msaa, "half_res": self.half_res, "directions": self.directions,
                "steps": self.steps, "blur": self.blur, "blur_res": self.blur_res}


def _cell_config(title, msaa, half, res, d, s, blur) -> BenchConfig | None:
    """The configuration of one table cell; None where the row does not apply (a full-res blur
    row has no NoBlur cells)."""
    if res == "full" and not blur:
        return None
    return BenchConfig(title, msaa, half, d, s, blur, res)


def slice_configurations(technique: str) -> list[BenchConfig]:
    """A slice engine's runs: every quality level at full res, NoAA, blurred; its default
    level also at half res and with 4xAA; and the whitepaper-default HBAO frame to compare."""
    from ..render.settings import DEFAULT_SLICE_QUALITY, SLICE_QUALITIES

    default = DEFAULT_SLICE_QUALITY[technique]
    out = [BenchConfig("NoAA", "1", False, d, s, True, technique=technique, quality=q)
           for q, (d, s) in SLICE_QUALITIES.items()]
    d, s = SLICE_QUALITIES[default]
    out += [BenchConfig("NoAA", "1", True, d, s, True, technique=technique, quality=default),
            BenchConfig("4xAA", "4", False, d, s, True, technique=technique, quality=default)]
    return out + [c for c in configurations() if c.id == BASELINE_ID]


def preset_configuration(name: str) -> BenchConfig:
    """A preset's frame (a bundled name or a TOML path), timed beside the baseline."""
    from ..render.settings import SLICE_TECHNIQUES, RenderSettings, apply_flat, load_preset

    s = apply_flat(RenderSettings(), load_preset(name))
    t = s.ao.technique
    d, st = s.gtao.level(t) if t in SLICE_TECHNIQUES else (s.ao.directions, s.ao.steps)
    return BenchConfig("NoAA" if s.msaa.samples == 1 else f"{s.msaa.samples}xAA", s.msaa.mode, s.ao.half_res,
                       d, st, s.blur.enabled, s.blur.resolution, technique=t, preset=name)


def configurations(patterns: str | None = None, technique: str = "hbao",
                   presets: tuple = ()) -> list[BenchConfig]:
    """The 24 cells in table order (each table: full-res row, half-res row, half-res with
    full-res blur row), or a slice engine's runs (slice_configurations), optionally only those
    whose id matches one of the comma-separated fnmatch `patterns`; then each of `presets`'
    frames (and the baseline, if not there yet)."""
    if technique not in TECHNIQUES:
        raise UserError(f"--technique must be one of {', '.join(TECHNIQUES)}, got {technique!r}")
    if technique == "hbao":
        out = [c for title, msaa, cols in TABLES for half, res, _ in ROWS for d, s, blur in cols
               if (c := _cell_config(title, msaa, half, res, d, s, blur)) is not None]
    else:
        out = slice_configurations(technique)
    if patterns:
        every = out
        pats = [p.strip().lower() for p in patterns.split(",") if p.strip()]
        out = [c for c in out if any(fnmatch.fnmatchcase(c.id, p) for p in pats)]
        if not out:
            ids = ", ".join(c.id for c in every)
            raise UserError(f"--configs {patterns!r} matches no configuration (ids: {ids})")
    if presets:
        if not any(c.id == BASELINE_ID for c in out):
            out += [c for c in configurations() if c.id == BASELINE_ID]
        out += [preset_configuration(p) for p in presets]
    return out


def is_software(ctx) -> bool:
    name = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(k in name for k in SOFTWARE_RENDERERS)


class PassTimer:
    """Times one GL submission. GPU: a GL_TIME_ELAPSED query. Software renderer: wall clock
    and process CPU time around glFinish (llvmpipe's queries cover only part of a draw)."""

    INVALID = 0xFFFFFFFF

    def __init__(self, ctx):
        self.ctx = ctx
        self.software = is_software(ctx)
        self._query = None if self.software else ctx.query(time=True)

    @property
    def method(self) -> str:
        return ("wall clock around glFinish (software renderer), plus process CPU time" if self.software
                else "GL_TIME_ELAPSED timer query")

    def time(self, fn) -> tuple[float, float | None]:
        """(ms, CPU ms or None) of fn()."""
        ctx = self.ctx
        ctx.finish()
        t0, c0 = time.perf_counter(), time.process_time()
        if self.software:
            fn()
            ctx.finish()
            return (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
        with self._query:
            fn()
        ns = self._query.elapsed
        if ns >= self.INVALID:
            ctx.finish()
            return (time.perf_counter() - t0) * 1e3, None
        return ns / 1e6, None

    def release(self) -> None:
        if self._query is not None and hasattr(self._query, "release"):
            self._query.release()
        self._query = None


class KernelPair:
    """The AO pass (HBAO, gtao or bitmask) and its fetch-limit kernel on copies of the inputs
    of the frame the renderer drew last: its depth and normal buffers at the size the passes
    ran at (with the guard band), the second depth layer, the bitmask's march depth (the
    thickness prepass's output: its grid at half res), the same widened camera, and the same
    region (under a guard band, only what the cropped image reads). So `ao()` is the
    frame's own AO pass, drawn again alone: its output equals the frame's AO texture, bit for
    bit (tests/test_bench.py), and the "AO pass" column times the same draw as the frame's
    pass column, outside the frame."""

    def __init__(self, renderer, frame, camera, settings):
        from ..render import constants

        ctx = self.ctx = renderer.ctx
        inputs = renderer.last_inputs
        self.lib, self.settings, self.radius = renderer.lib, settings, inputs["radius"]
        self.camera, self.size = inputs["camera"], inputs["size"]
        self._own = []
        self.depth = self._copy(inputs["depth"])
        self.normal = self._copy(inputs["normal"])
        self.layer2 = tuple(self._copy(x) for x in inputs["layer2"]) if inputs["layer2"] else None
        self.gbuffer_grid = inputs.get("gbuffer_grid", False)  # the normal at the AO's resolution
        self.technique = tech = settings.ao.technique
        pattern = constants.slice_pattern(settings.ao, settings.gtao) if tech != "hbao" else settings.ao
        jit = constants.jitter_data(settings.ao.seed, pattern.directions)
        self.jitter = ctx.texture(jit.shape[1::-1], 4, jit.tobytes(), dtype="f4")
        # As the AO stage's: the region of the AO's grid the frame's pass drew (all of it without
        # a guard band), its texel 0 at that region's origin (passes.common.origin).
        x, y, w, h = renderer.ao_stage.ao_region
        self.carry_normals = renderer.ao_stage.carried_normals  # as the frame's pass wrote them
        self.target = ctx.texture((w, h), 4 if self.carry_normals else 2, dtype="f4")
        self.target.extra = (x, y)
        self.fbo = ctx.framebuffer([self.target])
        self.march_depth = self.depth
        if tech == "bitmask" and settings.gtao.adaptive_thickness:
            self.march_depth = self._copy(renderer.ao_stage.march_depth)
        self._own += [self.jitter, self.fbo, self.target]

    def _copy(self, tex):
        """A texture with `tex`'s contents (a blit: the same bits, the same format)."""
        import moderngl

        ctx = self.ctx
        copy = ctx.texture(tex.size, tex.components, dtype=tex.dtype, internal_format=_internal_format(tex))
        copy.filter = (moderngl.NEAREST, moderngl.NEAREST)
        src, dst = ctx.framebuffer([tex]), ctx.framebuffer([copy])
        ctx.copy_framebuffer(dst, src)
        src.release()
        dst.release()
        self._own.append(copy)
        return copy

    def ao(self) -> None:
        from ..render.passes import bitmask as bitmask_pass
        from ..render.passes import gtao as gtao_pass
        from ..render.passes import hbao as hbao_pass

        s, t = self.settings, self.technique
        if t == "hbao":
            hbao_pass.run(self.lib, self.fbo, self.depth, self.normal, self.jitter, s.ao, s.hbao, self.radius,
                          self.camera, self.size, carry_normals=self.carry_normals)
        elif t == "gtao":
            gtao_pass.run(self.lib, self.fbo, self.march_depth, self.normal, self.jitter, s.ao, s.gtao, self.radius,
                          self.camera, self.size, carry_normals=self.carry_normals)
        else:
            bitmask_pass.run(self.lib, self.fbo, self.march_depth, self.normal, self.jitter, s.ao, s.gtao,
                             self.radius, self.camera, self.size, layer2=self.layer2, gbuffer_grid=self.gbuffer_grid,
                             carry_normals=self.carry_normals)

    def fetch_limit(self) -> None:
        from ..render.passes import fetchlimit

        s = self.settings
        if self.technique == "hbao":
            fetchlimit.run(self.lib, self.fbo, self.depth, self.normal, self.jitter, s.ao, s.hbao, self.radius,
                           self.camera, self.size)
        else:
            fetchlimit.run_slices(self.lib, self.fbo, self.march_depth, self.normal, self.jitter, s.ao, s.gtao,
                                  self.technique, self.radius, self.camera, self.size,
                                  self.layer2[0] if self.layer2 and self.technique == "bitmask" else None,
                                  self.gbuffer_grid)

    def read(self):
        """The last kernel's output over its whole target (the region of the AO's grid the
        frame's AO texture holds, of which Frame.ao_raw is a crop), top row first."""
        import numpy as np

        w, h = self.target.size
        return np.frombuffer(self.fbo.read(viewport=(0, 0, w, h), components=1, dtype="f4"),
                             np.float32).reshape(h, w)[::-1].copy()

    def release(self) -> None:
        for obj in self._own:
            obj.release()
        self._own = []


def _internal_format(tex) -> int | None:
    """The GL internal format to give a copy of `tex`: the pipeline's normals are RGBA8_SNORM."""
    from ..render.pipeline import GL_RGBA8_SNORM

    return GL_RGBA8_SNORM if tex.dtype == "f1" and tex.components == 4 else None


def _median(values):
    return float(statistics.median(values)) if values else None


def _paired_median(num, den):
    return _median([a / b for a, b in zip(num, den) if b > 0])


def machine_info(ctx) -> dict:
    """The device and host the numbers belong to."""
    from ..render.context import capabilities

    caps = capabilities(ctx)
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "renderer": caps["renderer"], "vendor": caps["vendor"], "gl_version": caps["gl_version"],
        "device": f"{caps['renderer']} | {caps['gl_version']}",
        "software": is_software(ctx), "cpu": cpu, "cpu_count": os.cpu_count(),
        "python": platform.python_version(), "platform": platform.platform(),
    }


class ConfigRun:
    """One configuration's measurements: prepare() warms it up and copies its inputs for the
    kernels; each sample() is one timed round of (frame, AO pass, fetch-limit kernel)."""

    def __init__(self, renderer, scene, camera, config: BenchConfig, settings, timer: PassTimer):
        self.renderer, self.scene, self.camera, self.config, self.timer = renderer, scene, camera, config, timer
        self.settings = settings  # config.settings(size)
        renderer.check(settings)
        self.pair = None
        self.frame_ms, self.passes, self.ao_ms, self.fl_ms, self.ao_cpu, self.fl_cpu = [], {}, [], [], [], []

    def prepare(self, warmup: int) -> None:
        r, s = self.renderer, self.settings
        for _ in range(warmup):
            r.render(self.scene, self.camera, s, read_back=False)
        frame = r.render(self.scene, self.camera, s)  # the kernels' inputs
        self.pair = KernelPair(r, frame, self.camera, s)
        for fn in (self.pair.ao, self.pair.fetch_limit):  # compile and warm both
            for _ in range(max(warmup, 1)):
                self.timer.time(fn)

    def sample(self) -> None:
        ctx = self.renderer.ctx
        ctx.finish()
        t0 = time.perf_counter()
        f = self.renderer.render(self.scene, self.camera, self.settings, read_back=False)
        ctx.finish()
        self.frame_ms.append((time.perf_counter() - t0) * 1e3)
        for name, ms in f.timings.items():
            self.passes.setdefault(name, []).append(ms)
        a, ac = self.timer.time(self.pair.ao)
        b, bc = self.timer.time(self.pair.fetch_limit)
        self.ao_ms.append(a)
        self.fl_ms.append(b)
        if ac is not None and bc is not None:
            self.ao_cpu.append(ac)
            self.fl_cpu.append(bc)

    def release(self) -> None:
        if self.pair is not None:
            self.pair.release()
            self.pair = None

    def record(self) -> dict:
        c, s = self.config, self.settings
        fm = _median(self.frame_ms)
        rec = {
            "id": c.id, "table": c.table, "row": c.row, "column": c.column,
            "technique": c.technique, "preset": c.preset,
            "quality": c.quality or (s.hbao.quality if c.technique == "hbao" else s.gtao.quality),
            "msaa": s.msaa.samples, "msaa_mode": c.msaa, "half_res": c.half_res,
            "directions": c.directions, "steps": c.steps, "blur": c.blur, "blur_res": c.blur_res,
            "frame_ms": fm, "fps": 1000.0 / fm if fm else None,
            "passes": {k: _median(v) for k, v in self.passes.items()},
            "ao_pass_ms": _median(self.ao_ms), "fetch_limit_ms": _median(self.fl_ms),
            # Median of the per-round ratios: the two kernels ran back to back, so a change of
            # load on the machine hits both.
            "ao_over_limit": _median([a / b for a, b in zip(self.ao_ms, self.fl_ms) if b > 0]),
            "samples": {"frame_ms": self.frame_ms, "passes": self.passes, "ao_pass_ms": self.ao_ms,
                        "fetch_limit_ms": self.fl_ms},
        }
        if self.ao_cpu:
            rec["cpu_time"] = {"ao_pass_ms": _median(self.ao_cpu), "fetch_limit_ms": _median(self.fl_cpu),
                               "ao_over_limit": _median([a / b for a, b in zip(self.ao_cpu, self.fl_cpu) if b > 0])}
        return rec


def blur_ms(record: dict) -> float:
    """The blur passes of a record (blur_x, blur_y and their MSAA-edge variants)."""
    return sum(ms for name, ms in record["passes"].items() if name.startswith("blur"))


def targets(records: list[dict]) -> list[dict]:
    """Issue 8's three ratios, from the NoAA 8x8 records (None where a record is missing)."""
    by_id = {r["id"]: r for r in records}
    full, half = by_id.get("noaa-full-8x8"), by_id.get("noaa-half-8x8")
    out = []
    ratio = full["ao_over_limit"] if full else None
    cpu = full.get("cpu_time", {}).get("ao_over_limit") if full else None
    out.append({"name": "HBAO normal 8x8 AO pass / its fetch-limit kernel (Full-Res, NoAA)",
                "value": ratio, "cpu_time_value": cpu, "goal": f"<= {TARGET_AO_OVER_LIMIT}x",
                "met": None if ratio is None else ratio <= TARGET_AO_OVER_LIMIT, "unit": "x"})
    # Rounds are interleaved over the configurations, so round i of two records ran close in
    # time: per-round ratios, then their median.
    speed = _paired_median(full["samples"]["frame_ms"], half["samples"]["frame_ms"]) if full and half else None
    out.append({"name": "Full-Res frame / Half-Res frame (8x8, NoAA)", "value": speed,
                "goal": f">= {TARGET_HALF_SPEEDUP}x",
                "met": None if speed is None else speed >= TARGET_HALF_SPEEDUP, "unit": "x"})
    share = None
    if half:
        blur = [sum(v) for v in zip(*[ms for n, ms in half["samples"]["passes"].items() if n.startswith("blur")])]
        share = _paired_median(blur, half["samples"]["frame_ms"]) if blur else 0.0
    out.append({"name": "blur / Half-Res frame (8x8, NoAA)", "value": share,
                "goal": f"<= {TARGET_BLUR_SHARE:.0%}",
                "met": None if share is None else share <= TARGET_BLUR_SHARE, "unit": "%"})
    # The same two ratios with the whitepaper's full-res blur of the half-res AO, for reference.
    wp = by_id.get("noaa-half-8x8-fullblur")
    if full and wp:
        speed = _paired_median(full["samples"]["frame_ms"], wp["samples"]["frame_ms"])
        out.append({"name": "Full-Res frame / Half-Res frame with the whitepaper's full-res blur (8x8, NoAA)",
                    "value": speed, "goal": f">= {TARGET_HALF_SPEEDUP}x",
                    "met": speed >= TARGET_HALF_SPEEDUP, "unit": "x"})
    if wp:
        blur = [sum(v) for v in zip(*[ms for n, ms in wp["samples"]["passes"].items() if n.startswith("blur")])]
        share = _paired_median(blur, wp["samples"]["frame_ms"])
        out.append({"name": "blur / Half-Res frame with the whitepaper's full-res blur (8x8, NoAA)",
                    "value": share, "goal": f"<= {TARGET_BLUR_SHARE:.0%}",
                    "met": share <= TARGET_BLUR_SHARE, "unit": "%"})
    return out


def slice_targets(records: list[dict], technique: str) -> list[dict]:
    """A slice engine's cost targets: its default quality's frame against the whitepaper-default
    HBAO frame (per-round ratios: the rounds are interleaved), that quality's AO pass against
    its fetch limit, and its full-res frame against its half-res one."""
    from ..render.settings import DEFAULT_SLICE_QUALITY

    by_id = {r["id"]: r for r in records}
    quality = DEFAULT_SLICE_QUALITY[technique]
    eng, base = by_id.get(f"{technique}-{quality}"), by_id.get(BASELINE_ID)
    goal = TARGET_FRAME_OVER_HBAO[technique]
    ratio = _paired_median(eng["samples"]["frame_ms"], base["samples"]["frame_ms"]) if eng and base else None
    out = [{"name": f"{technique} {quality} frame / whitepaper-default HBAO frame (16x8, Full-Res, NoAA)",
            "value": ratio, "goal": f"<= {goal}x", "met": None if ratio is None else ratio <= goal, "unit": "x"}]
    limit = eng["ao_over_limit"] if eng else None
    cpu = eng.get("cpu_time", {}).get("ao_over_limit") if eng else None
    goal = TARGET_SLICE_OVER_LIMIT[technique]
    out.append({"name": f"{technique} {quality} AO pass / its fetch-limit kernel (Full-Res, NoAA)",
                "value": limit, "cpu_time_value": cpu, "goal": f"<= {goal}x",
                "met": None if limit is None else limit <= goal, "unit": "x"})
    half = by_id.get(f"{technique}-{quality}-half")
    speed = _paired_median(eng["samples"]["frame_ms"], half["samples"]["frame_ms"]) if eng and half else None
    out.append({"name": f"{technique} {quality} Full-Res frame / Half-Res frame (NoAA)", "value": speed,
                "goal": f">= {TARGET_SLICE_HALF_SPEEDUP}x",
                "met": None if speed is None else speed >= TARGET_SLICE_HALF_SPEEDUP, "unit": "x"})
    return out


def preset_targets(records: list[dict]) -> list[dict]:
    """Each preset's frame against the whitepaper-default HBAO frame, with issue 18's rule for
    the default: a preset may be the default if it costs at most 1.5x that frame."""
    base = next((r for r in records if r["id"] == BASELINE_ID), None)
    out = []
    for rec in records:
        if rec.get("preset") is None or base is None:
            continue
        ratio = _paired_median(rec["samples"]["frame_ms"], base["samples"]["frame_ms"])
        out.append({"name": f"preset {rec['preset']} frame / whitepaper-default HBAO frame (16x8, Full-Res, NoAA)",
                    "value": ratio, "goal": f"<= {TARGET_DEFAULT_OVER_HBAO}x",
                    "met": ratio <= TARGET_DEFAULT_OVER_HBAO, "unit": "x"})
    return out


def target_key(settings) -> tuple:
    """What decides a Renderer's render targets for `settings`: configurations with equal keys
    can share one without reallocating between their frames."""
    ao, bl = settings.ao, settings.blur
    return (settings.width, settings.height, settings.guard_band, settings.msaa.mode,
            settings.msaa.edge_threshold > 0, ao.half_res, ao.depth_layers, ao.technique,
            settings.gtao.adaptive_thickness, bl.enabled, bl.resolution)


class Progress:
    """What the bench is doing, on `stream` (stderr): the plan and a rough estimate of its
    time first; then a tqdm bar with the ETA on a terminal (as `ssao batch`), else a line per
    configuration warmed up and per measured round, with the time so far and the ETA."""

    def __init__(self, stream=None, *, tty: bool | None = None):
        import sys

        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.bar = None
        self.total = self.done = 0
        self.t0 = time.perf_counter()

    def say(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def start(self, total: int) -> None:
        """`total` units of work to come: frames (a warm-up frame, or a measured round of a
        configuration's frame, AO pass and fetch-limit kernel)."""
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        if self.tty and total:
            try:
                from tqdm import tqdm
            except ImportError:
                return
            self.bar = tqdm(total=total, unit="frame", file=self.stream, dynamic_ncols=True, smoothing=0.05)

    def advance(self, units: int, label: str, line: bool = True) -> None:
        """`units` done; `label` says what (a line per call without a terminal, if `line`)."""
        self.done += units
        if self.bar is not None:
            self.bar.set_description(label, refresh=False)
            self.bar.update(units)
        elif line:
            spent = time.perf_counter() - self.t0
            left = spent / self.done * (self.total - self.done) if self.done else 0.0
            print(f"{label}: {_duration(spent)} so far, about {_duration(left)} left "
                  f"({self.done}/{self.total} frames)", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


class _LineProgress(Progress):
    """A callable given each line (the Python API's old progress=print)."""

    def __init__(self, fn):
        super().__init__(tty=False)
        self.fn = fn

    def say(self, text: str) -> None:
        self.fn(text)

    def advance(self, units: int, label: str, line: bool = True) -> None:
        self.done += units
        if line:
            spent = time.perf_counter() - self.t0
            left = spent / self.done * (self.total - self.done) if self.done else 0.0
            self.fn(f"{label}: {_duration(spent)} so far, about {_duration(left)} left "
                    f"({self.done}/{self.total} frames)")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.1f} min"


def estimate_seconds(settings_list, frames: int, warmup: int) -> float:
    """A rough time for the run before anything is measured, from each configuration's
    pixels and depth reads: the guide's llvmpipe figure of ~2.4 G texel reads a second
    (64 reads a pixel at 1600x1200 in ~50 ms), an AO pass at ~2.5x its reads, and ~20 reads'
    worth a full-res pixel for the other passes. A frame renders the AO pass once; a measured
    round adds the pass again and its fetch-limit kernel; a warm-up adds shader compilation
    (~1 s a configuration). It is the bar's (or the lines') ETA that follows the real speed."""
    from ..render import constants
    from ..render.pipeline import render_size

    total = 0.0
    for s in settings_list:
        w, h = render_size(s)
        ao = s.ao
        reads = ao.directions * ao.steps
        if ao.technique in ("gtao", "bitmask"):
            slices, steps = s.gtao.level(ao.technique)
            reads = 2 * slices * steps * ao.depth_layers
        elif ao.technique == "raymarch":
            reads = ao.directions * ao.steps * s.raymarch.rays_per_dir
        ao_px = constants.ao_size(w, h, ao.half_res)
        ao_s = ao_px[0] * ao_px[1] * reads / 2.4e9
        frame_s = 2.5 * ao_s + w * h * s.msaa.samples * 20 / 2.4e9
        total += warmup * frame_s + 1.0 + frames * (frame_s + 3.5 * ao_s)
    return total


def run_bench(scene: str = "nave", size: str = "1600x1200", *, frames: int = 5, warmup: int = 1,
              configs: str | None = None, backend: str = "auto", device: int | None = None,
              glsl_dir=None, progress=None, technique: str = "hbao", presets: tuple = ()) -> dict:
    """Run every configuration (or those matching `configs`) and return the result dict that
    `ssao bench --json` writes. `progress`: a Progress (the plan, then the bar or lines with
    the ETA), or a callable given each line of text, or None.
    `technique` gtao or bitmask: that engine's quality levels beside the whitepaper-default
    HBAO frame (slice_configurations) instead of the whitepaper's tables. `presets`: each
    one's frame too (bundled names or TOML paths), beside the baseline."""
    from ..render.pipeline import Renderer, scene_camera
    from ..scene.scene import load_scene, resolve_scene_path
    from ..render.settings import parse_size

    if frames < 1:
        raise UserError(f"--frames must be at least 1, got {frames}")
    if warmup < 0:
        raise UserError(f"--warmup must be at least 0, got {warmup}")
    w, h = parse_size(size)
    chosen = configurations(configs, technique, tuple(presets))
    path = resolve_scene_path(scene)
    sc, cam = scene_camera(load_scene(path))
    t_start = time.perf_counter()
    if progress is not None and not isinstance(progress, Progress):
        progress = _LineProgress(progress)
    all_settings = [cfg.settings((w, h)) for cfg in chosen]
    if progress:
        ids = ", ".join(c.id for c in chosen)
        progress.say(f"ssao bench: {len(chosen)} configuration(s) on {path.stem} at {w}x{h} ({ids}); each "
                     f"{warmup} warm-up frame(s), then {frames} measured round(s) interleaved over them "
                     f"(the frame, then its AO pass alone and its fetch-limit kernel); about "
                     f"{_duration(estimate_seconds(all_settings, frames, warmup))} by a rough estimate")
        progress.start(len(chosen) * (warmup + 1 + frames))
    # One Renderer per set of render targets (target_key) on one context keeps every
    # configuration's targets allocated, so the measured rounds can be interleaved over the
    # configurations (a change of load on the machine then hits all of them alike) without
    # reallocating in a frame: a Renderer shared by configurations whose targets differ (the
    # guard band's size, an engine's prepass, the layers) reallocated them in every frame,
    # up to a tenth of the frame at 1600x1200.
    with Renderer(backend=backend, device=device, glsl_dir=glsl_dir) as base:
        timer = PassTimer(base.ctx)
        renderers = {}  # target_key -> Renderer
        runs = []
        try:
            info = machine_info(base.ctx)
            for cfg, settings in zip(chosen, all_settings):
                key = target_key(settings)
                if key not in renderers:
                    renderers[key] = base if not renderers else Renderer(base.ctx, glsl_dir=glsl_dir)
                runs.append(ConfigRun(renderers[key], sc, cam, cfg, settings, timer))
            for run in runs:
                run.prepare(warmup)
                if progress:
                    progress.advance(warmup + 1, f"warmed up {run.config.id}")
            for i in range(frames):
                t0 = time.perf_counter()
                for run in runs:
                    run.sample()
                    if progress:
                        progress.advance(1, f"round {i + 1}/{frames}: {run.config.id}", line=False)
                if progress and progress.bar is None:
                    progress.advance(0, f"round {i + 1}/{frames} over {len(runs)} configurations: "
                                        f"{time.perf_counter() - t0:.1f} s")
            records = [run.record() for run in runs]
        finally:
            for run in runs:
                run.release()
            for r in renderers.values():
                if r is not base:
                    r.release()
            timer.release()
            if progress:
                progress.close()
    if progress:
        for i, rec in enumerate(records):
            progress.say(f"[{i + 1}/{len(records)}] {rec['table']} {rec['row']} {rec['column']}: "
                     f"{rec['frame_ms']:.1f} ms/frame, AO pass {rec['ao_pass_ms']:.1f} ms = "
                     f"{rec['ao_over_limit']:.2f}x its fetch limit ({rec['fetch_limit_ms']:.1f} ms)")
    return {
        "scene": path.stem, "size": [w, h], "frames": frames, "warmup": warmup, "technique": technique,
        "timer": timer.method, "machine": info, "device": info["device"],
        "wall_s": time.perf_counter() - t_start,
        "records": records,
        "targets": (targets(records) if technique == "hbao" else slice_targets(records, technique))
        + preset_targets(records),
        "whitepaper": {"device": "GeForce GTX 280", "size": [1600, 1200], "fps": _whitepaper_by_id()},
    }


def _whitepaper_by_id() -> dict:
    """The whitepaper's fps by the id of the configuration that does what it measured (its
    Half-Res AO blurs at full res: our -fullblur ids, and the NoBlur cells)."""
    out = {}
    for (title, msaa, cols), fps_rows in zip(TABLES, WHITEPAPER_FPS):
        for half, fps in zip((False, True), fps_rows):
            for (d, s, blur), v in zip(cols, fps):
                out[BenchConfig(title, msaa, half, d, s, blur, "full" if half and blur else "ao").id] = v
    return out


# --- output ---------------------------------------------------------------------------------
def pass_names(records: list[dict]) -> list[str]:
    """Every pass name in the records, in pipeline order."""
    seen: list[str] = []
    for r in records:
        seen += [n for n in r["passes"] if n not in seen]
    order = {n: i for i, n in enumerate(PASS_ORDER)}
    return sorted(seen, key=lambda n: (order.get(n, len(order)), seen.index(n)))


def _cell(rec: dict | None) -> str:
    if rec is None:
        return "-"
    return f"{rec['frame_ms']:.1f} ms ({rec['fps']:.2f} fps)"


def _fmt(v, unit):
    if v is None:
        return "n/a"
    return f"{v:.0%}" if unit == "%" else f"{v:.2f}x"


def markdown(result: dict) -> str:
    """The whitepaper's layout with this device's numbers, the per-pass breakdown and the
    targets, as markdown."""
    w, h = result["size"]
    by_id = {r["id"]: r for r in result["records"]}
    m = result["machine"]
    lines = [f"## ssao bench: {result['scene']} at {w}x{h}", "",
             f"Device: {m['device']}  ", f"Host: {m['cpu'] or '?'}, {m['cpu_count']} logical CPUs  ",
             f"Median of {result['frames']} frame(s) per configuration, measured in interleaved rounds over "
             f"the configurations, after {result['warmup']} warm-up frame(s) each; "
             f"ms per frame (fps). Timer: {result['timer']}.", ""]
    wp = result["whitepaper"]["fps"]
    if result.get("technique", "hbao") != "hbao":
        lines += _slice_table(result, result["records"])
    elif any(r.get("preset") for r in result["records"]):  # the presets beside the tables' baseline
        lines += _slice_table(result, [r for r in result["records"] if r.get("preset") or r["id"] == BASELINE_ID])
    for title, msaa, cols in (TABLES if result.get("technique", "hbao") == "hbao" else ()):
        cfgs = [[_cell_config(title, msaa, half, res, d, s, blur) for d, s, blur in cols] for half, res, _ in ROWS]
        if not any(c is not None and c.id in by_id for row in cfgs for c in row):
            continue
        lines.append(f"| {w}x{h} {title} | " + " | ".join(c.column for c in cfgs[0]) + " |")
        lines.append("|---|" + "---|" * len(cols))
        for (_, _, name), row in zip(ROWS, cfgs):
            lines.append(f"| {name} | " + " | ".join(_cell(by_id.get(c.id) if c else None) for c in row) + " |")
        full_row, half_row = cfgs[0], cfgs[1]
        wp_half = [cfgs[2][i] or half_row[i] for i in range(len(cols))]  # its NoBlur cells: no blur at all
        lines += ["", f"Whitepaper, {result['whitepaper']['device']} at 1600x1200 (its Half-Res AO blurs at full "
                  "resolution): Full-Res AO " + " / ".join(str(wp[c.id]) for c in full_row)
                  + " fps; Half-Res AO " + " / ".join(str(wp[c.id]) for c in wp_half) + " fps", ""]
    names = pass_names(result["records"])
    lines += ["### Per-pass breakdown (median ms)", "",
              "| configuration | " + " | ".join(names) + " | frame | AO pass | fetch limit | AO / limit |",
              "|---|" + "---:|" * (len(names) + 4)]
    for r in result["records"]:
        cells = [f"{r['passes'][n]:.1f}" if n in r["passes"] else "-" for n in names]
        cpu = r.get("cpu_time")
        ratio = f"{r['ao_over_limit']:.2f}x" + (f" (CPU {cpu['ao_over_limit']:.2f}x)" if cpu else "")
        first = r["table"] if r.get("technique", "hbao") == "hbao" else r["technique"]
        lines.append(f"| {first} {r['row']} {r['column']} | " + " | ".join(cells)
                     + f" | {r['frame_ms']:.1f} | {r['ao_pass_ms']:.1f} | {r['fetch_limit_ms']:.1f} | {ratio} |")
    lines += [""] + [f"- {line}" for line in COLUMNS]
    lines += ["", "### Targets", "", "| target | measured | goal | met |", "|---|---:|---|---|"]
    for t in result["targets"]:
        v = _fmt(t["value"], t["unit"])
        if t.get("cpu_time_value") is not None:
            v += f" (CPU time {_fmt(t['cpu_time_value'], t['unit'])})"
        met = "n/a" if t["met"] is None else ("yes" if t["met"] else "no")
        lines.append(f"| {t['name']} | {v} | {t['goal']} | {met} |")
    lines.append("")
    return "\n".join(lines)


def _slice_table(result: dict, recs: list[dict]) -> list[str]:
    """A slice engine's runs (or presets') against the whitepaper-default HBAO frame of the
    same rounds."""
    base = next((r for r in result["records"] if r["id"] == BASELINE_ID), None)
    lines = ["| configuration | frame | frame / HBAO 16x8 | AO pass | fetch limit | AO / limit |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in recs:
        rel = (_paired_median(r["samples"]["frame_ms"], base["samples"]["frame_ms"]) if base else None)
        name = "HBAO normal 16x8 (whitepaper default)" if r["id"] == BASELINE_ID else f"{r['technique']} {r['column']}"
        lines.append(f"| {name}, {r['row']} | {_cell(r)} | {_fmt(rel, 'x')} | {r['ao_pass_ms']:.1f} | "
                     f"{r['fetch_limit_ms']:.1f} | {r['ao_over_limit']:.2f}x |")
    return lines + [""]


def write_json(path, result: dict) -> None:
    """Write atomically: a temporary file in the same folder, then a rename."""
    import json

    from ..images.io import write_text

    write_text(path, json.dumps(result, indent=2) + "\n")


def plot(path, result: dict) -> None:
    """Bar chart: stacked per-pass ms per configuration, with the fetch limit marked beside
    each AO pass; a second panel with AO pass / fetch limit against the target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = result["records"]
    labels = [f"{r.get('technique', 'hbao')} {r['table']} {'half' if r['half_res'] else 'full'} {r['column']}"
              + (" full-res blur" if r.get("blur_res") == "full" else "") for r in recs]
    names = pass_names(recs)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 0.45 * len(recs) + 2.5),
                                  gridspec_kw={"width_ratios": [3, 1]}, sharey=True)
    ys = range(len(recs))
    left = [0.0] * len(recs)
    cmap = plt.get_cmap("tab10")
    for i, n in enumerate(names):
        vals = [r["passes"].get(n, 0.0) for r in recs]
        ax.barh(ys, vals, left=left, color=cmap(i % 10), label=n, height=0.7)
        left = [a + b for a, b in zip(left, vals)]
    # The fetch limit drawn inside the AO pass's segment, from where that segment starts.
    def ao_pass(r):
        return r.get("technique", "hbao")

    starts = [sum(r["passes"].get(n, 0.0) for n in names[:names.index(ao_pass(r))]) if ao_pass(r) in names else 0.0
              for r in recs]
    ax.scatter([s + r["fetch_limit_ms"] for s, r in zip(starts, recs)], ys, marker="|", s=250, color="black",
               zorder=3, label="the AO pass's fetch limit")
    ax.set_yticks(list(ys), labels)
    ax.invert_yaxis()
    w, h = result["size"]
    ax.set_xlabel("ms per frame (median)")
    ax.set_title(f"ssao bench: {result['scene']} {w}x{h} on {result['machine']['renderer']}", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    ax2.barh(ys, [r["ao_over_limit"] for r in recs], color="grey", height=0.7)
    ax2.set_xlabel("AO pass / fetch limit")
    if result.get("technique", "hbao") == "hbao":  # issue 8's target is HBAO's
        ax2.axvline(TARGET_AO_OVER_LIMIT, color="red", linestyle="--", label=f"target {TARGET_AO_OVER_LIMIT}x")
        ax2.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    ext = os.path.splitext(str(path))[1].lower().lstrip(".") or "png"
    try:
        from ..images.io import atomic_write

        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format=ext))
    finally:
        plt.close(fig)


def check_output(path, kind: str) -> None:
    """Validate an output path before the (long) run: its folder exists, it is no folder,
    and a plot has an extension matplotlib writes."""
    p = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(p))
    if os.path.isdir(p):
        raise UserError(f"{kind} output {p} is a folder")
    if not os.path.isdir(folder):
        raise UserError(f"{kind} output folder does not exist: {folder}")
    if kind == "plot":
        ext = os.path.splitext(p)[1].lower()
        if ext not in (".png", ".svg", ".pdf"):
            raise UserError(f"plot output must end in .png, .svg or .pdf, got {p}")
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UserError("--plot needs matplotlib: pip install 'ssao[plot]'") from None
