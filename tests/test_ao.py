"""AO engines: HBAO low/normal/high, ray-march, gtao, bitmask, bilateral blur, half resolution. Each test
asserts a property of the image, not a stored number."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import plane_scene
from hbao_reference import hbao_normal
from ssao.render import constants
from ssao.scene.camera import Camera, look_at
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings

SMALL = RenderSettings(width=160, height=120)
ROOM_CORNER = (0.0, 0.0, 0.0)       # scenes/make_scenes.py: floor and both walls meet here
ROOM_OPEN_FLOOR = (3.0, 0.0, 3.0)   # at least 1.5 m from any object

ENGINES = [dict(technique="hbao", quality="low"), dict(technique="hbao", quality="normal"),
           dict(technique="hbao", quality="high"), dict(technique="raymarch"), dict(technique="gtao"),
           dict(technique="bitmask")]


def project(cam, point, w, h):
    """Pixel (col, row from top) of a world point."""
    p = cam.view @ np.array([*point, 1.0])
    c = cam.projection(w / h) @ p
    ndc = c[:2] / c[3]
    return int((ndc[0] * 0.5 + 0.5) * w), int((0.5 - ndc[1] * 0.5) * h)


@pytest.mark.parametrize("engine", ENGINES, ids=lambda e: "-".join(e.values()))
@pytest.mark.parametrize("half_res", [False, True], ids=["full", "half"])
def test_flat_plane_facing_camera_is_unoccluded(renderer, engine, half_res):
    scene = plane_scene(distance=5.0)
    _, cam = scene_camera(scene, scene.camera)
    f = renderer.render(scene, cam, SMALL, radius=1.0, half_res=half_res, **engine)
    assert f.ao.min() > 0.98, f.ao.min()


@pytest.mark.parametrize("engine", ENGINES, ids=lambda e: "-".join(e.values()))
def test_room_inside_corner_darker_than_open_floor(renderer, engine):
    scene, cam = scene_camera(load_scene("room"))
    w, h = 200, 150
    # hbao with the whitepaper's even steps: crowded ones fail low (test_hbao_with_crowded_steps_...)
    even = {"sample_power": 1.0} if engine["technique"] == "hbao" else {}
    f = renderer.render(scene, cam, RenderSettings(width=w, height=h), **engine, **even)
    cx, cy = project(cam, (0.04, 0.0, 0.04), w, h)   # on the floor, just inside the corner
    fx, fy = project(cam, ROOM_OPEN_FLOOR, w, h)
    corner = float(f.ao[cy - 1:cy + 2, cx - 1:cx + 2].mean())
    floor = float(f.ao[fy - 1:fy + 2, fx - 1:fx + 2].mean())
    assert floor > 0.95, floor
    assert corner < floor - 0.25, (corner, floor)


def _world_positions(frame, cam):
    h, w = frame.depth.shape
    proj = cam.projection(w / h)
    xs = (np.arange(w) + 0.5) / w * 2 - 1
    ys = 1 - (np.arange(h) + 0.5) / h * 2
    z = frame.depth
    eye = np.stack([xs[None, :] / proj[0, 0] * z, ys[:, None] / proj[1, 1] * z, -z, np.ones_like(z)], -1)
    return (eye @ cam.pose.T)[..., :3]


def sphere_faceting(renderer, angle_bias, sample_power=1.0):
    """Std of the per-facet mean AO over the upper half of the low-tessellated sphere (away
    from the floor), unblurred: how much the tessellation shows in HBAO's AO (normal quality,
    by default with the whitepaper's even steps)."""
    scene = load_scene("spheres")
    sphere = next(p for n, p, _ in scene.meshes if n == "sphere")
    centre = (sphere.min(axis=0) + sphere.max(axis=0)) / 2
    rad = float((sphere.max(axis=0) - sphere.min(axis=0))[1] / 2)
    scene, cam = scene_camera(scene)
    f = renderer.render(scene, cam, RenderSettings(width=320, height=240), technique="hbao", quality="normal",
                        angle_bias=angle_bias, sample_power=sample_power, blur=False)
    wp = _world_positions(f, cam)
    m = (f.depth > 0) & (np.linalg.norm(wp - centre, axis=-1) < 1.1 * rad) & (wp[..., 1] > centre[1] + 0.15 * rad)
    key = np.round(f.normal[m] * 8).astype(int)  # facets have one normal each
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    means = np.bincount(inv.ravel(), f.ao[m]) / cnt
    big = cnt >= 10
    assert big.sum() >= 10
    return float(means[big].std())


FACETING_BOUND = 0.003  # measured: ~0.0019 at 30 deg, ~0.0046 at 0 deg (320x240, normal quality)


def test_angle_bias_removes_faceting_on_low_tess_sphere(renderer):
    biased = sphere_faceting(renderer, 30.0)
    unbiased = sphere_faceting(renderer, 0.0)
    assert biased < FACETING_BOUND < unbiased, (biased, unbiased)


def test_hbao_keeps_even_steps_by_default_so_open_floors_stay_open_and_the_bias_removes_faceting(renderer):
    """The crowded steps tuned for the slice engines are not HBAO's default: its angle bias,
    tangent and both-way horizons are made for even steps (crowded at 1.75: open floor 0.936
    at low quality, faceting 0.035 at normal)."""
    scene, cam = scene_camera(load_scene("room"))
    w, h = 200, 150
    s = RenderSettings(width=w, height=h).with_overrides(technique="hbao")
    assert s.ao.power == 1.0 and RenderSettings().ao.power > 1.0
    f = renderer.render(scene, cam, s, quality="low")
    fx, fy = project(cam, ROOM_OPEN_FLOOR, w, h)
    floor = float(f.ao[fy - 1:fy + 2, fx - 1:fx + 2].mean())
    biased = sphere_faceting(renderer, 30.0, None)
    assert floor > 0.95 and biased < FACETING_BOUND, (floor, biased)


# Mean |difference| over foreground pixels; measured on llvmpipe at 160x120: normal-high
# 0.008, normal-raymarch 0.007, high-raymarch ~0.008.
AGREEMENT_BOUND = 0.02


def test_hbao_normal_high_and_raymarch_agree_on_room(renderer):
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=160, height=120).with_overrides(technique="hbao")
    normal = renderer.render(scene, cam, s, quality="normal")
    high = renderer.render(scene, cam, s, quality="high")
    ray = renderer.render(scene, cam, s, technique="raymarch", directions=16, rays_per_dir=8, steps=32)
    fg = normal.depth > 0
    d_nh = float(np.abs(normal.ao - high.ao)[fg].mean())
    d_nr = float(np.abs(normal.ao - ray.ao)[fg].mean())
    d_hr = float(np.abs(high.ao - ray.ao)[fg].mean())
    assert max(d_nh, d_nr, d_hr) < AGREEMENT_BOUND, (d_nh, d_nr, d_hr)


@pytest.mark.parametrize("size", [(160, 120), (161, 119), (101, 77)])
def test_half_res_agrees_with_full_res_and_borders_are_valid(renderer, size):
    w, h = size
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=w, height=h)
    full = renderer.render(scene, cam, s).ao
    half = renderer.render(scene, cam, s, half_res=True).ao
    assert half.shape == (h, w)
    assert np.isfinite(half).all() and half.min() >= 0 and half.max() <= 1
    assert float(np.abs(full - half).mean()) < 0.03
    # No black lines or shifts at the borders: each border row/column matches full res.
    for edge_h, edge_f in [(half[0], full[0]), (half[-1], full[-1]), (half[:, 0], full[:, 0]), (half[:, -1], full[:, -1])]:
        assert float(np.abs(edge_h - edge_f).mean()) < 0.06
        assert edge_h.min() > 0.2  # a black line would be ~0
    # And no row/column shift: the image correlates best at zero offset.
    def err(dx, dy):
        a = full[2:-2, 2:-2]
        b = np.roll(np.roll(half, dy, 0), dx, 1)[2:-2, 2:-2]
        return float(np.abs(a - b).mean())
    assert err(0, 0) <= min(err(1, 0), err(-1, 0), err(0, 1), err(0, -1))


def test_two_renders_are_bit_identical(renderer):
    scene, cam = scene_camera(load_scene("nave"))
    a = renderer.render(scene, cam, SMALL, half_res=True)
    b = renderer.render(scene, cam, SMALL, half_res=True)
    assert np.array_equal(a.ao, b.ao) and np.array_equal(a.color, b.color)
    c = renderer.render(scene, cam, SMALL, half_res=True, seed=7)
    assert not np.array_equal(a.ao, c.ao)  # the seed really drives the jitter


def test_numpy_reference_matches_glsl_normal_quality(renderer):
    scene, cam = scene_camera(load_scene("room"))
    w, h = 64, 48
    # The reference marches the buffers it is given with even steps: no guard band, power 1.
    s = RenderSettings(width=w, height=h, guard_band=0.0).with_overrides(
        technique="hbao", quality="normal", sample_power=1.0, blur=False, directions=8, steps=6)
    f = renderer.render(scene, cam, s)
    jitter = constants.jitter_data(s.ao.seed, s.ao.directions)
    radius = constants.ao_radius(s.ao, scene.diagonal)
    ref = hbao_normal(f.depth[::-1], f.normal[::-1], cam.projection(w / h), jitter, radius=radius,
                      directions=8, steps=6, angle_bias_deg=s.hbao.angle_bias, attenuation=s.ao.attenuation,
                      contrast=s.ao.contrast)[::-1]
    diff = np.abs(ref - f.ao_raw)
    assert f.ao_raw.min() < 0.8  # the comparison covers real occlusion
    assert np.percentile(diff, 99) <= 2 / 255 and diff.mean() < 0.5 / 255, (diff.max(), diff.mean())


def test_blur_sharpness_zero_is_gaussian_and_sharpness_keeps_edges(renderer):
    scene, cam = scene_camera(load_scene("spheres"))
    raw = renderer.render(scene, cam, SMALL, blur=False)
    sharp = renderer.render(scene, cam, SMALL)
    soft = renderer.render(scene, cam, SMALL, blur_sharpness=0.0)
    fg = raw.depth > 0
    # Blur reduces noise: neighbouring-pixel differences shrink.
    def roughness(a):
        return float(np.abs(np.diff(a, axis=1))[fg[:, 1:] & fg[:, :-1]].mean())
    assert roughness(sharp.ao) < roughness(raw.ao)
    # A pure Gaussian bleeds the dark contact shadows onto the background sky and across
    # silhouettes more than the depth-aware blur does: compare at silhouette pixels.
    d = raw.depth
    edge = np.zeros_like(fg)
    edge[:, 1:] |= np.abs(np.diff(d, axis=1)) > 0.1 * np.maximum(d[:, 1:], 1e-6)
    edge &= fg
    assert edge.sum() > 20
    assert float(np.abs(soft.ao - raw.ao)[edge].mean()) > float(np.abs(sharp.ao - raw.ao)[edge].mean())


def test_blur_depth_weight_is_scale_invariant(renderer):
    """Scaling the scene and camera together leaves the blurred AO unchanged."""
    scene0 = load_scene("room")
    _, cam0 = scene_camera(scene0)
    out = []
    for k in (1.0, 10.0):
        from ssao.scene.scene import Scene
        sc = Scene([(n, p * np.float32(k), i) for n, p, i in scene0.meshes], None, "room")
        pose = cam0.pose.copy()
        pose[:3, 3] *= k
        _, cam = scene_camera(sc, Camera(pose=pose, yfov=cam0.yfov))
        out.append(renderer.render(sc, cam, SMALL).ao)
    assert float(np.abs(out[0] - out[1]).max()) < 0.02


def test_orthographic_camera(renderer):
    """Ortho: the radius is not divided by depth, so moving the camera back changes nothing."""
    scene = load_scene("room")
    aos = []
    for dist in (8.0, 16.0):
        eye = np.array([1.0, 1.0, 1.0]) * dist / math.sqrt(3) + np.array([1.5, 0.0, 1.5])
        cam = Camera(pose=look_at(eye, (1.5, 0.0, 1.5)), kind="orthographic", ymag=3.0)
        _, cam = scene_camera(scene, cam)
        f = renderer.render(scene, cam, SMALL)
        aos.append(f)
    assert float(np.abs(aos[0].ao - aos[1].ao).mean()) < 0.01
    f = aos[0]
    cx, cy = project(f.camera, (0.04, 0.0, 0.04), 160, 120)
    fx, fy = project(f.camera, ROOM_OPEN_FLOOR, 160, 120)
    assert f.ao[cy, cx] < f.ao[fy, fx] - 0.2
    # And a plane facing an ortho camera is unoccluded.
    plane = plane_scene(5.0)
    _, oc = scene_camera(plane, Camera(pose=np.eye(4), kind="orthographic", ymag=2.0))
    assert renderer.render(plane, oc, SMALL, radius=0.5).ao.min() > 0.98


def test_presets_reproduce_whitepaper_configurations():
    from ssao.render.settings import apply_flat, bundled_presets, load_preset

    presets = bundled_presets()
    for name, (d, st) in {"6x6": (6, 6), "8x8": (8, 8), "12x6": (12, 6), "16x8": (16, 8)}.items():
        s = apply_flat(RenderSettings(), load_preset(name))
        assert (s.ao.directions, s.ao.steps) == (d, st)
    assert set(presets) >= {"6x6", "8x8", "12x6", "16x8"}


def test_raymarch_converges(renderer):
    """Documented in README: past 16 directions x 8 rays x 32 steps the reference stops changing."""
    scene, cam = scene_camera(load_scene("room"))
    a = renderer.render(scene, cam, SMALL, technique="raymarch", directions=16, rays_per_dir=8, steps=32).ao
    b = renderer.render(scene, cam, SMALL, technique="raymarch", directions=32, rays_per_dir=16, steps=32).ao
    c = renderer.render(scene, cam, SMALL, technique="raymarch", directions=4, rays_per_dir=2, steps=4).ao
    fg = a < 1.0
    assert float(np.abs(a - b)[fg].mean()) < 0.002
    assert float(np.abs(a - c)[fg].mean()) > float(np.abs(a - b)[fg].mean())  # and it does move before that
