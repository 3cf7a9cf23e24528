"""The ray-traced ground truth (ssao.evaluation.reference): analytic cases within the stated noise,
depth agreement with the GL renderer, determinism, and the `ssao reference` command."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("embreex")

from conftest import plane_scene, run_cli  # noqa: E402

from ssao.evaluation import reference  # noqa: E402
from ssao.scene.camera import Camera, fit_clip_planes, look_at  # noqa: E402
from ssao.scene.scene import Scene  # noqa: E402


def quad(corners):
    """Two triangles of a planar quad given counter-clockwise."""
    return np.asarray(corners, dtype=np.float32), np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)


def scene_of(*quads, camera=None) -> Scene:
    meshes = [(f"q{i}", p, idx) for i, (p, idx) in enumerate(quads)]
    return Scene(meshes, camera, "test")


def with_clip(scene: Scene, cam: Camera) -> Camera:
    return fit_clip_planes(cam, scene.bounds)


# --- analytic cases -------------------------------------------------------------------------

@pytest.mark.parametrize("weighting", ["cosine", "falloff"])
def test_flat_plane_is_unoccluded(weighting):
    scene = plane_scene()
    cam = with_clip(scene, scene.camera)
    res = reference.reference_ao(scene, cam, 64, 48, radius=7.0, spp=16, weighting=weighting)
    assert res.foreground.all()
    assert np.all(res.ao == 1.0)
    assert np.all(res.stderr == 0.0) and res.noise == 0.0


def slab_scene(c=1.0, half=20.0):
    """A floor at y = 0 and a ceiling at y = c, both much wider than R plus the visible patch,
    and a camera between them looking straight down at the floor."""
    floor = quad([[-half, 0, -half], [-half, 0, half], [half, 0, half], [half, 0, -half]])
    ceil = quad([[-half, c, -half], [half, c, -half], [half, c, half], [-half, c, half]])
    scene = scene_of(floor, ceil)
    cam = Camera(pose=look_at((0.0, 0.5 * c, 0.0), (0.0, 0.0, 0.0)), yfov=math.radians(50))
    return scene, with_clip(scene, cam)


# Floor point under a parallel ceiling at height c, rays of length R > c. A ray at polar
# angle theta (mu = cos theta) hits the ceiling at distance d = c / mu, within R iff mu > mu0 = c/R.
#  cosine: occlusion = integral over mu in (mu0, 1) of the cosine density 2 mu dmu = 1 - mu0^2,
#          so AO = mu0^2; per ray a Bernoulli(1 - mu0^2) variable.
#  falloff (uniform solid angle, dw = 2 pi dmu, normalised by 2 pi): a hit counts
#          1 - W0 d^2/R^2 = 1 - W0 mu0^2/mu^2; occlusion = (1 - mu0) - W0 mu0^2 (1/mu0 - 1)
#          = (1 - mu0) - W0 mu0 (1 - mu0); W0 = 1 gives (1 - mu0)^2, W0 = 0 gives 1 - mu0.
#          Second moment E[o^2] = integral (1 - W0 mu0^2/mu^2)^2 dmu
#          = (1 - mu0) - 2 W0 mu0 (1 - mu0) + W0^2 mu0 (1 - mu0^3) / 3.
def slab_expected(weighting, mu0, w0):
    if weighting == "cosine":
        p = 1.0 - mu0 ** 2
        return 1.0 - p, math.sqrt(p * (1 - p))
    mean = (1 - mu0) - w0 * mu0 * (1 - mu0)
    m2 = (1 - mu0) - 2 * w0 * mu0 * (1 - mu0) + w0 ** 2 * mu0 * (1 - mu0 ** 3) / 3
    return 1.0 - mean, math.sqrt(m2 - mean ** 2)


@pytest.mark.parametrize("weighting,w0", [("cosine", 1.0), ("falloff", 1.0), ("falloff", 0.0)])
def test_slab_matches_analytic_within_noise(weighting, w0):
    c, radius, spp = 1.0, 2.0, 32
    scene, cam = slab_scene(c)
    res = reference.reference_ao(scene, cam, 80, 60, radius=radius, spp=spp, weighting=weighting,
                                 attenuation=w0, seed=3)
    fg = res.foreground
    assert fg.all()
    assert np.allclose(res.normal[fg], [0, 1, 0])
    expected, sigma = slab_expected(weighting, c / radius, w0)
    ao = res.ao[fg].astype(np.float64)
    n = ao.size
    # The mean over n independent pixels is within 4 standard errors of the mean.
    se_mean = math.sqrt(np.mean(res.stderr[fg].astype(np.float64) ** 2) / n)
    assert abs(ao.mean() - expected) < 4 * se_mean, (ao.mean(), expected, se_mean)
    # The stated noise is honest: the printed mean SE is the analytic sigma / sqrt(spp) (the
    # sample SD of 32 draws is slightly biased low, hence 10%), and per-pixel errors scaled
    # by the analytic SE have mean square 1 (chi-square with n dof: sd sqrt(2/n) = 0.02).
    assert res.noise == pytest.approx(sigma / math.sqrt(spp), rel=0.1)
    z2 = np.mean((ao - expected) ** 2) / (sigma ** 2 / spp)
    assert 0.9 < z2 < 1.1, z2


def lambert_form_factor(points, normal, polygon):
    """Form factor from differential areas at `points` (N,3) with unit `normal` to a polygon
    (K,3) wholly above their tangent planes: Lambert's contour integral
    F = (1/2pi) |sum_i angle(r_i, r_i+1) * n . unit(r_i x r_i+1)|, r_i = vertex_i - point."""
    r = polygon[None, :, :] - points[:, None, :]
    r /= np.linalg.norm(r, axis=2, keepdims=True)
    r1 = np.roll(r, -1, axis=1)
    cross = np.cross(r, r1)
    length = np.linalg.norm(cross, axis=2, keepdims=True)
    gamma = np.arccos(np.clip(np.sum(r * r1, axis=2), -1, 1))
    unit = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    return np.abs(np.sum(gamma * (unit @ normal), axis=1)) / (2 * math.pi)


def test_crease_of_perpendicular_planes_matches_lambert():
    # A floor (y = 0, x in [-3, 3], z in [-3, 0]) meeting a wall (z = 0, x in [-1.5, 1.5],
    # y in [0, 1.5]) along the crease z = 0. With R larger than every distance the hemisphere
    # is unclipped, so cosine-weighted AO = 1 - F, F the form factor to the other plane. As a
    # floor point approaches the crease at |x| < 1.5, every ray toward the wall (half the
    # hemisphere by the symmetry of the cosine lobe about the vertical plane through the
    # normal) hits it, so F -> 1/2 and AO -> 0.5 on the crease line.
    floor_poly = np.array([[-3, 0, -3], [-3, 0, 0], [3, 0, 0], [3, 0, -3]], dtype=float)
    wall_poly = np.array([[-1.5, 0, 0], [1.5, 0, 0], [1.5, 1.5, 0], [-1.5, 1.5, 0]], dtype=float)
    scene = scene_of(quad(floor_poly), quad(wall_poly))
    cam = with_clip(scene, Camera(pose=look_at((0.0, 1.6, -2.6), (0.0, 0.35, -0.4)), yfov=math.radians(55)))
    spp = 32
    res = reference.reference_ao(scene, cam, 96, 72, radius=50.0, spp=spp, seed=1)
    fg = res.foreground
    floor_px = fg & np.isclose(res.normal[..., 1], 1.0)
    wall_px = fg & np.isclose(res.normal[..., 2], -1.0)
    assert floor_px.sum() > 1500 and wall_px.sum() > 1500
    exp = np.zeros(res.ao.shape)
    exp[floor_px] = 1 - lambert_form_factor(res.position[floor_px], np.array([0.0, 1.0, 0.0]), wall_poly)
    exp[wall_px] = 1 - lambert_form_factor(res.position[wall_px], np.array([0.0, 0.0, -1.0]), floor_poly)
    # The formula's own limit on the crease line:
    at_crease = 1 - lambert_form_factor(np.array([[0.2, 0.0, -1e-7]]), np.array([0.0, 1.0, 0.0]), wall_poly)
    assert at_crease[0] == pytest.approx(0.5, abs=1e-5)
    m = floor_px | wall_px
    ao = res.ao[m].astype(np.float64)
    sigma = np.sqrt(np.clip((1 - exp[m]) * exp[m], 1e-12, None) / spp)  # Bernoulli SE per pixel
    z = (ao - exp[m]) / sigma
    assert abs(z.mean()) < 4 / math.sqrt(z.size), z.mean()
    assert 0.85 < np.mean(z ** 2) < 1.15, np.mean(z ** 2)
    # Floor pixels next to the crease (within 2 cm of it) average 0.5 within their noise.
    near = floor_px & (res.position[..., 2] > -0.02) & (np.abs(res.position[..., 0]) < 1.0)
    assert near.sum() >= 10
    se = math.sqrt(np.sum(res.stderr[near].astype(np.float64) ** 2) + 1e-12) / near.sum()
    assert abs(res.ao[near].mean() - exp[near].mean()) < 4 * max(se, 0.25 / math.sqrt(spp * near.sum()))
    assert exp[near].mean() == pytest.approx(0.5, abs=0.02)


# --- agreement with the GL renderer ---------------------------------------------------------

def _ambiguous(scene, cam, w, h, tol=1e-3, eps=1.0 / 128):
    """Pixels whose centre lies within eps px of an edge between different depths: GL's
    rasterizer snaps vertices to a subpixel grid (llvmpipe: 1/256 px), so such a pixel may
    land on either side. Found by tracing again at centres moved by eps."""
    d0 = reference.trace_depth(scene, cam, w, h)
    amb = np.zeros((h, w), bool)
    for off in ((eps, 0), (-eps, 0), (0, eps), (0, -eps)):
        d = reference.trace_depth(scene, cam, w, h, off)
        amb |= ((d > 0) != (d0 > 0)) | (np.abs(d - d0) > tol * np.maximum(d0, 1e-9))
    return amb


@pytest.mark.parametrize("name,ortho", [("room", False), ("spheres", False), ("thin", True)])
def test_depth_matches_gl_pixel_for_pixel(renderer, name, ortho):
    from ssao.render.pipeline import scene_camera
    from ssao.scene.scene import load_scene
    from ssao.render.settings import RenderSettings

    w, h = 160, 120
    scene = load_scene(name)
    cam = None
    if ortho:
        base = scene.camera
        cam = Camera(pose=base.pose, kind="orthographic", ymag=0.35 * scene.diagonal)
    scene, cam = scene_camera(scene, cam)
    settings = RenderSettings(width=w, height=h).with_overrides(blur=False)
    frame = renderer.render(scene, cam, settings)
    # the truth sees what Scene3D draws: the single-sided back faces it culls are seen through
    rt = reference.reference_ao(scene, cam, w, h, radius=0.1, spp=1, cull_back_faces=settings.cull_back_faces).depth
    assert (frame.depth > 0).any()
    bad = ((frame.depth > 0) != (rt > 0))
    both = (frame.depth > 0) & (rt > 0)
    rel = np.zeros_like(rt)
    rel[both] = np.abs(frame.depth[both] - rt[both]) / rt[both]
    bad |= rel > 1e-3
    # Every disagreement is a pixel centre on an edge (GL's subpixel snapping decides it).
    amb = _ambiguous(scene, cam, w, h)
    assert not np.any(bad & ~amb), np.argwhere(bad & ~amb)[:5]
    assert bad.sum() <= 0.001 * w * h


def test_reference_for_uses_the_renderer_radius():
    from ssao.render.constants import ao_radius
    from ssao.render.settings import RenderSettings

    scene = plane_scene()
    cam = with_clip(scene, scene.camera)
    st = RenderSettings(width=16, height=12).with_overrides(radius_scale=2.0)
    res = reference.reference_for(scene, cam, st, spp=2)
    assert res.radius == pytest.approx(ao_radius(st.ao, scene.diagonal))
    assert res.ao.shape == (12, 16)


# --- determinism and plumbing ----------------------------------------------------------------

def test_deterministic_and_independent_of_batching(monkeypatch):
    scene, cam = slab_scene()
    a = reference.reference_ao(scene, cam, 40, 30, radius=2.0, spp=8, seed=5)
    monkeypatch.setattr(reference, "RAYS_PER_CALL", 1000)
    b = reference.reference_ao(scene, cam, 40, 30, radius=2.0, spp=8, seed=5)
    c = reference.reference_ao(scene, cam, 40, 30, radius=2.0, spp=8, seed=6)
    assert np.array_equal(a.ao, b.ao) and np.array_equal(a.stderr, b.stderr)
    assert not np.array_equal(a.ao, c.ao)


def test_occluder_breakdown():
    # Under the slab the only occluder is the ceiling, behind the camera: all off-screen.
    scene, cam = slab_scene()
    res = reference.reference_ao(scene, cam, 40, 30, radius=2.0, spp=8, breakdown=True)
    sh = res.occlusion_shares()
    assert sh["offscreen"] == pytest.approx(1.0) and sh["hidden"] == 0.0
    assert np.allclose(res.occ_offscreen, 1.0 - res.ao)
    # Breakdown changes nothing in the AO itself.
    plain = reference.reference_ao(scene, cam, 40, 30, radius=2.0, spp=8)
    assert np.array_equal(plain.ao, res.ao) and plain.occ_hidden is None and plain.occlusion_shares() is None


def test_classify_points_against_a_depth_image():
    scene = plane_scene(distance=5.0)
    cam = with_clip(scene, scene.camera)
    depth = reference.trace_depth(scene, cam, 40, 30)
    assert np.allclose(depth, 5.0, rtol=1e-5)
    # Tolerance 0.1 R = 0.01; the clip range is about [4.95, 5.19].
    pts = np.array([[0.0, 0.0, -5.005],    # on the visible surface, within tolerance
                    [0.0, 0.0, -5.1],      # behind it
                    [0.0, 0.0, -4.96],     # in front of it
                    [100.0, 0.0, -5.0],    # outside the view
                    [0.0, 0.0, -5.5],      # past the far plane
                    [0.0, 0.0, 1.0]])      # behind the camera
    assert reference.classify_points(pts, cam, depth, radius=0.1).tolist() == [0, 2, 3, 1, 1, 1]


def test_hash_uniform_is_uniform():
    pix = np.repeat(np.arange(1000), 100)
    smp = np.tile(np.arange(100), 1000)
    u = reference.hash_uniform(0, pix, smp, 0)
    v = reference.hash_uniform(0, pix, smp, 1)
    assert u.min() >= 0 and u.max() < 1
    hist = np.histogram(u, bins=20, range=(0, 1))[0]
    assert np.all(np.abs(hist - 5000) < 5 * math.sqrt(5000))
    assert abs(np.corrcoef(u, v)[0, 1]) < 0.01


def test_orthonormal_basis():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(500, 3))
    n = np.concatenate([n, [[0, 0, 1], [0, 0, -1], [1, 0, 0]]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t, b = reference.orthonormal_basis(n)
    for x, y in ((t, b), (t, n), (b, n)):
        assert np.allclose(np.sum(x * y, axis=1), 0, atol=1e-12)
    assert np.allclose(np.linalg.norm(t, axis=1), 1) and np.allclose(np.linalg.norm(b, axis=1), 1)


def test_bad_arguments():
    from ssao.errors import UserError

    scene = plane_scene()
    cam = with_clip(scene, scene.camera)
    for kw in ({"spp": 0}, {"weighting": "uniform"}, {"radius": -1.0}, {"attenuation": 2.0}):
        args = {"radius": 1.0, **kw}
        with pytest.raises(UserError):
            reference.reference_ao(scene, cam, 8, 8, **args)


def test_cli_writes_ao_and_depth(tmp_path):
    from ssao.images.io import read_image

    out = tmp_path / "gt.exr"
    p = run_cli("reference", "spheres", "-o", out, "--size", "64x48", "--spp", "4")
    assert p.returncode == 0, p.stderr
    assert "standard error" in p.stdout
    assert "reference cosine 4 spp" in p.stderr and "100.0%" in p.stderr
    ao, depth = read_image(out), read_image(tmp_path / "gt_depth.exr")
    assert ao.shape == (48, 64, 1) and depth.shape == (48, 64, 1)
    assert (depth > 0).any() and (depth == 0).any()
    assert np.all(ao[depth == 0] == 1.0)


def test_cli_quiet_falloff_and_custom_depth_path(tmp_path):
    out, dep, se = tmp_path / "a.exr", tmp_path / "d.png", tmp_path / "se.exr"
    p = run_cli("reference", "room", "-o", out, "--depth-out", dep, "--stderr-out", se, "--size", "32x24",
                "--spp", "2", "--weighting", "falloff", "--quiet", "--json", "--cull-back-faces")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    import json

    info = json.loads(p.stdout)
    assert info["weighting"] == "falloff" and info["spp"] == 2 and info["cull_back_faces"] is True
    assert out.exists() and dep.exists() and se.exists()


@pytest.mark.parametrize("args,msg", [
    (["--spp", "0"], "--spp"),
    (["--size", "0x10"], "size"),
    (["-o", "x.jpg"], "unsupported output image format"),
    (["--radius", "-2"], "radius"),
])
def test_cli_bad_input_exits_2_without_output(tmp_path, args, msg):
    p = run_cli("reference", "spheres", "-o", tmp_path / "gt.exr", *args, "--quiet")
    assert p.returncode == 2
    assert p.stderr.startswith("error:") and msg in p.stderr and "Traceback" not in p.stderr
    assert list(tmp_path.iterdir()) == []


# --- alpha cut-outs and culled back faces: the truth sees what Scene3D draws -----------------

def textured_scene(*parts, camera=None) -> Scene:
    """A scene with materials from (corners (4,3), uv (4,2), Material) quads, each two
    counter-clockwise triangles."""
    from ssao.scene.materials import Look

    meshes, looks, mats = [], [], []
    for i, (corners, uv, material) in enumerate(parts):
        pos, idx = quad(corners)
        meshes.append((f"q{i}", pos, idx))
        looks.append(Look(np.tile(np.asarray(material.base_color, np.float32), (4, 1)),
                          np.asarray(uv, np.float32), np.full(2, i, np.int32)))
        mats.append(material)
    return Scene(meshes, camera, "test", looks=looks, materials=mats)


def stripes(alpha=(255, 0), **sampler):
    """A 2x1 texture whose texels have these alphas, nearest-filtered unless told."""
    from ssao.scene.materials import NEAREST, Sampler, Texture

    rgba = np.full((1, len(alpha), 4), 200, np.uint8)
    rgba[0, :, 3] = alpha
    return Texture(rgba), Sampler(**{"mag_filter": NEAREST, "min_filter": NEAREST, **sampler})


def masked(texture=None, sampler=None, mode="MASK", cutoff=0.5, double_sided=True, color=(1.0, 1.0, 1.0, 1.0)):
    from ssao.scene.materials import Material, Sampler

    return Material("m", tuple(color), texture, sampler or Sampler(), mode, cutoff, double_sided)


def solid(material):
    from dataclasses import replace

    return replace(material, alpha_mode="OPAQUE")


def floor_and_grille(grille_material, c=1.0, half=20.0, period=8.0):
    """A floor at y = 0 and above it at y = c a grille as wide, whose texture's u = x / period:
    with `stripes`, bars (texel 0) over x in [0, 4) mod 8 and holes over [4, 8) mod 8."""
    floor = ([[-half, 0, -half], [-half, 0, half], [half, 0, half], [half, 0, -half]], np.zeros((4, 2)),
             masked(mode="OPAQUE"))
    corners = np.array([[-half, c, -half], [half, c, -half], [half, c, half], [-half, c, half]])
    uv = np.stack([corners[:, 0] / period, corners[:, 2] / period], axis=1)
    return textured_scene(floor, (corners, uv, grille_material))


def test_depth_through_a_cutout_hole_is_the_floor_and_the_gl_depth(renderer):
    from ssao.evaluation.compare import depth_agreement
    from ssao.render.settings import RenderSettings

    w, h = 96, 72
    scene = floor_and_grille(masked(*stripes()))
    cam = with_clip(scene, Camera(pose=look_at((0.0, 5.0, 0.0), (0.0, 0.0, 0.0), up=(0, 0, -1)), yfov=math.radians(70)))
    truth = reference.reference_ao(scene, cam, w, h, radius=0.5, spp=1)
    gl = renderer.render(scene, cam, RenderSettings(width=w, height=h), technique="none").depth
    o, d, _, _ = reference.primary_rays(cam, w, h)
    x = np.mod(o[:, 0] + (1.0 - o[:, 1]) / d[:, 1] * d[:, 0], 8.0).reshape(h, w)  # where it crosses the grille
    hole, bar = (x > 4.2) & (x < 7.8), (x > 0.2) & (x < 3.8)
    assert hole.sum() > 500 and bar.sum() > 500
    np.testing.assert_allclose(truth.depth[hole], 5.0, rtol=1e-5)  # the floor, seen through the holes
    np.testing.assert_allclose(truth.depth[bar], 4.0, rtol=1e-5)   # the bars
    check = depth_agreement(gl, truth.depth)
    amb = _ambiguous(scene, cam, w, h)
    assert not np.any(check["bad_mask"] & ~amb) and check["over_tolerance"] <= 0.002 * w * h
    # Opaque, the grille hides the floor in the truth too.
    opaque = reference.trace_depth(floor_and_grille(solid(masked(*stripes()))), cam, w, h)
    np.testing.assert_allclose(opaque[hole], 4.0, rtol=1e-5)


def test_ao_under_a_cutout_grille_is_darker_only_under_its_bars():
    """Seen from between the floor and the grille (R = 2, c = 1: a ray reaches the grille's
    plane within sqrt(3) of its foot), floor points under the middle of a hole see no bar
    within R, and under the middle of a bar only the bar, as under a solid grille."""
    scene = floor_and_grille(masked(*stripes()))
    opaque = floor_and_grille(solid(masked(*stripes())))
    cam = with_clip(scene, Camera(pose=look_at((0.0, 0.5, 0.0), (0.0, 0.0, 0.0)), kind="orthographic", ymag=3.0))
    kw = dict(radius=2.0, spp=32, seed=2)
    cut, full = (reference.reference_ao(s, cam, 64, 48, **kw) for s in (scene, opaque))
    assert cut.foreground.all() and np.allclose(cut.depth, 0.5, rtol=1e-5)
    x = cut.position[..., 0]
    under_hole = np.abs(x + 2.0) < 2.0 - math.sqrt(3.0)
    under_bar = np.abs(x - 2.0) < 2.0 - math.sqrt(3.0)
    assert under_hole.sum() > 50 and under_bar.sum() > 50
    assert np.all(cut.ao[under_hole] == 1.0)                                   # nothing in reach
    assert np.array_equal(cut.ao[under_bar], full.ao[under_bar])               # the same rays blocked
    assert full.ao[under_hole].mean() == pytest.approx(0.25, abs=0.05)         # mu0^2 under the solid one
    # Between the two, a ray sees through the holes: less occluded than under solid, never more.
    assert np.all(cut.ao >= full.ao) and cut.ao.mean() > full.ao.mean() + 0.2


def test_a_fully_opaque_cutout_takes_the_new_path_and_changes_nothing():
    """A MASK material whose texels are all above the cutoff is traced through the pass-through
    path (Visibility) yet gives the bits of the same scene traced as solid triangles."""
    scene = floor_and_grille(masked(*stripes((255, 200))))
    opaque = floor_and_grille(solid(masked(*stripes((255, 200)))))
    assert reference.Visibility.of(scene) is not None and reference.Visibility.of(opaque) is None
    cam = with_clip(scene, Camera(pose=look_at((3.0, 0.5, 2.0), (0.0, 0.0, -1.0)), yfov=math.radians(60)))
    for weighting, breakdown in (("cosine", False), ("falloff", True)):
        a, b = (reference.reference_ao(s, cam, 48, 36, radius=2.0, spp=8, weighting=weighting, breakdown=breakdown)
                for s in (scene, opaque))
        for k in ("ao", "depth", "stderr", "position", "normal", "occ_hidden"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), (weighting, k)


@pytest.mark.parametrize("wrap", [10497, 33648, 33071])
@pytest.mark.parametrize("mag", [9728, 9729])
def test_cutout_edges_follow_the_gl_sampler(renderer, wrap, mag):
    """u runs -0.5..1.5 across a quad in front of a wall; alpha ramps across a 3x1 texture
    (0, 90, 255), cut at 0.3: where the cut-out's edges fall depends on the wrap mode and on
    nearest or bilinear magnification, and the truth puts them where GL does."""
    from ssao.evaluation.compare import depth_agreement
    from ssao.render.settings import RenderSettings

    w, h = 96, 48
    tex, smp = stripes((0, 90, 255), mag_filter=mag, wrap_s=wrap, wrap_t=wrap)
    grille = ([[-2, -1, -3], [2, -1, -3], [2, 1, -3], [-2, 1, -3]], [[-0.5, 0.5], [1.5, 0.5], [1.5, 0.5], [-0.5, 0.5]],
              masked(tex, smp, cutoff=0.3))
    wall = ([[-9, -9, -6], [9, -9, -6], [9, 9, -6], [-9, 9, -6]], np.zeros((4, 2)), masked(mode="OPAQUE"))
    scene = textured_scene(grille, wall)
    cam = with_clip(scene, Camera(pose=np.eye(4), yfov=math.radians(45)))
    gl = renderer.render(scene, cam, RenderSettings(width=w, height=h), technique="none").depth
    rt = reference.trace_depth(scene, cam, w, h)
    seen = (rt > 2.9) & (rt < 3.1)
    assert 0.05 * w * h < seen.sum() < 0.5 * w * h  # part of the quad is cut out, part drawn
    check = depth_agreement(gl, rt)
    amb = _ambiguous(scene, cam, w, h)
    assert not np.any(check["bad_mask"] & ~amb), np.argwhere(check["bad_mask"] & ~amb)[:5]
    assert check["over_tolerance"] <= 0.01 * w * h


def test_vertex_and_factor_alpha_cut_too():
    """No texture: the alpha is the vertex colour's (base colour factor x COLOR_0)."""
    faint = masked(mode="BLEND", color=(1.0, 1.0, 1.0, 0.4))  # BLEND: a cut-out at 0.5
    scene = floor_and_grille(faint)
    cam = with_clip(scene, Camera(pose=look_at((0.0, 5.0, 0.0), (0.0, 0.0, 0.0), up=(0, 0, -1)), yfov=math.radians(40)))
    assert np.allclose(reference.trace_depth(scene, cam, 32, 24), 5.0, rtol=1e-5)
    assert np.allclose(reference.trace_depth(floor_and_grille(masked(color=(1, 1, 1, 0.6))), cam, 32, 24), 4.0,
                       rtol=1e-5)


def test_culled_back_faces_are_seen_through_only_when_culling(renderer):
    """A single-sided ceiling whose front faces up: from below, the camera and the floor's
    rays meet its back. With cull_back_faces (the default, as `ssao render` culls it) it is not
    there for either; without (`--no-cull-back-faces`), it is solid."""
    from ssao.render.settings import RenderSettings

    half = 20.0
    floor = ([[-half, 0, -half], [-half, 0, half], [half, 0, half], [half, 0, -half]], np.zeros((4, 2)),
             masked(mode="OPAQUE"))
    ceiling = ([[-half, 1, -half], [-half, 1, half], [half, 1, half], [half, 1, -half]], np.zeros((4, 2)),
               masked(mode="OPAQUE", double_sided=False))
    scene = textured_scene(floor, ceiling)
    down = with_clip(scene, Camera(pose=look_at((0.0, 0.5, 0.0), (0.0, 0.0, 0.0)), yfov=math.radians(50)))
    kw = dict(radius=2.0, spp=16)
    assert reference.reference_ao(scene, down, 32, 24, **kw).ao.min() == 1.0  # the default culls, as render's
    assert reference.reference_ao(scene, down, 32, 24, cull_back_faces=False, **kw).ao.mean() == \
        pytest.approx(0.25, abs=0.08)
    st = RenderSettings(width=32, height=24).with_overrides(radius=2.0)
    assert reference.reference_for(scene, down, st, spp=16).ao.min() == 1.0
    st = st.with_overrides(cull_back_faces=False)
    assert reference.reference_for(scene, down, st, spp=16).ao.mean() == pytest.approx(0.25, abs=0.08)
    # Looking up from the floor: through the ceiling's back to the background, as GL culls it.
    up = with_clip(scene, Camera(pose=look_at((0.0, 0.2, 0.0), (0.0, 1.0, 0.0), up=(0, 0, 1)), yfov=math.radians(50)))
    for cull in (False, True):
        gl = renderer.render(scene, up, RenderSettings(width=32, height=24), technique="none",
                             cull_back_faces=cull).depth
        rt = reference.trace_depth(scene, up, 32, 24, cull_back_faces=cull)
        assert np.array_equal(gl > 0, rt > 0) and (rt > 0).all() != cull
        assert np.allclose(gl[rt > 0], rt[rt > 0], rtol=1e-3)


def test_too_many_layers_warn(monkeypatch, capsys):
    monkeypatch.setattr(reference, "MAX_PASS_ROUNDS", 1)
    see_through = masked(color=(1, 1, 1, 0.1))
    layers = [([[-2, -2, -z], [2, -2, -z], [2, 2, -z], [-2, 2, -z]], np.zeros((4, 2)), see_through) for z in (3, 4, 5)]
    scene = textured_scene(*layers)
    cam = with_clip(scene, Camera(pose=np.eye(4), yfov=math.radians(30)))
    depth = reference.trace_depth(scene, cam, 16, 12)
    assert "warning:" in capsys.readouterr().err and np.allclose(depth[depth > 0], 4.0, rtol=1e-5)


def test_cutout_scenes_get_their_own_cache_key():
    from ssao.evaluation import refcache

    cut = floor_and_grille(masked(*stripes()))
    cam = with_clip(cut, Camera(pose=look_at((0.0, 5.0, 0.0), (0.0, 0.0, 0.0), up=(0, 0, -1))))
    kw = dict(radius=1.0, spp=4, weighting="cosine", attenuation=1.0, seed=0, breakdown=False)
    keys = {refcache.reference_key(s, cam, 32, 24, **kw) for s in
            (cut, floor_and_grille(solid(masked(*stripes()))), floor_and_grille(masked(*stripes((0, 255)))),
             floor_and_grille(masked(*stripes(), cutoff=0.6)))}
    assert len(keys) == 4
    # Culling only keys scenes it changes: one without single-sided materials keeps its key.
    plain = plane_scene()
    assert refcache.reference_key(plain, cam, 32, 24, cull_back_faces=True, **kw) == \
        refcache.reference_key(plain, cam, 32, 24, **kw)


def test_cli_compare_on_the_blender_grille_has_a_clean_depth_check(tmp_path):
    import json

    grille = Path(__file__).parent / "fixtures" / "gltf_corpus" / "grille-blender.glb"
    p = run_cli("compare", grille, "--size", "160x120", "--spp", "4", "-o", tmp_path / "c", "--quiet",
                "--no-warmup", "--no-cache", "--candidate", "hbao:technique=hbao")
    assert p.returncode == 0, p.stderr
    check = json.loads((tmp_path / "c" / "metrics.json").read_text())["depth_check"]
    assert check["over_tolerance"] == 0 and check["background_mismatch"] == 0, check
