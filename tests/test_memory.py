"""Steady memory: many renders in one process hold RSS growth under 5%.

The renders go through ssao.render.pipeline.Renderer (the Python API) in a fresh subprocess, so
the numbers are the renderer's own and not the test session's.  Each render loads its
scene anew (new vertex buffers; the old ones must be released), and the loop cycles
through two scenes, two sizes (render targets are re-made) and settings that need other
programs (HBAO low/normal/high, ray-march, MSAA 4, half resolution, no blur).  The first
two full cycles are warm-up (programs compile once and are cached); RSS is sampled after
them and at the end.

The default suite runs 60 renders; the slow test runs 500 (`pytest -m slow`).  Run it by
hand with `python tests/test_memory.py 500`.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

GROWTH_LIMIT = 0.05

VARIANTS = [
    {},
    {"quality": "low", "blur": False},
    {"quality": "high", "directions": 8},
    {"technique": "raymarch", "steps": 4, "rays_per_dir": 2},
    {"msaa": "4"},
    {"half_res": True},
    {"half_res": True, "blur_res": "full"},
    {"half_res": True, "msaa": "4"},
]
SCENES = ("spheres", "thin")
SIZES = ("64x48", "80x60")


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def measure(renders: int) -> dict:
    """Run the render loop; returns RSS after warm-up and at the end (bytes)."""
    import gc

    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    cycle = len(VARIANTS) * len(SIZES) * len(SCENES)
    warmup = 2 * cycle
    samples = []
    with Renderer() as renderer:
        for i in range(warmup + renders):
            scene = load_scene(SCENES[i % len(SCENES)])
            scene, cam = scene_camera(scene)
            size = SIZES[(i // len(SCENES)) % len(SIZES)]
            settings = RenderSettings().with_overrides(size=size, **VARIANTS[i % len(VARIANTS)])
            frame = renderer.render(scene, cam, settings)
            assert frame.ao.shape == tuple(int(v) for v in size.split("x"))[::-1]
            del frame, scene
            if i + 1 == warmup or (i + 1 - warmup) % cycle == 0:
                gc.collect()
                samples.append(rss_bytes())
    return {"renders": renders, "baseline": samples[0], "end": samples[-1], "samples": samples}


def run_measure(renders: int) -> dict:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run([sys.executable, __file__, str(renders)], capture_output=True, text=True,
                       timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def check(result: dict) -> None:
    growth = (result["end"] - result["baseline"]) / result["baseline"]
    mib = [round(s / 2**20, 1) for s in result["samples"]]
    print(f"{result['renders']} renders: RSS {mib[0]} MiB -> {mib[-1]} MiB ({growth:+.2%}); samples {mib}")
    assert growth < GROWTH_LIMIT, f"RSS grew {growth:.1%} over {result['renders']} renders: {mib} MiB"


def test_memory_steady_60_renders():
    check(run_measure(60))


@pytest.mark.slow
def test_memory_steady_500_renders():
    check(run_measure(500))


if __name__ == "__main__":
    print(json.dumps(measure(int(sys.argv[1]) if len(sys.argv) > 1 else 500)))
