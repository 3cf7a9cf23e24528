"""In-process A/B of an AO pass between shader folders: one Renderer per folder on one GL
context, each timing the frame's own AO pass and its fetch-limit kernel (ssao.apps.bench.KernelPair)
in alternating rounds, by process CPU time (which a busy machine disturbs less than the wall
clock). How BENCHMARKS.md's issue-21 attempts were measured.

    python examples/ab_pass.py --size 800x600 --rounds 7 glsl /path/to/variant/glsl
    python examples/ab_pass.py --set technique=gtao glsl /path/to/variant/glsl
"""
import argparse
import statistics
import sys
import time

import numpy as np

from ssao.apps.bench import KernelPair
from ssao.render.pipeline import Renderer, scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", help="shader folders; the first is the baseline")
    p.add_argument("--scene", default="nave")
    p.add_argument("--size", default="800x600")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a setting by its flat name (a number, true/false or a word); the guard band is 0 unless set")
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    over = {"guard_band": 0.0}
    for kv in args.set:
        k, v = kv.split("=", 1)
        over[k] = {"true": True, "false": False}.get(v, v)
        for cast in (int, float):
            try:
                over[k] = cast(v)
                break
            except ValueError:
                pass
    s = RenderSettings(width=w, height=h).with_overrides(**over)
    scene, cam = scene_camera(load_scene(args.scene))
    with Renderer() as base:
        renderers = [Renderer(base.ctx, glsl_dir=d) for d in args.dirs]
        pairs = []
        for r in renderers:
            frame = r.render(scene, cam, s, read_back=False)
            pairs.append(KernelPair(r, frame, cam, s))
        outs = []
        for pair in pairs:  # compile and warm both kernels; the AO outputs to compare
            pair.ao()
            outs.append(pair.read())
            pair.fetch_limit()
        for d, o in zip(args.dirs[1:], outs[1:]):
            diff = np.abs(o - outs[0])
            print(f"{d} against {args.dirs[0]}: AO max |diff| {diff.max():.3g}, mean {diff.mean():.3g}")
        times = [{"ao": [], "limit": []} for _ in pairs]
        for _ in range(args.rounds):
            for pair, t in zip(pairs, times):
                for name, fn in (("ao", pair.ao), ("limit", pair.fetch_limit)):
                    base.ctx.finish()
                    c0 = time.process_time()
                    fn()
                    base.ctx.finish()
                    t[name].append((time.process_time() - c0) * 1e3)
        for d, t in zip(args.dirs, times):
            rel = statistics.median(a / b for a, b in zip(t["ao"], times[0]["ao"]))
            ratio = statistics.median(a / b for a, b in zip(t["ao"], t["limit"]))
            print(f"{d}: AO pass {statistics.median(t['ao']):.1f} ms CPU ({rel:.3f}x the first), "
                  f"fetch limit {statistics.median(t['limit']):.1f} ms, AO / limit {ratio:.2f}x")
        for pair in pairs:
            pair.release()
        for r in renderers:
            r.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
