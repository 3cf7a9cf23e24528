"""Rendering core (Scene3D, resolve, scene loading, CLI errors), checked against geometry and
against an independent renderer."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import plane_scene, run_cli
from ssao.scene.camera import Camera, look_at
from ssao.render.pipeline import scene_camera
from ssao.scene.scene import from_arrays, load_scene
from ssao.render.settings import RenderSettings

SMALL = RenderSettings(width=160, height=120)


def test_plane_head_on_has_constant_depth_equal_to_distance(renderer):
    scene = plane_scene(distance=5.0)
    _, cam = scene_camera(scene, scene.camera)
    f = renderer.render(scene, cam, SMALL, technique="none")
    assert f.depth.shape == (120, 160)
    assert np.all(f.background == False)  # noqa: E712
    np.testing.assert_allclose(f.depth, 5.0, rtol=1e-5)
    # The normal of a plane facing the camera points straight at it.
    np.testing.assert_allclose(f.normal[60, 80], [0, 0, 1], atol=0.02)


def test_sphere_centre_normal_points_at_camera(renderer):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    eye = np.array([0.3, 0.2, 4.0])
    centre = np.array([0.3, 0.2, 0.0])  # the camera looks at the sphere through its centre...
    m.apply_translation(centre)
    scene = from_arrays(m.vertices, m.faces, "sphere", Camera(pose=look_at(eye, centre)))
    _, cam = scene_camera(scene, scene.camera)
    f = renderer.render(scene, cam, SMALL, technique="none")
    n = f.normal[59:61, 79:81].reshape(-1, 3).mean(axis=0)
    n /= np.linalg.norm(n)
    assert n[2] > 0.995, n  # ... so the normal at the image centre faces +Z (toward the eye)
    # and the depth there is distance to the sphere's front: 4 - 1.
    assert abs(float(f.depth[59:61, 79:81].mean()) - 3.0) < 0.01


def _write_child_node_scene(path):
    from ssao.scene.gltf_writer import Mesh, Node, PerspectiveCamera, write_gltf

    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3]])
    # Parent moves by (0, 0, -10); child rotates 90 degrees about +Y and scales by 2:
    # the unit quad's local +X edge lands on world -Z.
    s = math.sqrt(0.5)
    child = Node("child", mesh=Mesh("quad", pos, idx), rotation=(0, s, 0, s), scale=(2, 2, 2))
    parent = Node("parent", children=[child], translation=(0, 0, -10))
    cam = Node("cam", camera=PerspectiveCamera(yfov=math.radians(50), znear=0.1), translation=(6, 0, -10),
               rotation=(0, s, 0, s))  # at +X of the quad, looking down -X
    write_gltf(path, [parent, cam])


def test_gltf_rotated_scaled_child_lands_where_expected(tmp_path, renderer):
    path = tmp_path / "child.glb"
    _write_child_node_scene(path)
    scene = load_scene(path)
    pos = np.concatenate([m[1] for m in scene.meshes])
    # Local (x, y, 0) -> rotate about Y by 90 deg: (0, y, -x) -> scale 2 -> translate.
    assert np.allclose(sorted(set(np.round(pos[:, 0], 5))), [0.0])
    np.testing.assert_allclose(pos[:, 1].min(), -2)
    np.testing.assert_allclose([pos[:, 2].min(), pos[:, 2].max()], [-12, -8], atol=1e-6)
    # The file's camera sits at x = 6 looking down -X at the quad (now in the x = 0 plane).
    _, cam = scene_camera(scene)
    np.testing.assert_allclose(cam.pose[:3, 3], [6, 0, -10], atol=1e-6)
    f = renderer.render(scene, cam, SMALL, technique="none")
    assert abs(float(f.depth[60, 80]) - 6.0) < 1e-4
    assert f.background[2, 2]  # the 4x4 quad at distance 6 does not cover the corner


def test_msaa4_resolved_depth_equals_single_sample_away_from_edges(renderer):
    scene = load_scene("room")
    scene, cam = scene_camera(scene)
    f1 = renderer.render(scene, cam, SMALL, technique="none")
    d1, n1 = f1.depth, f1.normal
    d4 = renderer.render(scene, cam, SMALL, technique="none", msaa="4").depth
    # Away from edges and creases: the 3x3 neighbourhood has smooth depth and one normal.
    pad = np.pad(d1, 1, mode="edge")
    npad = np.pad(n1, ((1, 1), (1, 1), (0, 0)), mode="edge")
    nb = np.stack([pad[1 + dy:121 + dy, 1 + dx:161 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    nn = np.stack([npad[1 + dy:121 + dy, 1 + dx:161 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    flat = np.abs(nn - n1).max(axis=(0, 3)) < 0.02
    interior = (np.abs(nb - d1).max(axis=0) < 0.02 * np.maximum(d1, 1e-6)) & (d1 > 0) & flat
    assert interior.mean() > 0.8
    np.testing.assert_allclose(d4[interior], d1[interior], rtol=2e-3)


def _fronto_parallel_scene(path):
    """Quads at several depths, all facing a rotated camera: depth is constant on each, so a
    sub-pixel difference in where the two renderers sample cannot change it."""
    from ssao.scene.gltf_writer import Mesh, Node, write_gltf

    pose = look_at((2.0, 1.0, 3.0), (0.0, 0.0, -4.0))
    right, up, back = pose[:3, 0], pose[:3, 1], pose[:3, 2]
    eye = pose[:3, 3]
    nodes = []
    for k, (dist, sx, sy, half) in enumerate([(9.0, 0.0, 0.0, 8.0), (6.0, -1.0, 0.5, 0.8), (4.0, 0.8, -0.4, 0.5),
                                              (3.0, -0.3, -0.5, 0.3), (7.5, 1.5, 1.2, 0.9)]):
        c = eye - back * dist + right * sx + up * sy
        quad = np.array([c + (-right - up) * half, c + (right - up) * half, c + (right + up) * half,
                         c + (-right + up) * half], dtype=np.float32)
        nodes.append(Node(f"q{k}", mesh=Mesh(f"q{k}", quad, np.array([[0, 1, 2], [0, 2, 3]]))))
    write_gltf(path, nodes)
    return Camera(pose=pose, yfov=math.radians(55))


def test_depth_agrees_with_pyrender(tmp_path, renderer):
    pytest.importorskip("pyrender")
    path = tmp_path / "quads.glb"
    cam0 = _fronto_parallel_scene(path)
    scene, cam = scene_camera(load_scene(path), cam0)
    w, h = 160, 120
    ours = renderer.render(scene, cam, RenderSettings(width=w, height=h), technique="none").depth
    out = tmp_path / "pr.npy"
    pose = ",".join(repr(float(v)) for v in cam.pose.flatten())
    cmd = [sys.executable, str(Path(__file__).with_name("pyrender_depth.py")), str(path), str(w), str(h),
           str(out), repr(cam.yfov), repr(cam.znear), repr(cam.zfar), pose]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    theirs = np.load(out)
    assert ((ours > 0) != (theirs > 0)).mean() < 0.02  # same coverage, up to silhouettes
    # Pixels whose 3x3 neighbourhood lies on one quad in both renders.
    def interior(d):
        pad = np.pad(d, 1, mode="edge")
        nb = np.stack([pad[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
        return (np.abs(nb - d).max(axis=0) < 1e-3 * np.maximum(d, 1e-6)) & (d > 0)
    both = interior(ours) & interior(theirs)
    assert both.mean() > 0.8
    assert len(np.unique(np.round(ours[both], 2))) >= 5  # every quad is seen
    rel = np.abs(ours[both] - theirs[both]) / theirs[both]
    assert rel.max() < 1e-3, rel.max()


def test_depth_on_tilted_floor_matches_ray_intersection(renderer):
    """Our depth against an analytic ray-plane intersection on the room's floor (y = 0)."""
    scene, cam = scene_camera(load_scene("room"))
    w, h = 160, 120
    d = renderer.render(scene, cam, RenderSettings(width=w, height=h), technique="none").depth
    proj = cam.projection(w / h)
    for x, y in [(80, 110), (10, 115), (150, 100)]:
        ndc = np.array([(x + 0.5) / w * 2 - 1, 1 - (y + 0.5) / h * 2])
        ray = cam.pose[:3, :3] @ np.array([ndc[0] / proj[0, 0], ndc[1] / proj[1, 1], -1.0])
        depth = -cam.pose[1, 3] / ray[1]  # eye-space ray has z = -1: lambda is the depth
        assert abs(d[y, x] - depth) < 1e-4 * depth


@pytest.mark.needs_system("osmesa")
def test_egl_and_osmesa_agree():
    from ssao.render.pipeline import Renderer

    scene, cam = scene_camera(load_scene("spheres"))
    frames = {}
    for backend in ("egl", "osmesa"):
        with Renderer(backend=backend) as r:
            assert "llvmpipe" in r.ctx.info["GL_RENDERER"] or backend == "egl"
            frames[backend] = r.render(scene, cam, RenderSettings(width=96, height=72))
    a, b = frames["egl"], frames["osmesa"]
    np.testing.assert_allclose(a.depth, b.depth, rtol=1e-6)
    assert np.abs(a.color - b.color).max() <= 1 / 255 + 1e-6


def _api_frame(renderer, scene_name, size, **flat):
    w, h = size
    scene, cam = scene_camera(load_scene(scene_name))
    return renderer.render(scene, cam, RenderSettings(width=w, height=h).with_overrides(**flat))


def _png(values):
    """What an 8-bit PNG holds for float values: round(clip(v) * 255) / 255."""
    return np.rint(np.clip(values, 0.0, 1.0) * 255.0) / 255.0


def _srgb_png(linear):
    """What an 8-bit PNG of a linear colour holds: the sRGB curve (IEC 61966-2-1), then 8 bits."""
    c = np.clip(linear, 0.0, 1.0).astype(np.float64)
    return _png(np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055))


def _close_to_srgb(png, linear):
    """ssao encodes from a table (2^-11 buckets): at most one 8-bit level off the exact curve, rarely."""
    d = np.abs(png - _srgb_png(linear))
    return d.max() <= 1 / 255 + 1e-6 and (d > 1e-6).mean() < 0.01


def test_render_cli_writes_each_output_with_its_documented_mapping(tmp_path, renderer):
    """Every output of `ssao render` read back and checked against the Python API's frame of
    the same settings: -o the composite (colour x AO), --ao-out the AO, --depth-out the linear
    depth (raw in EXR, / the farthest surface in PNG, background 0), --normal-out the eye-space
    normals (raw in EXR, n*0.5+0.5 in PNG, background 0), --color-out Scene3D's colour before AO;
    colours in PNG sRGB-encoded, in EXR linear."""
    from ssao.images.io import read_image

    out = {k: tmp_path / f"{k}.{ext}" for k, ext in (("main", "png"), ("main_f", "exr"), ("ao", "exr"),
                                                      ("ao_p", "png"), ("d", "exr"), ("d_p", "png"), ("n", "exr"),
                                                      ("n_p", "png"), ("c", "png"))}
    for flags in (["-o", out["main"], "--ao-out", out["ao"], "--depth-out", out["d"], "--normal-out", out["n"],
                   "--color-out", out["c"]],
                  ["-o", out["main_f"], "--ao-out", out["ao_p"], "--depth-out", out["d_p"], "--normal-out",
                   out["n_p"]]):
        r = run_cli("render", "spheres", "--size", "64x48", *flags)
        assert r.returncode == 0, r.stderr
    f = _api_frame(renderer, "spheres", (64, 48))
    fg = f.depth > 0
    assert fg.any() and (~fg).any()
    # the composite: sRGB 8-bit in PNG, linear float in EXR, and it is colour x AO
    assert np.array_equal(read_image(out["main_f"]), f.color)
    assert _close_to_srgb(read_image(out["main"]), f.color)
    assert np.allclose(f.color, f.scene_color * f.ao[..., None], atol=1e-6)
    # AO: raw in EXR, 8-bit in PNG; somewhere occluded
    ao = read_image(out["ao"])[..., 0]
    assert np.array_equal(ao, f.ao) and ao.min() < 0.9
    assert np.abs(read_image(out["ao_p"])[..., 0] - _png(f.ao)).max() < 1e-6
    # depth: raw eye depth in EXR; in PNG divided by the farthest surface, background 0
    assert np.array_equal(read_image(out["d"])[..., 0], f.depth)
    d_png = read_image(out["d_p"])[..., 0]
    assert np.abs(d_png - _png(np.where(fg, f.depth / f.depth[fg].max(), 0.0))).max() < 1e-6
    assert d_png[~fg].max() == 0.0 and d_png.max() == 1.0
    # normals: raw in EXR; n*0.5+0.5 in PNG (a camera-facing normal (0, 0, 1) is (0.5, 0.5, 1)), background 0
    assert np.array_equal(read_image(out["n"]), f.normal)
    n_png = read_image(out["n_p"])
    assert np.abs(n_png - np.where(fg[..., None], _png(f.normal * 0.5 + 0.5), 0.0)).max() < 1e-6
    assert (n_png[~fg] == 0).all() and n_png[fg].min() >= 0.0 and (n_png[fg][:, 2] > 0.5).all()
    # the colour before AO: Scene3D's colour, lighter than the composite where the AO darkens
    c = read_image(out["c"])
    assert _close_to_srgb(c, f.scene_color)
    dark = fg & (f.ao < 0.8)
    assert dark.sum() > 5 and (c[dark].sum(-1) > read_image(out["main"])[dark].sum(-1) + 0.05).all()


def test_render_json_and_timings_report_the_render(tmp_path):
    import json

    out = tmp_path / "r.png"
    r = run_cli("render", "room", "--size", "48x36", "-o", out, "--json", "--ao-out", tmp_path / "a.png")
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["outputs"] == {"output": str(out), "ao": str(tmp_path / "a.png")} and j["size"] == [48, 36]
    assert {"scene3d", "composite"} <= set(j["timings_ms"]) and all(v >= 0 for v in j["timings_ms"].values())
    assert j["radius"] > 0 and len(j["camera"]["pose"]) == 4 and 0 < j["camera"]["znear"] < j["camera"]["zfar"]
    r = run_cli("render", "room", "--size", "48x36", "-o", out, "--timings")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert lines[0].split() == ["pass", "ms"] and lines[-1] == str(out)
    rows = {ln.split()[0]: float(ln.split()[1]) for ln in lines[1:-1]}
    assert "scene3d" in rows and "composite" in rows and "total" in rows
    assert abs(rows["total"] - sum(v for k, v in rows.items() if k != "total")) < 0.01 * len(rows)


def test_an_untimed_render_is_the_same_picture_without_the_pass_times(renderer):
    """render(timed=False) drops the timer query around each pass (the view times a few frames
    a second): Frame.timings is empty, and every image is the timed frame's, bit for bit."""
    from ssao.scene.scene import load_scene

    scene = load_scene("nave")
    for half in (False, True):
        timed = renderer.render(scene, width=96, height=72, half_res=half)
        untimed = renderer.render(scene, width=96, height=72, half_res=half, timed=False)
        assert set(timed.timings) >= {"scene3d", "composite"} and untimed.timings == {}
        for name in ("color", "ao", "depth"):
            assert np.array_equal(getattr(timed, name), getattr(untimed, name)), name
        assert renderer.render(scene, width=96, height=72, half_res=half).timings  # timed again by default


def test_the_half_res_composite_writes_the_pictures_png_bytes_where_asked(renderer):
    """render(encode_into=tex): the half-res detail composite (ssao view's default path) also
    writes the opaque picture's PNG bytes, top row first, into tex (Frame.encoded): the bytes
    ssao.images.color.encode_srgb8 makes of the picture read back. Elsewhere (the full-res
    fragment composite) tex is left alone and Frame.encoded is False."""
    from ssao.images.color import encode_srgb8
    from ssao.scene.scene import load_scene

    scene, (w, h) = load_scene("nave"), (96, 72)
    renderer.make_current()  # another test may have left its own context current
    tex = renderer.ctx.texture((w, h), 4, dtype="f1")
    try:
        for half, background in ((True, "black"), (True, "steelblue"), (False, "black")):
            tex.write(bytes([7]) * (w * h * 4))
            f = renderer.render(scene, width=w, height=h, half_res=half, background=background,
                                encode_into=tex, read_back="color")
            got = np.frombuffer(tex.read(), np.uint8).reshape(h, w, 4)
            assert f.encoded == half
            if half:
                assert np.array_equal(got[..., :3], encode_srgb8(f.color)) and (got[..., 3] == 255).all()
            else:
                assert (got == 7).all()
        with pytest.raises(ValueError, match="encode_into"):
            renderer.render(scene, width=w + 2, height=h, half_res=True, encode_into=tex)
    finally:
        tex.release()


def test_keep_picture_false_writes_the_same_bytes_and_no_linear_picture(renderer):
    """render(encode_into=tex, keep_picture=False), what ssao view runs: the same PNG bytes as
    with the picture kept, and the linear picture left unwritten (picture_texture() None; the
    old contents of its texture stay). A read-back, or a composite that does not write the
    bytes (full res), keeps the picture all the same."""
    from ssao.scene.scene import load_scene

    scene, (w, h) = load_scene("nave"), (96, 72)
    renderer.make_current()  # another test may have left its own context current
    tex = renderer.ctx.texture((w, h), 4, dtype="f1")
    try:
        kept = renderer.render(scene, width=w, height=h, half_res=True, encode_into=tex, read_back=False)
        want = tex.read()
        picture = renderer.picture_texture()
        assert kept.encoded and picture is not None
        before = picture.read()
        tex.write(bytes(len(want)))
        f = renderer.render(scene, width=w, height=h, half_res=True, steps=3, encode_into=tex, keep_picture=False,
                            read_back=False)
        assert f.encoded and renderer.picture_texture() is None
        assert picture.read() == before  # a different frame (steps=3), not written into it
        renderer.render(scene, width=w, height=h, half_res=True, encode_into=tex, keep_picture=False, read_back=False)
        assert tex.read() == want
        f = renderer.render(scene, width=w, height=h, half_res=True, encode_into=tex, keep_picture=False,
                            read_back="color")
        assert renderer.picture_texture() is not None and f.color is not None and tex.read() == want
        f = renderer.render(scene, width=w, height=h, encode_into=tex, keep_picture=False, read_back=False)
        assert not f.encoded and renderer.picture_texture() is not None
    finally:
        tex.release()


def test_info_json_without_a_scene_describes_the_renderer():
    import json

    r = run_cli("info", "--json")
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert "llvmpipe" in j["renderer"].lower() or j["renderer"]
    assert j["gl_version"].startswith("4.") and j["max_texture_size"] >= 4096 and j["max_samples"] >= 1


@pytest.mark.parametrize("args,needle", [
    (["render", "/nonexistent/x.glb"], "not found"),
    (["render", "NOTASCENE_PATH.txt"], "not found"),
    (["render", "spheres", "--msaa", "8q"], "supports"),
    (["render", "spheres", "--msaa", "3"], "invalid choice"),
    (["render", "spheres", "--size", "0x100"], "size"),
    (["render", "spheres", "--size", "20000x100"], "GL_MAX_TEXTURE_SIZE"),
    (["render", "spheres", "--directions", "0"], "directions"),
])
def test_bad_input_exit_2_one_line(tmp_path, args, needle):
    out = tmp_path / "o.png"
    r = run_cli(*args, "-o", out)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and (lines[0].startswith("error:") or "usage" in r.stderr), r.stderr
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_not_gltf_file_is_error(tmp_path):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"this is not a glTF file at all")
    r = run_cli("render", bad, "-o", tmp_path / "o.png")
    assert r.returncode == 2 and r.stderr.startswith("error:") and len(r.stderr.strip().splitlines()) == 1
    bad2 = tmp_path / "bad.gltf"
    bad2.write_text("{not json")
    r = run_cli("render", bad2, "-o", tmp_path / "o.png")
    assert r.returncode == 2 and r.stderr.startswith("error:")


def test_info_prints_capabilities():
    r = run_cli("info")
    assert r.returncode == 0
    for key in ("renderer", "gl_version", "max_samples", "max_texture_size", "timer_query", "compute_shader"):
        assert key in r.stdout


def test_scenes_lists_bundled():
    r = run_cli("scenes")
    assert r.returncode == 0
    for name in ("nave", "room", "spheres", "thin"):
        assert name in r.stdout


def test_orbit_pitch_raises_camera():
    scene = load_scene("room")
    _, c0 = scene_camera(scene)
    _, c1 = scene_camera(scene, orbit=(0.0, 20.0))
    assert c1.pose[1, 3] > c0.pose[1, 3]
    d0 = np.linalg.norm(c0.pose[:3, 3] - scene.centre)
    d1 = np.linalg.norm(c1.pose[:3, 3] - scene.centre)
    assert abs(d0 - d1) < 1e-6 * d0  # orbit keeps the distance
    _, cz = scene_camera(scene, zoom=2.0)
    assert abs(np.linalg.norm(cz.pose[:3, 3] - scene.centre) - d0 / 2) < 1e-6 * d0


def test_exr_composite_is_float_not_8bit(tmp_path):
    out = tmp_path / "c.exr"
    r = run_cli("render", "room", "--size", "64x48", "-o", out)
    assert r.returncode == 0, r.stderr
    from ssao.images.io import read_image

    img = read_image(out)
    assert img.dtype == np.float32
    steps = img * 255.0
    assert np.abs(steps - np.round(steps)).max() > 1e-3  # not quantized to 1/255


def test_edge_threshold_range_checked_before_gl(tmp_path):
    r = run_cli("render", "room", "--size", "32x24", "--edge-threshold", "-1", "-o", tmp_path / "o.png")
    assert r.returncode == 2 and "edge_threshold" in r.stderr and not (tmp_path / "o.png").exists()


# --- Scene3D draw order (front to back) ------------------------------------------------------

NAVE = Path(__file__).resolve().parents[1] / "scenes" / "nave.glb"


def _flat(scene):
    """All of a scene's triangles as one (T, 3) uint32 array into the concatenated positions."""
    starts = np.cumsum([0] + [len(m[1]) for m in scene.meshes])[:-1]
    tri = np.concatenate([i.astype(np.int64) + b for (_, _, i), b in zip(scene.meshes, starts)])
    return np.concatenate([m[1] for m in scene.meshes]), tri.astype(np.uint32)


def test_draw_order_is_a_permutation_of_whole_triangles():
    from ssao.render.passes.scene3d import DrawOrder

    scene, cam = scene_camera(load_scene(NAVE))
    pos, tri = _flat(scene)
    out = DrawOrder(pos, tri).indices(cam.view).reshape(-1, 3)
    assert out.dtype == np.uint32 and out.shape == tri.shape
    # Same triangles, each with its own vertex order (winding) intact.
    assert sorted(map(tuple, out)) == sorted(map(tuple, tri))
    assert not np.array_equal(out, tri), "the nave's file order is not front to back"


def test_draw_order_puts_the_nearer_quad_first_and_follows_the_camera():
    from ssao.render.passes.scene3d import DrawOrder

    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    pos = np.concatenate([quad, quad + [0, 0, -10]]).astype(np.float32)  # a near and a far quad
    tri = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], np.uint32)
    order = DrawOrder(pos, tri)
    front = Camera(pose=look_at((0.5, 0.5, 5.0), (0.5, 0.5, 0.0))).view
    back = Camera(pose=look_at((0.5, 0.5, -15.0), (0.5, 0.5, -10.0))).view
    np.testing.assert_array_equal(order.indices(front).reshape(-1, 3), tri)
    np.testing.assert_array_equal(order.indices(back).reshape(-1, 3), tri[[2, 3, 0, 1]])


def test_draw_order_changes_depth_only_at_z_ties_and_not_with_history(renderer):
    """Front to back rejects hidden fragments early; the image is the file order's except where
    two surfaces meet within z-buffer precision, and a view renders the same whatever view
    came before it."""
    from ssao.render.passes import scene3d

    scene, cam = scene_camera(load_scene(NAVE))
    _, side = scene_camera(scene, orbit=(40.0, 10.0))
    s = RenderSettings(width=320, height=240)
    a = renderer.render(scene, cam, s, technique="none")
    renderer.render(scene, side, s, technique="none")  # re-orders the index buffer
    b = renderer.render(scene, cam, s, technique="none")
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.normal, b.normal)

    file_order = _flat(scene)[1].reshape(-1)
    orig = scene3d.DrawOrder.indices
    try:
        scene3d.DrawOrder.indices = lambda self, view: file_order
        renderer._order_view = None
        c = renderer.render(scene, cam, s, technique="none")
    finally:
        scene3d.DrawOrder.indices = orig
        renderer._order_view = None
    rel = np.abs(a.depth - c.depth) / np.maximum(c.depth, 1e-6)
    assert np.count_nonzero(rel > 1e-6) <= 0.0005 * rel.size
    assert rel.max() < 1e-4  # z-buffer precision, not a different surface


def test_scene_without_triangles_is_a_user_error(renderer):
    from ssao.errors import UserError

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    scene = from_arrays(pos, np.zeros((0, 3), np.uint32), camera=Camera(pose=look_at((0, 0, 3), (0, 0, 0))))
    with pytest.raises(UserError, match="no triangles"):
        renderer.render(scene, scene.camera, RenderSettings(width=64, height=48))


def test_one_row_frame_arrays_are_writable_copies(renderer):
    scene = plane_scene(distance=5.0)
    _, cam = scene_camera(scene, scene.camera)
    f = renderer.render(scene, cam, RenderSettings(width=64, height=1))
    for name in ("color", "scene_color", "depth", "normal", "ao"):
        a = getattr(f, name)
        assert a.flags.c_contiguous and a.flags.writeable and a.flags.owndata, name
