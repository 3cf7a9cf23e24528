"""How close is `ssao render --no-ao` to pyrender's render of the same glTF? (QUALITY.md, "The
look against pyrender".)

pyrender draws each file with its smooth vertex normals, its base colour factors and textures,
the camera ssao renders with, and ssao's light as near as its shading model allows
(tests/pyrender_shade.py says how). ssao renders it as a user would, `ssao render FILE --no-ao
--msaa 4 --background transparent` (over black, as pyrender's RGBA is).

    python docs/quality/pyrender_look.py [-o out/pyrender-look] [--size 480x360]

For each model: DIR/NAME.png (ssao | pyrender | |difference| x 4) and, printed and in
DIR/results.json, the mean absolute difference over the pixels either draws in 8-bit levels of
the two images, and in linear light (each decoded with its own curve: sRGB, and pyrender's
2.2 power).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import pyrender_shade  # noqa: E402

SHADING = ROOT / "tests" / "fixtures" / "shading"
MODELS = {"suzanne": SHADING / "suzanne.glb", "can": SHADING / "can.glb",
          "nave": "nave", "room": "room", "spheres": "spheres", "thin": "thin"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "out" / "pyrender-look")
    ap.add_argument("--size", default="480x360")
    args = ap.parse_args()
    from ssao.images import io as images

    size = tuple(int(v) for v in args.size.split("x"))
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, model in MODELS.items():
        ours = args.out / f"{name}-ssao.png"
        subprocess.run([sys.executable, "-m", "ssao", "render", str(model), "--no-ao", "--msaa", "4", "--size",
                        args.size, "-o", str(ours), "--background", "transparent"], check=True, stdout=subprocess.DEVNULL)
        theirs = pyrender_shade.render(model, size, args.out / f"{name}-pyrender.npy")
        row, sheet = pyrender_shade.difference(ours, theirs)
        rows.append({"model": name, **row})
        images.write_image(args.out / f"{name}.png", sheet)
        print(f"{name:8} mean |ssao - pyrender| {row['mean_8bit']:.2f} levels (linear {row['mean_linear']:.4f}), "
              f"95th percentile {row['p95_8bit']:.0f}; mean level ssao {row['mean_ssao_8bit']:.1f}, "
              f"pyrender {row['mean_pyrender_8bit']:.1f}", flush=True)
    (args.out / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
