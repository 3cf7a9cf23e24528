"""The Python integration API: ambient_occlusion on numpy depth (linear and every hardware
depth convention), ambient_occlusion_texture in a caller's moderngl context, pyrender interop,
and the code blocks of docs/api.md."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ssao
import ssao.render.api  # the module itself: ssao.render.api is not imported by `import ssao` alone
from ssao.scene.camera import Camera, look_at
from ssao.errors import UserError
from ssao.render.pipeline import scene_camera
from ssao.render.settings import RenderSettings

ROOT = Path(__file__).resolve().parents[1]
W, H = 160, 120


# The API has only the buffers it is given, so it matches Renderer.render without a guard band
# (which renders the scene wider than the image).
PLAIN = RenderSettings(width=W, height=H).with_overrides(guard_band=0.0)


@pytest.fixture(scope="module")
def room(renderer):
    scene, cam = scene_camera(ssao.load_scene("room"))
    f = renderer.render(scene, cam, PLAIN)
    return scene, cam, f, cam.projection(W / H)


def _ao(frame, P, renderer, **kw):
    return ssao.ambient_occlusion(frame.depth, kw.pop("normals", frame.normal), projection=P,
                                  radius=frame.radius, ctx=renderer.ctx, **kw)


def test_lazy_top_level_import():
    code = "import sys, ssao; assert 'moderngl' not in sys.modules; ssao.Renderer; ssao.ambient_occlusion"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")
    assert r.returncode == 0, r.stderr


def test_linear_depth_matches_renderer(room, renderer):
    _, _, f, P = room
    assert np.array_equal(_ao(f, P, renderer), f.ao)


@pytest.mark.parametrize("technique", ["gtao", "bitmask"])
def test_slice_engines_match_renderer_and_reconstruct_normals(room, renderer, technique):
    scene, cam, _, P = room
    f = renderer.render(scene, cam, PLAIN, technique=technique, quality="low")
    assert np.array_equal(_ao(f, P, renderer, technique=technique, quality="low"), f.ao)
    fg = f.depth > 0
    no_n = _ao(f, P, renderer, normals=None, technique=technique, quality="low")
    assert np.abs(no_n - f.ao)[fg].mean() < 0.01


def _hardware(d, n, f, *, ortho=False, rng="0,1", reversed_z=False, infinite=False):
    """Hardware depth from linear eye depth with the projection maths (float64)."""
    with np.errstate(divide="ignore"):
        if ortho:
            z = (d - n) / (f - n)
        elif infinite:
            z = 1.0 - n / d
        else:
            z = f * (d - n) / (d * (f - n))
    z = np.where(d > 0, z, 1.0)
    if reversed_z:
        z = 1.0 - z
    return z * 2.0 - 1.0 if rng == "-1,1" else z


@pytest.mark.parametrize("opts", [dict(), dict(rng="-1,1"), dict(reversed_z=True), dict(infinite=True),
                                  dict(infinite=True, reversed_z=True), dict(rng="-1,1", reversed_z=True)])
def test_hardware_depth_round_trips(room, renderer, opts):
    _, cam, f, P = room
    d = f.depth.astype(np.float64)
    hw = _hardware(d, cam.znear, cam.zfar, **opts)
    a = ssao.ambient_occlusion(hw, f.normal, projection=P, radius=f.radius, ctx=renderer.ctx,
                               depth_kind="hardware", near=cam.znear, far=None if opts.get("infinite") else cam.zfar,
                               depth_range=opts.get("rng", "0,1"), reversed_z=opts.get("reversed_z", False),
                               infinite_far=opts.get("infinite", False))
    ref = _ao(f, P, renderer)
    assert np.abs(a - ref).max() < 2e-3  # float64 input: only R16F rounding of AO differs


def test_orthographic_projection(renderer):
    from ssao.scene.scene import from_arrays

    # A floor and a wall meeting at a corner, seen by an orthographic camera.
    pos = np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2],
                    [-2, 0, -2], [2, 0, -2], [2, 4, -2], [-2, 4, -2]], dtype=np.float32)
    idx = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]], dtype=np.uint32)
    cam = Camera(pose=look_at((0, 3, 6), (0, 0.5, -1)), kind="orthographic", ymag=2.5, znear=0.1, zfar=20)
    scene = from_arrays(pos, idx, "corner", cam)
    f = renderer.render(scene, cam, PLAIN)
    P = cam.projection(W / H)
    a = _ao(f, P, renderer)
    assert np.array_equal(a, f.ao)
    hw = _hardware(f.depth.astype(np.float64), cam.znear, cam.zfar, ortho=True)
    b = ssao.ambient_occlusion(hw, f.normal, projection=P, radius=f.radius, ctx=renderer.ctx,
                               depth_kind="hardware", near=cam.znear, far=cam.zfar)
    assert np.abs(b - a).max() < 2e-3
    assert a[f.depth > 0].min() < 0.9  # the corner is occluded


def test_no_normals_close_to_with_normals(room, renderer):
    _, _, f, P = room
    fg = f.depth > 0
    with_n = _ao(f, P, renderer)
    hbao = _ao(f, P, renderer, normals=None)
    assert np.abs(hbao - with_n)[fg].mean() < 0.03  # measured 0.023 (silhouettes differ)
    assert np.median(np.abs(hbao - with_n)[fg]) < 0.01
    # Ray-march: normals reconstructed from the depth (glsl/normals.frag).
    rm = _ao(f, P, renderer, normals=None, technique="raymarch")
    rm_ref = _ao(f, P, renderer, technique="raymarch")
    assert np.abs(rm - rm_ref)[fg].mean() < 0.01  # measured 0.0034


def test_normals_from_depth_match_the_scenes_normals(room, renderer):
    from ssao.render.api import ProjectionCamera
    from ssao.render.passes import normals as normals_pass

    _, _, f, P = room
    ctx = renderer.ctx
    depth = ctx.texture((W, H), 1, np.ascontiguousarray(f.depth[::-1]).tobytes(), dtype="f4")
    out = ctx.texture((W, H), 4, dtype="f4")
    fbo = ctx.framebuffer([out])
    try:
        normals_pass.run(renderer.lib, fbo, depth, ProjectionCamera(P), (W, H))
        n = np.frombuffer(out.read(), np.float32).reshape(H, W, 4)[::-1, :, :3]
    finally:
        for o in (fbo, out, depth):
            o.release()
    fg = f.depth > 0
    cos = (n * f.normal).sum(-1)[fg]
    assert np.median(cos) > 0.999  # flat walls and floor: exact
    assert np.mean(cos > 0.9) > 0.9  # silhouettes and the balls' facets differ
    assert np.allclose(n[~fg], (0, 0, 1))


def test_background_by_mask_and_far_plane(room, renderer):
    _, cam, f, P = room
    ref = _ao(f, P, renderer)
    # Linear depth: background given as +inf, or by a mask over arbitrary values.
    d = np.where(f.depth > 0, f.depth, np.inf)
    assert np.array_equal(ssao.ambient_occlusion(d, f.normal, projection=P, radius=f.radius, ctx=renderer.ctx), ref)
    d2 = np.where(f.depth > 0, f.depth, 123.0)
    mask = f.depth <= 0
    a = ssao.ambient_occlusion(d2, f.normal, projection=P, radius=f.radius, ctx=renderer.ctx, background=mask)
    assert np.array_equal(a, ref)
    assert np.all(a[mask] == 1.0)
    # Hardware depth: far plane = background; a mask can add more.
    hw = _hardware(f.depth.astype(np.float64), cam.znear, cam.zfar)
    extra = np.zeros_like(mask)
    extra[:, : W // 4] = True
    b = ssao.ambient_occlusion(hw, f.normal, projection=P, radius=f.radius, ctx=renderer.ctx,
                               depth_kind="hardware", near=cam.znear, far=cam.zfar, background=extra)
    assert np.all(b[:, : W // 4] == 1.0)


def test_keyword_overrides_and_settings_object(room, renderer):
    _, _, f, P = room
    s = RenderSettings().with_overrides(quality="high", directions=8, radius=f.radius)
    a = ssao.ambient_occlusion(f.depth, f.normal, projection=P, settings=s, ctx=renderer.ctx)
    b = ssao.ambient_occlusion(f.depth, f.normal, projection=P, ctx=renderer.ctx, quality="high", directions=8,
                               radius=f.radius)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _ao(f, P, renderer))
    half = _ao(f, P, renderer, half_res=True, blur=False)
    assert half.shape == (H, W)
    with pytest.raises(UserError):
        _ao(f, P, renderer, no_such_setting=1)
    with pytest.raises(UserError):
        ssao.ambient_occlusion(f.depth, projection=P, depth_kind="hardware")  # no near/far


def test_default_radius_from_depth(room, renderer):
    scene, _, f, P = room
    r = ssao.render.api.default_radius(f.depth, P, RenderSettings())
    assert 0.3 * f.radius < r < 1.5 * f.radius  # the visible part of the bounds


def test_texture_api_in_user_context(room, renderer):
    import moderngl

    _, _, f, P = room
    ctx = renderer.ctx  # "the user's" context: their own textures on it
    depth = ctx.texture((W, H), 1, np.ascontiguousarray(f.depth[::-1]).tobytes(), dtype="f4")
    nrm4 = np.concatenate([f.normal, np.zeros((H, W, 1), np.float32)], -1)
    normal = ctx.texture((W, H), 4, np.ascontiguousarray(nrm4[::-1]).tobytes(), dtype="f4")
    for t in (depth, normal):
        t.filter = (ctx.NEAREST, ctx.NEAREST)
    try:
        tex = ssao.ambient_occlusion_texture(ctx, depth, normal, projection=P, radius=f.radius)
        assert isinstance(tex, moderngl.Texture) and tex.size == (W, H)
        a = np.frombuffer(tex.read(), np.float32).reshape(H, W, 2)[::-1, :, 0]
        ref = _ao(f, P, renderer)
        fg = f.depth > 0
        assert np.array_equal(a[fg], ref[fg])
        tex2 = ssao.ambient_occlusion_texture(ctx, depth, None, projection=P, radius=f.radius)
        assert tex2.size == (W, H)
        b = np.frombuffer(tex2.read(), np.float32).reshape(H, W, 2)[::-1, :, 0]
        assert np.abs(b - ref)[fg].mean() < 0.01  # normals from the depth: close to the true ones
        with pytest.raises(UserError):
            ssao.ambient_occlusion_texture(ctx, depth, normal, projection=P)  # radius required
    finally:
        depth.release()
        normal.release()
        ssao.release(ctx)


def test_calls_with_other_target_sizes_in_a_row(room):
    """The stage's targets are made anew when the sizes change; the framebuffer restored
    after a call must not be one of the released ones (it was: AttributeError)."""
    _, _, f, proj = room
    full = ssao.ambient_occlusion(f.depth, projection=proj, radius=f.radius)
    half = ssao.ambient_occlusion(f.depth, projection=proj, radius=f.radius, half_res=True)
    assert full.shape == half.shape == f.depth.shape
    assert np.array_equal(full, ssao.ambient_occlusion(f.depth, projection=proj, radius=f.radius))


@pytest.mark.parametrize("name,value", [("guard_band", 0.1), ("depth_layers", 2)])
def test_settings_that_need_the_scene_are_refused(name, value):
    """A guard band renders the scene wider, a second layer peels it: the API has only the
    caller's buffers, so it refuses both rather than ignore them."""
    with pytest.raises(UserError, match=name):
        ssao.ambient_occlusion(np.full((8, 8), 2.0), projection=Camera(pose=np.eye(4)).projection(1.0),
                               **{name: value})


def test_a_render_settings_guard_band_and_layers_are_not_used():
    """The same RenderSettings serves Renderer.render and the API: its guard band and second
    layer (how the renderer draws its scene) leave the API's result unchanged."""
    from ssao.render.settings import RenderSettings

    depth = np.full((24, 32), 3.0, np.float32)
    depth[8:16, 10:20] = 2.8  # a box in front of a wall, within R of it
    proj = Camera(pose=np.eye(4)).projection(32 / 24)
    plain = RenderSettings(width=32, height=24).with_overrides(guard_band=0.0, depth_layers=1)
    wide = plain.with_overrides(guard_band=0.3, depth_layers=2)
    a = ssao.ambient_occlusion(depth, projection=proj, settings=plain, radius=0.5)
    assert a.min() < 0.95  # there is occlusion to compare
    assert np.array_equal(a, ssao.ambient_occlusion(depth, projection=proj, settings=wide, radius=0.5))


def test_bad_projection_is_user_error():
    with pytest.raises(UserError):
        ssao.ambient_occlusion(np.ones((4, 4)), projection=np.eye(3))
    P = Camera(pose=np.eye(4)).projection(1.0)
    P[0, 2] = 0.2
    with pytest.raises(UserError):
        ssao.ambient_occlusion(np.ones((4, 4)), projection=P)


# pyrender gives depth only, so the example runs the no-normals path: against the Renderer
# (true normals) the gap is that path's (test_no_normals_close_to_with_normals); against our
# own depth through the same no-normals path it is pyrender's depth alone.
PYRENDER_VS_RENDERER = 0.03
PYRENDER_VS_SAME_PATH = 0.01  # measured 0.0064 with the bitmask (its thin slabs), 0.004 with HBAO


def test_pyrender_example_agrees_with_renderer(room, renderer, tmp_path):
    pytest.importorskip("pyrender")
    scene, cam, _, _ = room
    out, npy = tmp_path / "ao.png", tmp_path / "ao.npy"
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "pyrender_ao.py"), "--scene", "room",
                        "--size", f"{W}x{H}", "--out", str(out), "--npy", str(npy)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.exists()
    theirs = np.load(npy)
    f = renderer.render(scene, cam, PLAIN)
    same = ssao.ambient_occlusion(f.depth, projection=cam.projection(W / H), radius=f.radius, ctx=renderer.ctx)
    for name, ref, bound in (("Renderer", f.ao, PYRENDER_VS_RENDERER), ("same path", same, PYRENDER_VS_SAME_PATH)):
        diff = np.abs(theirs - ref)
        print(f"pyrender example vs {name}: mean {diff.mean():.4f}, median {np.median(diff):.4f}, "
              f"p95 {np.quantile(diff, 0.95):.4f}, max {diff.max():.4f}")
        assert diff.mean() < bound


def _doc_blocks():
    text = (ROOT / "docs" / "api.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_docs_code_blocks_run(tmp_path, monkeypatch):
    blocks = _doc_blocks()
    assert len(blocks) >= 3
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    restore = ssao.render.api._egl_current()  # the docs make contexts; the session renderer's must stay current
    try:
        for block in blocks:
            exec(compile(block, "docs/api.md", "exec"), ns)  # noqa: S102 - our own docs
        ssao.release()
    finally:
        if restore is not None:
            restore()
