"""CPU time of one warm frame and of writing its picture (BENCHMARKS.md, "Smooth colour,
RGBA16F and the sRGB encode"). Process CPU time (every llvmpipe thread) rather than wall time:
it is steadier on a machine that others share. Runs with the ssao it is imported from, so an
A/B is this script run in two checkouts, alternately.

    python examples/bench_frame_cpu.py [SCENE] [--size 1600x1200] [--rounds 5]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", default="nave")
    ap.add_argument("--size", default="1600x1200")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    from ssao.images import io as images
    from ssao.images.outputs import main_image
    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    settings = RenderSettings().with_overrides(size=args.size)
    scene, cam = scene_camera(load_scene(args.scene))
    out = str(Path(tempfile.mkdtemp()) / "frame.png")
    frames, writes = [], []
    with Renderer() as r:
        r.render(scene, cam, settings)  # compiles the programs
        for _ in range(args.rounds):
            t0 = time.process_time()
            frame = r.render(scene, cam, settings)
            t1 = time.process_time()
            try:
                picture = main_image(frame, settings, out)
            except TypeError:  # a checkout from before the picture took its file's format
                picture = main_image(frame, settings)
            images.write_image(out, picture)
            frames.append(t1 - t0)
            writes.append(time.process_time() - t1)
    print(f"{args.scene} {args.size}: frame {statistics.median(frames) * 1e3:.0f} ms CPU, "
          f"picture written {statistics.median(writes) * 1e3:.0f} ms CPU (medians of {args.rounds})")


if __name__ == "__main__":
    main()
