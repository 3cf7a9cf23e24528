"""MSAA: Sobel edge mask and the per-sample (supersampled) blur at edge pixels (issue 4)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import run_cli
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings

W, H = 200, 150


def _neighbourhood(frame, r=1):
    """Masks: 'flat' (same normal and smooth depth over the (2r+1)^2 window) and 'jump'
    (a relative depth jump > 10% to a 3x3 neighbour: a silhouette)."""
    d, n = frame.depth, frame.normal
    h, w = d.shape
    dp = np.pad(d, r, mode="edge")
    np_ = np.pad(n, ((r, r), (r, r), (0, 0)), mode="edge")
    flat = d > 0
    jump = np.zeros_like(flat)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            nb = dp[r + dy:h + r + dy, r + dx:w + r + dx]
            big = np.abs(nb - d) > 0.1 * np.maximum(np.maximum(nb, d), 1e-6)
            flat &= (np.abs(np_[r + dy:h + r + dy, r + dx:w + r + dx] - n).max(-1) < 0.02) & ~big
            if abs(dx) <= 1 and abs(dy) <= 1:
                jump |= big
    return flat, jump


def test_edge_mask_covers_silhouettes_and_not_flat_interiors(renderer):
    scene, cam = scene_camera(load_scene("room"))
    f = renderer.render(scene, cam, RenderSettings(width=W, height=H), msaa="4")
    assert f.edges is not None
    e = f.edges > 0.5
    flat, jump = _neighbourhood(f)
    assert jump.sum() > 200 and flat.sum() > 0.5 * W * H
    assert (e & jump).sum() / jump.sum() > 0.95
    assert (e & flat).sum() <= 0.0005 * flat.sum()


def test_edge_threshold_extremes(renderer):
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=W, height=H)
    default = renderer.render(scene, cam, s, msaa="4").edges > 0.5
    huge = renderer.render(scene, cam, s, msaa="4", edge_threshold=1e9).edges > 0.5
    tiny = renderer.render(scene, cam, s, msaa="4", edge_threshold=1e-9)
    t = tiny.edges > 0.5
    assert huge.sum() == 0
    assert (t | ~default).all() and t.sum() > default.sum()
    # A tiny threshold flags every depth change that is not a plane: silhouettes and creases.
    flat, jump = _neighbourhood(tiny)
    crease = ~flat & (tiny.depth > 0)
    assert t[jump].all()
    assert t[crease].mean() > 0.9


def _halo(renderer, name, half_res, blur_mode):
    scene, cam = scene_camera(load_scene(name))
    # Ground for silhouettes: a 4x supersampled single-sample render, box-downsampled.
    ref = renderer.render(scene, cam, RenderSettings(width=2 * W, height=2 * H), half_res=half_res,
                          blur_mode=blur_mode).ao
    ref = ref.reshape(H, 2, W, 2).mean(axis=(1, 3))
    s = RenderSettings(width=W, height=H).with_overrides(blur_mode=blur_mode)
    on = renderer.render(scene, cam, s, msaa="4", half_res=half_res)
    off = renderer.render(scene, cam, s, msaa="4", half_res=half_res, edge_threshold=0)
    e = on.edges > 0.5
    return float(np.abs(on.ao - ref)[e].mean()), float(np.abs(off.ao - ref)[e].mean()), on, off


# Measured at 200x150 on llvmpipe: the edge path cuts the silhouette error by 10-16% (half res:
# per-sample upsample in the composite; room 14%, spheres 16%); with the default bitmask, by
# 6-11% (room) and 22-28% (spheres) with the detail blur, 10% (room) with the bilateral.
HALO_MARGIN = 0.95


@pytest.mark.parametrize("blur_mode", ["detail", "bilateral"])
@pytest.mark.parametrize("name,half_res", [("room", False), ("spheres", False), ("room", True), ("spheres", True)])
def test_edge_path_reduces_halos(renderer, name, half_res, blur_mode):
    err_on, err_off, on, off = _halo(renderer, name, half_res, blur_mode)
    assert err_on < HALO_MARGIN * err_off, (err_on, err_off)
    # Away from edges the paths agree (they differ only through blur taps that read edge pixels).
    e = on.edges > 0.5
    assert float(np.abs(on.ao - off.ao)[~e].mean()) < 0.01
    if blur_mode == "detail":
        # Not the next check: the detail blur keeps a silhouette pixel to its own surface, so
        # it keeps more of its own noise (room: 15% of them darker than both neighbours by more
        # than 0.02, 11% with the bilateral blur).
        return
    # Silhouette pixels lie between the foreground and background AO: those of their nearest
    # and farthest 3x3 neighbours (within 0.02). Measured: 88% (room), 90% (spheres); with the
    # default bitmask: 87% (room).
    a, d = on.ao, on.depth
    h, w = a.shape
    pa, pd = np.pad(a, 1, mode="edge"), np.pad(d, 1, mode="edge")
    na = np.stack([pa[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    nd = np.stack([pd[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    fg = np.take_along_axis(na, np.argmin(np.where(nd > 0, nd, np.inf), 0)[None], 0)[0]
    bg = np.take_along_axis(na, np.argmax(nd, 0)[None], 0)[0]
    between = (a >= np.minimum(fg, bg) - 0.02) & (a <= np.maximum(fg, bg) + 0.02)
    assert between[e].mean() > 0.85, between[e].mean()


@pytest.mark.parametrize("msaa", ["1", "2", "4"])
def test_msaa_counts_render(renderer, msaa):
    scene, cam = scene_camera(load_scene("spheres"))
    f = renderer.render(scene, cam, RenderSettings(width=96, height=72), msaa=msaa)
    assert f.ao.min() < 0.9 and f.depth.max() > 0
    if msaa != "1":
        assert "resolve" in f.timings and "edges" in f.timings and "blur_y_ss" in f.timings


def test_unsupported_msaa_fails_cleanly(tmp_path):
    r = run_cli("render", "spheres", "--msaa", "16q", "--size", "32x24", "-o", tmp_path / "o.png")
    assert r.returncode == 2 and r.stderr.startswith("error:") and "supports 1, 2, 4" in r.stderr
    assert not (tmp_path / "o.png").exists()


def test_coverage_mode_warns(tmp_path):
    r = run_cli("render", "spheres", "--msaa", "8", "--size", "32x24", "-o", tmp_path / "o.png")
    assert r.returncode == 0 and "warning:" in r.stderr and "coverage" in r.stderr


@pytest.mark.parametrize("view", ["edges", "depth", "normals", "ao-raw", "ao", "color", "depth2"])
def test_debug_views(tmp_path, view, renderer):
    """Each --debug-view writes its buffer (read back here as EXR, the values unquantized),
    the same as the Python API's frame: edges the MSAA mask (1 on silhouettes, 0 else), depth
    and depth2 the linear depth / the farthest surface, normals n*0.5+0.5 (background 0),
    ao-raw the AO before blur, ao the final AO, color Scene3D's colour."""
    from ssao.images.io import read_image

    out = tmp_path / f"{view}.exr"
    extra = ["--depth-layers", "2"] if view == "depth2" else []
    r = run_cli("render", "room", "--msaa", "4", "--size", "64x48", "--debug-view", view, "-o", out, *extra)
    assert r.returncode == 0, r.stderr
    img = read_image(out)
    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=64, height=48).with_overrides(msaa="4", depth_layers=2 if extra else 1)
    f = renderer.render(scene, cam, s)
    fg = f.depth > 0
    want = {
        "edges": lambda: f.edges,
        "depth": lambda: np.where(fg, f.depth / f.depth[fg].max(), 0.0),
        "depth2": lambda: np.where(f.depth2 > 0, f.depth2 / f.depth2.max(), 0.0),
        "normals": lambda: np.where(fg[..., None], f.normal * 0.5 + 0.5, 0.0),
        "ao-raw": lambda: f.ao_raw,
        "ao": lambda: f.ao,
        "color": lambda: f.scene_color,
    }[view]()
    want = np.asarray(want, dtype=np.float32)
    if want.ndim == 2:
        want = want[..., None]
    assert img.shape == want.shape, (img.shape, want.shape)
    assert np.abs(img - want).max() < 1e-6
    if view == "edges":
        assert set(np.unique(img)) == {0.0, 1.0} and 0 < img.mean() < 0.5
    if view == "normals":
        assert (img[~fg] == 0).all()
        assert (img[fg][:, 2] > 0.5).mean() > 0.98  # visible faces face the camera (grazing ones ~0.5)
    if view == "depth2":
        assert (f.depth2 > 0).any() and not np.array_equal(f.depth2, f.depth)
