"""In-process A/B of whole frames between shader folders: one Renderer per folder on one GL
context, the same scene and settings, frames in alternating rounds; per configuration the
median frame by process CPU time (which a busy machine disturbs less than the wall clock) and
by the wall clock, each pass's median (Frame.timings), and how far the pictures differ. How
BENCHMARKS.md's issue-21 frame-level attempts (62 on) were measured.

    python examples/ab_frame.py --size 1600x1200 --set half_res=true glsl /path/to/variant/glsl
    python examples/ab_frame.py --pipeline AO_GBUFFER=false,true --set half_res=true glsl

`--pipeline NAME=A,B` runs one folder with a module constant of ssao.render.pipeline set to each
value in turn instead (a switch of the orchestration rather than of a shader); `MODULE.NAME`
names one of a pass module, ssao.render.passes.MODULE (`--pipeline scene3d.DEPTH_PREPASS=false,true`).
"""
import argparse
import importlib
import resource
import statistics
import sys
import time

import numpy as np

import ssao.render.pipeline as pipeline
from ssao.evaluation.views import open_scene
from ssao.render.pipeline import Renderer
from ssao.render.settings import RenderSettings


def _value(v: str):
    low = v.lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return v


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", help="shader folders; the first is the baseline")
    p.add_argument("--scene", default="nave", help="a bundled scene, a named view or a file")
    p.add_argument("--size", default="1600x1200")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a setting by its flat name (a number, true/false or a word)")
    p.add_argument("--pipeline", metavar="NAME=A,B", help="one folder, ssao.render.pipeline.NAME set to A then B")
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    s = RenderSettings(width=w, height=h).with_overrides(**{k: _value(v) for k, v in
                                                            (kv.split("=", 1) for kv in args.set)})
    scene, cam, _ = open_scene(args.scene)  # a bundled scene, a named view (ssao models) or a file
    if args.pipeline:
        name, values = args.pipeline.split("=", 1)
        arms = [(args.dirs[0], (name, _value(v))) for v in values.split(",")]
    else:
        arms = [(d, None) for d in args.dirs]
    labels = [f"{d}" + (f" {flag[0]}={flag[1]}" if flag else "") for d, flag in arms]
    with Renderer() as base:
        renderers = [Renderer(base.ctx, glsl_dir=d) for d, _ in arms]

        def frame(i, read_back=False):
            flag = arms[i][1]
            if flag:
                # NAME, or module.NAME for a module of ssao.render.passes
                mod, _, attr = flag[0].rpartition(".")
                target = importlib.import_module(f"ssao.render.passes.{mod}") if mod else pipeline
                setattr(target, attr, flag[1])
            r = renderers[i]
            r.make_current()
            f = r.render(scene, cam, s, read_back=read_back)
            r.ctx.finish()
            return f

        firsts = [frame(i, read_back="color") for i in range(len(arms))]  # compile, warm; the pictures
        for label, f in zip(labels[1:], firsts[1:]):
            d = np.abs(f.color - firsts[0].color)
            a = np.abs(f.ao - firsts[0].ao)
            print(f"{label} against {labels[0]}: colour max |diff| {d.max():.3g} ({int((d > 0).any(-1).sum())} pixels), "
                  f"AO max {a.max():.3g}, mean {a.mean():.3g}")
        cpu = [[] for _ in arms]
        wall = [[] for _ in arms]
        passes = [{} for _ in arms]
        for _ in range(args.rounds):
            for i in range(len(arms)):
                c0, t0 = _cpu(), time.perf_counter()
                f = frame(i)
                wall[i].append(time.perf_counter() - t0)
                cpu[i].append(_cpu() - c0)
                for k, v in f.timings.items():
                    passes[i].setdefault(k, []).append(v)
        for r in renderers:
            r.release()
    for i, label in enumerate(labels):
        ratio = "" if i == 0 else f", CPU {statistics.median(a / b for a, b in zip(cpu[i], cpu[0])):.3f}x of the first"
        print(f"{label}: frame CPU {1e3 * statistics.median(cpu[i]):.1f} ms, wall {1e3 * statistics.median(wall[i]):.1f} ms"
              f"{ratio}; passes " + ", ".join(f"{k} {statistics.median(v):.1f}" for k, v in passes[i].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
