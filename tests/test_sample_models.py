"""The shading models of tests/fixtures/shading/ (made with Blender's exporter:
make_models.py) and the bundled scenes, each rendered as a user renders it, `ssao render FILE
FLAGS -o OUT.png`, and compared with its stored picture in tests/fixtures/shading/references/
(apart from the AO regression suite's reference_images/: these pin the look, colour and AO
together). Why each reference is what it is: tests/fixtures/shading/README.md.

Like the AO references, the pixels are compared on every renderer: on the one that made them
(references/renderer.json) with this file's own tight tolerance; anywhere else with the
tolerance that the picture's measured cross-renderer spread needs (references/spread.json,
`make spreads`), never less than the tight one. The property tests here (smooth Suzanne and can, domes lit from the
light's side in every UV rotation and mirror, TANGENT or not alike, the look against pyrender)
run everywhere."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ssao.images import imagediff, io as images, regression

HERE = Path(__file__).resolve().parent
SHADING = HERE / "fixtures" / "shading"
REFS = SHADING / "references"
DIFFS = HERE / "_diffs"
MANIFEST = json.loads((SHADING / "models.json").read_text())
sys.path.insert(0, str(SHADING))
from make_models import render_argv  # noqa: E402

# A render of the reference's renderer is the reference, bit for bit (tests/test_regression.py's
# argument); the tolerance leaves room for an 8-bit level on a few edge pixels.
OWN = regression.Tolerance(fail=1.5 / 255, failpercent=0.05, hardfail=0.1)


def widen(t: regression.Tolerance) -> regression.Tolerance:
    """A tolerance at least as loose as OWN in every term."""
    return regression.Tolerance(fail=max(t.fail, OWN.fail), failpercent=max(t.failpercent, OWN.failpercent),
                                hardfail=max(t.hardfail, OWN.hardfail))


def judgement(name: str, recorded: dict | None, now: dict, spreads) -> regression.Judgement:
    """How picture `name` is compared here: OWN on the references' renderer; elsewhere the
    measured spread's tolerance (widened to OWN), or, for a picture never measured, the
    largest spread measured over the others."""
    if regression.same_renderer(recorded, now):
        return regression.Judgement("exact", OWN, "this is the renderer that made the references")
    j = regression.judge(name, None, now, spreads)
    return regression.Judgement(j.mode, widen(j.tolerance), j.why)


@pytest.fixture(scope="module")
def recorded_and_spreads(renderer):
    recorded = regression.read_json(REFS / "renderer.json")
    if recorded is None:
        pytest.fail("no tests/fixtures/shading/references/renderer.json: run make_models.py --references")
    return recorded, regression.renderer_identity(renderer.ctx), regression.SpreadTable.load(REFS / "spread.json")


def render(cli, tmp_path, name) -> np.ndarray:
    out = tmp_path / f"{name}.png"
    rc, _, err = cli(*render_argv(name, str(out)))
    assert rc == 0, err
    return images.read_image(out)


@pytest.mark.parametrize("name", list(MANIFEST["renders"]))
def test_render_matches_its_reference(cli, tmp_path, recorded_and_spreads, name):
    got = render(cli, tmp_path, name)
    ref = images.read_image(REFS / f"{name}.png")
    j = judgement(name, *recorded_and_spreads)
    result = regression.compare(got, ref, j.tolerance)
    if result.verdict is imagediff.Verdict.FAIL:
        DIFFS.mkdir(exist_ok=True)
        images.write_image(DIFFS / f"shading-{name}_diff.png", imagediff.diff_image(got, ref))
        images.write_image(DIFFS / f"shading-{name}_actual.png", got)
        raise AssertionError(f"{name}: {result.reason()}; max error {result.max_error:.4g} at ({result.max_x}, "
                             f"{result.max_y}) [{j.describe()}]; diff image {DIFFS / f'shading-{name}_diff.png'}")


def test_every_picture_has_a_measured_spread():
    """references/spread.json covers every picture, on at least three renderer runs
    (`make spreads` measures it), so no renderer is judged by a guess."""
    table = regression.SpreadTable.load(REFS / "spread.json")
    assert table is not None, "no tests/fixtures/shading/references/spread.json: run `make spreads`"
    missing = [n for n in MANIFEST["renders"] if n not in table.cases]
    assert not missing, f"pictures without a measured spread (run `make spreads`): {missing}"
    assert len(table.variants) >= 3


def test_judgement_is_exact_only_on_the_references_renderer():
    """OWN on the recorded renderer; elsewhere the measured spread's tolerance, never tighter
    than OWN (a 128-bit llvmpipe is judged by its own measured runs)."""
    recorded = {"GL_RENDERER": "llvmpipe (LLVM 15.0.6, 256 bits)", "GL_VERSION": "4.5 Mesa 22.3.6", "cpu": "avx2"}
    other = {**recorded, "GL_RENDERER": "llvmpipe (LLVM 15.0.6, 128 bits)"}
    big = regression.CaseSpread(max_levels=40, over_one_percent=2.0)
    spreads = regression.SpreadTable({"v128": {"renderer": other}}, {"suzanne": {"v128": big}}, {})
    assert judgement("suzanne", recorded, recorded, spreads).tolerance == OWN
    j = judgement("suzanne", recorded, other, spreads)
    assert j.mode == "tolerance" and j.tolerance == widen(regression.tolerance_from_spread(big))
    assert j.tolerance.failpercent == 3.0 and j.tolerance.hardfail == pytest.approx(50.5 / 255)
    tiny = regression.SpreadTable({"v128": {"renderer": other}}, {"suzanne": {"v128": regression.CaseSpread()}}, {})
    assert judgement("suzanne", recorded, other, tiny).tolerance == OWN


def test_every_model_passes_the_validator():
    assert all(m["validator_errors"] == 0 for m in MANIFEST["models"]), MANIFEST["models"]


def _laplacian(a: np.ndarray) -> np.ndarray:
    return np.abs(a[1:-1, 2:] + a[1:-1, :-2] + a[2:, 1:-1] + a[:-2, 1:-1] - 4 * a[1:-1, 1:-1])


def _shade_curvature(cli, tmp_path, path: Path, tag: str, mask=None):
    """|Laplacian| of the linear colour of `path` (--no-ao) where the surface is continuous: 2
    pixels inside the silhouette, and the depth's own relative Laplacian under 1 % (no
    occlusion edges). Returns (values, mask)."""
    out, depth = tmp_path / f"{tag}.exr", tmp_path / f"{tag}-depth.exr"
    rc, _, err = cli("render", path, "--no-ao", "--size", MANIFEST["size"], "-o", out, "--depth-out", depth)
    assert rc == 0, err
    img, dep = images.read_image(out).mean(-1), images.read_image(depth)[..., 0]
    if mask is None:
        inside = _erode(dep > 0, 2)[1:-1, 1:-1]
        mask = inside & (_laplacian(dep) / np.maximum(dep[1:-1, 1:-1], 1e-6) < 0.01)
    return _laplacian(img)[mask], mask


def _strip(tmp_path, path: Path, name: str, normals=False, texture=False) -> Path:
    """A copy of the glTF file without its NORMAL (glTF: flat) and TANGENT, or without its base
    colour textures."""
    sys.path.insert(0, str(HERE / "fixtures" / "gltf_corpus"))
    from make_corpus import glb, glb_parts

    doc, binary = glb_parts(path.read_bytes())
    for mesh in doc["meshes"]:
        for p in mesh["primitives"]:
            if normals:
                p["attributes"].pop("NORMAL", None)
                p["attributes"].pop("TANGENT", None)
    for m in doc.get("materials", []) if texture else []:
        m.get("pbrMetallicRoughness", {}).pop("baseColorTexture", None)
    out = tmp_path / name
    out.write_bytes(glb(doc, binary))
    return out


@pytest.mark.parametrize("model", ["suzanne", "can"])
def test_blender_models_render_smooth(cli, tmp_path, model):
    """Blender's subdivided Suzanne and the can (sides smooth by angle), shaded smooth in the
    file: no facet edges on their continuous surfaces. The measure is the colour's |Laplacian|
    at 320x240 (the can's label texture removed: its stripes are edges of their own), against
    the same triangles with the file's NORMAL removed (glTF: flat). Measured 90th percentiles:
    Suzanne 0.0334 smooth, 0.1428 flat; the can 0.0010 smooth, 0.0342 flat."""
    path = SHADING / f"{model}.glb"
    if model == "can":
        path = _strip(tmp_path, path, "can-untextured.glb", texture=True)
    smooth, mask = _shade_curvature(cli, tmp_path, path, "smooth")
    flat, _ = _shade_curvature(cli, tmp_path, _strip(tmp_path, path, "flat.glb", normals=True), "flat", mask)
    s, f = float(np.percentile(smooth, 90)), float(np.percentile(flat, 90))
    print(f"{model}: 90th percentile |Laplacian| smooth {s:.4f}, flat {f:.4f} ({mask.sum()} pixels)")
    assert mask.sum() > 5000 and s < 0.4 * f


def _erode(mask: np.ndarray, n: int) -> np.ndarray:
    m = mask.copy()
    for _ in range(n):
        p = np.pad(m, 1)
        m = m & p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
    return m


def _pixels(camera, size, points):
    """(row, column) of world points in an image of `size` seen by `camera`."""
    w, h = size
    p = np.c_[points, np.ones(len(points))] @ (camera.projection(w / h) @ camera.view).T
    ndc = p[:, :2] / p[:, 3:]
    return np.stack([(1 - ndc[:, 1]) / 2 * h, (ndc[:, 0] + 1) / 2 * w], -1).astype(int)


# Dome centres (4 x 4 per tile) and radius, in glTF's world (Blender's exporter: x, z, -y):
# NormalTangentTest's four tiles of side 1 at x = -1.8 .. 1.8, y = 0.55, whatever their UV
# rotation; the mirror test's tile of side 1.2 at x = -0.7 (its right half has mirrored UVs).
_CELLS = np.array([-0.375, -0.125, 0.125, 0.375])
DOMES = {
    "normal-tangent.glb": [(np.array([x + cx, 0.55 + cy, 0.0]), 0.0875) for x in (-1.8, -0.6, 0.6, 1.8)
                           for cx in _CELLS for cy in _CELLS],
    "normal-tangent-mirror.glb": [(np.array([-0.7 + 1.2 * cx, 1.2 * cy, 0.0]), 0.105) for cx in _CELLS for cy in _CELLS],
}


@pytest.mark.parametrize("model", list(DOMES))
def test_every_dome_is_lit_from_the_lights_side(cli, tmp_path, model):
    """The light comes from the upper right (eye space (0.35, 0.6, 0.7)). A normal map of domes
    read right, under every UV rotation and on mirrored UVs, puts the brighter side of each
    dome to the right and at the top: a flipped green channel, a lost bitangent sign or a
    tangent along the wrong axis turns some dome's light around."""
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene

    size = (960, 720)
    out = tmp_path / "domes.png"
    path = SHADING / model
    rc, _, err = cli("render", path, "--no-ao", "--size", f"{size[0]}x{size[1]}", "-o", out)
    assert rc == 0, err
    img = images.read_image(out).mean(-1)
    _, cam = scene_camera(load_scene(path))
    wrong = []
    for k, (c, r) in enumerate(DOMES[model]):
        pts = [c + r * 0.6 * np.array(d) for d in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))]
        (ry, rx), (ly, lx), (uy, ux), (dy, dx) = _pixels(cam, size, np.array(pts))
        right, left, up, down = img[ry, rx], img[ly, lx], img[uy, ux], img[dy, dx]
        if not (right > left + 0.02 and up > down + 0.02):
            wrong.append((k, round(float(right - left), 3), round(float(up - down), 3)))
    assert not wrong, f"domes lit from the wrong side (index, right - left, up - down): {wrong}"


@pytest.mark.parametrize("model", ["normal-tangent", "normal-tangent-mirror"])
def test_computed_tangents_render_as_blenders(cli, tmp_path, model):
    """The file without TANGENT (ssao's MikkTSpace) and Blender's export with it render alike:
    measured, at most 1/255 apart on every pixel."""
    imgs = []
    for suffix in ("", "-tangents"):
        out = tmp_path / f"{model}{suffix}.png"
        rc, _, err = cli("render", SHADING / f"{model}{suffix}.glb", "--no-ao", "--size", MANIFEST["size"], "-o", out)
        assert rc == 0, err
        imgs.append(images.read_image(out))
    assert np.abs(imgs[0] - imgs[1]).max() <= 1.5 / 255


# pyrender's render of the same file (tests/pyrender_shade.py: smooth normals, the same light as
# near as its shading allows): the mean |difference| in 8-bit levels over the pixels either
# draws must stay near what was measured at 240x180 (docs/quality/pyrender_look.py measures
# more models at 480x360; QUALITY.md). The can's saturated red label differs most, in its dark
# green and blue channels, which pyrender's white specular term and its 2.2 curve lift.
PYRENDER_MEAN_LEVELS = {"suzanne": 1.5, "spheres": 1.0, "can": 13.0}


@pytest.mark.parametrize("model", list(PYRENDER_MEAN_LEVELS))
def test_no_ao_look_is_pyrenders(tmp_path, model):
    from conftest import run_cli
    from pyrender_shade import difference, render as pyrender_render

    path = str(SHADING / f"{model}.glb") if model != "spheres" else "spheres"
    ours = tmp_path / "ssao.png"
    r = run_cli("render", path, "--no-ao", "--msaa", "4", "--size", "240x180", "--background", "transparent", "-o", ours)
    assert r.returncode == 0, r.stderr
    row, sheet = difference(ours, pyrender_render(path, (240, 180), tmp_path / "pyrender.npy"))
    print(f"{model}: mean |ssao - pyrender| {row['mean_8bit']:.2f} levels, 95th percentile {row['p95_8bit']:.0f}")
    if row["mean_8bit"] > PYRENDER_MEAN_LEVELS[model]:
        DIFFS.mkdir(exist_ok=True)
        images.write_image(DIFFS / f"pyrender-{model}.png", sheet)
    assert row["pixels"] > 2000 and row["mean_8bit"] <= PYRENDER_MEAN_LEVELS[model], row
