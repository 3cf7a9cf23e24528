"""Half-res AO blurred at the AO's resolution (the default) and its depth-aware upsample:
the upsample never mixes surfaces, interpolates on smooth ones, falls back to the nearest
depth on features the half-res grid missed; the result agrees with the whitepaper's
full-resolution blur and with the ray-traced ground truth as well as it does."""
from __future__ import annotations

import numpy as np
import pytest

from ssao.render import constants
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import BlurSettings, RenderSettings, whitepaper_settings

SHARPNESS = 40.0


def _at_texels(full):
    """What the AO texels saw: texel c is computed at pixel 2c, counted in GL's bottom-up rows."""
    return full[::-1][::2, ::2][::-1]


def _upsample(renderer, depth, ao_half, depth_half):
    """Run glsl/upsample.frag in the bilateral mode (depth weights alone; the detail mode:
    test_denoise) on numpy inputs (rows top first); returns the (H, W) AO."""
    from ssao.render.passes import upsample as upsample_pass

    ctx = renderer.ctx
    renderer.make_current()
    h, w = depth.shape
    d = ctx.texture((w, h), 1, np.ascontiguousarray(depth[::-1], np.float32).tobytes(), dtype="f4")
    half = np.stack([ao_half, depth_half], -1)[::-1]
    a = ctx.texture(half.shape[1::-1], 2, np.ascontiguousarray(half, np.float32).tobytes(), dtype="f4")
    a.repeat_x = a.repeat_y = False
    out = ctx.texture((w, h), 2, dtype="f4")
    fbo = ctx.framebuffer([out])
    try:
        upsample_pass.run(renderer.lib, fbo, a, d, BlurSettings(mode="bilateral", sharpness=SHARPNESS))
        res = np.frombuffer(out.read(), np.float32).reshape(h, w, 2)[::-1, :, 0]
    finally:
        for obj in (fbo, out, a, d):
            obj.release()
    return res


def test_blur_kernel_keeps_its_footprint_on_the_half_res_grid():
    assert constants.blur_kernel(BlurSettings(radius=7), 1) == (7, pytest.approx(1 / 32))  # sigma 4 px
    assert constants.blur_kernel(BlurSettings(radius=7), 2) == (4, pytest.approx(1 / 8))   # sigma 2 texels
    assert constants.blur_kernel(BlurSettings(radius=0), 2)[0] == 0


def test_upsample_never_mixes_two_surfaces(renderer):
    # Two planes at depths 2 and 3, split at an odd column and an odd row, each with its own AO.
    h, w = 40, 60
    depth = np.full((h, w), 2.0, np.float32)
    depth[:, 31:] = 3.0
    depth[25:, :] = 3.0
    d_half = _at_texels(depth)
    ao_half = np.where(d_half == 2.0, 0.2, 0.8).astype(np.float32)
    up = _upsample(renderer, depth, ao_half, d_half)
    want = np.where(depth == 2.0, 0.2, 0.8)
    assert np.abs(up - want).max() < 1e-4


def test_upsample_interpolates_on_one_surface(renderer):
    h, w = 20, 30
    depth = np.full((h, w), 5.0, np.float32)
    # AO varies along both axes, differently, so a swapped row or column order shows.
    ao_half = (np.linspace(0.1, 0.5, 10, dtype=np.float32)[:, None] ** 2
               + np.linspace(0.0, 0.4, 15, dtype=np.float32)[None, :])
    up = _upsample(renderer, depth, ao_half, _at_texels(depth))
    gl = up[::-1]                                 # GL rows: pixel (2i, 2j) holds texel (i, j)
    half = ao_half[::-1]
    np.testing.assert_allclose(gl[::2, ::2], half, atol=1e-6)  # texels land on their own pixel
    np.testing.assert_allclose(gl[::2, 1:-1:2], 0.5 * (half[:, :-1] + half[:, 1:]), atol=1e-5)
    np.testing.assert_allclose(gl[1:-1:2, ::2], 0.5 * (half[:-1] + half[1:]), atol=1e-5)
    np.testing.assert_allclose(gl[1:-1:2, 1:-1:2],
                               0.25 * (half[:-1, :-1] + half[:-1, 1:] + half[1:, :-1] + half[1:, 1:]), atol=1e-5)
    # The last row and column (odd) clamp: their outer neighbour is the texel itself.
    np.testing.assert_allclose(gl[::2, -1], half[:, -1], atol=1e-6)
    np.testing.assert_allclose(gl[-1, ::2], half[-1], atol=1e-6)


def test_upsample_never_blends_in_background_even_with_sharpness_0(renderer):
    import test_halfres as me

    h, w = 4, 8
    depth = np.full((h, w), 3.0, np.float32)
    depth[:, 4:] = 0.0  # background from column 4: column 3 sits between a surface and background texel
    d_half = _at_texels(depth)
    ao_half = np.where(d_half > 0, 0.2, 1.0).astype(np.float32)
    old = me.SHARPNESS
    try:
        for me.SHARPNESS in (0.0, 40.0):
            up = _upsample(renderer, depth, ao_half, d_half)
            assert np.allclose(up[:, :4], 0.2) and np.all(up[:, 4:] == 1.0), (me.SHARPNESS, up)
    finally:
        me.SHARPNESS = old


def test_upsample_falls_back_to_the_nearest_depth_on_a_missed_feature(renderer):
    # A one-pixel post at an odd column: no half-res texel was computed on it.
    h, w = 8, 9
    depth = np.full((h, w), 10.0, np.float32)
    depth[:, 3] = 2.0
    d_half = _at_texels(depth).copy()
    d_half[:, 2] = 9.0  # the texel right of the post is a little nearer than its left one
    ao_half = np.full(d_half.shape, 0.7, np.float32)
    ao_half[:, 2] = 0.3
    up = _upsample(renderer, depth, ao_half, d_half)
    assert np.allclose(up[:, 3], 0.3)  # nearest in depth, not a blend of unrelated surfaces
    assert np.all(_upsample(renderer, np.zeros((4, 4), np.float32), np.zeros((2, 2), np.float32),
                            np.zeros((2, 2), np.float32)) == 1.0)  # background stays unoccluded


@pytest.mark.parametrize("name", ["room", "nave", "spheres"])
def test_ao_res_blur_agrees_with_the_full_res_blur(renderer, name):
    # The whitepaper's method (its 15x15 bilateral blur on HBAO's 16 directions). The default's
    # two slices leave more noise and its detail blur is narrower and keeps more edges, so its
    # two resolutions differ more (nave: mean 0.011, 99th percentile 0.15); the default's
    # property is test_ao_res_blur_is_as_faithful_to_ground_truth.
    scene, cam = scene_camera(load_scene(name))
    wp = whitepaper_settings(width=320, height=240)
    ao_res = renderer.render(scene, cam, wp, half_res=True, blur_res="ao")
    full = renderer.render(scene, cam, wp, half_res=True, blur_res="full")
    assert ao_res.timings.keys() == full.timings.keys()
    fg = ao_res.depth > 0
    diff = np.abs(ao_res.ao - full.ao)[fg]
    assert float(diff.mean()) < 0.01 and float(np.percentile(diff, 99)) < 0.06, (diff.mean(), np.percentile(diff, 99))
    # blur_res only matters with half-res AO
    s = RenderSettings(width=320, height=240)
    a = renderer.render(scene, cam, s, blur_res="ao").ao
    assert np.array_equal(a, renderer.render(scene, cam, s, blur_res="full").ao)


def test_ao_res_blur_is_as_faithful_to_ground_truth(renderer):
    pytest.importorskip("embreex")
    from ssao.evaluation.compare import run_compare

    scene, cam = scene_camera(load_scene("room"))
    r = {}
    for res in ("ao", "full"):
        s = RenderSettings(width=160, height=120).with_overrides(half_res=True, blur_res=res)
        out = run_compare(scene, cam, s, spp=64, renderer=renderer, warmup=False)
        r[res] = {c.key: c.metrics["raw"]["pearson"] for c in out.candidates}
    for key, full_r in r["full"].items():
        assert r["ao"][key] >= full_r - 0.01, (key, r)


def test_api_returns_full_size_half_res_ao(renderer):
    import ssao

    scene, cam = scene_camera(load_scene("room"))
    P = cam.projection(160 / 120)
    # No guard band: the API has only the buffers it is given (it does not use one).
    f = renderer.render(scene, cam, RenderSettings(width=160, height=120, guard_band=0.0), half_res=True)
    a = ssao.ambient_occlusion(f.depth, f.normal, projection=P, radius=f.radius, ctx=renderer.ctx, half_res=True)
    assert a.shape == (120, 160)
    fg = f.depth > 0
    assert float(np.abs(a - f.ao)[fg].mean()) < 0.005  # the same passes on the same buffers
    # The texture API: full size with blur (either resolution), the raw half-size AO without.
    ctx = renderer.ctx
    depth = ctx.texture((160, 120), 1, np.ascontiguousarray(f.depth[::-1]).tobytes(), dtype="f4")
    rgba = np.concatenate([f.normal, np.zeros((120, 160, 1), np.float32)], -1)[::-1]
    normal = ctx.texture((160, 120), 4, np.ascontiguousarray(rgba).tobytes(), dtype="f4")
    try:
        for kw, size in [({}, (160, 120)), ({"blur_res": "full"}, (160, 120)), ({"blur": False}, (80, 60))]:
            tex = ssao.ambient_occlusion_texture(ctx, depth, normal, projection=P, radius=f.radius, half_res=True,
                                                 **kw)
            assert tex.size == size, kw
    finally:
        depth.release()
        normal.release()
        ssao.release(ctx)


def test_which_frames_draw_the_ao_resolution_gbuffer():
    from ssao.render.pipeline import ao_gbuffer

    s = RenderSettings(width=160, height=120).with_overrides(half_res=True)  # the default at half res
    assert ao_gbuffer(s, 1)
    assert not ao_gbuffer(s.with_overrides(half_res=False), 1)
    assert not ao_gbuffer(s, 4)  # MSAA: the AO reads the resolve
    assert not ao_gbuffer(s.with_overrides(depth_layers=2), 1)  # the peel is drawn at full res
    assert not ao_gbuffer(s, 1, mapped_ao_normals=True)  # the shading normals need the colour draw
    assert not ao_gbuffer(s.with_overrides(technique="gtao"), 1)  # marches full-res depth
    assert not ao_gbuffer(s.with_overrides(adaptive_thickness=False), 1)  # likewise
    assert not ao_gbuffer(s.with_overrides(blur_res="full"), 1)  # a full-res blur reads full-res normals
    assert not ao_gbuffer(s.with_overrides(blur_mode="bilateral"), 1)
    assert ao_gbuffer(s.with_overrides(blur=False), 1)


def _split(renderer, scene, cam, s, on):
    import ssao.render.pipeline as pl

    old, pl.AO_GBUFFER = pl.AO_GBUFFER, on
    try:
        return renderer.render(scene, cam, s)
    finally:
        pl.AO_GBUFFER = old


def test_the_ao_resolution_gbuffer_texel_c_is_the_surface_at_pixel_2c(renderer):
    """A half-res AO under a guard band reads a G-buffer drawn at its own resolution (its
    projection shifted a quarter texel), not the full-res one at even pixels: the same
    surfaces, to the rasterizer's rounding."""
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=161, height=119).with_overrides(half_res=True)  # odd: the grid rounds up
    _split(renderer, scene, cam, s, False)
    t = renderer._targets
    w, h = t["depth"].size
    full_d = np.frombuffer(t["depth"].read(), np.float32).reshape(h, w)
    full_n = np.frombuffer(t["normal"].read(), np.int8).reshape(h, w, 4)
    frame = _split(renderer, scene, cam, s, True)
    t = renderer._targets
    assert "scene3d_ao" in frame.timings and t["color"].size == t["depth"].size == (161, 119)
    gw, gh = t["grid_depth"].size
    assert (gw, gh) == constants.ao_size(w, h, True)
    grid_d = np.frombuffer(t["grid_depth"].read(), np.float32).reshape(gh, gw)
    grid_n = np.frombuffer(t["grid_normal"].read(), np.int8).reshape(gh, gw, 4)
    want_d, want_n = full_d[::2, ::2], full_n[::2, ::2]  # GL rows, bottom first: texel c is pixel 2c
    assert want_d.shape == grid_d.shape
    fg = (want_d > 0) & (grid_d > 0)
    assert np.mean((want_d > 0) != (grid_d > 0)) < 0.002  # coverage, to a few edge texels
    rel = np.abs(grid_d - want_d)[fg] / want_d[fg]
    assert np.mean(rel < 1e-5) > 0.995, np.percentile(rel, [50, 99, 99.9])
    assert np.mean(np.abs(grid_n.astype(int) - want_n).max(-1)[fg] <= 1) > 0.995


@pytest.mark.parametrize("name", ["room", "nave", "thin"])
def test_the_ao_resolution_gbuffer_changes_the_half_res_frame_by_rounding_alone(renderer, name):
    scene, cam = scene_camera(load_scene(name))
    from ssao.render.pipeline import ao_gbuffer

    s = RenderSettings(width=320, height=240).with_overrides(half_res=True)  # big enough for nave's triangles
    assert ao_gbuffer(s, 1, triangles=scene.triangle_count)
    a, b = _split(renderer, scene, cam, s, False), _split(renderer, scene, cam, s, True)
    assert "scene3d_ao" in b.timings and "scene3d_ao" not in a.timings
    d = np.abs(a.ao - b.ao)
    assert d.mean() < 1e-3 and np.mean(d > 0.02) < 0.005, (d.mean(), np.mean(d > 0.02))
    c = np.abs(a.scene_color - b.scene_color).max(-1)  # the colour draw covers the crop alone now
    assert np.mean(c > 1e-3) < 0.001 and np.array_equal(a.alpha, b.alpha)
    assert np.allclose(a.depth, b.depth, rtol=1e-4, atol=0)


def test_the_ao_resolution_gbuffer_is_drawn_only_where_the_second_draw_pays(renderer):
    """The AO-resolution G-buffer draws the scene a second time, so it is chosen only where the
    band's pixels the colour draw then skips are at least SECOND_DRAW_PIXELS_PER_TRIANGLE a
    triangle (a heavy mesh at a small size: the panda view at 640x480 was 1.22x slower with
    it); elsewhere the colour draw covers the band and the prepass runs on its grid."""
    from ssao.render.pipeline import SECOND_DRAW_PIXELS_PER_TRIANGLE, ao_gbuffer, render_size

    s = RenderSettings(width=160, height=120).with_overrides(half_res=True)
    w, h = render_size(s)
    most = (w * h - 160 * 120) // SECOND_DRAW_PIXELS_PER_TRIANGLE
    assert ao_gbuffer(s, 1, triangles=most) and not ao_gbuffer(s, 1, triangles=most + 1)
    for name in ("room", "nave"):
        scene, cam = scene_camera(load_scene(name))
        drawn = scene.triangle_count <= most
        frame = renderer.render(scene, cam, s)
        assert ("scene3d_ao" in frame.timings) == drawn and ("grid_depth" in renderer._targets) == drawn
        assert ("thickness" in frame.timings) == (not drawn)
    assert load_scene("room").triangle_count <= most < load_scene("nave").triangle_count  # one of each


@pytest.mark.parametrize("name,grid", [("room", True), ("nave", False)])
def test_the_blur_hands_the_composite_its_texels_normals_bit_for_bit(renderer, name, grid, monkeypatch):
    """A half-res AO blurred at its own resolution comes out of the Y pass with each texel's
    normal packed in its third channel (RGBA32F), and composite_half.comp reads a texel's AO,
    depth and normal in one fetch (AO_NORMALS): the same picture, bit for bit, as fetching
    those normals from the G-buffer, on the AO-resolution G-buffer's path and on the
    prepass's."""
    import ssao.render.pipeline as pipeline
    from ssao.render.passes import composite
    from ssao.render.passes.common import packed_normals_in

    scene, cam = scene_camera(load_scene(name))
    s = RenderSettings(width=160, height=120).with_overrides(half_res=True)
    assert pipeline.ao_gbuffer(s, 1, triangles=scene.triangle_count) == grid
    frames = {}
    for carry in (False, True):
        monkeypatch.setattr(pipeline, "AO_CARRY_OUT", carry)
        frames[carry] = renderer.render(scene, cam, s, read_back="color")
        assert packed_normals_in(renderer.ao_stage._t["ao_blur"]) == carry
    assert composite.AO_NORMALS
    assert np.array_equal(frames[True].color, frames[False].color)
    assert np.array_equal(frames[True].ao, frames[False].ao)
    assert frames[True].ao.min() < 0.9  # occluded somewhere: the normal weights mattered


def test_scene3d_packs_depth_and_normal_for_the_half_res_composite_bit_for_bit(renderer, monkeypatch):
    """With an AO-resolution G-buffer the composite alone reads Scene3D's full-res depth and
    normal, so Scene3D writes them into one RG32F target (PACKED_NORMAL: the normal's 8-bit
    texel packed) and the composite reads a pixel's two in one fetch: the same frame, bit for
    bit, as the two targets, its read-back depth and normals and the baked occlusion too."""
    import ssao.render.pipeline as pipeline

    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=160, height=120).with_overrides(half_res=True)
    assert pipeline.ao_gbuffer(s, 1, triangles=scene.triangle_count)
    frames = {}
    for packed in (False, True):
        monkeypatch.setattr(pipeline, "PACKED_SCENE", packed)
        frames[packed] = renderer.render(scene, cam, s, baked_ao_out=True)
        assert ("normal" in renderer._targets) != packed and renderer._targets["depth"].components == 1 + packed
    a, b = frames[False], frames[True]
    for name in ("color", "ao", "depth", "normal", "scene_color", "alpha", "baked_ao"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.depth > 0).all() and a.ao.min() < 0.9  # an interior: no background
    assert np.allclose(np.linalg.norm(b.normal[b.depth > 0], axis=-1), 1.0, atol=0.02)
