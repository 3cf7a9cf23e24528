"""The glTF corpus (tests/fixtures/gltf_corpus, made by its make_corpus.py with gltf-transform,
gltfpack and Blender): every file behaves as the Khronos glTF-Validator's verdict beside it says.

* A file the validator accepts renders; one made from another file (quantized, meshopt, Draco,
  instanced, unwelded) matches its source's depth and AO within TOLERANCES, rendered with the
  source's camera; one decoded by gltf-transform (`*.decoded.glb`) gives ssao's decoding of
  its source to the bit.
* A file with validator errors is exit 2 with one `error:` line.
* The Blender grille's alpha-masked holes show the wall behind in depth; its crate's texture
  shows in the colour output."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ssao.errors import UserError
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "fixtures" / "gltf_corpus"
SCENES = HERE.parent / "scenes"
MANIFEST = json.loads((CORPUS / "corpus.json").read_text())
SIZE = RenderSettings(width=96, height=72)

# Agreement of a compressed or quantized file with its source, rendered at 96x72 (HBAO, the
# defaults): pixels whose coverage differs (file vs source, background vs geometry); among
# pixels covered in both, those whose depth differs by more than 1 % (silhouettes and creases
# moved by quantization), and the 99th percentile of the relative depth error; the mean AO
# difference, and the pixels whose AO differs by more than 0.05.
TOLERANCES = {"coverage_flips": 0.01, "depth_over_1pct": 0.005, "depth_rel_p99": 5e-3,
              "ao_mean": 0.005, "ao_over_0.05": 0.01}


def _path(name: str) -> Path:
    return CORPUS / name if (CORPUS / name).exists() else SCENES / name


def test_manifest_matches_the_validator_reports():
    files = {m["file"] for m in MANIFEST}
    assert len(files) == len(MANIFEST) >= 20
    for m in MANIFEST:
        report = json.loads((CORPUS / (m["file"] + ".report.json")).read_text())
        assert report["issues"]["numErrors"] == m["validator_errors"], m["file"]
        assert m["expect"] == ("render" if m["validator_errors"] == 0 else "error"), m["file"]
    kinds = " ".join(m["covers"] + " " + m["made_by"] for m in MANIFEST)
    for needed in ("KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_draco_mesh_compression",
                   "EXT_mesh_gpu_instancing", "MASK", "textured", "Blender", "gltfpack", "gltf-transform"):
        assert needed in kinds, needed


@pytest.mark.parametrize("entry", [m for m in MANIFEST if m["expect"] == "error"], ids=lambda m: m["file"])
def test_files_with_validator_errors_exit_2(entry, capsys):
    from ssao.cli.main import main

    with pytest.raises(UserError):
        load_scene(CORPUS / entry["file"])
    rc = main(["render", str(CORPUS / entry["file"]), "--size", "32x24", "-o", str(CORPUS / "never-written.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: "), err
    assert not (CORPUS / "never-written.png").exists()


def _measure(a, b) -> dict:
    cov_a, cov_b = a.depth > 0, b.depth > 0
    both = cov_a & cov_b
    rel = np.abs(a.depth - b.depth)[both] / a.depth[both]
    dao = np.abs(a.ao - b.ao)
    return {"coverage_flips": float(np.mean(cov_a != cov_b)), "depth_over_1pct": float(np.mean(rel > 0.01)),
            "depth_rel_p99": float(np.percentile(rel, 99)), "ao_mean": float(dao.mean()),
            "ao_over_0.05": float(np.mean(dao > 0.05))}


@pytest.mark.parametrize("entry", [m for m in MANIFEST if m["expect"] == "render"], ids=lambda m: m["file"])
def test_files_the_validator_accepts_render(entry, renderer):
    scene = load_scene(CORPUS / entry["file"])
    if entry.get("decodes"):
        theirs, ours = scene, load_scene(CORPUS / entry["decodes"])
        assert len(theirs.meshes) == len(ours.meshes)
        for (_, p, i), (_, q, j) in zip(theirs.meshes, ours.meshes):
            assert p.tobytes() == q.tobytes() and np.array_equal(i, j)
        return
    if entry["source"] is None:
        sc, cam = scene_camera(scene)
        f = renderer.render(sc, cam, SIZE)
        assert np.mean(f.depth > 0) > 0.5 and np.all(np.isfinite(f.ao)) and f.ao.min() < 0.9
        return
    source, cam = scene_camera(load_scene(_path(entry["source"])))
    a = renderer.render(source, cam, SIZE)
    b = renderer.render(scene, cam, SIZE)
    got = _measure(a, b)
    over = {k: v for k, v in got.items() if v > TOLERANCES[k]}
    assert not over, f"{entry['file']} against {entry['source']}: {over} (tolerances {TOLERANCES})"


def _edited_glb(path: Path, edit, out: Path) -> Path:
    import struct

    data = path.read_bytes()
    jlen = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jlen])
    edit(doc)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    rest = data[20 + jlen:]
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + rest
    out.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return out


@pytest.mark.parametrize("name", ["grille-blender.glb", "grille-gltfpack.glb", "grille-draco.glb"])
def test_grille_holes_show_the_wall_and_the_crate_its_texture(name, renderer, tmp_path):
    scene, cam = scene_camera(load_scene(CORPUS / name))
    s = RenderSettings(width=160, height=120)
    masked = renderer.render(scene, cam, s)

    def opaque(doc):
        for m in doc["materials"]:
            m.pop("alphaMode", None)
    solid = load_scene(_edited_glb(CORPUS / name, opaque, tmp_path / "opaque.glb"))
    ref = renderer.render(scene_camera(solid)[0], cam, s)
    # Through the holes (16 squares of 6x6 texels in a 32x32 texture: 56 % of the grille) the
    # masked grille shows the wall, farther away; nothing comes nearer.
    holes = (ref.depth > 0) & (masked.depth > ref.depth + 0.1)
    assert holes.sum() > 200 and not np.any(masked.depth < ref.depth - 0.1)
    rows, cols = np.nonzero(holes)
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    assert 0.35 < holes[box].mean() < 0.75
    # the crate (red and blue checker) shows both colours
    col = masked.scene_color
    red = (col[..., 0] > 0.3) & (col[..., 2] < 0.1)
    blue = (col[..., 2] > 0.3) & (col[..., 0] < 0.1)
    assert red.sum() > 30 and blue.sum() > 30


def test_info_describes_a_scene(capsys):
    from ssao.cli.main import main

    assert main(["info", str(CORPUS / "grille-blender.glb"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    mats = {m["name"]: m for m in info["materials"]}
    assert mats["grille"]["alpha_mode"] == "MASK" and mats["grille"]["alpha_cutoff"] == 0.5
    assert "cut-out" in mats["grille"]["ssao"] and mats["crate"]["texture"] == [4, 4]
    assert sorted(t["size"] for t in info["textures"]) == [[4, 4], [32, 32]]
    assert info["triangles"] == 18 and info["meshes"] == 4 and "perspective" in info["camera"]
    assert main(["info", str(CORPUS / "nave-gltfpack-mi.glb")]) == 0
    text = capsys.readouterr().out
    assert "EXT_mesh_gpu_instancing" in text and "required  every instance is drawn" in text
    assert "78 drawn" in text and "GPU instances" in text
