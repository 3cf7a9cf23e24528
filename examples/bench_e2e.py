"""`ssao render` end to end against a plain pyrender render of the same scene (issue 21):
both as fresh processes (Python start, imports, the GL context, the render and the PNG),
alternating, the best of N each, after one untimed run of each (the file cache, Mesa's shader
cache and, with --bytecode cached, Python's bytecode caches).

    python examples/bench_e2e.py --scene room --size 1600x1200 --repeat 3

--bytecode says what the two processes find of compiled Python:
  cached  both use bytecode caches, as after a normal install (the untimed runs write ssao's
          own where this environment has none: an editable install under
          PYTHONDONTWRITEBYTECODE); the default;
  env     as this environment is (PYTHONDONTWRITEBYTECODE as set: site-packages, pyrender's
          included, have caches, an editable ssao has none; what round 1 of issue 21 measured);
  none    neither has any (PYTHONDONTWRITEBYTECODE=1 and an empty PYTHONPYCACHEPREFIX): both
          compile every module they import.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def timed(cmd, env) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def child_env(mode: str, prefix: str) -> dict:
    env = dict(os.environ)
    if mode == "cached":
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    elif mode == "none":
        env.update(PYTHONDONTWRITEBYTECODE="1", PYTHONPYCACHEPREFIX=prefix)
    return env


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="room")
    p.add_argument("--size", default="1600x1200")
    p.add_argument("--repeat", type=int, default=3, help="runs of each, alternating; the best is reported")
    p.add_argument("--out", default="out", help="folder for the two PNGs")
    p.add_argument("--bytecode", choices=("cached", "env", "none"), default="cached")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    sys.path.insert(0, str(HERE))
    from pyrender_plain import ssao_camera  # the view, computed once here: the timed runs import no ssao code

    camera = json.dumps(ssao_camera(args.scene))
    ssao = [str(Path(sys.executable).with_name("ssao")), "render", args.scene, "--size", args.size,
            "-o", os.path.join(args.out, "e2e_ssao.png")]
    plain = [sys.executable, str(HERE / "pyrender_plain.py"), "--scene", args.scene, "--size", args.size,
             "--out", os.path.join(args.out, "e2e_pyrender.png"), "--camera", camera]
    times = {"ssao render": [], "pyrender": []}
    with tempfile.TemporaryDirectory() as prefix:
        env = child_env(args.bytecode, prefix)
        if args.bytecode != "none":
            timed(plain, env)
            timed(ssao, env)
        for _ in range(args.repeat):
            times["pyrender"].append(timed(plain, env))
            times["ssao render"].append(timed(ssao, env))
    print(f"bytecode: {args.bytecode}")
    for name, t in times.items():
        print(f"{name}: " + ", ".join(f"{x:.2f}" for x in t) + f" s; best {min(t):.2f} s")
    ratio = min(times["ssao render"]) / min(times["pyrender"])
    print(f"ssao render / pyrender (best of {args.repeat}): {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
