"""The slice engines, gtao and the visibility bitmask (issue 18): analytic cases (an open
plane, the 90-degree crease), a thin pole in front of a wall against the ray-traced truth,
agreement with a numpy restatement (tests/slices_reference.py), bent normals, settings and
the command line. Small sizes; no timings."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import plane_scene, run_cli
from test_ao import _world_positions
from slices_reference import bitmask as bitmask_ref
from slices_reference import gtao as gtao_ref
from ssao.render import constants
from ssao.scene.camera import Camera, look_at
from ssao.errors import UserError
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import from_arrays, load_scene
from ssao.render.settings import DEFAULT_SLICE_CONTRAST, DEFAULT_SLICE_QUALITY, SLICE_QUALITIES, RenderSettings

ENGINES = ("gtao", "bitmask")
SMALL = RenderSettings(width=160, height=120)


def quad(a, b, c, d):
    return np.array([a, b, c, d], np.float32), np.array([[0, 1, 2], [0, 2, 3]], np.uint32)


def merge(*parts):
    pos, idx, base = [], [], 0
    for p, i in parts:
        pos.append(p)
        idx.append(i + base)
        base += len(p)
    return np.concatenate(pos), np.concatenate(idx)


def world_positions(frame):
    """(H, W, 3) world positions of the frame's pixels (perspective camera)."""
    return _world_positions(frame, frame.camera)


# --- an open plane is unoccluded ----------------------------------------------------------------

@pytest.mark.parametrize("technique", ENGINES)
@pytest.mark.parametrize("view", ["facing", "tilted", "ortho"])
def test_open_plane_gives_one(renderer, technique, view):
    """Visible measure over the open hemisphere's: 1 on any open plane, facing the camera or
    seen at 60 degrees from its normal, perspective or orthographic."""
    if view == "tilted":  # a floor seen from 2 m up, looking 30 degrees down
        scene = from_arrays(*quad((-50, 0, 50), (50, 0, 50), (50, 0, -50), (-50, 0, -50)), "floor")
        cam = Camera(pose=look_at((0, 2, 0), (0, 0, -2 / math.tan(math.radians(30)))))
    else:
        scene = plane_scene(5.0)
        cam = (Camera(pose=np.eye(4), kind="orthographic", ymag=2.0) if view == "ortho" else scene.camera)
    _, cam = scene_camera(scene, cam)
    f = renderer.render(scene, cam, SMALL, technique=technique, radius=0.5, blur=False)
    fg = f.depth > 0
    assert fg.mean() > 0.4
    assert f.ao_raw[fg].min() > 0.995, f.ao_raw[fg].min()


# --- the 90-degree crease --------------------------------------------------------------------------

def crease_frame(renderer, technique, bent_normals=False, **over):
    """A floor (y = 0, x > 0) meeting a wall (x = 0, y > 0) along the z axis, seen across the
    crease; R = 0.5, so the planes reach far past R."""
    floor = quad((0, 0, 20), (20, 0, 20), (20, 0, -20), (0, 0, -20))
    wall = quad((0, 0, 20), (0, 0, -20), (0, 20, -20), (0, 20, 20))
    scene = from_arrays(*merge(floor, wall), "crease")
    _, cam = scene_camera(scene, Camera(pose=look_at((2.0, 1.5, 0.3), (0.0, 0.0, 0.0)), yfov=math.radians(50)))
    s = RenderSettings(width=160, height=120).with_overrides(technique=technique, radius=0.5, contrast=1.0, **over)
    return renderer.render(scene, cam, s, bent_normals=bent_normals), 0.5


def crease_truth(eps):
    """Cosine-weighted visibility within R of a point at distance eps R from a perpendicular
    infinite plane: the occluded directions are those with omega_x < -eps, a segment of the
    projected unit disk."""
    e = np.clip(eps, 0, 1)
    return 1 - (np.arccos(e) - e * np.sqrt(1 - e * e)) / math.pi


@pytest.mark.parametrize("technique", ENGINES)
def test_crease_line_is_half_occluded_and_follows_the_analytic_profile(renderer, technique):
    f, radius = crease_frame(renderer, technique, blur=False, quality="ultra")
    wp = world_positions(f)
    fg = f.depth > 0
    # distance to the other plane: floor pixels (y ~ 0) to the wall, wall pixels to the floor
    on_floor = fg & (np.abs(wp[..., 1]) < 1e-3)
    on_wall = fg & (np.abs(wp[..., 0]) < 1e-3) & ~on_floor
    dist = np.where(on_floor, wp[..., 0], wp[..., 1])
    band = (on_floor | on_wall) & (np.abs(wp[..., 2]) < 1.0)
    line = band & (dist < 0.03 * radius)
    assert line.sum() > 20
    assert abs(float(f.ao_raw[line].mean()) - 0.5) < 0.03, float(f.ao_raw[line].mean())
    near = band & (dist < 0.8 * radius)
    err = np.abs(f.ao_raw - crease_truth(dist / radius))[near]
    assert near.sum() > 500 and err.mean() < 0.03, err.mean()
    far = band & (dist > 1.2 * radius)
    assert f.ao_raw[far].min() > 0.99


# --- a thin pole in front of a wall --------------------------------------------------------------

def pole_scene():
    """A wall at z = -6 and a 10 cm square pole 0.7 m in front of it, camera at the origin."""
    wall = quad((-20, -20, -6), (20, -20, -6), (20, 20, -6), (-20, 20, -6))
    x0, x1, z0, z1 = -0.05, 0.05, -5.3, -5.2
    box = np.array([[x, y, z] for x in (x0, x1) for y in (-3, 3) for z in (z0, z1)], np.float32)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                      [1, 5, 7], [1, 7, 3], [0, 2, 6], [0, 6, 4]], np.uint32)
    return from_arrays(*merge(wall, (box, faces)), "pole", Camera(pose=np.eye(4)))


def test_thin_pole_near_a_wall_darker_with_gtao_than_bitmask_and_bitmask_nearer_the_truth(renderer):
    pytest.importorskip("embreex")
    from ssao.evaluation.reference import reference_for

    scene = pole_scene()
    _, cam = scene_camera(scene, scene.camera)
    s = RenderSettings(width=96, height=72).with_overrides(radius=1.0, blur=False, contrast=1.0)  # calibrated
    g = renderer.render(scene, cam, s, technique="gtao")
    b = renderer.render(scene, cam, s, technique="bitmask")
    truth = reference_for(scene, cam, s, spp=64, seed=0)
    wp = world_positions(g)
    # the wall beside the pole, where the pole is within R
    beside = (np.abs(wp[..., 2] + 6) < 1e-3) & (np.abs(wp[..., 0]) > 0.1) & (np.abs(wp[..., 0]) < 0.6)
    beside &= np.abs(wp[..., 1]) < 2.0
    assert beside.sum() > 100
    gm, bm, tm = (float(a[beside].mean()) for a in (g.ao_raw, b.ao_raw, truth.ao))
    assert gm < bm - 0.1, (gm, bm, tm)
    assert abs(bm - tm) < abs(gm - tm) / 2, (gm, bm, tm)


def test_bitmask_with_infinite_thickness_reproduces_gtao(renderer):
    """A thickness far beyond R makes every sample infinitely deep: gtao's horizons, to the
    sector quantization (gtao without falloff, the bitmask has none)."""
    scene, cam = scene_camera(load_scene("room"))
    s = SMALL.with_overrides(blur=False, contrast=1.0)
    g = renderer.render(scene, cam, s, technique="gtao", falloff_range=0.0).ao_raw
    b = renderer.render(scene, cam, s, technique="bitmask", thickness=1e6, adaptive_thickness=False).ao_raw
    assert g.min() < 0.6
    assert float(np.abs(g - b).mean()) < 0.005 and np.percentile(np.abs(g - b), 99) < 0.05


# --- the numpy restatements ------------------------------------------------------------------------

@pytest.mark.parametrize("technique,over", [
    ("gtao", dict(quality="medium")),
    ("gtao", dict(directions=3, steps=5, falloff_range=0.6, thin_occluder_compensation=0.5, sample_power=1.0)),
    ("bitmask", dict(quality="medium")),
    ("bitmask", dict(directions=3, steps=5, adaptive_thickness=False, sample_power=1.0)),
    ("bitmask", dict(directions=2, steps=7, sample_power=3.0)),
], ids=["gtao-medium", "gtao-3x5-toc-even", "bitmask-medium", "bitmask-3x5-fixed-even", "bitmask-2x7-power3"])
@pytest.mark.parametrize("name", ["room", "thin"])
def test_glsl_agrees_with_numpy_restatement(renderer, technique, over, name):
    scene, cam = scene_camera(load_scene(name))
    w, h = 64, 48
    # No guard band: the restatements march the buffers they are given.
    s = RenderSettings(width=w, height=h, guard_band=0.0).with_overrides(technique=technique, blur=False, **over)
    f = renderer.render(scene, cam, s)
    jitter = constants.jitter_data(s.ao.seed, constants.slice_pattern(s.ao, s.gtao).directions)
    radius = constants.ao_radius(s.ao, scene.diagonal)
    slices, steps = s.gtao.level(technique)
    args = (f.depth[::-1], f.normal[::-1], cam.projection(w / h), jitter)
    if technique == "gtao":
        ref = gtao_ref(*args, radius=radius, slices=slices, steps=steps, falloff_range=s.gtao.falloff_range,
                       toc=s.gtao.thin_occluder_compensation, contrast=s.gtao.contrast_for(technique),
                       sample_power=s.ao.power)
    else:
        ref = bitmask_ref(*args, radius=radius, slices=slices, steps=steps, contrast=s.gtao.contrast_for(technique),
                          thickness=constants.bitmask_thickness(s.gtao, radius), adaptive=s.gtao.adaptive_thickness,
                          sample_power=s.ao.power)
    diff = np.abs(ref[::-1] - f.ao_raw)
    assert f.ao_raw.min() < 0.7  # the comparison covers real occlusion
    # gtao: float rounding; bitmask: a sample's end sector can round the other way, and one
    # sector is at most 8 % of a slice's open measure (slices_reference.sector_measures),
    # about 0.05 of a two-slice pixel's AO at contrast 1.3
    assert np.percentile(diff, 99) < 1e-3 and diff.mean() < 2e-4 and diff.max() < 0.06, \
        (diff.max(), np.percentile(diff, 99), diff.mean())


@pytest.mark.parametrize("technique", ["hbao", "gtao", "bitmask"])
def test_a_power_in_quarters_renders_as_pow_does(renderer, technique):
    """SAMPLE_POWER_Q's product of t, sqrt t and its root (1.75, 2: common/hbao_pattern.glsl)
    places the steps where pow does: a power a millionth off, which takes the pow path, gives
    the same AO, and both differ from the even steps."""
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=64, height=48, guard_band=0.0).with_overrides(technique=technique, blur=False)
    even = renderer.render(scene, cam, s, sample_power=1.0).ao_raw
    for p in (1.75, 2.0):
        assert "SAMPLE_POWER_Q" in constants.sample_power_define(s.with_overrides(sample_power=p).ao)
        assert "SAMPLE_POWER_Q" not in constants.sample_power_define(s.with_overrides(sample_power=p + 1e-6).ao)
        q = renderer.render(scene, cam, s, sample_power=p).ao_raw
        assert np.abs(q - even).mean() > 1e-3  # the power moves the steps
        # measured: identical on llvmpipe (the snapped texels are the same)
        assert np.abs(q - renderer.render(scene, cam, s, sample_power=p + 1e-6).ao_raw).max() < 1e-3


# --- determinism, resolutions, MSAA -------------------------------------------------------------

@pytest.mark.parametrize("technique", ENGINES)
def test_bit_identical_renders_and_the_seed_drives_the_jitter(renderer, technique):
    scene, cam = scene_camera(load_scene("nave"))
    s = SMALL.with_overrides(technique=technique)
    a = renderer.render(scene, cam, s, bent_normals=True)
    b = renderer.render(scene, cam, s, bent_normals=True)
    assert np.array_equal(a.ao, b.ao) and np.array_equal(a.bent_normal, b.bent_normal)
    assert not np.array_equal(a.ao_raw, renderer.render(scene, cam, s, seed=3).ao_raw)


@pytest.mark.parametrize("technique", ENGINES)
def test_half_res_and_msaa_agree_with_full_res(renderer, technique):
    scene, cam = scene_camera(load_scene("room"))
    s = SMALL.with_overrides(technique=technique)
    full = renderer.render(scene, cam, s).ao
    half = renderer.render(scene, cam, s, half_res=True).ao
    msaa = renderer.render(scene, cam, s, msaa="4")
    assert msaa.edges is not None
    fg = full < 1.0
    assert float(np.abs(full - half)[fg].mean()) < 0.03
    assert float(np.abs(full - msaa.ao)[fg].mean()) < 0.03


# --- bent normals ------------------------------------------------------------------------------------

@pytest.mark.parametrize("technique", ENGINES)
def test_bent_normals(renderer, technique):
    """Open plane: the bent normal is the normal. Crease: it leans away from the other plane to
    the cosine-weighted mean direction of the open quarter space, atan(4 / (3 pi) / (2 / 3)) =
    32.5 degrees from the normal (the centroid of a half disk, projected)."""
    scene = plane_scene(5.0)
    _, cam = scene_camera(scene, scene.camera)
    f = renderer.render(scene, cam, SMALL, technique=technique, radius=0.5, bent_normals=True, quality="ultra")
    fg = f.depth > 0
    assert np.allclose(np.linalg.norm(f.bent_normal[fg], axis=-1), 1, atol=1e-4)
    assert (np.sum(f.bent_normal * f.normal, -1)[fg] > 0.99).all()
    assert (f.bent_normal[~fg] == 0).all()
    # The default level's two slices integrate the azimuth at two angles only: away from the
    # view axis the slices' arcs differ with the angle, so a pixel's bent normal is off by up to
    # ~10 degrees (measured: cos 0.9835 at the image's edge; ultra's four slices: 0.996), and
    # right on average.
    cos = np.sum(renderer.render(scene, cam, SMALL, technique=technique, radius=0.5, bent_normals=True).bent_normal
                 * f.normal, -1)[fg]
    assert cos.min() > 0.98 and cos.mean() > 0.998, (cos.min(), cos.mean())
    c, _ = crease_frame(renderer, technique, bent_normals=True, blur=False)
    wp = world_positions(c)
    world_bent = c.bent_normal @ c.camera.pose[:3, :3].T
    line = (c.depth > 0) & (np.abs(wp[..., 1]) < 1e-3) & (wp[..., 0] < 0.01) & (np.abs(wp[..., 2]) < 1)
    assert line.sum() > 10
    lean = np.degrees(np.arctan2(world_bent[line][:, 0], world_bent[line][:, 1]))
    assert abs(float(np.median(lean)) - 32.5) < 4, np.median(lean)


def test_bent_normals_need_a_slice_engine(renderer):
    scene, cam = scene_camera(load_scene("room"))
    with pytest.raises(UserError, match="bent normals"):
        renderer.render(scene, cam, SMALL, technique="hbao", bent_normals=True)


# --- settings --------------------------------------------------------------------------------------

def test_quality_names_levels_and_explicit_overrides():
    base = RenderSettings()
    assert (base.ao.directions, base.ao.steps, base.hbao.quality) == (16, 8, "normal")  # whitepaper HBAO
    g = base.with_overrides(technique="gtao")
    assert g.hbao == base.hbao and g.gtao.quality is None
    for tech in ENGINES:  # each engine's default level
        assert g.gtao.level(tech) == SLICE_QUALITIES[DEFAULT_SLICE_QUALITY[tech]]
    assert base.with_overrides(technique="gtao", quality="ultra").gtao.level("gtao") == SLICE_QUALITIES["ultra"]
    low = SLICE_QUALITIES["low"]
    assert base.with_overrides(technique="bitmask", quality="low", directions=5).gtao.level("bitmask") == (5, low[1])
    over = base.with_overrides(technique="gtao", directions=3, steps=7)
    assert over.gtao.level("gtao") == (3, 7) and (over.ao.directions, over.ao.steps) == (3, 7)
    with pytest.raises(UserError, match="low, normal, high for hbao"):
        base.with_overrides(technique="hbao", quality="ultra")
    with pytest.raises(UserError, match="low, medium, high, ultra for gtao"):
        base.with_overrides(technique="gtao", quality="normal")
    assert base.with_overrides(technique="hbao", directions=32).ao.directions == 32  # HBAO's range stands
    with pytest.raises(UserError, match=r"\[1, 16\] for gtao"):
        base.with_overrides(technique="gtao", directions=17)
    assert base.with_overrides(technique="gtao").gtao.contrast_for("gtao") == DEFAULT_SLICE_CONTRAST["gtao"] == 1.0
    assert base.with_overrides(contrast=1.2).gtao.contrast_for("bitmask") == 1.2


def test_thickness_default_is_a_fraction_of_the_radius():
    s = RenderSettings().with_overrides(technique="bitmask")
    from ssao.render.settings import THICKNESS_FRACTION

    assert constants.bitmask_thickness(s.gtao, 2.0) == pytest.approx(2.0 * THICKNESS_FRACTION)
    assert constants.bitmask_thickness(s.with_overrides(thickness_fraction=0.05).gtao, 2.0) == pytest.approx(0.1)
    # an explicit thickness wins over the fraction
    assert constants.bitmask_thickness(s.with_overrides(thickness=0.3, thickness_fraction=0.05).gtao, 2.0) == 0.3
    with pytest.raises(UserError, match="thickness"):
        s.with_overrides(thickness=0.0)
    with pytest.raises(UserError, match="thickness_fraction"):
        s.with_overrides(thickness_fraction=0.0)


@pytest.mark.parametrize("args,msg", [
    (["--technique", "hbao", "--quality", "ultra"], "for hbao"),
    (["--technique", "gtao", "--quality", "normal"], "for gtao and bitmask"),
    (["--technique", "hbao", "--bent-normal-out", "{tmp}/b.exr"], "--bent-normal-out needs --technique"),
    (["--technique", "bitmask", "--thickness", "-1"], "thickness"),
    (["--technique", "gtao", "--falloff-range", "2"], "falloff_range"),
])
def test_cli_bad_input_is_one_error_line(tmp_path, args, msg):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    r = run_cli("render", "room", "--size", "32x24", "-o", tmp_path / "x.png", *args)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("error:") and len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_render_writes_bent_normals(tmp_path, renderer):
    """--bent-normal-out writes the frame's bent normals (raw in EXR, n*0.5+0.5 in PNG): the
    Python API's for the same settings, not the plain normals, which they leave where occluded."""
    from ssao.images.io import read_image

    out, bent, png = tmp_path / "x.png", tmp_path / "bent.exr", tmp_path / "bent.png"
    for path in (bent, png):
        r = run_cli("render", "room", "--size", "48x36", "-o", out, "--technique", "bitmask", "--bent-normal-out",
                    path, "--half-res")
        assert r.returncode == 0, r.stderr
    b = read_image(bent)
    assert b.shape == (36, 48, 3)
    n = np.linalg.norm(b, axis=-1)
    assert ((np.abs(n - 1) < 1e-3) | (n == 0)).all() and (n > 0).mean() > 0.5
    scene, cam = scene_camera(load_scene("room"))
    f = renderer.render(scene, cam, RenderSettings(width=48, height=36).with_overrides(technique="bitmask",
                                                                                       half_res=True),
                        bent_normals=True)
    assert np.array_equal(b, f.bent_normal)
    fg = f.depth > 0
    want = np.where(fg[..., None], np.rint(np.clip(f.bent_normal * 0.5 + 0.5, 0, 1) * 255) / 255, 0)
    assert np.abs(read_image(png) - want).max() < 1e-6
    occluded = fg & (f.ao < np.percentile(f.ao[fg], 5))  # the darkest twentieth
    assert occluded.sum() > 10
    # where the AO is dark the bent normal leans off the surface normal, by degrees on average
    cos = np.sum(b * f.normal / np.linalg.norm(f.normal, axis=-1, keepdims=True).clip(1e-6), -1)
    assert np.degrees(np.arccos(np.clip(cos[occluded], -1, 1))).mean() > 5


def test_dual_layer_hook_takes_the_backs_from_a_second_depth_layer(renderer):
    """bitmask.frag with DUAL_LAYER: a sample's back is the second layer's depth where there is
    a back face there (the peel stores those negated; here the first layer pushed far back:
    infinitely deep, as gtao) and the thickness where there is none (0: the plain bitmask)."""
    import moderngl

    from ssao.apps.bench import KernelPair
    from ssao.render.passes.common import draw_fullscreen, fullscreen_spec

    scene, cam = scene_camera(load_scene("room"))
    # No guard band: the hook's pass runs on the frame's own buffers alone.
    s = SMALL.with_overrides(technique="bitmask", blur=False, adaptive_thickness=False, guard_band=0.0)
    f = renderer.render(scene, cam, s)
    pair = KernelPair(renderer, f, cam, s)
    ctx = renderer.ctx
    try:
        spec = fullscreen_spec("bitmask.frag", **constants.bitmask_defines(s.ao, s.gtao, dual_layer=True))
        uniforms = constants.bitmask_uniforms(s.ao, s.gtao, f.radius, cam, *s.size)
        out = {}
        for name, layer2 in (("none", np.zeros_like(f.depth)), ("far", np.where(f.depth > 0, -(f.depth + 1e6), 0))):
            tex = ctx.texture(s.size, 1, np.ascontiguousarray(layer2[::-1], np.float32).tobytes(), dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            draw_fullscreen(renderer.lib, spec, pair.fbo, {"u_depth": pair.depth, "u_normal": pair.normal,
                                                          "u_jitter": pair.jitter, "u_depth2": tex}, uniforms)
            out[name] = pair.read()
            tex.release()
    finally:
        pair.release()
    assert np.array_equal(out["none"], f.ao_raw)
    deep = renderer.render(scene, cam, s, thickness=1e6).ao_raw
    assert float(np.abs(out["far"] - deep).mean()) < 1e-3 and out["far"].mean() < f.ao_raw.mean() - 0.005
