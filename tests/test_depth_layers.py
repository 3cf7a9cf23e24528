"""Dual-layer depth (--depth-layers 2): a second Scene3D pass peels the nearest surface behind
the first (Bavoil & Sainz 2009). Layer 2 of a quad in front of a quad is the back quad, of a
single quad nothing; the facing is kept; layer 1 does not change; the ray-march engine reads
layer 2 as each object's back and moves toward the ray-traced truth on thin objects."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import run_cli
from test_slices import merge
from ssao.images import metrics
from ssao.scene.camera import Camera
from ssao.render.pipeline import scene_camera
from ssao.evaluation.reference import reference_for
from ssao.scene.scene import from_arrays, load_scene
from ssao.render.settings import RenderSettings

W, H = 96, 72
S = RenderSettings(width=W, height=H)


def _quad(z, half, flip=False):
    pos = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    return pos, idx[:, ::-1] if flip else idx  # counter-clockwise seen from +z: a front face


def _scene(*quads):
    return from_arrays(*merge(*quads), "quads", Camera(pose=np.eye(4)))


def _render(renderer, scene, **over):
    _, cam = scene_camera(scene, scene.camera)
    return renderer.render(scene, cam, S, depth_layers=2, **over)


@pytest.mark.parametrize("flip", [False, True], ids=["back-quad-front-facing", "back-quad-back-facing"])
def test_quad_in_front_of_a_quad(renderer, flip):
    # A small quad at z = -3 in front of a big one at z = -6 (camera at the origin, fovy 60).
    f = _render(renderer, _scene(_quad(-3.0, 0.5), _quad(-6.0, 10.0, flip)))
    front = np.abs(f.depth - 3.0) < 1e-3
    back = np.abs(f.depth - 6.0) < 1e-3
    assert front.sum() > 200 and back.sum() > 2000 and (front | back).all()
    assert np.abs(f.depth2[front] - 6.0).max() < 1e-3      # behind the small quad: the big one
    assert (f.depth2[back] == 0).all()                       # behind the big one: nothing
    assert np.allclose(f.normal2[front][:, :3], (0, 0, 1), atol=0.02)
    assert (f.normal2[front][:, 3] == (-1.0 if flip else 1.0)).all()  # the facing by winding
    assert (f.normal2[back] == 0).all()


def test_single_quad_has_no_second_layer(renderer):
    f = _render(renderer, _scene(_quad(-4.0, 10.0)))
    assert (f.depth > 0).all() and (f.depth2 == 0).all()


def test_first_layer_and_hbao_do_not_change(renderer):
    scene, cam = scene_camera(load_scene("room"))
    # hbao does not read layer 2 (raymarch, below, and the bitmask, test_slices, do)
    a = renderer.render(scene, cam, S, technique="hbao")
    b = renderer.render(scene, cam, S, technique="hbao", depth_layers=2)
    for k in ("depth", "normal", "scene_color", "ao", "color"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.depth2 is None and b.depth2.shape == (H, W)
    assert "peel" in b.timings and "peel" not in a.timings
    # Closed objects: layer 2 is behind layer 1 wherever it exists, and mostly back faces.
    has = b.depth2 > 0
    assert (b.depth2[has] > b.depth[has]).all()
    assert (b.normal2[has][:, 3] < 0).mean() > 0.9


@pytest.mark.parametrize("over", [{"msaa": "4"}, {"half_res": True}, {"guard_band": 0.2},
                                  {"msaa": "4", "guard_band": 0.1, "half_res": True}],
                         ids=["msaa4", "half", "guard", "all"])
def test_layer_two_with_msaa_half_res_and_guard_band(renderer, over):
    scene, cam = scene_camera(load_scene("thin"))
    a = renderer.render(scene, cam, S, depth_layers=2, technique="raymarch")
    b = renderer.render(scene, cam, S, depth_layers=2, technique="raymarch", **over)
    c = renderer.render(scene, cam, S, depth_layers=2, technique="raymarch", **over)
    assert b.depth2.shape == (H, W) and np.array_equal(b.depth2, c.depth2) and np.array_equal(b.ao, c.ao)
    same = (a.depth2 > 0) == (b.depth2 > 0)
    assert same.mean() > 0.99  # MSAA resolves layer 1 to sample 0, as the peel reads it
    both = (a.depth2 > 0) & (b.depth2 > 0)
    assert np.median(np.abs(a.depth2 - b.depth2)[both] / a.depth2[both]) < 1e-5


def test_raymarch_with_layer_two_is_closer_to_the_truth_on_thin_objects(renderer):
    """The thin scene's poles and rails: one layer makes each infinitely deep behind its
    front, two layers end it at its back. (At 160x120: at 96x72 the poles are under a pixel
    wide and the two score alike.)"""
    scene, cam = scene_camera(load_scene("thin"))
    s = RenderSettings(width=160, height=120).with_overrides(technique="raymarch", blur=False)
    truth = reference_for(scene, cam, s, spp=128, seed=0)
    one = renderer.render(scene, cam, s)
    two = renderer.render(scene, cam, s, depth_layers=2)
    mask = (one.depth > 0) & truth.foreground
    r1 = metrics.pearson(one.ao, truth.ao, mask)
    r2 = metrics.pearson(two.ao, truth.ao, mask)
    assert r2 > r1 + 0.05, (r1, r2)
    assert two.ao.mean() > one.ao.mean()  # less occlusion: the space behind thin objects is free


def test_cli(tmp_path):
    out = tmp_path / "d2.png"
    r = run_cli("render", "thin", "--size", "64x48", "--depth-layers", "2", "--debug-view", "depth2", "-o", out)
    assert r.returncode == 0, r.stderr
    r = run_cli("render", "thin", "--size", "64x48", "--debug-view", "depth2", "-o", tmp_path / "x.png")
    assert r.returncode == 2 and "--depth-layers 2" in r.stderr and not (tmp_path / "x.png").exists()
    r = run_cli("render", "thin", "--size", "64x48", "--depth-layers", "3", "-o", tmp_path / "x.png")
    assert r.returncode == 2


@pytest.mark.parametrize("scene_name,darker", [("spheres", 5e-4), ("thin", 0.0)])
def test_bitmask_layer_two_only_adds_occlusion(renderer, scene_name, darker):
    """The bitmask takes layer 2 as a back deeper than its thickness, or as a hidden occluder:
    either sets more sectors, never fewer, so no pixel gets lighter; balls deeper than the
    thickness darken around them (the thin scene's poles are thinner than it)."""
    scene, cam = scene_camera(load_scene(scene_name))
    s = RenderSettings(width=W, height=H).with_overrides(technique="bitmask", blur=False)
    one = renderer.render(scene, cam, s)
    two = renderer.render(scene, cam, s, depth_layers=2)
    assert (two.ao_raw <= one.ao_raw + 1e-6).all(), (two.ao_raw - one.ao_raw).max()
    assert (one.ao_raw - two.ao_raw).mean() >= darker
