"""Ground-truth ambient occlusion: rays traced against the scene's triangles on the CPU
(Embree, through the `embreex` bindings), vectorized over all pixels.

Primary rays go through the same pixel centres, with the same camera and clip planes, as
the GL renderer, so both see the same surface; the depth written is the same linear eye
depth as `Frame.depth` (0 = background). At each visible point, `spp` rays of length R
(the renderer's radius) are cast over the hemisphere around the geometric (triangle)
normal, turned to face the camera. Two weightings:

- ``cosine``: AO = (1/pi) * integral of V(w) cos(theta) dw, binary visibility V within R,
  cosine-weighted: the standard ground truth (rays drawn from a cosine density, so the
  estimate is the fraction of unoccluded rays).
- ``falloff``: HBAO's own integral (Bavoil & Sainz 2008, eq. 1): AO = 1 - (1/2pi) *
  integral of (1 - V(w)) W(d) dw over the hemisphere's solid angle, where an occluder at
  distance d < R counts W(d) = 1 - W0 d^2 / R^2 (rays drawn uniformly over solid angle).

Every ray sees what Scene3D draws (`Visibility`): it passes through texels of alpha cut-out
materials below their cutoff and, with `cull_back_faces`, single-sided faces seen from
behind, re-traced from just past them. A scene with neither is traced exactly as before.

Random numbers come from a counter-based hash of (seed, pixel, sample, dimension), so the
image does not depend on how the work is batched: same inputs, bit-identical output.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..scene.camera import Camera
from ..errors import UserError
from ..scene.materials import texture_alpha
from ..scene.scene import Scene

WEIGHTINGS = ("cosine", "falloff")
# Bump when the estimator changes what it computes (ray origins, sampling, hashing...):
# cached references (ssao.evaluation.refcache) made by another version are not reused.
REFERENCE_VERSION = 1
MAX_SPP = 1 << 16
RAYS_PER_CALL = 1 << 20  # hemisphere rays traced per Embree call: bounds memory (~100 MiB)


@dataclass
class ReferenceResult:
    """Ray-traced AO of one view. Images are top row first, like `Frame`."""

    ao: np.ndarray        # (H, W) float32, 1 = unoccluded; background 1
    depth: np.ndarray     # (H, W) float32 linear eye depth, 0 = background
    stderr: np.ndarray    # (H, W) float32 Monte Carlo standard error of each pixel's AO
    position: np.ndarray  # (H, W, 3) float64 world-space hit points (0 for background)
    normal: np.ndarray    # (H, W, 3) float64 world-space geometric normal facing the camera
    spp: int
    weighting: str
    radius: float
    attenuation: float
    seed: int
    seconds: float = 0.0
    # With breakdown=True: the part of each pixel's occlusion (1 - ao) caused by occluders
    # outside the view, and by occluders hidden behind the visible surface (not in the
    # depth buffer), which no screen-space method can see. None otherwise.
    occ_offscreen: np.ndarray | None = None
    occ_hidden: np.ndarray | None = None

    def occlusion_shares(self) -> dict | None:
        """Fractions of the total occlusion over surface pixels due to off-screen and hidden
        occluders (None without a breakdown)."""
        if self.occ_offscreen is None:
            return None
        fg = self.foreground
        total = float(np.sum(1.0 - self.ao[fg], dtype=np.float64))
        if total <= 0:
            return {"offscreen": 0.0, "hidden": 0.0, "visible": 1.0}
        off = float(np.sum(self.occ_offscreen[fg], dtype=np.float64)) / total
        hid = float(np.sum(self.occ_hidden[fg], dtype=np.float64)) / total
        return {"offscreen": off, "hidden": hid, "visible": 1.0 - off - hid}

    @property
    def foreground(self) -> np.ndarray:
        return self.depth > 0.0

    @property
    def noise(self) -> float:
        """The mean per-pixel standard error over surface pixels: the estimate's noise level."""
        fg = self.foreground
        return float(self.stderr[fg].mean()) if fg.any() else 0.0

    @property
    def noise_rms(self) -> float:
        """sqrt(mean SE^2): the RMSE a perfect candidate would show against this estimate."""
        fg = self.foreground
        return float(np.sqrt(np.mean(np.square(self.stderr[fg], dtype=np.float64)))) if fg.any() else 0.0


def _embree():
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError:
        raise UserError("the ray-traced reference needs embreex: pip install 'ssao[reference]'") from None
    return rtcore_scene, TriangleMesh


# Rays re-traced past hits Scene3D does not draw (Visibility) at most this many times each.
MAX_PASS_ROUNDS = 64


@dataclass(eq=False)
class Visibility:
    """What Scene3D leaves out of a scene's triangles, so the tracer sees past it as the GL
    depth does: texels of alpha cut-out materials (Material.cutoff: MASK, BLEND) whose alpha
    is below the cutoff, and with cull_back_faces the back faces of single-sided materials.
    Arrays are per traced face (the meshes' triangles in order) and per vertex.

    The alpha is glsl/scene3d.frag's: the vertex colour's (base colour factor x COLOR_0),
    times the texture's at the hit's interpolated texture coordinate, read with the sampler's
    wrap modes and mag filter on the base level (materials.texture_alpha). Where GL minifies
    the texture it reads a mip level instead, an average over the pixel's footprint: that
    moves the cut-out's edge by under a texel of the footprint, a sub-pixel difference in the
    depth, and hemisphere rays have no footprint at all, so the base level is their truth."""

    face_material: np.ndarray    # (F,) int64, indices into materials
    alpha: np.ndarray            # (V,) float64 vertex alpha
    uv: np.ndarray | None        # (V, 2) float64 texture coordinates (None: no textures)
    materials: list
    cutoff: np.ndarray           # (len(materials),) float64, -inf for opaque materials
    cutout: np.ndarray           # (F,) bool: a face of a cut-out material
    culled: np.ndarray | None    # (F,) bool: a face whose back is culled (None: no culling)
    front: np.ndarray            # (F,) float64: +1, or -1 where the mesh is mirrored (its front winds clockwise)

    @staticmethod
    def of(scene: Scene, cull_back_faces: bool = True) -> "Visibility | None":
        """The scene's Visibility; None where Scene3D draws every triangle whole from both
        sides (no cut-out material in use, no culling), so it is traced as solid triangles."""
        if scene.looks is None:
            return None  # drawn without materials: nothing is cut out or culled
        mats = scene.materials
        face_mat = np.concatenate([np.asarray(lk.material, np.int64) for lk in scene.looks])
        cutoff = np.array([-np.inf if m.cutoff is None else float(m.cutoff) for m in mats], np.float64)
        cutout = np.isfinite(cutoff)[face_mat]
        culled = None
        if cull_back_faces:
            culled = np.array([not m.double_sided for m in mats], bool)[face_mat]
            culled = culled if culled.any() else None
        if not cutout.any() and culled is None:
            return None
        alpha = np.concatenate([np.asarray(lk.colors, np.float64)[:, 3] for lk in scene.looks])
        uv = None
        if any(lk.uv is not None for lk in scene.looks):
            uv = np.concatenate([np.asarray(lk.uv, np.float64) if lk.uv is not None else np.zeros((len(p), 2))
                                 for lk, (_, p, _) in zip(scene.looks, scene.meshes)])
        front = np.concatenate([np.full(len(i), -1.0 if lk.mirrored else 1.0)
                                for lk, (_, _, i) in zip(scene.looks, scene.meshes)])
        return Visibility(face_mat, alpha, uv, list(mats), cutoff, cutout, culled, front)

    def digest(self) -> str:
        """sha256 of everything `hidden` depends on besides the triangles (for ssao.evaluation.refcache)."""
        import hashlib

        h = hashlib.sha256()
        for a in (self.face_material, self.alpha, self.cutoff, self.front):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(b"uv" + (np.ascontiguousarray(self.uv).tobytes() if self.uv is not None else b""))
        h.update(b"cull" + (np.packbits(self.culled).tobytes() if self.culled is not None else b""))
        for m in self.materials:
            if m.texture is not None:
                smp = m.sampler
                h.update(repr((m.texture.rgba.shape, smp.mag_filter, smp.wrap_s, smp.wrap_t)).encode())
                h.update(np.ascontiguousarray(m.texture.rgba[..., 3]).tobytes())
            else:
                h.update(b"-")
        return h.hexdigest()

    def hidden(self, prim, u, v, dirs, faces, face_normals) -> np.ndarray:
        """True where a hit (primID prim, Embree's barycentrics u, v, ray directions dirs)
        lies on something Scene3D does not draw; False for misses (prim -1)."""
        out = np.zeros(len(prim), bool)
        hit = np.flatnonzero(prim >= 0)
        if self.culled is not None:
            p = prim[hit]
            facing = np.einsum("ij,ij->i", face_normals[p] * self.front[p, None], dirs[hit])
            out[hit] = self.culled[p] & (facing > 0.0)  # seen from behind: GL culls it
            hit = hit[~out[hit]]
        sel = hit[self.cutout[prim[hit]]]
        if not sel.size:
            return out
        p = prim[sel]
        uu, vv = np.asarray(u, np.float64)[sel], np.asarray(v, np.float64)[sel]
        w = np.stack([1.0 - uu - vv, uu, vv], axis=1)  # hit = w0 v0 + w1 v1 + w2 v2
        tri = faces[p]
        alpha = np.einsum("ij,ij->i", w, self.alpha[tri])
        mat = self.face_material[p]
        for m in np.unique(mat):
            material = self.materials[m]
            if material.texture is not None:
                k = mat == m
                uv = np.einsum("ij,ijk->ik", w[k], self.uv[tri[k]])
                alpha[k] *= texture_alpha(material.texture, material.sampler, uv)
        out[sel] = alpha < self.cutoff[mat]
        return out


class _Tracer:
    """One Embree scene of all the scene's triangles, in one geometry so primID indexes `faces`.
    Hits on what Scene3D does not draw (Visibility: cut-out texels, culled back faces) are
    passed through: the ray goes on from just past them."""

    def __init__(self, scene: Scene, cull_back_faces: bool = True):
        rtcore_scene, TriangleMesh = _embree()
        verts, faces, base = [], [], 0
        for _, pos, idx in scene.meshes:
            verts.append(np.asarray(pos, dtype=np.float64))
            faces.append(np.asarray(idx, dtype=np.int64) + base)
            base += len(pos)
        self.vertices = np.concatenate(verts)
        self.faces = np.concatenate(faces)
        tri = self.vertices[self.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        self.face_normals = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
        # Offsets off a surface follow the scene's scale and float32 precision of the coordinates.
        self.eps = 2e-6 * (float(np.abs(self.vertices).max()) + scene.diagonal)
        self.visibility = Visibility.of(scene, cull_back_faces)
        self.unresolved = 0  # rays still on hidden hits after MAX_PASS_ROUNDS
        self.scene = rtcore_scene.EmbreeScene()
        # Kept referenced: Embree reads the buffers it was given.
        self._v32 = np.ascontiguousarray(self.vertices, dtype=np.float32)
        self._f32 = np.ascontiguousarray(self.faces, dtype=np.int32)
        self._mesh = TriangleMesh(self.scene, self._v32, self._f32)

    def _nearest(self, origins, directions, tfar):
        """Embree's nearest hits within tfar: primID (-1: miss), distance, barycentrics u, v."""
        res = self.scene.run(np.ascontiguousarray(origins, dtype=np.float32),
                             np.ascontiguousarray(directions, dtype=np.float32),
                             dists=np.ascontiguousarray(tfar, dtype=np.float32), output=1)
        return np.asarray(res["primID"]), np.asarray(res["tfar"], dtype=np.float64), res["u"], res["v"]

    def first_hit(self, origins, directions, tfar):
        """(primID, distance) of the nearest drawn hit within tfar; primID -1 for a miss."""
        prim, dist, u, v = self._nearest(origins, directions, tfar)
        if self.visibility is None:
            return prim, dist
        return self._pass_hidden(origins, directions, tfar, prim, dist, u, v)

    def _pass_hidden(self, origins, directions, tfar, prim, dist, u, v):
        """Re-trace the rays whose hit Scene3D does not draw from just past it, until every
        ray hits something drawn or runs out of length (at most MAX_PASS_ROUNDS rounds)."""
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        tmax = np.asarray(tfar, dtype=np.float64)
        prim, vis = prim.astype(np.int64), self.visibility
        todo = np.flatnonzero(vis.hidden(prim, u, v, d, self.faces, self.face_normals))
        for _ in range(MAX_PASS_ROUNDS):
            if not todo.size:
                break
            # Restart eps off the hit's plane (at most 100 eps along the ray at grazing
            # angles), from the ray's own origin so that nothing drifts.
            cos = np.abs(np.einsum("ij,ij->i", self.face_normals[prim[todo]], d[todo]))
            start = dist[todo] + self.eps / np.maximum(cos, 0.01)
            left = tmax[todo] - start
            out = left <= 0.0
            prim[todo[out]], dist[todo[out]] = -1, tmax[todo[out]]
            todo, start, left = todo[~out], start[~out], left[~out]
            p, t, uu, vv = self._nearest(o[todo] + d[todo] * start[:, None], d[todo], left)
            prim[todo] = p
            dist[todo] = np.where(p >= 0, start + t, tmax[todo])
            todo = todo[vis.hidden(p.astype(np.int64), uu, vv, d[todo], self.faces, self.face_normals)]
        self.unresolved += int(todo.size)  # these keep their last hit, as if it were drawn
        return prim, dist

    def occluded(self, origins, directions, tfar):
        """True where anything drawn lies within tfar along the ray."""
        res = self.scene.run(np.ascontiguousarray(origins, dtype=np.float32),
                             np.ascontiguousarray(directions, dtype=np.float32),
                             dists=np.ascontiguousarray(tfar, dtype=np.float32), query="OCCLUDED")
        hit = np.asarray(res) >= 0
        if self.visibility is not None:
            # Any-hit cannot say what it hit: rays that met a triangle get their nearest drawn one.
            sel = np.flatnonzero(hit)
            hit[sel] = self.first_hit(origins[sel], directions[sel], tfar[sel])[0] >= 0
        return hit

    def warn_unresolved(self) -> None:
        """One warning line on stderr if some rays were still on hidden hits after
        MAX_PASS_ROUNDS re-traces."""
        if self.unresolved:
            print(f"warning: {self.unresolved} rays still met alpha cut-out texels or culled back faces after "
                  f"{MAX_PASS_ROUNDS} re-traces; they count as hitting the last one", file=sys.stderr)


# --- counter-based random numbers ---------------------------------------------------------

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective 64-bit hash."""
    x = x ^ (x >> np.uint64(30))
    x = x * _M1
    x = x ^ (x >> np.uint64(27))
    x = x * _M2
    return x ^ (x >> np.uint64(31))


def hash_uniform(seed: int, pixel: np.ndarray, sample: np.ndarray, dim: int) -> np.ndarray:
    """Uniform [0, 1) float64 numbers, a pure function of (seed, pixel, sample, dim)."""
    with np.errstate(over="ignore"):
        key = _mix64(np.uint64(seed & 0xFFFFFFFF) * _GOLDEN + np.uint64(dim + 1))
        x = _mix64(pixel.astype(np.uint64) * _GOLDEN ^ key)
        x = _mix64(x + sample.astype(np.uint64) * _GOLDEN + key)
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


# --- geometry helpers ---------------------------------------------------------------------

def orthonormal_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent and bitangent for unit normals (N, 3): the branchless frame of Duff et al. 2017,
    "Building an Orthonormal Basis, Revisited"."""
    s = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (s + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + s * n[:, 0] ** 2 * a, s * b, -s * n[:, 0]], axis=1)
    bt = np.stack([b, s + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, bt


def primary_rays(camera: Camera, width: int, height: int, pixel_offset=(0.0, 0.0)):
    """World-space rays through the GL pixel centres, starting on the near plane.

    Returns (origins (H*W,3), unit directions (H*W,3), eye-depth per unit distance (H*W,),
    tmax (H*W,)) in float64, rows top first. Pixel (x, y) from the top has NDC
    ((x+0.5)/W*2-1, 1-(y+0.5)/H*2); eye-space xy per unit depth is ndc / (P00, P11)
    (perspective), or the eye-space xy itself (orthographic, parallel rays). `pixel_offset`
    (dx, dy) in pixels (+y down) moves every sample point off the centre."""
    proj = camera.projection(width / height)
    fx, fy = float(proj[0, 0]), float(proj[1, 1])
    dx, dy = (float(v) for v in pixel_offset)
    xs = ((np.arange(width) + 0.5 + dx) / width * 2.0 - 1.0) / fx
    ys = (1.0 - (np.arange(height) + 0.5 + dy) / height * 2.0) / fy
    ex, ey = np.meshgrid(xs, ys)
    ex, ey = ex.ravel(), ey.ravel()
    n, f = float(camera.znear), float(camera.zfar)
    rot, eye = camera.pose[:3, :3].astype(np.float64), camera.pose[:3, 3].astype(np.float64)
    if camera.is_ortho:
        o_eye = np.stack([ex, ey, np.full_like(ex, -n)], axis=1)
        d_eye = np.tile([0.0, 0.0, -1.0], (ex.size, 1))
    else:
        d_eye = np.stack([ex, ey, -np.ones_like(ex)], axis=1)
        o_eye = d_eye * n  # on the near plane, like GL's clipping
    length = np.linalg.norm(d_eye, axis=1)
    origins = o_eye @ rot.T + eye
    dirs = (d_eye / length[:, None]) @ rot.T
    depth_per_t = 1.0 / length          # eye depth gained per unit of distance along the ray
    tmax = (f - n) * length             # stop at the far plane
    return origins, dirs, depth_per_t, tmax


def _trace_primary(tracer: _Tracer, camera: Camera, width: int, height: int, pixel_offset=(0.0, 0.0)):
    """Nearest hits of the primary rays: (origins, dirs, primID, distance, eye depth), flat."""
    origins, dirs, depth_per_t, tmax = primary_rays(camera, width, height, pixel_offset)
    npix = width * height
    prim = np.full(npix, -1, dtype=np.int64)
    dist = np.zeros(npix)
    for s in range(0, npix, RAYS_PER_CALL):
        e = min(s + RAYS_PER_CALL, npix)
        prim[s:e], dist[s:e] = tracer.first_hit(origins[s:e], dirs[s:e], tmax[s:e])
    hit = prim >= 0
    depth = np.where(hit, float(camera.znear) + dist * depth_per_t, 0.0)
    return origins, dirs, prim, dist, depth


def trace_depth(scene: Scene, camera: Camera, width: int, height: int, pixel_offset=(0.0, 0.0), *,
                cull_back_faces: bool = True) -> np.ndarray:
    """(H, W) float32 linear eye depth of the nearest surface through each pixel centre
    (0 = background): what `Frame.depth` holds, by ray tracing instead of rasterizing
    (`cull_back_faces` as the render setting)."""
    tracer = _Tracer(scene, cull_back_faces)
    _, _, _, _, depth = _trace_primary(tracer, camera, width, height, pixel_offset)
    tracer.warn_unresolved()
    return depth.reshape(height, width).astype(np.float32)


HIDDEN_TOLERANCE = 0.1  # an occluder within 0.1 R of the visible surface counts as seen


def classify_points(points: np.ndarray, camera: Camera, depth: np.ndarray, radius: float) -> np.ndarray:
    """Where world points (N,3) lie relative to a depth image (H, W) of `camera`:
    0 seen (within HIDDEN_TOLERANCE * radius of the depth at their pixel), 1 off-screen
    (outside the image or the clip range, or over background), 2 hidden behind the
    visible surface, 3 in front of it (counted as seen)."""
    h, w = depth.shape
    eye = points @ camera.view[:3, :3].T + camera.view[:3, 3]
    z = -eye[:, 2]
    proj = camera.projection(w / h)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = 1.0 if camera.is_ortho else 1.0 / z
        ndc_x = proj[0, 0] * eye[:, 0] * scale
        ndc_y = proj[1, 1] * eye[:, 1] * scale
    px = np.floor((ndc_x + 1.0) * 0.5 * w)
    py = np.floor((1.0 - ndc_y) * 0.5 * h)
    inside = (z >= camera.znear) & (z <= camera.zfar) & (px >= 0) & (px < w) & (py >= 0) & (py < h)
    out = np.ones(len(points), dtype=np.int8)
    ix = np.where(inside, px, 0).astype(np.int64)
    iy = np.where(inside, py, 0).astype(np.int64)
    d = depth[iy, ix].astype(np.float64)
    inside &= d > 0
    tol = HIDDEN_TOLERANCE * radius
    out[inside & (np.abs(z - d) <= tol)] = 0
    out[inside & (z > d + tol)] = 2
    out[inside & (z < d - tol)] = 3
    return out


def reference_ao(scene: Scene, camera: Camera, width: int, height: int, *, radius: float, spp: int = 64,
                 weighting: str = "cosine", attenuation: float = 1.0, seed: int = 0,
                 progress: bool = False, breakdown: bool = False,
                 cull_back_faces: bool = True, label: str | None = None) -> ReferenceResult:
    """Ray-traced AO of `scene` seen by `camera` (with clip planes, as from
    `pipeline.scene_camera`) at width x height pixels. See the module docstring.
    `breakdown` also splits the occlusion by where the occluder lies (`classify_points`);
    it traces nearest hits instead of any-hit queries, so it is slower.

    Every ray, primary and hemisphere, sees what Scene3D draws (Visibility): it passes
    through alpha cut-out texels, and with `cull_back_faces` (the render setting) through
    single-sided faces seen from behind, as if they were not there. `progress` shows a bar
    with an ETA on stderr (`ssao.evaluation.progress`), named `label`."""
    if weighting not in WEIGHTINGS:
        raise UserError(f"weighting must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}")
    if isinstance(spp, bool) or int(spp) != spp or not (1 <= spp <= MAX_SPP):
        raise UserError(f"spp must be an integer in [1, {MAX_SPP}], got {spp}")
    if not (math.isfinite(radius) and radius > 0):
        raise UserError(f"radius must be a positive number, got {radius}")
    if not (0.0 <= attenuation <= 1.0):
        raise UserError(f"attenuation must be in [0, 1], got {attenuation}")
    spp = int(spp)
    t_start = time.perf_counter()
    tracer = _Tracer(scene, cull_back_faces)
    npix = width * height

    origins, dirs, prim, dist, depth = _trace_primary(tracer, camera, width, height)
    fg = np.flatnonzero(prim >= 0)
    position = np.zeros((npix, 3))
    position[fg] = origins[fg] + dirs[fg] * dist[fg, None]
    normal = np.zeros((npix, 3))
    nrm = tracer.face_normals[prim[fg]]
    flip = np.einsum("ij,ij->i", nrm, dirs[fg]) > 0.0  # face the camera, as scene3d.frag does
    nrm[flip] *= -1.0
    normal[fg] = nrm

    # Hemisphere rays: offset origins along the normal to clear the surface itself.
    eps = tracer.eps
    sum_o = np.zeros(fg.size)
    sum_o2 = np.zeros(fg.size)
    sum_off = np.zeros(fg.size) if breakdown else None
    sum_hid = np.zeros(fg.size) if breakdown else None
    depth_img = depth.reshape(height, width)
    per_chunk = max(1, RAYS_PER_CALL // spp)
    from .progress import Progress

    bar = Progress(fg.size * spp, label or f"reference {weighting} {spp} spp", unit="rays", enabled=progress)
    inv_r2 = 1.0 / (radius * radius)
    try:
        for s in range(0, fg.size, per_chunk):
            e = min(s + per_chunk, fg.size)
            pix = fg[s:e]
            n = normal[pix]
            t, b = orthonormal_basis(n)
            pid = np.repeat(pix, spp)
            sid = np.tile(np.arange(spp), e - s)
            u1 = hash_uniform(seed, pid, sid, 0)
            u2 = hash_uniform(seed, pid, sid, 1)
            phi = 2.0 * math.pi * u2
            if weighting == "cosine":
                # Cosine density (Malley's method): disc point lifted to the hemisphere.
                r, z = np.sqrt(u1), np.sqrt(1.0 - u1)
            else:
                # Uniform over solid angle: cos(theta) uniform in [0, 1).
                z = 1.0 - u1
                r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
            lx, ly = r * np.cos(phi), r * np.sin(phi)
            k = e - s
            lx, ly, z = lx.reshape(k, spp), ly.reshape(k, spp), z.reshape(k, spp)
            d = lx[..., None] * t[:, None, :] + ly[..., None] * b[:, None, :] + z[..., None] * n[:, None, :]
            o = np.broadcast_to((position[pix] + n * eps)[:, None, :], d.shape)
            d, o = d.reshape(-1, 3), o.reshape(-1, 3)
            tfar = np.full(len(d), radius)
            if weighting == "cosine" and not breakdown:
                occ = tracer.occluded(o, d, tfar).astype(np.float64)
            else:
                hit, hd = tracer.first_hit(o, d, tfar)
                if weighting == "cosine":
                    occ = (hit >= 0).astype(np.float64)
                else:
                    occ = np.where(hit >= 0, 1.0 - attenuation * np.minimum(hd * hd * inv_r2, 1.0), 0.0)
            if breakdown:
                where = np.zeros(len(d), dtype=np.int8)
                sel = np.flatnonzero(hit >= 0)
                where[sel] = classify_points(o[sel] + d[sel] * hd[sel, None], camera, depth_img, radius)
                sum_off[s:e] = np.where(where == 1, occ, 0.0).reshape(k, spp).sum(axis=1)
                sum_hid[s:e] = np.where(where == 2, occ, 0.0).reshape(k, spp).sum(axis=1)
            occ = occ.reshape(k, spp)
            sum_o[s:e] = occ.sum(axis=1)
            sum_o2[s:e] = np.square(occ).sum(axis=1)
            bar.update(k * spp)
    finally:
        bar.close()
    tracer.warn_unresolved()
    mean = sum_o / spp
    ao = np.ones(npix)
    ao[fg] = 1.0 - mean
    se = np.zeros(npix)
    if spp > 1:
        var = np.maximum(sum_o2 - spp * mean * mean, 0.0) / (spp - 1)
        se[fg] = np.sqrt(var / spp)
    shape = (height, width)
    parts = {}
    if breakdown:
        for name, acc in (("occ_offscreen", sum_off), ("occ_hidden", sum_hid)):
            img = np.zeros(npix)
            img[fg] = acc / spp
            parts[name] = img.reshape(shape).astype(np.float32)
    return ReferenceResult(
        ao=ao.reshape(shape).astype(np.float32), depth=depth.reshape(shape).astype(np.float32),
        stderr=se.reshape(shape).astype(np.float32), position=position.reshape(shape + (3,)),
        normal=normal.reshape(shape + (3,)), spp=spp, weighting=weighting, radius=float(radius),
        attenuation=float(attenuation), seed=int(seed), seconds=time.perf_counter() - t_start, **parts)


def reference_for(scene: Scene, camera: Camera, settings, *, spp: int = 64, weighting: str = "cosine",
                  seed: int | None = None, progress: bool = False, breakdown: bool = False) -> ReferenceResult:
    """`reference_ao` with the radius, attenuation, size, seed and back-face culling a render
    with `settings` (a RenderSettings) would use."""
    from ..render.constants import ao_radius

    w, h = settings.size
    return reference_ao(scene, camera, w, h, radius=ao_radius(settings.ao, scene.diagonal), spp=spp,
                        weighting=weighting, attenuation=settings.ao.attenuation,
                        seed=settings.ao.seed if seed is None else seed, progress=progress,
                        breakdown=breakdown, cull_back_faces=settings.cull_back_faces)
