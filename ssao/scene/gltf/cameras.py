"""glTF cameras: parameter checks, and the first camera of the scene with its world pose."""
from __future__ import annotations

import math

import numpy as np

from ..camera import Camera
from ...errors import UserError
from .validation import Checker, show


def check_camera(ck: Checker, i: int, cam: dict) -> None:
    what = f"camera {i}"
    kind = cam.get("type", "perspective")
    if kind not in ("perspective", "orthographic"):
        ck.fail(f"{what} type must be 'perspective' or 'orthographic', got {show(kind, 30)}")
    params = ck.obj(cam.get(kind, {}), f"{what} {kind}")
    if kind == "perspective":
        yfov = ck.number(params, "yfov", f"{what} yfov", default=math.radians(60))
        if not 0.0 < yfov < math.pi:
            ck.fail(f"{what} yfov is {yfov}, out of range (0, pi) radians")
        ck.number(params, "aspectRatio", f"{what} aspectRatio")
    else:
        for key in ("xmag", "ymag"):
            v = ck.number(params, key, f"{what} {key}", default=1.0)
            if not v > 0.0:
                ck.fail(f"{what} {key} is {v}, must be > 0")
    ck.number(params, "znear", f"{what} znear")
    ck.number(params, "zfar", f"{what} zfar")


def _node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=float).reshape(4, 4).T  # glTF is column-major
    m = np.eye(4)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m[:3, :3] = rot * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=float)[None, :]
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m


def first_camera(doc: dict, roots) -> Camera | None:
    """The first camera met walking the node tree down from `roots` (the shown scene's, checked),
    with its world pose."""
    nodes = doc.get("nodes", [])
    cams = doc.get("cameras", [])
    stack = [(int(r), np.eye(4)) for r in reversed(list(roots))]
    seen = set()
    while stack:
        idx, parent = stack.pop()
        if idx in seen or not (0 <= idx < len(nodes)):
            continue
        seen.add(idx)
        node = nodes[idx]
        world = parent @ _node_matrix(node)
        if "camera" in node and 0 <= node["camera"] < len(cams):
            c = cams[node["camera"]]
            pose = world.copy()
            # Remove scale from the pose: cameras are rigid.
            for k in range(3):
                n = np.linalg.norm(pose[:3, k])
                if n > 0:
                    pose[:3, k] /= n
            if not np.all(np.isfinite(pose)) or abs(np.linalg.det(pose[:3, :3])) < 1e-6:
                name = node.get("name") if isinstance(node.get("name"), str) else str(idx)
                raise UserError(f"camera node {name[:60]!r} has a degenerate transform "
                                "(a zero scale, or NaN/infinite values)")
            if c.get("type") == "orthographic":
                o = c.get("orthographic", {})
                return Camera(pose=pose, kind="orthographic", ymag=float(o.get("ymag", 1.0)))
            pp = c.get("perspective", {})
            return Camera(pose=pose, kind="perspective", yfov=float(pp.get("yfov", math.radians(60))))
        for ch in reversed(node.get("children", [])):
            stack.append((int(ch), world))
    return None
