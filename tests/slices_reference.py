"""A CPU numpy restatement of the slice engines, gtao and the visibility bitmask
(shared/design/gtao_bitmask_math.md), vectorized over pixels, used to check the GLSL passes
independently. Written from the formulas, not from the shaders: angles by arccos, sector
measures by numerical quadrature, the slice geometry by explicit projections."""
from __future__ import annotations

import math

import numpy as np


TANGENT_EPS = 1e-2  # samples occlude only above P's tangent plane (normals are 8-bit)


class Buffers:
    """Eye-space positions and normals of a depth + normal buffer pair (GL row order: row 0
    at the BOTTOM), and the sampling pattern's per-pixel constants (common/hbao_pattern.glsl)."""

    def __init__(self, depth, normal_gl, proj, jitter, *, radius, steps, ortho=False, sample_power=1.0):
        self.h, self.w = h, w = depth.shape
        self.fx, self.fy = proj[0, 0], proj[1, 1]
        self.ortho = ortho
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        self.xs, self.ys = xs, ys
        self.z = z = depth.astype(np.float64)
        self.P = self.view_pos(xs, ys, z)
        N = np.stack([normal_gl[..., 0], normal_gl[..., 1], -normal_gl[..., 2]], -1).astype(np.float64)
        self.N = N / (np.linalg.norm(N, axis=-1, keepdims=True) + 1e-30)
        if ortho:
            self.V = np.broadcast_to(np.array([0.0, 0.0, -1.0]), self.P.shape)
        else:
            self.V = -self.P / (np.linalg.norm(self.P, axis=-1, keepdims=True) + 1e-30)
        radius_px = 0.5 * radius * self.fy * h
        if not ortho:
            radius_px = radius_px / np.where(z > 0, z, 1)
        nsteps = np.minimum(float(steps), radius_px)
        self.n = np.floor(nsteps).astype(int)
        self.step_px = radius_px / (self.n + 1)
        self.valid = (z > 0) & (nsteps >= 1)
        tile = jitter.shape[0]
        jit = jitter[ys.astype(int) % tile, xs.astype(int) % tile].astype(np.float64)
        self.rot, self.jj = jit[..., :2], jit[..., 2]
        self.steps = steps
        self.sample_power = float(sample_power)

    def view_pos(self, px, py, z):
        rx = ((px + 0.5) / self.w * 2 - 1) / self.fx
        ry = ((py + 0.5) / self.h * 2 - 1) / self.fy
        if self.ortho:
            return np.stack([rx, ry, z], -1)
        return np.stack([rx * z, ry * z, z], -1)

    def direction(self, k, count):
        """Pattern direction k of `count` (pixels): the jitter rotation turned by 2 pi k / count."""
        a = 2 * math.pi * k / count
        c, s = math.cos(a), math.sin(a)
        return np.stack([c * self.rot[..., 0] - s * self.rot[..., 1], s * self.rot[..., 0] + c * self.rot[..., 1]], -1)

    def samples(self, dirpx):
        """Per step s = 1..steps: (alive mask, texel x, y, eye position S, depth zs) along dirpx."""
        alive = self.valid.copy()
        for s in range(1, self.steps + 1):
            alive = alive & (s <= self.n)
            if self.sample_power == 1.0:
                off = self.step_px * (s + self.jj)
            else:  # radius_px ((s + jitter) / (n + 1))^p: the steps crowd toward the pixel
                off = self.step_px * (self.n + 1) * ((s + self.jj) / (self.n + 1)) ** self.sample_power
            qx = np.floor(self.xs + 0.5 + dirpx[..., 0] * off)
            qy = np.floor(self.ys + 0.5 + dirpx[..., 1] * off)
            alive = alive & (qx >= 0) & (qy >= 0) & (qx < self.w) & (qy < self.h)
            zs = self.z[np.clip(qy, 0, self.h - 1).astype(int), np.clip(qx, 0, self.w - 1).astype(int)]
            yield alive.copy(), qx, qy, self.view_pos(qx, qy, zs), zs


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _unit(a):
    return a / (np.linalg.norm(a, axis=-1, keepdims=True) + 1e-30)


def slice_frame(buf: Buffers, dirpx):
    """The slice plane's in-plane unit vector t (toward +dir, orthogonal to V), |n_p| and the
    projected normal's angle gamma from V (positive toward t)."""
    fx_px, fy_px = 2 / (buf.w * buf.fx), 2 / (buf.h * buf.fy)  # eye units per pixel at depth 1
    d3 = np.stack([dirpx[..., 0] * fx_px, dirpx[..., 1] * fy_px, np.zeros(dirpx.shape[:-1])], -1)
    V = buf.V
    t = _unit(d3 - V * _dot(V, d3)[..., None])
    axis = np.cross(t, V)
    npv = buf.N - axis * _dot(buf.N, axis)[..., None]
    np_len = np.linalg.norm(npv, axis=-1)
    cos_n = np.clip(_dot(npv, V) / np.maximum(np_len, 1e-20), -1, 1)
    gamma = np.where(_dot(npv, t) < 0, -1.0, 1.0) * np.arccos(cos_n)
    return t, np_len, gamma


def arc_measure(a, b, gamma):
    """Integral over [a, b] of cos(theta - gamma) |sin theta| (closed form, both signs of theta)."""
    def cum(th):
        m = 0.25 * (np.cos(gamma) - np.cos(2 * th - gamma) + 2 * th * np.sin(gamma))
        return np.where(th < 0, -m, m)
    return cum(b) - cum(a)


def gtao(depth, normal_gl, proj, jitter, *, radius, slices, steps, falloff_range, toc=0.0, contrast=1.0,
         ortho=False, sample_power=1.0):
    """GTAO (Jimenez et al. 2016, Algorithm 1 with XeGTAO's falloff): AO, 1 = open, GL row order."""
    reach = radius * (1 + falloff_range / 2)  # the ramp is centred on R
    buf = Buffers(depth, normal_gl, proj, jitter, radius=reach, steps=steps, ortho=ortho, sample_power=sample_power)
    span = max(falloff_range, 1e-6) * radius
    visible = np.zeros_like(buf.z)
    open_ = np.zeros_like(buf.z)
    for k in range(slices):
        dirpx = buf.direction(k, 2 * slices)
        t, np_len, gamma = slice_frame(buf, dirpx)
        h = {}
        for side in (1.0, -1.0):
            low = np.cos(gamma + side * math.pi / 2)  # the hemisphere's limit on this side
            hc = low.copy()
            for alive, qx, qy, S, zs in buf.samples(side * dirpx):
                D = S - buf.P
                c = _dot(_unit(D), buf.V)
                dist = np.linalg.norm(np.stack([D[..., 0], D[..., 1], D[..., 2] * (1 + toc)], -1), axis=-1)
                wgt = np.clip((reach - dist) / span, 0, 1)
                own = (qx == buf.xs) & (qy == buf.ys)
                above = _dot(D, buf.N) > TANGENT_EPS * np.linalg.norm(D, axis=-1)  # over P's tangent plane
                wgt = np.where(alive & (zs > 0) & ~own & above, wgt, 0.0)
                hc = np.maximum(hc, low + (c - low) * wgt)
            h[side] = side * np.arccos(np.clip(hc, -1, 1))
        visible += np_len * arc_measure(h[-1.0], h[1.0], gamma)
        open_ += np_len * arc_measure(gamma - math.pi / 2, gamma + math.pi / 2, gamma)
    ao = np.where(open_ > 0, visible / np.where(open_ > 0, open_, 1), 1.0)
    out = np.clip(1 - contrast * (1 - ao), 0, 1)
    out[~buf.valid] = 1.0
    return out


SECTORS = 32
MIN_COS_SLAB = 0.1


def slice_axes(buf: Buffers, t, np_len, gamma):
    """The slice's own axes for the bitmask: e_lo, the hemisphere's low edge (angle gamma - pi/2
    from V, in the slice plane), and N / |n_p|, which is the projected normal's unit direction
    for a vector in the slice plane and is orthogonal to all of P's tangent plane."""
    e_lo = np.sin(gamma)[..., None] * buf.V - np.cos(gamma)[..., None] * t
    n_dir = buf.N / np.maximum(np_len, 1e-6)[..., None]
    return e_lo, n_dir


def boundary_angles():
    """(33,) angle phi_k from e_lo of sector boundary k: sector k is the diamond angle
    p = u / (|u| + v) in [1 - (k + 1) / 16, 1 - k / 16], so boundary k is the direction
    (u, v) = (p_k, 1 - |p_k|) with p_k = 1 - k / 16."""
    p = 1 - np.arange(SECTORS + 1) / (SECTORS / 2)
    return np.arctan2(1 - np.abs(p), p)


def sector_measures(gamma, quad=16):
    """(..., 32): each sector's integral of cos(theta - gamma) |sin theta| over its angles
    theta = gamma - pi/2 + phi, by midpoint quadrature."""
    phi = boundary_angles()
    width = np.diff(phi)[:, None]
    u = (np.arange(quad)[None, :] + 0.5) / quad
    offs = phi[:-1, None] + u * width - math.pi / 2  # (32, quad) angle offsets from gamma
    th = gamma[..., None, None] + offs
    return (np.cos(th - gamma[..., None, None]) * np.abs(np.sin(th)) * (width / quad)).sum(-1)


def bitmask(depth, normal_gl, proj, jitter, *, radius, slices, steps, thickness, adaptive=True, contrast=1.0,
            ortho=False, sample_power=1.0):
    """Visibility bitmask (Therrien et al. 2023) with the slab thickness of glsl/bitmask.frag:
    AO, 1 = open, GL row order. A sample's front and back are placed in the slice by their
    components along e_lo and N / |n_p| (slice_axes) and binned by their diamond angle
    (boundary_angles); a back under P's tangent plane is the hemisphere's edge on the
    sample's side."""
    buf = Buffers(depth, normal_gl, proj, jitter, radius=radius, steps=steps, ortho=ortho, sample_power=sample_power)
    visible = np.zeros_like(buf.z)
    open_ = np.zeros_like(buf.z)
    sector = np.arange(SECTORS)

    def mark(bits, lo, hi, where):
        a, b = np.minimum(lo, hi), np.maximum(lo, hi)
        return bits | (where[..., None] & (sector >= a[..., None]) & (sector < b[..., None]))

    for k in range(slices):
        dirpx = buf.direction(k, 2 * slices)
        t, np_len, gamma = slice_frame(buf, dirpx)
        e_lo, n_dir = slice_axes(buf, t, np_len, gamma)
        bits = np.zeros(buf.z.shape + (SECTORS,), dtype=bool)
        for side in (1.0, -1.0):
            for alive, qx, qy, S, zs in buf.samples(side * dirpx):
                iy, ix = np.clip(qy, 0, buf.h - 1).astype(int), np.clip(qx, 0, buf.w - 1).astype(int)
                if adaptive:  # the slab model: t / cos(angle between the sample's normal and its ray)
                    Ns = buf.N[iy, ix]
                    Vs = np.broadcast_to([0.0, 0.0, -1.0], S.shape) if ortho else -_unit(buf.view_pos(qx, qy, np.ones_like(zs)))
                    factor = 1 / np.maximum(np.abs(_dot(Ns, Vs)), MIN_COS_SLAB)
                    # quantized to 31 levels, level = 31 sqrt((f - 1) / 9) (the shaders pack it
                    # into 5 mantissa bits and decode it as 1 + 9 (level / 31)^2)
                    level = np.round(31 * np.sqrt((factor - 1) / 9))
                    thick = thickness * (1 + 9 * (level / 31) ** 2)
                else:
                    thick = np.full_like(zs, thickness)
                D = S - buf.P
                Db = buf.view_pos(qx, qy, zs + thick) - buf.P
                own = (qx == buf.xs) & (qy == buf.ys)
                u, v = _dot(D, e_lo), _dot(D, n_dir)
                above = _dot(D, buf.N) > TANGENT_EPS * np.linalg.norm(D, axis=-1)  # over P's tangent plane
                inside = alive & (zs > 0) & ~own & above & (_dot(D, D) < radius * radius)

                def boundary(uu, vv):  # the boundary nearest the diamond angle
                    p = uu / np.where(np.abs(uu) + vv > 0, np.abs(uu) + vv, 1)
                    return np.floor((SECTORS / 2) * (1 - p) + 0.5)

                ub, vb = _dot(Db, e_lo), _dot(Db, n_dir)
                back = np.where(vb < 0, SECTORS if side > 0 else 0, boundary(ub, np.maximum(vb, 0)))
                bits = mark(bits, boundary(u, v), back, inside)
        visible += np_len * np.sum(np.where(bits, 0.0, sector_measures(gamma)), -1)
        open_ += np_len * arc_measure(gamma - math.pi / 2, gamma + math.pi / 2, gamma)
    ao = np.where(open_ > 0, visible / np.where(open_ > 0, open_, 1), 1.0)
    out = np.clip(1 - contrast * (1 - ao), 0, 1)
    out[~buf.valid] = 1.0
    return out
