"""Materials in Scene3D: base colour factor, vertex colours, base colour textures (sRGB, texCoord
sets, samplers, KHR_texture_transform), alpha cut-outs (MASK, and BLEND drawn as one), back-face
culling of single-sided materials, OBJ/MTL Kd and map_Kd; and the texture limits."""
from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pytest

from gltf_doc import Doc
from ssao.errors import UserError
from ssao.scene.gltf import limits
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings

W, H = 64, 48
YFOV = 0.8
LIGHT = np.array([0.35, 0.6, 0.7]) / np.linalg.norm([0.35, 0.6, 0.7])
SHADE_FRONT = 0.35 + 0.65 * LIGHT[2]  # a surface facing the camera (+Z)
RED, GREEN, BLUE, WHITE = (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)


def srgb_to_linear(c):
    c = np.asarray(c, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def quad(doc: Doc, z: float, half: float = 1.5, uv_scale: float = 1.0, material: int | None = None,
         colors=None, uv_set: int = 0, flip: bool = False) -> int:
    """A square facing +Z (counter-clockwise from the front; `flip` winds it the other way), uv
    (0, 0) at its top left; returns the mesh."""
    pos = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32) * uv_scale
    tri = np.array([0, 1, 2, 0, 2, 3] if not flip else [0, 2, 1, 0, 3, 2], np.uint16)
    attrs = {"POSITION": doc.accessor(pos), f"TEXCOORD_{uv_set}": doc.accessor(uv)}
    if colors is not None:
        attrs["COLOR_0"] = doc.accessor(np.asarray(colors))
    prim = {"attributes": attrs, "indices": doc.accessor(tri)}
    if material is not None:
        prim["material"] = material
    return doc.mesh([prim])


def pixel(x: float, y: float, z: float) -> tuple[int, int]:
    """(row, column) of the point (x, y, z) seen by the camera at the origin."""
    t = math.tan(YFOV / 2)
    col = (x / (-z * t * W / H) + 1) / 2 * W
    row = (1 - y / (-z * t)) / 2 * H
    return int(row), int(col)


def render(renderer, path, **settings):
    scene, cam = scene_camera(load_scene(path))
    return renderer.render(scene, cam, RenderSettings(width=W, height=H), **settings)


def test_texture_shows_in_the_colour_output_srgb_decoded(renderer, tmp_path):
    doc = Doc()
    tex = doc.texture(np.array([[RED, GREEN], [BLUE, (128, 128, 128)]], np.uint8), magFilter=9728, minFilter=9728)
    doc.node(mesh=quad(doc, -5.0, material=doc.material(pbrMetallicRoughness={"baseColorTexture": {"index": tex}})))
    doc.camera()
    f = render(renderer, doc.write(tmp_path / "tex.glb"), technique="none")
    cells = {(-0.7, 0.7): RED, (0.7, 0.7): GREEN, (-0.7, -0.7): BLUE, (0.7, -0.7): (128, 128, 128)}
    for (x, y), rgb in cells.items():
        got = f.scene_color[pixel(x, y, -5.0)]
        np.testing.assert_allclose(got, srgb_to_linear(rgb) * SHADE_FRONT, atol=2.5 / 255, err_msg=str(rgb))
    # uniform white stays uniform white
    white = render(renderer, tmp_path / "tex.glb", technique="none", diffuse=False)
    assert np.all(white.scene_color[white.depth > 0] == 1.0)


def test_base_colour_factor_and_vertex_colours_multiply(renderer, tmp_path):
    doc = Doc()
    mat = doc.material(pbrMetallicRoughness={"baseColorFactor": [0.5, 1.0, 1.0, 1.0]})
    colors = np.tile([1.0, 0.25, 1.0, 1.0], (4, 1)).astype(np.float32)
    doc.node(mesh=quad(doc, -5.0, material=mat, colors=colors))
    doc.camera()
    f = render(renderer, doc.write(tmp_path / "c.glb"), technique="none")
    np.testing.assert_allclose(f.scene_color[pixel(0, 0, -5)], np.array([0.5, 0.25, 1.0]) * SHADE_FRONT, atol=1.5 / 255)


def test_scene_without_materials_is_the_samples_green(renderer, tmp_path):
    doc = Doc()
    doc.node(mesh=quad(doc, -5.0))
    doc.camera()
    scene = load_scene(doc.write(tmp_path / "plain.glb"))
    assert scene.looks is None
    f = render(renderer, tmp_path / "plain.glb", technique="none")
    np.testing.assert_allclose(f.scene_color[pixel(0, 0, -5)], np.array([0.35, 0.85, 0.35]) * SHADE_FRONT,
                               atol=1.5 / 255)


def _grille(tmp_path, alpha_mode="MASK", cutoff=None, hole_alpha=0, name="grille.glb", front=False):
    """A wall at z = -8 behind a grille at z = -5 whose texture has 4 x 4 cells, the odd ones
    with alpha `hole_alpha`; with `front`, an opaque square at z = -3 hides the grille's middle."""
    doc = Doc()
    if front:
        doc.node(mesh=quad(doc, -3.0, half=1.2, material=doc.material(
            pbrMetallicRoughness={"baseColorFactor": [0.9, 0.2, 0.2, 1.0]})))
    cells = np.zeros((4, 4, 4), np.uint8)
    cells[..., :3] = (200, 180, 40)
    cells[..., 3] = 255
    cells[1::2, 1::2, 3] = hole_alpha
    cells[::2, ::2, 3] = hole_alpha
    tex = doc.texture(cells, magFilter=9728, minFilter=9728)
    mat = {"alphaMode": alpha_mode, "pbrMetallicRoughness": {"baseColorTexture": {"index": tex}}}
    if cutoff is not None:
        mat["alphaCutoff"] = cutoff
    doc.node(mesh=quad(doc, -5.0, material=doc.material(**mat)))
    doc.node(mesh=quad(doc, -8.0, half=6.0, material=doc.material(
        pbrMetallicRoughness={"baseColorFactor": [0.2, 0.2, 0.9, 1.0]})))
    doc.camera()
    return doc.write(tmp_path / name)


HOLE, BAR = (-1.5 + 0.375, 1.5 - 0.375), (-1.5 + 1.125, 1.5 - 0.375)  # cell (0, 0) and cell (0, 1) centres


def test_alpha_mask_holes_show_the_wall_in_depth_normals_and_colour(renderer, tmp_path):
    f = render(renderer, _grille(tmp_path), technique="hbao")
    hole, bar = pixel(*HOLE, -5.0), pixel(*BAR, -5.0)
    assert f.depth[hole] == pytest.approx(8.0, rel=1e-4) and f.depth[bar] == pytest.approx(5.0, rel=1e-4)
    np.testing.assert_allclose(f.scene_color[hole], np.array([0.2, 0.2, 0.9]) * SHADE_FRONT, atol=1.5 / 255)
    np.testing.assert_allclose(f.normal[hole], [0, 0, 1], atol=0.02)
    # Half the grille's cells are holes: its depth footprint is half its area.
    r0, c0 = pixel(-1.5, 1.5, -5.0)
    r1, c1 = pixel(1.5, -1.5, -5.0)
    inner = f.depth[r0 + 1:r1 - 1, c0 + 1:c1 - 1]
    assert 0.4 < np.mean(np.abs(inner - 5.0) < 0.01) < 0.6
    # Opaque, the same grille is a solid square in depth.
    g = render(renderer, _grille(tmp_path, alpha_mode="OPAQUE", name="solid.glb"), technique="none")
    assert np.all(np.abs(g.depth[r0 + 1:r1 - 1, c0 + 1:c1 - 1] - 5.0) < 0.01)


def test_alpha_cutoff_and_blend(renderer, tmp_path):
    hole = pixel(*HOLE, -5.0)
    depth = {}
    for mode, cutoff, alpha in (("MASK", 0.3, 102), ("MASK", 0.5, 102), ("BLEND", None, 51), ("BLEND", None, 204)):
        f = render(renderer, _grille(tmp_path, mode, cutoff, alpha, name=f"{mode}{cutoff}{alpha}.glb"), technique="none")
        depth[(mode, cutoff, alpha)] = round(float(f.depth[hole]), 2)
    assert depth == {("MASK", 0.3, 102): 5.0, ("MASK", 0.5, 102): 8.0,   # alpha 0.4 against the cutoff
                     ("BLEND", None, 51): 8.0, ("BLEND", None, 204): 5.0}  # BLEND: a cut-out at 0.5


def _two_cell_texture(doc, wrap):
    return doc.texture(np.array([[RED, BLUE]], np.uint8), magFilter=9728, minFilter=9728, wrapS=wrap, wrapT=wrap)


@pytest.mark.parametrize("wrap,pattern", [(10497, "RBRB"), (33648, "RBBR"), (33071, "RBBB")])
def test_sampler_wrap_modes(renderer, tmp_path, wrap, pattern):
    """u runs 0..2 across the quad over a 2x1 texture (red, blue)."""
    doc = Doc()
    tex = _two_cell_texture(doc, wrap)
    doc.node(mesh=quad(doc, -5.0, uv_scale=2.0, material=doc.material(
        pbrMetallicRoughness={"baseColorTexture": {"index": tex}})))
    doc.camera()
    f = render(renderer, doc.write(tmp_path / f"w{wrap}.glb"), technique="none")
    got = ""
    for k in range(4):
        x = -1.5 + 0.375 + 0.75 * k
        r, g, b = f.scene_color[pixel(x, 0.3, -5.0)]
        got += "R" if r > b else "B"
    assert got == pattern


def test_texture_transform_and_texcoord_set(renderer, tmp_path):
    """KHR_texture_transform: scale 0.5 and offset (0.5, 0) show the texture's right half over
    the whole quad; texCoord 1 is read from TEXCOORD_1."""
    doc = Doc()
    tex = doc.texture(np.array([[RED, BLUE]], np.uint8), magFilter=9728, minFilter=9728)
    info = {"index": tex, "texCoord": 1,
            "extensions": {"KHR_texture_transform": {"offset": [0.5, 0.0], "scale": [0.5, 1.0]}}}
    doc.node(mesh=quad(doc, -5.0, uv_set=1, material=doc.material(pbrMetallicRoughness={"baseColorTexture": info})))
    doc.camera()
    doc.use("KHR_texture_transform")
    f = render(renderer, doc.write(tmp_path / "tt.glb"), technique="none")
    for x in (-1.0, 0.0, 1.0):
        r, g, b = f.scene_color[pixel(x, 0.0, -5.0)]
        assert b > 0.5 and r < 0.05, x


def test_texture_transform_matrix_is_the_extensions_glsl():
    """The extension's GLSL builds T * R * S from columns; transcribed literally here."""
    from ssao.scene.gltf.ext.texture_transform import apply, parse
    from ssao.scene.gltf.validation import Checker
    from pathlib import Path

    off, rot, sc = (0.25, -0.5), 0.7, (2.0, 0.5)
    m, tc = parse(Checker(Path("x.glb")), {"extensions": {"KHR_texture_transform": {
        "offset": list(off), "rotation": rot, "scale": list(sc), "texCoord": 2}}}, "t")
    c, s = math.cos(rot), math.sin(rot)
    cols = lambda *v: np.array(v, float).reshape(3, 3).T  # noqa: E731 - GLSL mat3(...) is column major
    want = cols(1, 0, 0, 0, 1, 0, *off, 1) @ cols(c, s, 0, -s, c, 0, 0, 0, 1) @ cols(sc[0], 0, 0, 0, sc[1], 0, 0, 0, 1)
    uv = np.array([[0.3, 0.9], [1.0, 0.0]], np.float32)
    expect = (want @ np.c_[uv, np.ones(2)].T).T[:, :2]
    np.testing.assert_allclose(apply(m, uv), expect, rtol=1e-6)
    assert tc == 2


@pytest.mark.parametrize("double_sided", [False, True])
def test_back_face_culling_follows_double_sided(renderer, tmp_path, double_sided):
    doc = Doc()
    mat = doc.material(doubleSided=double_sided, pbrMetallicRoughness={"baseColorFactor": [1, 1, 1, 1]})
    doc.node(mesh=quad(doc, -5.0, material=mat, flip=True))  # its back faces the camera
    # a mirrored instance of a front-facing quad: its world winding flips back to the front
    doc.node(mesh=quad(doc, -5.0, half=0.5, material=mat), scale=[-1.0, 1.0, 1.0], translation=[0.0, 0.0, 1.0])
    doc.camera()
    path = doc.write(tmp_path / "cull.glb")
    plain = render(renderer, path, technique="none", cull_back_faces=False)  # --no-cull-back-faces
    culled = render(renderer, path, technique="none")  # the default: glTF's culling
    big, small = pixel(1.2, 1.2, -5.0), pixel(0.0, 0.0, -4.0)
    assert plain.depth[big] > 0 and plain.depth[small] > 0
    assert (culled.depth[big] > 0) == double_sided
    assert culled.depth[small] == pytest.approx(4.0, rel=1e-4)


def test_culling_is_the_default_and_no_cull_back_faces_draws_every_face():
    """glTF's doubleSided false culls by default (render, view, batch and the truth alike);
    --no-cull-back-faces turns it off, and a preset's value is overridden by either flag."""
    from ssao.apps.plan import settings_from_args
    from ssao.cli.main import build_parser

    def render_cull(*flags):
        return settings_from_args(build_parser().parse_args(["render", "room", *flags])).cull_back_faces

    assert render_cull() is True and render_cull("--cull-back-faces") is True
    assert render_cull("--no-cull-back-faces") is False
    from ssao.render.settings import RenderSettings

    reference = build_parser().parse_args
    assert reference(["reference", "room"]).cull_back_faces is RenderSettings().cull_back_faces is True
    assert reference(["reference", "room", "--no-cull-back-faces"]).cull_back_faces is False


def test_obj_mtl_kd_and_map_kd(renderer, tmp_path):
    from PIL import Image

    # 8 x 8 texels a quadrant: linear filtering leaves their centres pure
    Image.fromarray(np.kron(np.array([[RED, GREEN], [BLUE, WHITE]], np.uint8), np.ones((8, 8, 1), np.uint8))).save(
        tmp_path / "t.png")
    (tmp_path / "m.mtl").write_text("newmtl kd\nKd 0.8 0.2 0.2\nnewmtl tex\nKd 1 1 1\nmap_Kd t.png\n")
    # a textured quad (v up, as OBJ has it) at z = -5 and a Kd-only one nearer, lower left
    (tmp_path / "s.obj").write_text(
        "mtllib m.mtl\nv -1.5 -1.5 -5\nv 1.5 -1.5 -5\nv 1.5 1.5 -5\nv -1.5 1.5 -5\n"
        "v -1.5 -1.5 -4\nv -0.8 -1.5 -4\nv -0.8 -0.8 -4\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl tex\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\nusemtl kd\nf 5 6 7\n")
    scene = load_scene(tmp_path / "s.obj")
    assert sorted(m.name for m in scene.materials) == ["kd", "tex"]
    from ssao.scene.camera import Camera

    f = renderer.render(scene, Camera(pose=np.eye(4), yfov=YFOV), RenderSettings(width=W, height=H),
                        technique="none")
    for (x, y), rgb in {(-0.75, 0.75): RED, (0.75, 0.75): GREEN, (0.75, -0.75): WHITE}.items():
        np.testing.assert_allclose(f.scene_color[pixel(x, y, -5.0)], srgb_to_linear(rgb) * SHADE_FRONT,
                                   atol=2.5 / 255, err_msg=str(rgb))
    np.testing.assert_allclose(f.scene_color[pixel(-1.2, -1.3, -4.0)], np.array([0.8, 0.2, 0.2]) * SHADE_FRONT,
                               atol=2.5 / 255)


def _png_header(w: int, h: int) -> bytes:
    """A PNG whose header claims w x h pixels and whose data is a few bytes."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b""))


def test_texture_sizes_are_checked_before_decoding(tmp_path, monkeypatch):
    import tracemalloc

    doc = Doc()
    doc.json["images"] = [{"bufferView": doc.view(_png_header(60000, 60000)), "mimeType": "image/png"}]
    doc.json["textures"] = [{"source": 0}]
    doc.node(mesh=quad(doc, -5.0, material=doc.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}})))
    path = doc.write(tmp_path / "huge.glb")
    tracemalloc.start()
    try:
        with pytest.raises(UserError, match=r"image 0 is over the limits \(67,108,864 pixels\)"):
            load_scene(path)  # Pillow's own limit is met first
        doc.json["images"][0]["bufferView"] = doc.view(_png_header(9000, 8000))
        with pytest.raises(UserError, match=r"image 0 is 9000x8000 pixels, over the limits"):
            load_scene(doc.write(tmp_path / "big.glb"))
        assert tracemalloc.get_traced_memory()[1] < 20 << 20
    finally:
        tracemalloc.stop()
    monkeypatch.setattr(limits, "MAX_TEXTURES_PIXELS", 3)
    doc2 = Doc()
    tex = doc2.texture(np.zeros((2, 2, 3), np.uint8))
    doc2.node(mesh=quad(doc2, -5.0, material=doc2.material(pbrMetallicRoughness={"baseColorTexture": {"index": tex}})))
    with pytest.raises(UserError, match="textures add up to 4 pixels"):
        load_scene(doc2.write(tmp_path / "many.glb"))


def test_bad_images_are_one_line_errors(tmp_path):
    doc = Doc()
    doc.json["images"] = [{"bufferView": doc.view(b"not an image at all")}]
    doc.json["textures"] = [{"source": 0}]
    doc.node(mesh=quad(doc, -5.0, material=doc.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}})))
    with pytest.raises(UserError, match="image 0: not a PNG, JPEG or WebP image"):
        load_scene(doc.write(tmp_path / "bad.glb"))


def test_alpha_mask_holes_are_holes_in_the_second_depth_layer(renderer, tmp_path):
    """Behind an opaque square, the peeled layer sees the grille's bars, and the wall through
    its holes: the peel pass discards cut-out texels as Scene3D does."""
    f = render(renderer, _grille(tmp_path, front=True), technique="none", depth_layers=2)
    hole, bar = pixel(*HOLE, -5.0), pixel(*BAR, -5.0)
    assert f.depth[hole] == pytest.approx(3.0, rel=1e-4) and f.depth[bar] == pytest.approx(3.0, rel=1e-4)
    assert f.depth2[hole] == pytest.approx(8.0, rel=1e-4)
    assert f.depth2[bar] == pytest.approx(5.0, rel=1e-4)
