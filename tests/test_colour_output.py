"""The picture's colour: sRGB decoded once (base colour textures) and encoded once (8- and
16-bit files), linear in EXR; --background COLOR and transparent (RGBA with the MSAA coverage:
straight alpha in PNG, premultiplied in EXR) in render, batch and view; bad colours."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli
from gltf_doc import Doc
from ssao.images import io as images
from ssao.images.color import encode_srgb, parse_background, srgb_to_linear
from ssao.errors import UserError
from test_materials import pixel, quad
from test_view import xdisplay  # noqa: F401  (the Xvfb display fixture)

SIZE = ("--size", "64x48")
# 16 texels spread over the 8-bit range, darks included (where 8 bits of linear light would
# band), a different order in each channel
RAMP = np.array([0, 1, 2, 4, 7, 12, 20, 33, 50, 75, 100, 128, 160, 196, 230, 255])
TEXELS = np.stack([RAMP, RAMP[::-1], np.roll(RAMP, 5)], -1).reshape(4, 4, 3).astype(np.uint8)


def unlit_textured_quad(tmp_path):
    doc = Doc()
    rgba = np.concatenate([TEXELS, np.full((4, 4, 1), 255, np.uint8)], -1)
    tex = doc.texture(rgba, magFilter=9728, minFilter=9728)
    mat = doc.material(pbrMetallicRoughness={"baseColorTexture": {"index": tex}}, extensions={"KHR_materials_unlit": {}})
    doc.use("KHR_materials_unlit")
    doc.node(mesh=quad(doc, -5.0, material=mat))
    doc.camera()
    return doc.write(tmp_path / "unlit.glb")


def texel_centres():
    """(texel row, column) -> image pixel of its centre on the quad (half size 1.5 at z = -5)."""
    return {(r, c): pixel(-1.5 + (c + 0.5) * 0.75, 1.5 - (r + 0.5) * 0.75, -5.0) for r in range(4) for c in range(4)}


def test_an_unlit_textured_quad_gives_back_its_texels(tmp_path):
    """Decoded once (the sRGB texture), shaded by 1 (unlit), encoded once (the PNG): the
    texels come back within 1/255, the darkest included."""
    out = tmp_path / "q.png"
    r = run_cli("render", unlit_textured_quad(tmp_path), "--no-ao", *SIZE, "-o", out)
    assert r.returncode == 0, r.stderr
    png = np.rint(images.read_image(out) * 255).astype(int)
    for (row, col), (y, x) in texel_centres().items():
        assert np.abs(png[y, x] - TEXELS[row, col].astype(int)).max() <= 1, (row, col, png[y, x], TEXELS[row, col])
    # EXR stays linear: the texel decoded
    exr = tmp_path / "q.exr"
    assert run_cli("render", tmp_path / "unlit.glb", "--no-ao", *SIZE, "-o", exr).returncode == 0
    lin = images.read_image(exr)
    for (row, col), (y, x) in texel_centres().items():
        np.testing.assert_allclose(lin[y, x], srgb_to_linear(TEXELS[row, col] / 255.0), atol=2e-3)


def test_srgb_encode_inverts_the_decode():
    v = np.arange(256) / 255.0
    back = np.rint(encode_srgb(srgb_to_linear(v)) * 255)
    assert np.array_equal(back, np.arange(256))


def test_the_8_bit_encode_gives_the_bytes_of_the_float_encode_as_a_png_stores_them():
    from ssao.images.color import display_pixels, encode_srgb8
    from ssao.images.io import png_pixels

    rng = np.random.default_rng(3)
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, -1.0, 2.0, 1.0, 1e-30, 0.0031308, 0.5], np.float32)
    # every table bucket's two ends, and random values
    edges = (np.arange(0, 0x3F800 + 1, dtype=np.uint32) << 12)
    x = np.concatenate([special, edges.view(np.float32), (edges | 0xFFF).view(np.float32),
                        rng.random(100_000, dtype=np.float32)])
    assert np.array_equal(encode_srgb8(x), png_pixels(encode_srgb(x)[:, None]).reshape(-1))
    rgb, alpha = rng.random((7, 9, 3), dtype=np.float32), rng.random((7, 9), dtype=np.float32)
    alpha[0, :3] = (0.0, 1.0, 0.5)
    for a in (None, alpha):
        eight = display_pixels(rgb, a, linear_file=False, eight_bit=True)
        assert eight.dtype == np.uint8 and np.array_equal(eight, png_pixels(display_pixels(rgb, a, linear_file=False)))


@pytest.mark.parametrize("text, rgb", [("white", (255, 255, 255)), ("#000000", (0, 0, 0)), ("#FF8000", (255, 128, 0)),
                                       ("#f80", (255, 136, 0)), ("SteelBlue", (70, 130, 180)), ("BLACK", (0, 0, 0)),
                                       (" white ", (255, 255, 255)), ("gray", (128, 128, 128))])
def test_background_colours_parse(text, rgb):
    bg = parse_background(text)
    assert not bg.transparent
    np.testing.assert_allclose(bg.rgb, srgb_to_linear(np.array(rgb) / 255.0), atol=1e-12)
    assert parse_background("transparent").transparent


@pytest.mark.parametrize("bad", ["blu", "#12345", "#gggggg", "", "rgb(1,2,3)", "none"])
def test_a_bad_background_is_one_error_line_and_exit_2(tmp_path, bad):
    with pytest.raises(UserError):
        parse_background(bad)
    out = tmp_path / "x.png"
    r = run_cli("render", "spheres", *SIZE, "--background", bad, "-o", out)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: background must be"), r.stderr
    assert not out.exists()


def test_a_bad_background_in_batch(tmp_path):
    """For the whole batch (a flag of `ssao batch`): exit 2 with one line, nothing written. In
    one line of the jobs file: that job fails with the line, as a bad value does (exit 1)."""
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"scene": "spheres", "size": "64x48", "output": "a.png"}) + "\n")
    r = run_cli("batch", jobs, "--out", tmp_path / "out", "--background", "blu")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: background must be") and "did you mean 'blue'" in lines[0]
    assert not (tmp_path / "out").exists()
    jobs.write_text(jobs.read_text() + json.dumps({"scene": "spheres", "size": "64x48", "output": "b.png",
                                                   "background": "blu"}) + "\n")
    r = run_cli("batch", jobs, "--out", tmp_path / "out")
    assert r.returncode == 1, r.stderr
    record = [json.loads(line) for line in (tmp_path / "out" / "manifest.jsonl").read_text().splitlines()]
    assert [j["status"] for j in record] == ["ok", "failed"]
    assert record[1]["error"].startswith("background must be")


def tilted_quad(tmp_path):
    """A grey quad turned 30 degrees about the view axis (slanted edges, partly covered pixels)
    on nothing: its own colour is uniform."""
    doc = Doc()
    mat = doc.material(pbrMetallicRoughness={"baseColorFactor": [0.3, 0.3, 0.3, 1.0]}, extensions={"KHR_materials_unlit": {}})
    doc.use("KHR_materials_unlit")
    turn = [0.0, 0.0, float(np.sin(np.radians(15))), float(np.cos(np.radians(15)))]  # 30 degrees about z
    doc.node(mesh=quad(doc, -5.0, half=1.0, material=mat), rotation=turn)
    doc.camera()
    return doc.write(tmp_path / "tilted.glb")


def test_transparent_background_composites_over_white_and_black_without_a_fringe(tmp_path):
    """--background transparent with 4x MSAA: alpha is the coverage (0 outside, 1 inside, in
    between on the slanted edges); the PNG's straight colour on edge pixels is the quad's own
    (a premultiplied colour stored as straight would darken them by the coverage: the dark
    fringe); composited over white or black (in linear light) it equals the render with
    --background white / black within 2/255, every edge pixel between the quad's colour and
    the backdrop; the EXR is premultiplied. Measured on 56 edge pixels: the straight colour is
    the quad's (0/255 off), the composites are within 0.44/255 (white) and 0.62/255 (black)
    of the renders."""
    scene = tilted_quad(tmp_path)
    flags = ("--msaa", "4", *SIZE)
    outs = {}
    for bg, name in (("transparent", "t.png"), ("transparent", "t.exr"), ("white", "w.png"), ("black", "b.png")):
        outs[name] = tmp_path / name
        r = run_cli("render", scene, *flags, "--background", bg, "-o", outs[name])
        assert r.returncode == 0, r.stderr
    t = images.read_image(outs["t.png"])
    assert t.shape[2] == 4
    alpha = t[..., 3]
    edge = (alpha > 0) & (alpha < 1)
    inside = alpha == 1
    assert edge.sum() > 50 and inside.sum() > 300 and (alpha == 0).sum() > 300
    quad_srgb = float(np.median(t[inside][:, 0]))
    straight = t[edge][:, :3]
    assert np.abs(straight - quad_srgb).max() <= 1.5 / 255, np.abs(straight - quad_srgb).max()
    for name, backdrop in (("w.png", 1.0), ("b.png", 0.0)):
        over = encode_srgb(t[..., 3:] * srgb_to_linear(t[..., :3]) + (1 - t[..., 3:]) * backdrop)
        rendered = images.read_image(outs[name])
        assert np.abs(over - rendered).max() <= 2 / 255, (name, np.abs(over - rendered).max())
        lo, hi = sorted((quad_srgb, backdrop))
        assert rendered[edge].min() >= lo - 1 / 255 and rendered[edge].max() <= hi + 1 / 255, name
    exr = images.read_image(outs["t.exr"])
    assert exr.shape[2] == 4
    np.testing.assert_allclose(exr[..., 3], alpha, atol=0.5 / 255)
    quad_linear = float(srgb_to_linear(quad_srgb))
    np.testing.assert_allclose(exr[..., :3], np.repeat(exr[..., 3:], 3, 2) * quad_linear, atol=2e-3)  # premultiplied


def test_batch_takes_the_background_and_writes_what_render_writes(tmp_path):
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text(json.dumps({"scene": "spheres", "size": "64x48", "msaa": "4", "output": "t.png",
                                "background": "transparent"}) + "\n")
    r = run_cli("batch", jobs, "--out", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref.png"
    assert run_cli("render", "spheres", *SIZE, "--msaa", "4", "--background", "transparent", "-o", ref).returncode == 0
    assert (tmp_path / "out" / "t.png").read_bytes() == ref.read_bytes()
    assert images.read_image(ref).shape[2] == 4


@pytest.mark.needs_system("xvfb", "xdotool")
def test_view_takes_the_background(xdisplay, tmp_path):
    """ssao view: its screenshot with --background transparent is the RGBA PNG render writes;
    a bad colour is one error line and exit 2."""
    from test_view import View

    shot, window = tmp_path / "shot.png", tmp_path / "window.png"
    v = View(xdisplay, "spheres", *SIZE, "--background", "transparent", "--exit-after", 5, "--screenshot", shot,
             "--window-screenshot", window)
    assert v.close() == 0, v.err
    ref = tmp_path / "ref.png"
    assert run_cli("render", "spheres", *SIZE, "--background", "transparent", "-o", ref).returncode == 0
    assert shot.read_bytes() == ref.read_bytes()
    # the window shows the empty background as a grey checker (0.4 and 0.6), the scene as rendered
    shown = np.rint(images.read_image(window)[:48, :64, :3] * 255)
    empty = images.read_image(ref)[..., 3] == 0
    assert set(np.unique(shown[empty])) == {102.0, 153.0}
    v = View(xdisplay, "spheres", *SIZE, "--background", "#12", "--exit-after", 5)
    assert v.close() == 2
    assert len(v.err) == 1 and v.err[0].startswith("error: background must be"), v.err
