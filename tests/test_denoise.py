"""The detail-preserving denoise (--blur-mode detail): it keeps a crease that the whitepaper's
depth-only blur smears, still removes noise on planes (sloped ones too), agrees with a numpy
restatement at full and half resolution, and runs with MSAA, half res and the Python API."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import plane_scene
from detail_reference import detail_blur, detail_upsample
from test_slices import merge
from ssao.render import constants
from ssao.scene.camera import Camera, look_at
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import from_arrays, load_scene
from ssao.render.settings import BlurSettings, RenderSettings

W, H = 120, 90
# The 15x15 footprint of the whitepaper's blur for all three, so that they differ in their
# weights only (the detail mode's own default kernel is narrower: BLUR_MODE_DEFAULTS).
DETAIL = BlurSettings(mode="detail", radius=7, sharpness=40.0)
BILATERAL = BlurSettings(mode="bilateral", radius=7, sharpness=40.0)
PLANE_ONLY = BlurSettings(mode="detail", radius=7, normal_power=0.0, sharpness=10000.0)  # no normal fetch a tap


def _quad(corners):
    return np.array(corners, np.float32), np.array([[0, 1, 2], [0, 2, 3]], np.uint32)


def crease_scene():
    """A floor (y = 0) meeting a wall (z = -1) at a 90 degree crease, seen from the front and
    above: the crease is a horizontal line across the image."""
    fp, fi = _quad([(-3, 0, -1), (3, 0, -1), (3, 0, 3), (-3, 0, 3)])
    wp, wi = _quad([(-3, 0, -1), (3, 0, -1), (3, 3, -1), (-3, 3, -1)])
    cam = Camera(pose=look_at((0.0, 1.5, 2.5), (0.0, 0.6, -1.0)))
    return from_arrays(*merge((fp, fi), (wp, wi)), "crease", cam)


def _blur(renderer, ao, ao_z, depth, normal, cam, blur, scale=1):
    """Both blur passes (glsl/blur.frag) on numpy inputs (rows top first); returns (h, w) AO.
    `scale` 2: a half-res AO blurred at its own resolution."""
    from ssao.render.passes import blur as blur_pass

    ctx = renderer.ctx
    renderer.make_current()
    h, w = depth.shape

    def tex(a, comps):
        t = ctx.texture(a.shape[1::-1], comps, np.ascontiguousarray(a[::-1], np.float32).tobytes(), dtype="f4")
        t.repeat_x = t.repeat_y = False
        return t

    d = tex(depth, 1)
    n = tex(np.concatenate([normal, np.zeros((h, w, 1), np.float32)], -1), 4)
    a = tex(np.stack([ao, ao_z], -1), 2)
    tmp, out = (ctx.texture(a.size, 2, dtype="f4") for _ in range(2))
    fbos = [ctx.framebuffer([tmp]), ctx.framebuffer([out])]
    geo = {"normal": n, "camera": cam}
    try:
        blur_pass.run(renderer.lib, fbos[0], a, d, blur, (1, 0), scale, ao_res=scale > 1, **geo)
        blur_pass.run(renderer.lib, fbos[1], tmp, d, blur, (0, 1), scale, ao_res=scale > 1, **geo)
        res = np.frombuffer(out.read(), np.float32).reshape(out.height, out.width, 2)[::-1, :, 0]
    finally:
        for obj in (*fbos, tmp, out, a, n, d):
            obj.release()
    return res.copy()


def _crease_buffers(renderer):
    scene, cam = scene_camera(crease_scene(), crease_scene().camera)
    f = renderer.render(scene, cam, RenderSettings(width=W, height=H), ao=False)
    floor = f.normal[..., 1] > 0.7
    assert floor.any() and (~floor & (f.depth > 0)).any()
    return f, cam, floor


@pytest.mark.parametrize("detail", [DETAIL, PLANE_ONLY], ids=["normals", "plane-only"])
def test_detail_keeps_a_crease_that_bilateral_smears(renderer, detail):
    f, cam, floor = _crease_buffers(renderer)
    ao = np.where(floor, 0.3, 1.0).astype(np.float32)   # a step exactly at the crease
    bil = _blur(renderer, ao, f.depth, f.depth, f.normal, cam, BILATERAL)
    det = _blur(renderer, ao, f.depth, f.depth, f.normal, cam, detail)
    # The pixels up to 3 rows from the crease, on either side.
    rows = np.arange(H)[:, None]
    crease = np.argmax(floor, axis=0)[None, :]  # first floor row from the top, per column
    near = np.abs(rows - crease) <= 3
    err_bil = np.abs(bil - ao)[near]
    err_det = np.abs(det - ao)[near]
    assert err_bil.mean() > 0.1, err_bil.mean()           # the depth-only blur mixes the two faces
    assert err_det.max() < 0.01, err_det.max()            # the normal weight does not
    # Away from the crease both leave a constant field alone.
    far = np.abs(rows - crease) > 10
    assert np.abs(det - ao)[far].max() < 1e-4 and np.abs(bil - ao)[far].max() < 1e-4


@pytest.mark.parametrize("tilt", [0.0, 55.0], ids=["facing", "sloped-55"])
def test_detail_reduces_noise_on_a_plane(renderer, tilt):
    """Seeded white noise on a plane: the detail blur removes most of it, facing the camera
    or seen 55 degrees off its normal, where the depth-only blur keeps more of it (the
    depth changes along the plane, so it takes the slope for an edge)."""
    plane = plane_scene(5.0)
    a = np.radians(tilt)
    pose = look_at((0.0, -5.0 * np.sin(a), -5.0 + 5.0 * np.cos(a)), (0.0, 0.0, -5.0))
    _, cam = scene_camera(plane, Camera(pose=pose))
    f = renderer.render(plane, cam, RenderSettings(width=W, height=H), ao=False)
    assert (f.depth > 0).all()
    noisy = (0.6 + 0.2 * np.random.default_rng(1).standard_normal((H, W))).astype(np.float32)
    det = _blur(renderer, noisy, f.depth, f.depth, f.normal, cam, DETAIL)
    plane = _blur(renderer, noisy, f.depth, f.depth, f.normal, cam, PLANE_ONLY)
    bil = _blur(renderer, noisy, f.depth, f.depth, f.normal, cam, BILATERAL)
    inner = (slice(8, -8), slice(8, -8))
    sd_in, sd_det, sd_bil = noisy[inner].std(), det[inner].std(), bil[inner].std()
    # A 15-tap Gaussian of sigma 4 per axis leaves about 0.07 of white noise's SD.
    assert sd_det < 0.12 * sd_in, (sd_det, sd_in)
    assert plane[inner].std() < 0.12 * sd_in, plane[inner].std()  # one plane: even the sharpest weight keeps it
    assert abs(det[inner].mean() - 0.6) < 0.01
    if tilt:
        assert sd_bil > 1.5 * sd_det, (sd_bil, sd_det)


# 8 takes the shaders' power-of-two path (the squared cosine squared, DETAIL_POW2), 12 the log2
# and exp2 of any other power, 0 the plane term alone.
@pytest.mark.parametrize("half_res,power,sharpness", [(False, 8.0, 40.0), (True, 8.0, 40.0), (False, 12.0, 40.0),
                                                      (True, 12.0, 40.0), (False, 0.0, 2000.0), (True, 0.0, 2000.0)],
                         ids=["full", "half", "full-power-12", "half-power-12", "full-plane-only", "half-plane-only"])
def test_detail_matches_numpy_restatement(renderer, half_res, power, sharpness):
    scene, cam = scene_camera(load_scene("room"))
    w, h = 64, 48
    # No guard band: the restatement blurs the buffers it is given, the renderer's band would
    # give the border pixels taps beyond them.
    s = RenderSettings(width=w, height=h, guard_band=0.0).with_overrides(
        blur_mode="detail", half_res=half_res, blur_normal_power=power, blur_sharpness=sharpness)
    raw = renderer.render(scene, cam, s, blur=False)
    out = renderer.render(scene, cam, s)
    proj = cam.projection(w / h)
    focal = (proj[0, 0], proj[1, 1])
    scale = 2 if half_res else 1
    taps, falloff = constants.blur_kernel(s.blur, scale)
    gl = lambda a: a[::-1]  # noqa: E731 - to GL row order
    # The AO texels' depths: texel c was computed at full-res pixel min(c * scale, size - 1).
    cy, cx = np.mgrid[0:raw.ao_raw.shape[0], 0:raw.ao_raw.shape[1]]
    z_half = gl(raw.depth)[np.minimum(cy * scale, h - 1), np.minimum(cx * scale, w - 1)]
    ref = detail_blur(gl(raw.ao_raw), z_half, gl(raw.normal), focal=focal, full_size=(w, h), scale=scale,
                      taps=taps, falloff=falloff, sharpness=sharpness, normal_power=power)
    if half_res:
        ref = detail_upsample(ref, z_half, gl(raw.depth), gl(raw.normal), focal=focal, sharpness=sharpness,
                              normal_power=power)
    diff = np.abs(gl(out.ao) - ref)
    assert out.ao.min() < 0.85 and np.abs(out.ao - raw.ao).max() > 0.01  # real occlusion, really blurred
    assert diff.max() < 2e-4, diff.max()


def test_half_res_blur_at_ao_resolution_keeps_the_crease(renderer):
    f, cam, floor = _crease_buffers(renderer)
    ao_full = np.where(floor, 0.3, 1.0).astype(np.float32)
    # The half-res grid's texels (GL order: texel c at pixel 2c), as the AO pass would make them.
    gl_ao, gl_z = ao_full[::-1][::2, ::2], f.depth[::-1][::2, ::2]
    half_depth = np.ascontiguousarray(f.depth)
    det = _blur(renderer, gl_ao[::-1], gl_z[::-1], half_depth, f.normal, cam, DETAIL, scale=2)
    bil = _blur(renderer, gl_ao[::-1], gl_z[::-1], half_depth, f.normal, cam, BILATERAL, scale=2)
    want = gl_ao[::-1]
    floor_half = (f.normal[::-1][::2, ::2][::-1][..., 1] > 0.7)
    rows = np.arange(want.shape[0])[:, None]
    crease = np.argmax(floor_half, axis=0)[None, :]
    near = np.abs(rows - crease) <= 2
    assert np.abs(bil - want)[near].mean() > 0.1, np.abs(bil - want)[near].mean()
    assert np.abs(det - want)[near].max() < 0.01, np.abs(det - want)[near].max()


@pytest.mark.parametrize("over", [{}, {"half_res": True}, {"msaa": "4"}, {"msaa": "4", "half_res": True},
                                  {"msaa": "4", "half_res": True, "blur_res": "full"}],
                         ids=["full", "half", "msaa4", "half-msaa4", "half-fullblur-msaa4"])
def test_detail_mode_properties(renderer, over):
    """Every path of the mode: a plane facing the camera stays unoccluded, the room's inside
    corner is darker than its open floor, and two renders are bit-identical."""
    plane = plane_scene(5.0)
    _, pcam = scene_camera(plane, plane.camera)
    s = RenderSettings(width=W, height=H).with_overrides(blur_mode="detail", **over)
    assert renderer.render(plane, pcam, s, radius=1.0).ao.min() > 0.98
    from test_ao import ROOM_OPEN_FLOOR, project

    scene, cam = scene_camera(load_scene("room"))
    a = renderer.render(scene, cam, s)
    b = renderer.render(scene, cam, s)
    assert np.array_equal(a.ao, b.ao) and np.array_equal(a.color, b.color)
    cx, cy = project(cam, (0.04, 0.0, 0.04), W, H)
    fx, fy = project(cam, ROOM_OPEN_FLOOR, W, H)
    assert a.ao[cy - 1:cy + 2, cx - 1:cx + 2].mean() < a.ao[fy - 1:fy + 2, fx - 1:fx + 2].mean() - 0.2
    assert not np.array_equal(a.ao, renderer.render(scene, cam, s, blur_mode="bilateral").ao)


@pytest.mark.parametrize("half_res", [False, True], ids=["full", "half"])
def test_api_detail_mode_agrees_with_the_renderer(renderer, half_res):
    from ssao.render import api

    scene, cam = scene_camera(load_scene("room"))
    # No guard band: the API has only the buffers it is given (it does not use one).
    s = RenderSettings(width=W, height=H, guard_band=0.0).with_overrides(blur_mode="detail", half_res=half_res)
    f = renderer.render(scene, cam, s)
    proj = cam.projection(W / H)
    with_n = api.ambient_occlusion(f.depth, f.normal, projection=proj, settings=s, radius=f.radius)
    assert np.abs(with_n - f.ao).max() < 1e-3
    # Without normals: HBAO's no-normals path, and the plane of the blur from the depth (the
    # other techniques get normals reconstructed from the depth, and the blur reads those).
    s = s.with_overrides(technique="hbao")
    f = renderer.render(scene, cam, s)
    no_n = api.ambient_occlusion(f.depth, projection=proj, settings=s, radius=f.radius)
    bil = api.ambient_occlusion(f.depth, projection=proj, settings=s, radius=f.radius, blur_mode="bilateral")
    assert not np.array_equal(no_n, bil)
    assert np.abs(no_n - f.ao).mean() < 0.02


def test_settings_and_flags(tmp_path):
    from conftest import run_cli

    assert RenderSettings().blur.mode == "detail"  # the measured default (QUALITY.md)
    assert RenderSettings().with_overrides(blur_mode="detail", blur_normal_power=4).blur == \
        BlurSettings(mode="detail", normal_power=4.0)
    # each mode has its own kernel where none is given; given ones apply to both
    from ssao.render.settings import BLUR_MODE_DEFAULTS

    for mode, (k, sharp) in BLUR_MODE_DEFAULTS.items():
        b = BlurSettings(mode=mode)
        assert (b.kernel_radius, b.depth_sharpness) == (k, sharp)
        assert (BlurSettings(mode=mode, radius=5, sharpness=9.0).kernel_radius,
                BlurSettings(mode=mode, radius=5, sharpness=9.0).depth_sharpness) == (5, 9.0)
    r = run_cli("render", "room", "--size", "48x36", "--blur-mode", "sharp", "-o", tmp_path / "x.png")
    assert r.returncode == 2 and "invalid choice" in r.stderr
    r = run_cli("render", "room", "--size", "48x36", "--blur-normal-power", "-1", "-o", tmp_path / "x.png")
    assert r.returncode == 2 and r.stderr.startswith("error: blur_normal_power")


@pytest.mark.parametrize("over", [{}, {"half_res": True}, {"half_res": True, "blur_res": "full"}, {"msaa": "4"},
                                  {"technique": "gtao", "guard_band": 0.0}, {"blur_normal_power": 12.0},
                                  {"technique": "hbao"}],
                         ids=["full", "half", "half-fullblur", "msaa4", "gtao-noband", "power-12", "hbao"])
def test_the_blur_reads_its_taps_normals_from_the_ao_targets(renderer, over, monkeypatch):
    """The detail blur's taps read their normal texels from the AO texture they blur (its
    third channel, packed) instead of the normal buffer: the engines (the slice engines and
    HBAO) write them for the X pass, the X pass for the Y pass. The same blur, to the rounding
    of one 8-bit decode (bit for bit on llvmpipe)."""
    import ssao.render.passes.blur as blur_pass

    scene, cam = scene_camera(load_scene("room"))
    s = RenderSettings(width=96, height=72).with_overrides(**over)
    if s.msaa.samples not in renderer.supported_samples():
        pytest.skip(f"this driver lacks {s.msaa.samples}x MSAA")
    frames = {}
    for on in (False, True):
        monkeypatch.setattr(blur_pass, "CARRY_NORMALS", on)
        frames[on] = renderer.render(scene, cam, s)
        t = renderer.ao_stage._t
        assert t["ao_tmp"].components == (4 if on else 2)
        assert t["ao_raw"].components == (4 if on else 2)
        assert renderer.ao_stage.carried_normals == on
    a, b = frames[False], frames[True]
    assert a.ao.min() < 0.85  # real occlusion to blur
    assert np.abs(a.ao - b.ao).max() < 1e-5 and np.array_equal(a.ao_raw, b.ao_raw)
