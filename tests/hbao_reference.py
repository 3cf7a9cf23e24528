"""A CPU numpy restatement of HBAO normal quality (hbao_math.md), vectorized over pixels,
used to check the GLSL pass independently."""
from __future__ import annotations

import math

import numpy as np


def _sin_from_tan(t):
    return t / np.sqrt(1.0 + t * t)


def hbao_normal(depth, normal_gl, proj, jitter, *, radius, directions, steps, angle_bias_deg, attenuation,
                contrast, ortho=False):
    """depth (H, W) with row 0 at the BOTTOM (GL order), normals in GL eye space, likewise."""
    h, w = depth.shape
    fx, fy = proj[0, 0], proj[1, 1]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)

    def ray_xy(px, py):
        return ((px + 0.5) / w * 2 - 1) / fx, ((py + 0.5) / h * 2 - 1) / fy

    def view_pos(px, py, z):
        rx, ry = ray_xy(px, py)
        return (rx, ry, z) if ortho else (rx * z, ry * z, z)

    z = depth.astype(np.float64)
    P = view_pos(xs, ys, z)
    N = np.stack([normal_gl[..., 0], normal_gl[..., 1], -normal_gl[..., 2]], -1).astype(np.float64)
    N /= np.linalg.norm(N, axis=-1, keepdims=True) + 1e-30
    tan_bias = math.tan(math.radians(angle_bias_deg))
    radius_px1 = 0.5 * radius * fy * h
    radius_px = radius_px1 if ortho else radius_px1 / np.where(z > 0, z, 1)
    nsteps = np.minimum(float(steps), radius_px)
    n = np.floor(nsteps).astype(int)
    step_px = radius_px / (n + 1)
    tile = jitter.shape[0]
    jit = jitter[ys.astype(int) % tile, xs.astype(int) % tile]
    rot = jit[..., :2]
    jj = jit[..., 2]

    def tangent_tan(px, py):
        rx, ry = ray_xy(px, py)
        ndp = N[..., 0] * P[0] + N[..., 1] * P[1] + N[..., 2] * P[2]
        if ortho:
            lam = (ndp - N[..., 0] * rx - N[..., 1] * ry) / N[..., 2]
            X = (rx, ry, lam)
            bad = np.zeros_like(lam, dtype=bool)
        else:
            den = N[..., 0] * rx + N[..., 1] * ry + N[..., 2]
            lam = ndp / np.where(den == 0, 1e-30, den)
            bad = (den >= 0) | (lam <= 0)
            X = (rx * lam, ry * lam, lam)
        dx, dy = X[0] - P[0], X[1] - P[1]
        t = np.clip((P[2] - X[2]) / np.sqrt(np.maximum(dx * dx + dy * dy, 1e-30)), -1e3, 1e3)
        return np.where(bad, -1e3, t)

    ao = np.zeros_like(z)
    for d in range(directions):
        a = 2 * math.pi * d / directions
        dirx = math.cos(a) * rot[..., 0] - math.sin(a) * rot[..., 1]
        diry = math.sin(a) * rot[..., 0] + math.cos(a) * rot[..., 1]
        t = np.arctan(tangent_tan(xs + dirx * step_px, ys + diry * step_px))
        tan_h = np.tan(np.minimum(t + math.atan(tan_bias), 0.5 * math.pi - 1e-3))
        sin_h = _sin_from_tan(tan_h)
        alive = np.ones_like(z, dtype=bool)
        acc = np.zeros_like(z)
        for s in range(1, steps + 1):
            alive &= s <= n
            qx = np.floor(xs + dirx * (step_px * (s + jj)) + 0.5).astype(int)
            qy = np.floor(ys + diry * (step_px * (s + jj)) + 0.5).astype(int)
            alive &= (qx >= 0) & (qy >= 0) & (qx < w) & (qy < h)
            zs = z[np.clip(qy, 0, h - 1), np.clip(qx, 0, w - 1)]
            S = view_pos(qx.astype(float), qy.astype(float), zs)
            D = (S[0] - P[0], S[1] - P[1], S[2] - P[2])
            r2 = D[0] ** 2 + D[1] ** 2 + D[2] ** 2
            ok = alive & (zs > 0) & (r2 < radius * radius)
            tan_s = (P[2] - S[2]) / np.sqrt(np.maximum(D[0] ** 2 + D[1] ** 2, 1e-30))
            wgt = 1.0 - attenuation * r2 / (radius * radius)
            up = ok & (tan_s > tan_h)
            sin_s = _sin_from_tan(tan_s)
            acc = np.where(up, acc + wgt * (sin_s - sin_h), acc)
            tan_h = np.where(up, tan_s, tan_h)
            sin_h = np.where(up, sin_s, sin_h)
        ao += acc
    scale = contrast / (directions * (1 - math.sin(math.radians(angle_bias_deg))))
    out = np.clip(1.0 - ao * scale, 0.0, 1.0)
    out[(z <= 0) | (nsteps < 1)] = 1.0
    return out
