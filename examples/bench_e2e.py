"""`ssao render` end to end against a plain pyrender render of the same scene (issue 21):
both as fresh processes (Python start, imports, the GL context, the render and the PNG),
alternating, the best of N each.

    python examples/bench_e2e.py --scene room --size 1600x1200 --repeat 3
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def timed(cmd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="room")
    p.add_argument("--size", default="1600x1200")
    p.add_argument("--repeat", type=int, default=3, help="runs of each, alternating; the best is reported")
    p.add_argument("--out", default="out", help="folder for the two PNGs")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    ssao = [str(Path(sys.executable).with_name("ssao")), "render", args.scene, "--size", args.size,
            "-o", os.path.join(args.out, "e2e_ssao.png")]
    plain = [sys.executable, str(HERE / "pyrender_plain.py"), "--scene", args.scene, "--size", args.size,
             "--out", os.path.join(args.out, "e2e_pyrender.png")]
    times = {"ssao render": [], "pyrender": []}
    for _ in range(args.repeat):
        times["pyrender"].append(timed(plain))
        times["ssao render"].append(timed(ssao))
    for name, t in times.items():
        print(f"{name}: " + ", ".join(f"{x:.2f}" for x in t) + f" s; best {min(t):.2f} s")
    ratio = min(times["ssao render"]) / min(times["pyrender"])
    print(f"ssao render / pyrender (best of {args.repeat}): {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
