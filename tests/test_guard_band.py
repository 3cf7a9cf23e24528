"""Guard band (--guard-band F): Scene3D and the AO run on a larger image seen by a widened
camera, then the requested pixels are cropped out of its centre. Occluders just off screen
then darken the border; every output keeps the requested size and pixels, the AO aside near
the borders."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import plane_scene, run_cli
from test_slices import merge
from ssao.render import constants
from ssao.scene.camera import Camera, look_at, widened
from ssao.render.pipeline import render_size, scene_camera
from ssao.scene.scene import from_arrays, load_scene
from ssao.render.settings import RenderSettings

W, H = 160, 120


def _box(lo, hi):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    pos = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], np.float32)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    idx = np.array([t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))], np.uint32)
    return pos, idx


def _plane_with_offscreen_block():
    """The plane of plane_scene (z = -5, camera at the origin looking down -Z) and a block
    standing on it just right of the view: 3.9 < x < 4.5 at z = -5, the view's edge is at
    x = 3.85 there (fovy 60, aspect 4:3)."""
    (_, ppos, pidx), = plane_scene(5.0).meshes
    return from_arrays(*merge((ppos, pidx), _box((3.9, -1.0, -5.0), (4.5, 1.0, -4.6))), "plane+block",
                       Camera(pose=np.eye(4)))


def test_pad_is_rounded_up_to_whole_jitter_tiles_at_ao_resolution():
    assert constants.guard_band_pad(160, 120, 0.0) == (0, 0)
    assert constants.guard_band_pad(160, 120, 0.1) == (16, 16)     # 16, 12 -> 16
    assert constants.guard_band_pad(640, 480, 0.25) == (160, 120)
    assert constants.guard_band_pad(7, 5, 0.01) == (8, 8)
    assert render_size(RenderSettings(width=161, height=121, guard_band=0.1)) == (161 + 48, 121 + 32)  # 16.1 -> 24, 12.1 -> 16


@pytest.mark.parametrize("kind", ["perspective", "orthographic"])
def test_widened_camera_keeps_the_rays_of_the_inner_pixels(kind):
    cam = Camera(pose=np.eye(4), kind=kind, yfov=math.radians(50), ymag=2.0)
    w, h, gx, gy = 160, 120, 24, 16
    P = cam.projection(w / h)
    Pw = widened(cam, h, h + 2 * gy).projection((w + 2 * gx) / (h + 2 * gy))
    # Pixel centre x of the image and x + gx of the padded one: the same NDC / focal.
    for x, size, pad, axis in ((0, w, gx, 0), (w - 1, w, gx, 0), (0, h, gy, 1), (h - 1, h, gy, 1)):
        ndc = (x + 0.5) / size * 2 - 1
        ndc_w = (x + pad + 0.5) / (size + 2 * pad) * 2 - 1
        assert ndc / P[axis, axis] == pytest.approx(ndc_w / Pw[axis, axis], rel=1e-12)


@pytest.mark.parametrize("technique", ["hbao", "raymarch"])
def test_offscreen_occluder_darkens_the_border_only_with_the_band(renderer, technique):
    scene = _plane_with_offscreen_block()
    _, cam = scene_camera(scene, scene.camera)
    s = RenderSettings(width=W, height=H).with_overrides(radius=0.5, technique=technique, guard_band=0.0)
    plain = renderer.render(scene, cam, s)
    band = renderer.render(scene, cam, s.with_overrides(guard_band=0.25))
    assert band.ao.shape == plain.ao.shape == (H, W)
    rows = slice(H // 2 - 10, H // 2 + 10)  # beside the block (|y| < 1)
    assert plain.ao[rows, -3:].min() > 0.98          # the block is out of view: nothing occludes
    assert band.ao[rows, -3:].mean() < 0.9           # the band sees it
    assert np.abs(band.ao[:, :W // 2] - plain.ao[:, :W // 2]).max() < 1e-4  # far from it: the same


def _compare_outputs(a, b, margin):
    # The same surfaces, but not quite bit for bit: the larger target is rasterized with
    # another projection, so a pixel centre on a triangle edge can go to the other triangle
    # (2 pixels of room at 161x119), and depth is interpolated to rounding (relative 1e-5).
    same = np.all(a.scene_color == b.scene_color, -1) & np.all(a.normal == b.normal, -1)
    assert same.mean() > 0.9995, int((~same).sum())
    assert np.array_equal(a.depth > 0, b.depth > 0)
    fg = (a.depth > 0) & same
    assert (np.abs(a.depth - b.depth)[fg] / a.depth[fg]).max() < 1e-5
    # AO: the same away from the borders and from the pixels that differ (the AO and blur of
    # a pixel read `margin` pixels around it at most).
    h, w = a.ao.shape
    yy, xx = np.mgrid[0:h, 0:w]
    inner = (np.minimum(yy, h - 1 - yy) >= margin) & (np.minimum(xx, w - 1 - xx) >= margin)
    for y, x in np.argwhere(~same):
        inner &= np.maximum(abs(yy - y), abs(xx - x)) > margin
    assert inner.mean() > 0.15
    # MSAA samples tie too, unseen in the resolved buffers: a few edge pixels may move a bit.
    d = np.abs(a.ao - b.ao)[inner]
    assert (d > 1e-3).mean() < 2e-3 and d.max() < 0.05, ((d > 1e-3).sum(), d.max())
    assert np.abs(a.color - b.color)[inner].max() < 0.05
    assert a.ao_raw.shape == b.ao_raw.shape
    if a.edges is not None:
        assert a.edges.shape == b.edges.shape == a.depth.shape
        assert np.array_equal(a.edges[1:-1, 1:-1], b.edges[1:-1, 1:-1])


@pytest.mark.parametrize("over", [{}, {"half_res": True}, {"msaa": "4"}, {"half_res": True, "msaa": "4"},
                                  {"blur_res": "full", "half_res": True}],
                         ids=["full", "half", "msaa4", "half-msaa4", "half-fullblur"])
def test_outputs_keep_size_and_pixels_away_from_the_border(renderer, over):
    scene, cam = scene_camera(load_scene("room"))
    # odd sizes crop half-res texels too; `a` is the image without a band
    s = RenderSettings(width=W + 1, height=H - 1, guard_band=0.0).with_overrides(**over)
    a = renderer.render(scene, cam, s)
    b = renderer.render(scene, cam, s.with_overrides(guard_band=0.2))
    assert b.color.shape == (H - 1, W + 1, 3) and b.ao.shape == b.depth.shape == (H - 1, W + 1)
    assert b.camera is cam
    _compare_outputs(a, b, margin=20)


def test_orthographic_camera_with_band(renderer):
    scene = load_scene("room")
    eye = np.array([1.0, 1.0, 1.0]) * 8.0 / math.sqrt(3) + np.array([1.5, 0.0, 1.5])
    _, cam = scene_camera(scene, Camera(pose=look_at(eye, (1.5, 0.0, 1.5)), kind="orthographic", ymag=3.0))
    s = RenderSettings(width=W, height=H, guard_band=0.0)
    _compare_outputs(renderer.render(scene, cam, s), renderer.render(scene, cam, s, guard_band=0.15), margin=20)


def test_band_is_deterministic(renderer):
    scene, cam = scene_camera(load_scene("thin"))
    s = RenderSettings(width=W, height=H, guard_band=0.1)
    a, b = renderer.render(scene, cam, s), renderer.render(scene, cam, s)
    assert np.array_equal(a.ao, b.ao) and np.array_equal(a.color, b.color)


def test_debug_views_and_bad_values(tmp_path):
    out = tmp_path / "e.png"
    r = run_cli("render", "room", "--size", "64x48", "--guard-band", "0.2", "--msaa", "4", "--debug-view", "edges",
                "-o", out)
    assert r.returncode == 0, r.stderr
    from ssao.images import io as images
    assert images.read_image(str(out)).shape[:2] == (48, 64)
    for bad in ("-0.1", "1.5", "nan"):
        r = run_cli("render", "room", "--size", "64x48", "--guard-band", bad, "-o", tmp_path / "x.png")
        assert r.returncode == 2 and r.stderr.startswith("error: guard_band"), r.stderr
        assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("half_res", [False, True], ids=["full", "half"])
def test_bent_normals_are_cropped_too(renderer, half_res):
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=W + 1, height=H - 1).with_overrides(technique="gtao", half_res=half_res)
    a = renderer.render(scene, cam, s, bent_normals=True)
    b = renderer.render(scene, cam, s, bent_normals=True, guard_band=0.2)
    assert b.bent_normal.shape == a.bent_normal.shape == (H - 1, W + 1, 3)
    inner = (slice(20, -20), slice(20, -20))
    assert np.median(np.abs(a.bent_normal[inner] - b.bent_normal[inner])) < 1e-3


def test_pass_regions_cover_what_the_crop_reads():
    from ssao.render.ao_stage import pass_regions

    size, crop = (200, 150), (24, 16, 152, 118)
    full = pass_regions(size, size, crop, half_res=False, ao_res_blur=False, blur=True, taps=7)
    assert full["blur_y"] == crop and full["blur_x"] == (24, 9, 152, 132) and full["ao"] == (17, 9, 166, 132)
    half = pass_regions(size, (100, 75), crop, half_res=True, ao_res_blur=True, blur=True, taps=4)
    # texels 12..87 x 8..66 for the crop, +1 for the upsample's 2x2, then the taps
    assert half["blur_y"] == (11, 7, 78, 61) and half["ao"] == (7, 3, 86, 69) and half["edges"] == crop
    none = pass_regions(size, size, crop, half_res=False, ao_res_blur=False, blur=False, taps=7)
    assert none == {"ao": crop, "edges": crop}
    # clipped to the image
    assert pass_regions(size, size, (0, 0, 200, 150), half_res=False, ao_res_blur=False, blur=True,
                        taps=7)["ao"] == (0, 0, 200, 150)


@pytest.mark.parametrize("over", [{}, {"half_res": True}, {"msaa": "4", "blur_res": "full", "half_res": True},
                                  {"technique": "gtao", "blur_mode": "detail"}, {"blur": False, "half_res": True}],
                         ids=["full", "half", "msaa-fullblur", "gtao-detail", "half-noblur"])
def test_passes_outside_the_crop_read_nothing_stale(renderer, over):
    """With a band the AO passes draw only what the cropped image reads, so the targets keep
    the last frame elsewhere: whatever frame came before, the image is the same."""
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=W, height=H, guard_band=0.2).with_overrides(**over)
    wp, hp = render_size(s)
    images = []
    for other in ("thin", "spheres"):  # drawn whole into the same targets first
        osc, ocam = scene_camera(load_scene(other))
        renderer.render(osc, ocam, s, guard_band=0.0, width=wp, height=hp)
        f = renderer.render(scene, cam, s)
        images.append((f.ao, f.ao_raw, f.color))
    assert all(np.array_equal(a, b) for a, b in zip(*images))


@pytest.mark.parametrize("over", [{}, {"half_res": True}, {"half_res": True, "blur_res": "full"}, {"blur": False}],
                         ids=["full", "half", "half-fullblur", "noblur"])
def test_the_targets_hold_only_what_the_crop_reads(renderer, over):
    """Under a guard band the AO stage's targets are the size of their passes' regions
    (llvmpipe clears every byte it allocates), and the composite's the size of the crop."""
    from ssao.render.ao_stage import pass_regions

    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=W, height=H, guard_band=0.3).with_overrides(**over)
    renderer.render(scene, cam, s)
    size = render_size(s)
    aosize = constants.ao_size(*size, s.ao.half_res)
    ao_res = s.ao.half_res and s.blur.resolution == "ao"
    crop = ((size[0] - W) // 2, (size[1] - H) // 2, W, H)
    regions = pass_regions(size, aosize, crop, half_res=s.ao.half_res, ao_res_blur=ao_res, blur=s.blur.enabled,
                           taps=constants.blur_kernel(s.blur, 2 if ao_res else 1)[0])
    t = renderer.ao_stage._t
    held = {"ao": t["ao_raw"], "blur_x": t.get("ao_tmp"), "blur_y": t.get("ao_blur")}
    for name, tex in held.items():
        if not s.blur.enabled and name != "ao":
            assert tex is None  # nothing to blur: no blur targets
            continue
        assert (*tex.extra, *tex.size) == regions[name], name
    assert t["ao_raw"].width * t["ao_raw"].height < 0.7 * aosize[0] * aosize[1]
    assert renderer._targets["out_color"].size == (W, H)


def _march_frame(renderer, scene, cam, s, on, monkeypatch):
    import ssao.render.pipeline as pl

    monkeypatch.setattr(pl, "MARCH_DRAW", on)
    frame = renderer.render(scene, cam, s)
    march = renderer.ao_stage.march_depth
    w, h = march.size
    return frame, np.frombuffer(march.read(), np.float32).reshape(h, w).copy()


@pytest.mark.parametrize("name", ["room", "nave", "thin"])
def test_the_full_res_march_depth_drawn_over_the_band_is_the_prepass_output(renderer, name, monkeypatch):
    """Under a guard band the full-res bitmask's march depth is drawn by Scene3D's G-buffer
    program over the whole band, and the colour draw covers what the later passes read: the
    march depth is the thickness prepass's, texel for texel but for a slab level flipped by
    rounding, and the frame is the same to the float rounding."""
    from ssao.render.pipeline import march_drawn

    scene, cam = scene_camera(load_scene(name))
    s = RenderSettings(width=2 * W, height=2 * H, guard_band=0.3)  # big enough for the scene's triangles
    assert march_drawn(s, 1, triangles=scene.triangle_count) and not march_drawn(s.with_overrides(half_res=True), 1)
    assert not march_drawn(s.with_overrides(depth_layers=2), 1) and not march_drawn(s, 4)
    a, ma = _march_frame(renderer, scene, cam, s, False, monkeypatch)
    assert "march" not in renderer._targets
    b, mb = _march_frame(renderer, scene, cam, s, True, monkeypatch)
    assert "march" in renderer._targets
    assert "thickness" in a.timings and "thickness" in b.timings and ma.shape == mb.shape == render_size(s)[::-1]
    assert np.array_equal(np.isinf(ma), np.isinf(mb))  # background (-inf) in the same texels
    fg = np.isfinite(ma)
    assert np.mean(ma[fg] == mb[fg]) > 0.999 and np.allclose(ma[fg], mb[fg], rtol=1e-5, atol=0)
    for k in ("scene_color", "depth", "normal", "alpha"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert np.abs(a.ao - b.ao).max() < 1e-5 and np.abs(a.ao_raw - b.ao_raw).max() < 1e-5


def test_the_march_depth_is_drawn_only_where_the_second_geometry_pass_pays(renderer):
    """The band's march-depth draw draws the scene a second time, so it is chosen only where
    the band's pixels that the colour draw then skips are at least
    SECOND_DRAW_PIXELS_PER_TRIANGLE a triangle; elsewhere the colour draw covers the band and the
    thickness prepass runs, as without it."""
    from ssao.render.ao_stage import AOStage
    from ssao.render.pipeline import SECOND_DRAW_PIXELS_PER_TRIANGLE, march_drawn

    s = RenderSettings(width=W, height=H, guard_band=0.3)
    w, h = render_size(s)
    region = AOStage.regions((w, h), s, ((w - W) // 2, (h - H) // 2, W, H))["ao"]
    most = (w * h - region[2] * region[3]) // SECOND_DRAW_PIXELS_PER_TRIANGLE
    assert march_drawn(s, 1, triangles=most) and not march_drawn(s, 1, triangles=most + 1)
    scene, cam = scene_camera(load_scene("room"))
    for size, drawn in (((W, H), most >= scene.triangle_count), ((40, 30), False)):
        s2 = s.with_overrides(width=size[0], height=size[1])
        assert march_drawn(s2, 1, triangles=scene.triangle_count) == drawn
        renderer.render(scene, cam, s2)
        assert ("march" in renderer._targets) == drawn and ("slab" in renderer.ao_stage._t) == (not drawn)
    assert most >= scene.triangle_count  # the first size takes the drawn path
