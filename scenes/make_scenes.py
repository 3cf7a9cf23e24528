"""Build the bundled procedural scenes and write them as glTF 2.0 binaries.

Usage::

    python scenes/make_scenes.py [OUTDIR]      # default: this file's folder

Writes ``nave.glb``, ``room.glb``, ``spheres.glb`` and ``thin.glb``.  All
geometry is computed here with numpy (no mesh library), coordinates are
rounded to micrometres, so the output is byte-identical from run to run and
machine to machine.  World space is glTF's: +Y up, metres, right-handed.
Every scene has exactly one perspective camera node (it looks down its local
-Z axis, +Y up); the poses are listed in ``CAMERAS``.

Room scene reference points (world coordinates, also stored in the scene's
``extras`` in room.glb and as ``ROOM_CORNER`` / ``ROOM_OPEN_FLOOR`` below):

* inside corner where the back wall (plane z = 0), the left wall
  (plane x = 0) and the floor (plane y = 0) meet: ``(0, 0, 0)``;
* open floor point, at least 1.5 m from every object: ``(3.0, 0, 3.0)``.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
if (_HERE.parent / "ssao" / "scene" / "gltf_writer.py").is_file():  # run from a checkout
    sys.path.insert(0, str(_HERE.parent))

from ssao.scene.gltf_writer import (  # noqa: E402
    Mesh, Node, PerspectiveCamera, Primitive, look_at, write_gltf)

ROOM_CORNER = (0.0, 0.0, 0.0)
ROOM_OPEN_FLOOR = (3.0, 0.0, 3.0)

# scene -> (eye, look-at target), world coordinates in metres
CAMERAS = {
    "nave": ((0.0, 1.7, 1.2), (0.0, 3.2, -24.0)),
    "room": ((4.6, 3.0, 4.6), (1.6, 0.0, 1.6)),
    "spheres": ((0.0, 1.9, 4.6), (0.0, 0.85, 0.0)),
    "thin": ((0.0, 1.2, 3.0), (0.0, 0.75, -0.6)),
}
YFOV = math.radians(60.0)
ZNEAR, ZFAR = 0.05, 100.0

STONE = (0.78, 0.74, 0.66)
STONE_DARK = (0.62, 0.58, 0.52)
PLASTER = (0.86, 0.84, 0.80)
FLOOR = (0.55, 0.53, 0.50)
WOOD = (0.45, 0.30, 0.18)
WHITE = (0.85, 0.85, 0.85)
METAL = (0.50, 0.52, 0.55)


# --- geometry (all closed, outward counter-clockwise triangles) -----------------------

def _q(a) -> np.ndarray:
    """Round to micrometres (and turn -0.0 into 0.0) so output does not depend on libm."""
    return np.round(np.asarray(a, dtype=np.float64), 6) + 0.0


def _qf(x: float) -> float:
    return float(round(x, 9)) + 0.0


class Geo:
    """Positions (N,3), normals (N,3) and triangles (M,3) of one or more closed parts."""

    def __init__(self, v, n, f):
        self.v = np.asarray(v, dtype=np.float64)
        self.n = np.asarray(n, dtype=np.float64)
        self.f = np.asarray(f, dtype=np.int64)

    def __add__(self, other: "Geo") -> "Geo":
        return Geo(np.vstack([self.v, other.v]), np.vstack([self.n, other.n]),
                   np.vstack([self.f, other.f + len(self.v)]))

    def signed_volume(self) -> float:
        a, b, c = (self.v[self.f[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def prim(self, color, index_type=None) -> Primitive:
        assert self.signed_volume() > 0, "inward-facing geometry"
        n = self.n / np.linalg.norm(self.n, axis=1, keepdims=True)
        return Primitive(_q(self.v), self.f, normals=_q(n), color=color, index_type=index_type)


def box(lo, hi) -> Geo:
    """Axis-aligned box with flat normals (24 vertices, 12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    vs, ns, fs = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, w = (axis + 1) % 3, (axis + 2) % 3
            if sign < 0:
                u, w = w, u  # keep the quad counter-clockwise seen from outside
            base = len(vs)
            for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.where(np.arange(3) == axis, hi[axis] if sign > 0 else lo[axis], 0.0)
                p[u] = hi[u] if du else lo[u]
                p[w] = hi[w] if dw else lo[w]
                vs.append(p)
                ns.append(np.where(np.arange(3) == axis, sign, 0.0))
            fs += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Geo(vs, ns, fs)


def cylinder(radius: float, y0: float, y1: float, segments: int) -> Geo:
    """Cylinder about the Y axis from y0 to y1: smooth sides, flat caps."""
    t = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([radius * np.sin(t), np.zeros_like(t), radius * np.cos(t)], axis=1)
    radial = ring / radius
    s = segments
    bottom, top = ring + (0, y0, 0), ring + (0, y1, 0)
    v = [bottom, top]
    n = [radial, radial]
    f = []
    for i in range(s):
        j = (i + 1) % s
        f += [(i, j, s + j), (i, s + j, s + i)]
    # caps: ring copies with flat normals plus a centre vertex
    off = 2 * s
    v += [bottom, [(0, y0, 0)], top, [(0, y1, 0)]]
    n += [np.tile((0, -1, 0), (s, 1)), [(0, -1, 0)], np.tile((0, 1, 0), (s, 1)), [(0, 1, 0)]]
    cb, ct0 = off + s, off + s + 1
    ct = ct0 + s
    for i in range(s):
        j = (i + 1) % s
        f.append((cb, off + j, off + i))
        f.append((ct, ct0 + i, ct0 + j))
    return Geo(np.vstack(v), np.vstack(n), f)


def uv_sphere(radius: float, segments: int, rings: int, centre=(0, 0, 0)) -> Geo:
    """Latitude/longitude sphere with smooth (vertex) normals."""
    phi = np.pi * np.arange(1, rings) / rings
    theta = 2 * np.pi * np.arange(segments) / segments
    P, T = np.meshgrid(phi, theta, indexing="ij")
    d = np.stack([np.sin(P) * np.sin(T), np.cos(P), np.sin(P) * np.cos(T)], axis=-1).reshape(-1, 3)
    d = np.vstack([[(0, 1, 0)], d, [(0, -1, 0)]])
    s = segments
    south = len(d) - 1
    f = []
    for i in range(s):
        j = (i + 1) % s
        f.append((0, 1 + i, 1 + j))
        for r in range(rings - 2):
            a, b = 1 + r * s + i, 1 + r * s + j
            f += [(a, a + s, b + s), (a, b + s, b)]
        a, b = 1 + (rings - 2) * s + i, 1 + (rings - 2) * s + j
        f.append((south, b, a))
    return Geo(d * radius + np.asarray(centre, float), d, f)


def extrude(profile, tris, loop, z0: float, z1: float, smooth_deg: float = 35.0) -> Geo:
    """Prism from a 2D profile in the XY plane (counter-clockwise triangles
    ``tris`` and boundary ``loop``) swept from z0 to z1.  Side normals are
    shared across loop corners flatter than ``smooth_deg``."""
    p = np.asarray(profile, float)
    tris = np.asarray(tris, int)
    k = len(p)
    v = [np.c_[p, np.full(k, z1)], np.c_[p, np.full(k, z0)]]
    n = [np.tile((0, 0, 1.0), (k, 1)), np.tile((0, 0, -1.0), (k, 1))]
    f = [tris, tris[:, ::-1] + k]
    a, b = p[loop], p[np.roll(loop, -1)]
    d = b - a
    en = np.stack([d[:, 1], -d[:, 0]], axis=1)
    en /= np.linalg.norm(en, axis=1, keepdims=True)
    cos_lim = math.cos(math.radians(smooth_deg))

    def corner(e_this, e_other):
        if np.dot(e_this, e_other) >= cos_lim:
            m = e_this + e_other
            return m / np.linalg.norm(m)
        return e_this

    base = 2 * k
    sv, sn, sf = [], [], []
    m = len(loop)
    for e in range(m):
        na = corner(en[e], en[e - 1])
        nb = corner(en[e], en[(e + 1) % m])
        pa, pb = a[e], b[e]
        q = base + len(sv)
        sv += [(*pa, z0), (*pb, z0), (*pb, z1), (*pa, z1)]
        sn += [(*na, 0), (*nb, 0), (*nb, 0), (*na, 0)]
        sf += [(q, q + 1, q + 2), (q, q + 2, q + 3)]
    return Geo(np.vstack(v + [sv]), np.vstack(n + [sn]), np.vstack(f + [sf]))


def _strip_profile(inner, outer):
    """Quad strip between two polylines of equal length, as profile/tris/loop."""
    k = len(inner)
    prof = np.vstack([inner, outer])  # inner i -> i, outer i -> k + i
    tris = []
    for i in range(k - 1):
        tris += [(i, k + i, k + i + 1), (i, k + i + 1, i + 1)]
    loop = list(range(k, 2 * k)) + list(range(k - 1, -1, -1))
    return prof, tris, loop


def arcade(half_width: float, radius: float, height: float, z0: float, z1: float,
           segments: int = 16) -> Geo:
    """Wall slab [-half_width, half_width] x [0, height] in XY pierced by a round
    arch of ``radius`` springing from y = 0, extruded from z0 to z1."""
    corner = math.atan2(height, half_width)
    t = np.unique(np.round(np.r_[np.linspace(0, np.pi, segments + 1), corner, np.pi - corner], 12))
    c, s = np.cos(t), np.sin(t)
    with np.errstate(divide="ignore"):
        hit = np.minimum(np.where(np.abs(c) > 1e-12, half_width / np.abs(c), np.inf),
                         np.where(s > 1e-12, height / np.maximum(s, 1e-300), np.inf))
    inner = np.stack([radius * c, radius * s], axis=1)
    outer = np.stack([hit * c, hit * s], axis=1)
    return extrude(*_strip_profile(inner, outer), z0, z1)


def half_annulus(r_in: float, r_out: float, z0: float, z1: float, segments: int) -> Geo:
    """Half ring (a barrel vault's section) in the upper half of the XY plane."""
    t = np.linspace(0, np.pi, segments + 1)
    d = np.stack([np.cos(t), np.sin(t)], axis=1)
    return extrude(*_strip_profile(r_in * d, r_out * d), z0, z1)


# --- small helpers for nodes ----------------------------------------------------------

def rot_y(deg: float):
    h = math.radians(deg) / 2
    return (0.0, _qf(math.sin(h)), 0.0, _qf(math.cos(h)))


def mat_trs(t=(0, 0, 0), yaw_deg=0.0, pitch_deg=0.0, s=(1, 1, 1)) -> np.ndarray:
    """4x4 matrix: scale, then rotate about X (pitch), then about Y (yaw), then translate."""
    a, b = math.radians(yaw_deg), math.radians(pitch_deg)
    ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    m = np.eye(4)
    m[:3, :3] = ry @ rx @ np.diag(s)
    m[:3, 3] = t
    return np.round(m, 9) + 0.0


def camera_node(scene: str) -> Node:
    eye, target = CAMERAS[scene]
    quat = tuple(_qf(x) for x in look_at(eye, target))
    return Node(f"{scene}_camera", camera=PerspectiveCamera(yfov=_qf(YFOV), znear=ZNEAR, zfar=ZFAR),
                translation=eye, rotation=quat)


def box_node(name: str, mesh: Mesh, lo, hi, **kw) -> Node:
    """Place the unit cube ``mesh`` to fill the box [lo, hi] via translation/scale."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Node(name, mesh=mesh, translation=_q((lo + hi) / 2), scale=_q(hi - lo), **kw)


def unit_box(name: str, color) -> Mesh:
    return Mesh(name, primitives=[box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)).prim(color)])


# --- scenes ---------------------------------------------------------------------------

def nave() -> list[Node]:
    """A cathedral nave (after the Sibenik view of the HBAO paper): 7 m wide
    central nave with a barrel vault, two arcades of round arches on columns,
    side aisles, pews and a raised chancel with steps at the far (-Z) end."""
    z_front, z_back = 2.0, -24.0
    col_z = [-1.0 - 3.0 * i for i in range(7)]  # -1 .. -19
    spring, arcade_top, clere_top = 4.0, 5.8, 7.3
    stone = unit_box("stone_block", STONE)
    floor_box = unit_box("floor_block", FLOOR)

    column = Mesh("column", primitives=[
        cylinder(0.25, 0.3, 3.7, 24).prim(STONE),
        (box((-0.4, 0, -0.4), (0.4, 0.3, 0.4))
         + box((-0.38, 3.7, -0.38), (0.38, spring, 0.38))).prim(STONE_DARK),
    ])
    arch = Mesh("arcade_arch", primitives=[
        arcade(1.5, 1.15, arcade_top - spring, -0.25, 0.25, 16).prim(PLASTER)])
    vault = Mesh("vault", primitives=[
        half_annulus(3.5, 3.8, z_back, z_front, 32).prim(PLASTER, index_type="u32")])
    pew = Mesh("pew", primitives=[
        (box((-1.0, 0.0, -0.2), (1.0, 0.45, 0.2))
         + box((-1.0, 0.45, 0.14), (1.0, 0.95, 0.2))).prim(WOOD)])

    def arcade_row(side: str, x: float) -> Node:
        kids = [Node(f"{side}_column_{i}", mesh=column, translation=(0.0, 0.0, z))
                for i, z in enumerate(col_z)]
        kids += [Node(f"{side}_arch_{i}", mesh=arch, rotation=rot_y(90.0),
                      translation=(0.0, spring, _qf((a + b) / 2)))
                 for i, (a, b) in enumerate(zip(col_z, col_z[1:]))]
        kids += [box_node(f"{side}_lintel_front", stone, (-0.25, spring, col_z[0]),
                          (0.25, arcade_top, z_front)),
                 box_node(f"{side}_lintel_back", stone, (-0.25, spring, z_back),
                          (0.25, arcade_top, col_z[-1])),
                 box_node(f"{side}_clerestory", stone, (-0.25, arcade_top, z_back),
                          (0.25, clere_top, z_front))]
        return Node(f"arcade_{side}", children=kids, translation=(x, 0.0, 0.0))

    shell = Node("shell", children=[
        box_node("floor", floor_box, (-5.8, -0.2, z_back - 0.3), (5.8, 0.0, z_front + 0.3)),
        box_node("wall_left", stone, (-5.8, 0.0, z_back), (-5.5, 6.0, z_front)),
        box_node("wall_right", stone, (5.5, 0.0, z_back), (5.8, 6.0, z_front)),
        box_node("wall_front", stone, (-5.8, 0.0, z_front), (5.8, 11.4, z_front + 0.3)),
        box_node("wall_back", stone, (-5.8, 0.0, z_back - 0.3), (5.8, 11.4, z_back)),
        box_node("aisle_roof_left", stone, (-5.5, arcade_top, z_back), (-3.75, 6.0, z_front)),
        box_node("aisle_roof_right", stone, (3.75, arcade_top, z_back), (5.5, 6.0, z_front)),
        Node("vault", mesh=vault, matrix=mat_trs(t=(0.0, clere_top, 0.0))),
    ])
    steps = [box_node(f"step_{k}", stone, (-3.25, 0.0, z_back), (3.25, 0.17 * (k + 1), -20.0 - 0.35 * k))
             for k in range(3)]
    top = 0.17 * 3
    altar = Node("altar", mesh=stone, matrix=mat_trs(t=(0.0, top + 0.5, -22.6), s=(1.8, 1.0, 0.8)))
    chancel = Node("chancel", children=steps + [altar])
    pews = Node("pews", children=[
        Node(f"pew_{side}_{i}", mesh=pew, translation=(x, 0.0, _qf(-3.0 - 1.1 * i)))
        for side, x in (("left", -1.9), ("right", 1.9)) for i in range(10)])
    root = Node("nave", children=[shell, arcade_row("left", -3.5), arcade_row("right", 3.5),
                                  chancel, pews])
    return [root, camera_node("nave")]


def room() -> list[Node]:
    """Inside corner of a room: floor y = 0 (x, z in [0, 6]), back wall on z = 0,
    left wall on x = 0, with boxes and spheres on the floor, some against the walls."""
    shell = Mesh("room_shell", primitives=[
        box((-0.2, -0.1, -0.2), (6.0, 0.0, 6.0)).prim(FLOOR, index_type="u32"),
        (box((-0.2, 0.0, -0.2), (6.0, 3.0, 0.0))
         + box((-0.2, 0.0, 0.0), (0.0, 3.0, 6.0))).prim(WHITE, index_type="u32"),
    ])
    cube = unit_box("cube", STONE)
    ball = Mesh("ball", primitives=[uv_sphere(1.0, 32, 16).prim(METAL)])
    props = Node("props", children=[
        # 0.8 m cube against the back wall
        Node("cube_wall", mesh=cube, translation=(1.4, 0.4, 0.4), scale=(0.8, 0.8, 0.8)),
        # tall box, turned 30 degrees, free-standing
        Node("pillar_box", mesh=cube, matrix=mat_trs(t=(3.0, 0.6, 1.0), yaw_deg=30.0,
                                                     s=(0.6, 1.2, 0.6))),
        # 0.5 m ball touching the left wall
        Node("ball_wall", mesh=ball, translation=(0.5, 0.5, 2.6), scale=(0.5, 0.5, 0.5)),
        # small ball against the left wall
        Node("ball_small", mesh=ball, translation=(0.25, 0.25, 1.4), scale=(0.25, 0.25, 0.25)),
        # 0.3 m ball free on the floor
        Node("ball_free", mesh=ball, translation=(1.9, 0.3, 1.6), scale=(0.3, 0.3, 0.3)),
    ])
    return [Node("room", children=[Node("shell", mesh=shell), props]), camera_node("room")]


def spheres() -> list[Node]:
    """A coarse sphere (12 x 8 uv) and a 10-sided cylinder on a floor: their flat
    facets give the crease artefact of Figure 3 in the HBAO paper."""
    floor = Mesh("floor", primitives=[box((-4, -0.1, -4), (4, 0, 4)).prim(FLOOR)])
    sphere = Mesh("coarse_sphere", primitives=[uv_sphere(1.0, 12, 8).prim(WHITE)])
    cyl = Mesh("coarse_cylinder", primitives=[cylinder(0.8, 0.0, 2.0, 10).prim(WHITE)])
    objects = Node("objects", children=[
        Node("sphere", mesh=sphere, translation=(-1.25, 1.0, 0.0), rotation=rot_y(15.0)),
        Node("cylinder", mesh=cyl, translation=(1.3, 0.0, 0.0), rotation=rot_y(18.0)),
    ])
    return [Node("spheres", children=[Node("floor", mesh=floor), objects]),
            camera_node("spheres")]


def thin() -> list[Node]:
    """Thin geometry in front of a back wall: a fence of 4 cm poles with 3 cm
    rails, 1.5 cm blades at several angles, a leaning sheet and a 2 cm shelf."""
    plate = unit_box("plate", PLASTER)
    bar = unit_box("bar", METAL)
    pole = Mesh("pole", primitives=[cylinder(0.02, 0.0, 1.1, 8).prim(METAL)])
    base = Mesh("base", primitives=[
        box((-4, -0.1, -2), (4, 0, 4)).prim(FLOOR),
        box((-4, 0, -1.6), (4, 3.0, -1.4)).prim(WHITE),
    ])
    fence = Node("fence", translation=(0.0, 0.0, 0.3), children=(
        [Node(f"pole_{i}", mesh=pole, translation=(_qf(-1.8 + 0.3 * i), 0.0, 0.0))
         for i in range(13)]
        + [box_node(f"rail_{k}", bar, (-1.9, y - 0.015, -0.015), (1.9, y + 0.015, 0.015))
           for k, y in enumerate((0.45, 1.0))]))
    blades = Node("blades", translation=(0.0, 0.0, -0.7), children=[
        Node(f"blade_{i}", mesh=plate, translation=(_qf(-1.6 + 0.8 * i), 0.7, 0.0),
             rotation=rot_y(20.0 * i), scale=(0.5, 1.4, 0.015))
        for i in range(5)])
    extras = [
        Node("leaning_sheet", mesh=plate,
             matrix=mat_trs(t=(2.3, 0.79, -1.2), pitch_deg=-12.0, s=(0.6, 1.6, 0.01))),
        box_node("shelf", plate, (-1.0, 1.6, -1.4), (1.0, 1.62, -1.0)),
    ]
    return [Node("thin", children=[Node("base", mesh=base), fence, blades] + extras),
            camera_node("thin")]


SCENES = {"nave": nave, "room": room, "spheres": spheres, "thin": thin}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) > 1:
        print("usage: make_scenes.py [OUTDIR]", file=sys.stderr)
        return 2
    out = Path(argv[0]) if argv else _HERE
    out.mkdir(parents=True, exist_ok=True)
    for name, build in SCENES.items():
        path = out / f"{name}.glb"
        extras = None
        if name == "room":
            extras = {"corner": list(ROOM_CORNER), "open_floor": list(ROOM_OPEN_FLOOR)}
        write_gltf(path, build(), extras=extras)
        print(f"{path}  {os.path.getsize(path)} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
