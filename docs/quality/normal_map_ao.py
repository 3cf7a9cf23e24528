"""Should the AO's normal buffer take the normal-mapped normal? A measurement against the
ray-traced truth (QUALITY.md, "Normal maps and the AO").

A normal map stands for detail the mesh does not have. So each test panel is made twice: as
the detailed surface itself (a 400 x 400 grid displaced by a heightfield, its NORMAL exact),
whose ray-traced AO (`ssao reference`'s tracer) is the truth, and as what a user's file has, a
flat quad whose normal map is that heightfield's normals. The quad is rendered with the
normal buffer as Scene3D writes it (the triangles' own normals: the map is ignored by the
AO) and with the mapped normals (Renderer.render(mapped_ao_normals=True)), by the default
bitmask, gtao and HBAO (the whitepaper's), and each AO is scored against the truth over
the panel's pixels (ssao.images.metrics: raw MAE and RMSE). The detailed panel rendered by the
same engine shows what screen-space AO gets when the detail is geometry.

    python docs/quality/normal_map_ao.py [-o out/normal-map-ao] [--size 320x240] [--spp 512]

Writes DIR/results.json, DIR/results.md (the table QUALITY.md quotes) and DIR/sheet.png
(per panel: truth, the quad's AO without and with the mapped normals, the detailed panel's
AO). The panels' files are written too (DIR/*.glb: `ssao reference DIR/rivets-detail.glb
--radius 0.3 --eye 0,1.5,2.1 --target 0,0,0.15` traces the same truth).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from gltf_doc import Doc  # noqa: E402  (the tests' small glTF builder: textures and all)

RADIUS = 0.3
EYE, TARGET = (0.0, 1.5, 2.1), (0.0, 0.0, 0.15)
GRID = 400        # the detailed panel's quads per side
TEXELS = 512      # the normal map's size


def rivets(x, z):
    """4 x 4 hemispherical domes of radius 0.18 on a 2 x 2 panel: steep detail."""
    cx, cz = (np.mod(x + 1, 0.5) - 0.25), (np.mod(z + 1, 0.5) - 0.25)
    return np.sqrt(np.maximum(0.18 ** 2 - cx * cx - cz * cz, 0.0))


def waves(x, z):
    """An egg-crate of amplitude 0.05 and period 0.5: gentle detail."""
    return 0.05 * np.sin(2 * math.pi * x / 0.5) * np.sin(2 * math.pi * z / 0.5)


def grooves(x, z):
    """Tiles 0.5 wide between V grooves 0.1 wide and 0.05 deep: grout lines."""
    d = np.minimum(np.abs(np.mod(x + 1 + 0.25, 0.5) - 0.25), np.abs(np.mod(z + 1 + 0.25, 0.5) - 0.25))
    return -0.05 * np.maximum(0.0, 1.0 - d / 0.05)


PANELS = {"rivets": rivets, "waves": waves, "grooves": grooves}


def normals_of(height, x, z, eps=1e-4):
    """Unit normals of y = height(x, z), by central differences."""
    hx = (height(x + eps, z) - height(x - eps, z)) / (2 * eps)
    hz = (height(x, z + eps) - height(x, z - eps)) / (2 * eps)
    n = np.stack([-hx, np.ones_like(hx), -hz], -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def detailed_panel(height, path: Path) -> Path:
    k = np.linspace(-1.0, 1.0, GRID + 1)
    z, x = np.meshgrid(k, k, indexing="ij")
    pos = np.stack([x, height(x, z), z], -1).reshape(-1, 3).astype(np.float32)
    nrm = normals_of(height, x, z).reshape(-1, 3).astype(np.float32)
    i = np.arange(GRID)
    a = (i[:, None] * (GRID + 1) + i[None, :]).reshape(-1)
    quads = np.stack([a, a + GRID + 1, a + 1, a + 1, a + GRID + 1, a + GRID + 2], -1)  # counter-clockwise from +y
    doc = Doc()
    mat = doc.material(pbrMetallicRoughness={"baseColorFactor": [0.8, 0.8, 0.8, 1.0]})
    doc.node(mesh=doc.mesh([{"attributes": {"POSITION": doc.accessor(pos), "NORMAL": doc.accessor(nrm)},
                             "indices": doc.accessor(quads.reshape(-1).astype(np.uint32)), "material": mat}]))
    return doc.write(path)


def mapped_quad(height, path: Path) -> Path:
    """The flat quad (y = 0) whose normal map is `height`'s normals: u along +x, v along +z
    (the image's top at z = -1), so the tangent frame is T = +x, B = -z, N = +y."""
    t = (np.arange(TEXELS) + 0.5) / TEXELS * 2 - 1
    z, x = np.meshgrid(t, t, indexing="ij")  # row r at z = t[r]: the image's top row is v = 0, z = -1
    n = normals_of(height, x, z)
    tangent_space = np.stack([n[..., 0], -n[..., 2], n[..., 1]], -1)
    rgba = np.full((TEXELS, TEXELS, 4), 255, np.uint8)
    rgba[..., :3] = np.clip(np.rint((tangent_space * 0.5 + 0.5) * 255), 0, 255)
    doc = Doc()
    tex = doc.texture(rgba)
    mat = doc.material(pbrMetallicRoughness={"baseColorFactor": [0.8, 0.8, 0.8, 1.0]}, normalTexture={"index": tex})
    pos = np.array([[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1]], np.float32)
    uv = (pos[:, [0, 2]] + 1) / 2
    nrm = np.tile([0.0, 1.0, 0.0], (4, 1)).astype(np.float32)
    doc.node(mesh=doc.mesh([{"attributes": {"POSITION": doc.accessor(pos), "NORMAL": doc.accessor(nrm),
                                            "TEXCOORD_0": doc.accessor(uv.astype(np.float32))},
                             "indices": doc.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16)), "material": mat}]))
    return doc.write(path)


ENGINES = {"bitmask": {}, "gtao": {"technique": "gtao"}, "hbao": {"preset": "whitepaper"}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "out" / "normal-map-ao")
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--spp", type=int, default=512)
    args = ap.parse_args()
    from ssao.images import io as images, metrics
    from ssao.render.pipeline import Renderer, scene_camera
    from ssao.evaluation.refcache import cached_reference_for
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings, apply_flat, load_preset

    args.out.mkdir(parents=True, exist_ok=True)
    results, tiles = {}, []
    with Renderer() as r:
        for name, height in PANELS.items():
            detail = load_scene(detailed_panel(height, args.out / f"{name}-detail.glb"))
            quad = load_scene(mapped_quad(height, args.out / f"{name}-quad.glb"))
            base = RenderSettings().with_overrides(size=args.size, radius=RADIUS)
            d_scene, d_cam = scene_camera(detail, eye=EYE, target=TARGET)
            q_scene, q_cam = scene_camera(quad, eye=EYE, target=TARGET)
            truth, _ = cached_reference_for(d_scene, d_cam, base, spp=args.spp)
            own, _ = cached_reference_for(q_scene, q_cam, base, spp=args.spp)  # the flat quad's own truth
            row = [truth.ao]
            for engine, flat in ENGINES.items():
                st = apply_flat(base, {**(load_preset(flat["preset"]) if "preset" in flat else {}),
                                       **{k: v for k, v in flat.items() if k != "preset"}, "size": args.size,
                                       "radius": RADIUS})
                tri = r.render(q_scene, q_cam, st)
                mapped = r.render(q_scene, q_cam, st, mapped_ao_normals=True)
                geo = r.render(d_scene, d_cam, st)
                mask = (tri.depth > 0) & truth.foreground & own.foreground
                res = {}
                for key, ao in (("triangle normals", tri.ao), ("mapped normals", mapped.ao),
                                ("detailed geometry", geo.ao)):
                    cmp = metrics.compare(ao, truth.ao, mask)
                    m = cmp["raw"]
                    o = metrics.compare(ao, own.ao, mask)["raw"]
                    res[key] = {"mae": m["mae"], "rmse": m["rmse"], "pearson": m["pearson"], "ssim": m["ssim"],
                                "fit_rmse": cmp["fit"]["rmse"], "mean_ao": float(ao[mask].mean()),
                                "mae_vs_flat_truth": o["mae"], "rmse_vs_flat_truth": o["rmse"]}
                res["truth_mean_ao"] = float(truth.ao[mask].mean())
                res["flat_truth_mean_ao"] = float(own.ao[mask].mean())
                results[f"{name}/{engine}"] = res
                if engine == "bitmask":
                    row += [tri.ao, mapped.ao, geo.ao]
                print(f"{name:8} {engine:8} " + "  ".join(
                    f"{k}: rmse {v['rmse']:.4f} mae {v['mae']:.4f}" for k, v in res.items() if isinstance(v, dict)),
                    flush=True)
            tiles.append(np.concatenate(row, axis=1))
    (args.out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    lines = ["| panel / engine | truth mean AO | triangle normals: RMSE, RMSE fitted | mapped normals: RMSE, r, "
             "RMSE fitted | detailed geometry: RMSE, r | mapped normals vs the quad's own truth: RMSE |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for key, res in results.items():
        t, m, g = (res[k] for k in ("triangle normals", "mapped normals", "detailed geometry"))
        lines.append(f"| {key} | {res['truth_mean_ao']:.3f} | {t['rmse']:.4f}, {t['fit_rmse']:.4f} | "
                     f"{m['rmse']:.4f}, {m['pearson']:.2f}, "
                     f"{m['fit_rmse']:.4f} | {g['rmse']:.4f}, {g['pearson']:.2f} | {m['rmse_vs_flat_truth']:.4f} |")
    (args.out / "results.md").write_text("\n".join(lines) + "\n")
    images.write_image(args.out / "sheet.png", np.concatenate(tiles, axis=0))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
