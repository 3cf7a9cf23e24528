"""Tangent frames for normal maps where a file has none, as MikkTSpace defines them (Mikkelsen
2008, "Simulation of Wrinkled Surfaces Revisited"; the glTF 2.0 spec asks for its default
algorithm), in numpy: what Blender bakes and exports with, so a baked normal map shades as it
was baked.

Per triangle, the direction of increasing u in the plane of the triangle, signed by the
triangle's orientation in texture space. Per vertex and orientation, those directions are
projected into the plane of the vertex normal, normalized and summed weighted by the
triangle's angle at the vertex (in that plane), then normalized. A vertex used by triangles
of both orientations (a mirrored UV seam) is split in two, one per orientation. The sign w of
the bitangent B = w cross(N, T) points B toward the top of the image (glTF's texture space
has v growing downward; MikkTSpace's t grows upward).

Simplifications against the reference implementation: vertices are grouped by index, not
welded by value (glTF files already share a vertex wherever position, normal and uv agree),
and not split by connectivity within a vertex's fan; triangles with no area in texture space
add nothing and take their vertex's majority orientation."""
from __future__ import annotations

import numpy as np


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-20)


def mikktspace(positions: np.ndarray, normals: np.ndarray, uv: np.ndarray,
               triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tangents (N', 4) float32, triangles (M, 3) uint32, source (N',) int64): the tangent
    of each vertex (xyz unit, w +1 or -1), the triangles over the possibly split vertices,
    and for each vertex the input vertex it copies (split vertices are appended after the
    N inputs). A vertex no triangle gives a direction gets a zero tangent."""
    p = np.asarray(positions, np.float64)
    n = _normalize(np.asarray(normals, np.float64))
    st = np.asarray(uv, np.float64) * np.array([1.0, -1.0])  # MikkTSpace's t grows upward
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    nv, m = len(p), len(tri)
    if m == 0:
        return np.zeros((nv, 4), np.float32), tri.astype(np.uint32), np.arange(nv)

    # Per triangle: the direction of increasing s (eq. 18 of the reference), and its orientation.
    p0, p1, p2 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    s0, s1, s2 = st[tri[:, 0]], st[tri[:, 1]], st[tri[:, 2]]
    d1, d2 = p1 - p0, p2 - p0
    t21, t31 = s1 - s0, s2 - s0
    area = t21[:, 0] * t31[:, 1] - t21[:, 1] * t31[:, 0]
    os_dir = t31[:, 1:2] * d1 - t21[:, 1:2] * d2
    sign = np.where(area > 0, 1.0, -1.0)
    os_dir = _normalize(os_dir * sign[:, None])
    degenerate = np.abs(area) <= 1e-30
    os_dir[degenerate] = 0.0

    # Per corner: projected into the vertex normal's plane, weighted by the corner's angle.
    corner_v = tri.reshape(-1)                          # (3M,) vertex of each corner
    corner_f = np.repeat(np.arange(m), 3)
    nrm = n[corner_v]
    t = os_dir[corner_f]
    t = _normalize(t - nrm * np.sum(nrm * t, axis=1, keepdims=True))
    prev = tri[:, [2, 0, 1]].reshape(-1)
    nxt = tri[:, [1, 2, 0]].reshape(-1)
    e1 = p[prev] - p[corner_v]
    e2 = p[nxt] - p[corner_v]
    e1 = _normalize(e1 - nrm * np.sum(nrm * e1, axis=1, keepdims=True))
    e2 = _normalize(e2 - nrm * np.sum(nrm * e2, axis=1, keepdims=True))
    angle = np.arccos(np.clip(np.sum(e1 * e2, axis=1), -1.0, 1.0))

    # Orientation per corner; degenerate triangles take their vertex's majority.
    corner_sign = sign[corner_f]
    votes = np.zeros(nv)
    np.add.at(votes, corner_v[~degenerate[corner_f]], corner_sign[~degenerate[corner_f]])
    fallback = np.where(votes < 0, -1.0, 1.0)
    corner_sign = np.where(degenerate[corner_f], fallback[corner_v], corner_sign)

    # Groups: (vertex, orientation). The positive group keeps the vertex's index; a negative
    # group takes it too where the vertex has no positive corner, else a new vertex.
    neg = corner_sign < 0
    has_pos = np.zeros(nv, bool)
    has_pos[corner_v[~neg]] = True
    has_neg = np.zeros(nv, bool)
    has_neg[corner_v[neg]] = True
    both = np.flatnonzero(has_pos & has_neg)
    new_index = np.full(nv, -1, np.int64)
    new_index[both] = nv + np.arange(len(both))
    group = np.where(neg & has_pos[corner_v], new_index[corner_v], corner_v)
    total = nv + len(both)
    acc = np.zeros((total, 3))
    np.add.at(acc, group, t * angle[:, None])
    w = np.ones(total)
    w[corner_v[neg]] = np.where(has_pos[corner_v[neg]], 1.0, -1.0)
    w[nv:] = -1.0
    source = np.concatenate([np.arange(nv), both])
    tangents = np.zeros((total, 4), np.float32)
    with np.errstate(all="ignore"):  # huge coordinates: non-finite sums get no direction
        tangents[:, :3] = _normalize(np.where(np.isfinite(acc), acc, 0.0))
    tangents[:, 3] = w
    return tangents, group.reshape(-1, 3).astype(np.uint32), source
