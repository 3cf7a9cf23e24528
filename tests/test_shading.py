"""Scene3D's colour shading: vertex normals (NORMAL, trimesh's file normals, flat where a file
has none), normal maps (scale, TANGENT or MikkTSpace tangents, mirrored UVs, --no-normal-maps),
KHR_materials_unlit; the AO's normal buffer stays the triangles' own."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gltf_doc import Doc
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings
from test_materials import LIGHT, SHADE_FRONT, YFOV, pixel, quad

SPHERE_Z, SPHERE_R = -5.0, 1.2


def uv_sphere(segments=32, rings=16, radius=SPHERE_R, z=SPHERE_Z):
    """Positions, unit normals and triangles (counter-clockwise from outside) of a UV sphere."""
    th = np.linspace(0, math.pi, rings + 1)
    ph = np.linspace(0, 2 * math.pi, segments + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    n = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    pos = n * radius + np.array([0.0, 0.0, z])
    idx = []
    cols = segments + 1
    for i in range(rings):
        for j in range(segments):
            a, b, c, d = i * cols + j, i * cols + j + 1, (i + 1) * cols + j, (i + 1) * cols + j + 1
            idx += [[a, b, c], [b, d, c]]
    return pos.astype(np.float32), n.astype(np.float32), np.array(idx, np.uint32)


def add_floor(doc: Doc, y: float, near: float, far: float, half: float = 4.0) -> None:
    """A floor quad at height y from z = near to z = far, facing up, without a material."""
    floor = np.array([[-half, y, near], [half, y, near], [half, y, far], [-half, y, far]], np.float32)
    doc.node(mesh=doc.mesh([{"attributes": {"POSITION": doc.accessor(floor)},
                             "indices": doc.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16))}]))


def sphere_file(tmp_path, normals: bool, name="sphere.glb", floor: bool = False):
    """The UV sphere, with or without NORMAL; with `floor`, a floor it touches."""
    doc = Doc()
    pos, nrm, tri = uv_sphere()
    attrs = {"POSITION": doc.accessor(pos)}
    if normals:
        attrs["NORMAL"] = doc.accessor(nrm)
    doc.node(mesh=doc.mesh([{"attributes": attrs, "indices": doc.accessor(tri.reshape(-1))}]))
    if floor:
        add_floor(doc, -SPHERE_R, -1.0, -9.0)
    doc.camera()
    return doc.write(tmp_path / name)


def render_file(renderer, path, size=(160, 160), **settings):
    scene, cam = scene_camera(load_scene(path))
    return renderer.render(scene, cam, RenderSettings(width=size[0], height=size[1]), **settings)


def exact_sphere_shade(w, h):
    """The sample's light on the exact sphere, per pixel centre (NaN off the sphere), and each
    pixel's distance from the sphere's centre in units of its image radius."""
    t = math.tan(YFOV / 2)
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    d = np.stack([(xs / w * 2 - 1) * t * w / h, (1 - ys / h * 2) * t, -np.ones_like(xs)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.array([0.0, 0.0, SPHERE_Z])
    b = d @ c
    disc = b * b - (c @ c - SPHERE_R ** 2)
    hit = disc > 0
    s = b - np.sqrt(np.where(hit, disc, 0.0))
    n = (d * s[..., None] - c) / SPHERE_R
    shade = np.where(hit, 0.35 + 0.65 * np.maximum(n @ LIGHT, 0.0), np.nan)
    dist = float(np.sqrt(c @ c))
    rho = np.sqrt(np.maximum(0.0, 1.0 - b * b / (dist * dist))) / (SPHERE_R / dist)  # sin(off centre) / sin(limb)
    return shade, rho


def neighbour_steps(img, inner):
    """|difference| of horizontally and vertically neighbouring pixels, both inside `inner`."""
    dx = np.abs(np.diff(img, axis=1))[inner[:, 1:] & inner[:, :-1]]
    dy = np.abs(np.diff(img, axis=0))[inner[1:, :] & inner[:-1, :]]
    return np.concatenate([dx, dy])


def test_smooth_sphere_shades_smooth_where_flat_shows_steps(renderer, tmp_path):
    """A UV sphere (32 x 16 quads, 47 px in radius) lit by the sample's light: the shade steps
    between neighbouring pixels, inside 0.85 of its image radius, against those of the exact
    sphere (the steps a smooth function takes). Measured: with NORMAL the largest step is
    0.0192 (the exact sphere's 0.0199) and the largest excess over the exact sphere's step
    0.0024; with flat normals (no NORMAL) the largest step is 0.1583 and the excess 0.1475:
    faceting."""
    size = (160, 160)
    smooth = render_file(renderer, sphere_file(tmp_path, True), size, technique="none")
    flat = render_file(renderer, sphere_file(tmp_path, False, "flat.glb"), size, technique="none")
    exact, rho = exact_sphere_shade(*size)
    inner = (rho < 0.85) & np.isfinite(exact)
    assert inner.sum() > 3000
    ref = neighbour_steps(exact, inner)
    s_steps = neighbour_steps(smooth.scene_color[..., 1] / 0.85, inner)  # the sample's green: G = 0.85 x shade
    f_steps = neighbour_steps(flat.scene_color[..., 1] / 0.85, inner)
    smooth_excess, flat_excess = float(np.max(s_steps - ref)), float(np.max(f_steps - ref))
    print(f"max step: smooth {s_steps.max():.4f}, flat {f_steps.max():.4f}, exact {ref.max():.4f}; "
          f"excess over exact: smooth {smooth_excess:.4f}, flat {flat_excess:.4f}")
    assert smooth_excess < 0.015
    assert flat_excess > 0.05
    # and the smooth shade is the exact sphere's, to the polygon's approximation
    assert np.max(np.abs(smooth.scene_color[..., 1][inner] / 0.85 - exact[inner])) < 0.02


def test_vertex_normals_leave_the_normal_buffer_and_the_ao_bit_for_bit(renderer, tmp_path):
    """The same sphere with and without NORMAL: the colour differs, the AO's inputs and output
    do not (a floor under it gives the AO something to do)."""
    outs = []
    for normals in (True, False):
        path = sphere_file(tmp_path, normals, f"s{normals}.glb", floor=True)
        outs.append([render_file(renderer, path, (96, 72), msaa=m) for m in ("1", "4")])
    for a, b in zip(*outs):
        assert np.array_equal(a.normal, b.normal) and np.array_equal(a.depth, b.depth)
        assert np.array_equal(a.ao, b.ao) and np.array_equal(a.ao_raw, b.ao_raw)
        assert a.ao.min() < 0.9  # the AO did see the contact
        assert np.abs(a.scene_color - b.scene_color).max() > 0.05


def test_a_file_without_normals_shades_as_before(renderer, tmp_path):
    """No NORMAL: the scene has no normals, and a flat quad's shade is the derivative normal's;
    a NORMAL equal to the face normal gives the same shade."""
    plain = Doc()
    plain.node(mesh=quad(plain, -5.0))
    plain.camera()
    path = plain.write(tmp_path / "plain.glb")
    assert load_scene(path).normals is None
    with_n = Doc()
    m = quad(with_n, -5.0)
    with_n.json["meshes"][m]["primitives"][0]["attributes"]["NORMAL"] = with_n.accessor(
        np.tile([0.0, 0.0, 1.0], (4, 1)).astype(np.float32))
    with_n.node(mesh=m)
    with_n.camera()
    a = render_file(renderer, path, (64, 48), technique="none")
    b = render_file(renderer, with_n.write(tmp_path / "n.glb"), (64, 48), technique="none")
    centre = pixel(0, 0, -5)
    np.testing.assert_allclose(a.scene_color[centre], np.array([0.35, 0.85, 0.35]) * SHADE_FRONT, atol=1e-3)
    np.testing.assert_allclose(b.scene_color[centre], a.scene_color[centre], atol=1e-3)


# --- normal maps ---------------------------------------------------------------------------

def tangent_normal_texel(n):
    """The RGBA8 texel of a tangent-space normal."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    return tuple(int(round(v)) for v in (n * 0.5 + 0.5) * 255) + (255,)


def normal_mapped_quad(tmp_path, n_tangent, *, scale=None, mirror_u=False, normals=True, tangent=None,
                       name="nm.glb"):
    """A camera-facing quad whose normal map is the constant tangent-space normal `n_tangent`;
    `mirror_u` flips u (u grows to the left), `tangent` gives TANGENT."""
    doc = Doc()
    tex = doc.texture(np.array([[tangent_normal_texel(n_tangent)] * 2] * 2, np.uint8), magFilter=9728, minFilter=9728)
    info = {"index": tex}
    if scale is not None:
        info["scale"] = scale
    mat = doc.material(normalTexture=info)
    m = quad(doc, -5.0, material=mat)
    prim = doc.json["meshes"][m]["primitives"][0]
    if mirror_u:
        uv = np.array([[1, 1], [0, 1], [0, 0], [1, 0]], np.float32)
        prim["attributes"]["TEXCOORD_0"] = doc.accessor(uv)
    if normals:
        prim["attributes"]["NORMAL"] = doc.accessor(np.tile([0.0, 0.0, 1.0], (4, 1)).astype(np.float32))
    if tangent is not None:
        prim["attributes"]["TANGENT"] = doc.accessor(np.tile(tangent, (4, 1)).astype(np.float32))
    doc.node(mesh=m)
    doc.camera()
    return doc.write(tmp_path / name)


def lit(n):
    n = np.asarray(n, float) / np.linalg.norm(n)
    return 0.35 + 0.65 * max(float(n @ LIGHT), 0.0)


def shade_at_centre(renderer, path, **settings):
    f = render_file(renderer, path, (64, 48), technique="none", **settings)
    return float(f.scene_color[pixel(0.3, 0.2, -5)][0])  # the default material is white


@pytest.mark.parametrize("normals", [True, False], ids=["NORMAL (MikkTSpace tangents)", "flat (derivative frame)"])
@pytest.mark.parametrize("n_t, mirror, expect", [
    ((0.6, 0.0, 0.8), False, (0.6, 0.0, 0.8)),    # x: toward +u, the image's right
    ((0.0, 0.6, 0.8), False, (0.0, 0.6, 0.8)),    # y (green): toward the image's top
    ((-0.6, 0.0, 0.8), False, (-0.6, 0.0, 0.8)),
    ((0.6, 0.0, 0.8), True, (-0.6, 0.0, 0.8)),    # mirrored u: the right of the texture is the left
    ((0.0, 0.6, 0.8), True, (0.0, 0.6, 0.8)),     # ... and its top is still the top (bitangent sign -1)
], ids=["x", "green up", "-x", "mirrored x", "mirrored green"])
def test_normal_map_bends_the_shading_normal(renderer, tmp_path, normals, n_t, mirror, expect):
    got = shade_at_centre(renderer, normal_mapped_quad(tmp_path, n_t, mirror_u=mirror, normals=normals))
    assert got == pytest.approx(lit(expect), abs=3e-3), (got, lit(expect), lit((0, 0, 1)))


def test_normal_map_scale_and_the_file_tangent(renderer, tmp_path):
    """scale multiplies the texel's x and y; a TANGENT's w turns the bitangent."""
    n_t = (0.6, 0.6, 0.53)
    got = shade_at_centre(renderer, normal_mapped_quad(tmp_path, n_t, scale=0.4))
    assert got == pytest.approx(lit((0.24, 0.24, 0.53)), abs=3e-3)
    got = shade_at_centre(renderer, normal_mapped_quad(tmp_path, n_t, tangent=(1, 0, 0, -1), name="t.glb"))
    assert got == pytest.approx(lit((0.6, -0.6, 0.53)), abs=3e-3)
    got = shade_at_centre(renderer, normal_mapped_quad(tmp_path, n_t, tangent=(0, 1, 0, 1), name="t2.glb"))
    assert got == pytest.approx(lit((-0.6, 0.6, 0.53)), abs=3e-3)  # T = +y, B = cross(z, y) = -x


def test_no_normal_maps_and_the_normal_buffer(renderer, tmp_path):
    """--no-normal-maps shades with the vertex normal; the normal buffer ignores the map either way."""
    path = normal_mapped_quad(tmp_path, (0.6, 0.0, 0.8))
    assert shade_at_centre(renderer, path, normal_maps=False) == pytest.approx(SHADE_FRONT, abs=2e-3)
    on = render_file(renderer, path, (64, 48), technique="none")
    off = render_file(renderer, path, (64, 48), technique="none", normal_maps=False)
    assert np.array_equal(on.normal, off.normal)


def test_unlit_material_shows_its_base_colour(renderer, tmp_path):
    doc = Doc()
    mat = doc.material(pbrMetallicRoughness={"baseColorFactor": [0.5, 0.25, 1.0, 1.0]},
                       extensions={"KHR_materials_unlit": {}})
    doc.use("KHR_materials_unlit")
    doc.node(mesh=quad(doc, -5.0, material=mat))
    doc.camera()
    f = render_file(renderer, doc.write(tmp_path / "unlit.glb"), (64, 48), technique="none")
    np.testing.assert_allclose(f.scene_color[pixel(0, 0, -5)], [0.5, 0.25, 1.0], atol=1e-3)


# --- tangents ------------------------------------------------------------------------------

def test_mikktspace_quad_and_mirrored_quad():
    from ssao.scene.tangents import mikktspace

    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [3, -1, 0], [3, 1, 0]], np.float32)
    nrm = np.tile([0.0, 0.0, 1.0], (6, 1)).astype(np.float32)
    # the left quad maps u to the right, the right one mirrors it back (u 1 -> 0): they share
    # the middle edge's vertices, which must be split
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0], [0, 1], [0, 0]], np.float32)
    tri = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]], np.uint32)
    t, new_tri, src = mikktspace(pos, nrm, uv, tri)
    assert len(t) == 8 and list(src[6:]) == [1, 2]
    left = t[new_tri[:2].reshape(-1)]
    right = t[new_tri[2:].reshape(-1)]
    np.testing.assert_allclose(left, np.tile([1, 0, 0, 1], (6, 1)), atol=1e-6)
    np.testing.assert_allclose(right, np.tile([-1, 0, 0, -1], (6, 1)), atol=1e-6)
    assert np.array_equal(pos[src][new_tri], pos[tri])  # the same triangles, split vertices copied


def _file_tangents(path):
    """(positions, normals, uvs, triangles, TANGENT) of each primitive of a Blender export."""
    from ssao.scene.gltf.reader import Reader
    from ssao.scene.gltf.validation import Checker, parse_json, read_file, split_glb

    ck = Checker(path)
    raw, binary = split_glb(ck, read_file(ck, path))
    r = Reader(path, parse_json(ck, raw), binary)
    for mesh in r.meshes:
        for p in mesh["primitives"]:
            a = p["attributes"]
            pos, nrm, uv, tan = (r.accessors.read_float(a[k]) for k in ("POSITION", "NORMAL", "TEXCOORD_0", "TANGENT"))
            yield pos, nrm, uv, r.accessors.read(p["indices"]).reshape(-1, 3), tan


@pytest.mark.parametrize("name", ["normal-tangent-tangents.glb", "normal-tangent-mirror-tangents.glb",
                                  "suzanne-normal-map-tangents.glb"])
def test_mikktspace_matches_blenders_exported_tangents(name):
    """ssao's tangents for Blender's exports, from their positions, normals and uvs, against the
    TANGENT Blender's MikkTSpace wrote, per triangle corner: measured, at most 0.028 degrees
    apart on all three (Suzanne: seams, poles, mirrored UV islands), and the bitangent signs
    agree everywhere. (Suzanne is triangulated in Blender: on its quads, Blender's MikkTSpace
    sees other triangles than the exported ones, and differs by up to 51 degrees.)"""
    from pathlib import Path

    from ssao.scene.tangents import mikktspace

    path = Path(__file__).parent / "fixtures" / "shading" / name
    for pos, nrm, uv, idx, theirs in _file_tangents(path):
        t, tri, _ = mikktspace(pos, nrm, uv, idx)
        mine, ref = t[tri.reshape(-1)], theirs[idx.reshape(-1)]
        cos = np.sum(mine[:, :3] * ref[:, :3], 1) / np.linalg.norm(ref[:, :3], axis=1)
        angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        assert angle.max() < 0.1, (name, float(angle.max()))
        assert np.all(np.sign(mine[:, 3]) == np.sign(ref[:, 3]))


# --- other formats -------------------------------------------------------------------------

def test_obj_normals_are_read_and_stl_is_flat(tmp_path):
    obj = tmp_path / "tri.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0.6 0.8\nvn 0.6 0 0.8\nf 1//1 2//2 3//3\n")
    s = load_scene(obj)
    assert s.normals is not None
    np.testing.assert_allclose(s.normals[0], [[0, 0, 1], [0, 0.6, 0.8], [0.6, 0, 0.8]], atol=1e-6)
    bare = tmp_path / "bare.obj"
    bare.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert load_scene(bare).normals is None  # flat: trimesh is not asked to make some up


# --- the model's own AO: occlusionTexture ---------------------------------------------------

def occluded_quad(tmp_path, strength=0.6):
    """A camera-facing quad over a floor, its occlusionTexture on TEXCOORD_1: 2 texels, R 51
    (0.2, linear) on the left, 255 on the right. TEXCOORD_1 is TEXCOORD_0 mirrored, so the
    quad's left half reads the right texel: the baked AO darkens its right half."""
    doc = Doc()
    tex = doc.texture(np.array([[[51, 51, 51, 255], [255, 255, 255, 255]]], np.uint8), magFilter=9728, minFilter=9728)
    mat = doc.material(occlusionTexture={"index": tex, "texCoord": 1, "strength": strength},
                       pbrMetallicRoughness={"baseColorFactor": [0.8, 0.8, 0.8, 1.0]})
    m = quad(doc, -5.0, material=mat)
    prim = doc.json["meshes"][m]["primitives"][0]
    prim["attributes"]["TEXCOORD_1"] = doc.accessor(np.array([[1, 1], [0, 1], [0, 0], [1, 0]], np.float32))
    doc.node(mesh=m)
    add_floor(doc, -1.5, -3.0, -9.0)
    doc.camera()
    return doc.write(tmp_path / "occ.glb")


def test_occlusion_texture_multiplies_the_colour_with_its_strength_and_texcoord(renderer, tmp_path):
    path = occluded_quad(tmp_path)
    f = render_file(renderer, path, (64, 48), technique="none", baked_ao_out=True)
    left, right = pixel(-0.7, 0.3, -5), pixel(0.7, 0.3, -5)
    base = 0.8 * SHADE_FRONT
    assert f.scene_color[left][0] == pytest.approx(base, abs=2e-3)
    assert f.scene_color[right][0] == pytest.approx(base * (1 + 0.6 * (0.2 - 1)), abs=2e-3)  # glTF: 1 + s (R - 1)
    assert f.baked_ao[left] == pytest.approx(1.0, abs=1e-6) and f.baked_ao[right] == pytest.approx(0.52, abs=2 / 255)
    assert f.baked_ao[0, 0] == 1.0  # the background
    off = render_file(renderer, path, (64, 48), technique="none", baked_ao=False)
    assert off.scene_color[right][0] == pytest.approx(base, abs=2e-3)


def test_baked_ao_flags_and_the_screen_space_ao_out(tmp_path):
    """The composite is the colour x the baked AO x the screen-space AO; --ao-out is the
    screen-space AO alone, the same with --no-baked-ao; --baked-ao-out the texture's part."""
    from conftest import run_cli
    from ssao.images import io as images

    path = occluded_quad(tmp_path)
    common = ("--size", "64x48", "--msaa", "4")
    r = run_cli("render", path, *common, "-o", tmp_path / "c.exr", "--ao-out", tmp_path / "a.exr",
                "--baked-ao-out", tmp_path / "b.exr")
    assert r.returncode == 0, r.stderr
    r = run_cli("render", path, *common, "--no-baked-ao", "-o", tmp_path / "c0.exr", "--ao-out", tmp_path / "a0.exr")
    assert r.returncode == 0, r.stderr
    c, a, b = (images.read_image(tmp_path / n) for n in ("c.exr", "a.exr", "b.exr"))
    c0, a0 = images.read_image(tmp_path / "c0.exr"), images.read_image(tmp_path / "a0.exr")
    assert np.array_equal(a, a0)
    assert a.min() < 0.9  # the floor's contact
    inside = b[..., 0] < 1.0
    assert inside.sum() > 100 and b.min() == pytest.approx(0.52, abs=2 / 255)
    np.testing.assert_allclose(c, c0 * b, atol=2e-3)
    assert run_cli("render", path, *common, "--baked-ao-out", tmp_path / "b.png", "-o", tmp_path / "c.png").returncode == 0
    assert images.read_image(tmp_path / "b.png").shape == (48, 64, 1)


def test_info_says_what_is_read_and_what_is_ignored(cli):
    import json
    from pathlib import Path

    here = Path(__file__).parent / "fixtures" / "shading"
    rc, out, _ = cli("info", here / "occlusion.glb", "--json")
    info = json.loads(out)
    assert rc == 0 and info["normals"].startswith("the file's vertex normals on 3 of 3")
    assert all(m["occlusion_texture"] == {"size": [128, 128], "factor": 0.75} for m in info["materials"])
    assert "baked AO" in info["colour"] and {t["use"] for t in info["textures"]} == {"base colour", "occlusion"}
    assert [e["what"] for e in info["ignored"]] == ["metallic_roughness"]
    rc, out, _ = cli("info", here / "normal-tangent.glb")
    assert "normal map, scale 1 (off with --no-normal-maps)" in out and "(normal, linear)" in out
    assert "ignored     1" in out and "metallicRoughness" in out
    rc, out, _ = cli("info", "spheres")
    assert "normals     the file's vertex normals" in out


def test_baked_ao_out_says_when_it_is_all_ones(tmp_path):
    from conftest import run_cli

    r = run_cli("render", "spheres", "--size", "32x24", "-o", tmp_path / "a.png", "--baked-ao-out", tmp_path / "b.png")
    assert r.returncode == 0 and r.stderr.strip() == ("warning: spheres.glb has no occlusion texture: "
                                                      "--baked-ao-out is 1 everywhere")
    r = run_cli("render", occluded_quad(tmp_path), "--size", "32x24", "-o", tmp_path / "a.png", "--baked-ao-out",
                tmp_path / "b.png")
    assert r.returncode == 0 and r.stderr == ""
