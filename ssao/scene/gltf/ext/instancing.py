"""EXT_mesh_gpu_instancing: a node drawn once per instance, each placed by a TRANSLATION,
ROTATION and SCALE taken from accessors (float, or quantized integers as
KHR_mesh_quantization allows). An instance's world matrix is the node's world matrix times
the instance's T * R * S (the extension's order)."""
from __future__ import annotations

import numpy as np

from .. import limits
from ..accessors import FLOAT, QUANTIZED, SIGNED_NORMALIZED
from ..validation import Checker, show

NAME = "EXT_mesh_gpu_instancing"
_Q = "or (KHR_mesh_quantization) byte or short, normalized or not"
FORMATS = {
    "TRANSLATION": (("VEC3",), FLOAT | QUANTIZED, f"VEC3 float (5126), {_Q}"),
    "ROTATION": (("VEC4",), FLOAT | SIGNED_NORMALIZED, "VEC4 float (5126) or normalized byte or short"),
    "SCALE": (("VEC3",), FLOAT | QUANTIZED, f"VEC3 float (5126), {_Q}"),
}


def attributes(ck: Checker, node: dict, i: int, accessors) -> dict | None:
    """{TRANSLATION/ROTATION/SCALE: accessor} of node i's instancing extension, checked (one
    count for all), or None when the node has none."""
    ext = node.get("extensions")
    if not isinstance(ext, dict) or NAME not in ext:
        return None
    what = f"node {i} {NAME}"
    obj = ck.obj(ext[NAME], what)
    attrs = ck.obj(obj.get("attributes", {}), f"{what} attributes")
    out, count = {}, None
    for sem, a in attrs.items():
        if sem not in FORMATS:
            continue  # custom per-instance attributes (_ID, ...) do not place anything
        a = ck.index(attrs, sem, f"{what} {sem}", len(accessors.items), "accessors", required=True)
        fmt = accessors.format(a, f"{what} {sem}", *FORMATS[sem])
        if count is not None and fmt.count != count:
            ck.fail(f"{what}: {sem} has {fmt.count} instances, another attribute {count}")
        count = fmt.count
        out[sem] = a
    if not out:
        ck.fail(f"{what} has none of TRANSLATION, ROTATION, SCALE")
    if count > limits.MAX_INSTANCES:
        ck.fail(f"{what} has {count:,} instances, over the {limits.MAX_INSTANCES:,} limit")
    return out


def count(accessors, attrs: dict) -> int:
    return accessors.items[next(iter(attrs.values()))]["count"]


def matrices(ck: Checker, i: int, accessors, attrs: dict) -> np.ndarray:
    """(K, 4, 4) float64 instance matrices T @ R @ S."""
    k = count(accessors, attrs)
    t = accessors.read_float(attrs["TRANSLATION"]).astype(np.float64) if "TRANSLATION" in attrs else np.zeros((k, 3))
    s = accessors.read_float(attrs["SCALE"]).astype(np.float64) if "SCALE" in attrs else np.ones((k, 3))
    if "ROTATION" in attrs:
        q = accessors.read_float(attrs["ROTATION"]).astype(np.float64)
    else:
        q = np.tile([0.0, 0.0, 0.0, 1.0], (k, 1))
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(s)) and np.all(np.isfinite(q))):
        ck.fail(f"node {i} {NAME}: an instance has a NaN or infinite transform")
    norm = np.sqrt((q * q).sum(axis=1))
    if np.any(norm < 1e-6):
        bad = int(np.argmax(norm < 1e-6))
        ck.fail(f"node {i} {NAME}: instance {bad} has a zero rotation quaternion {show(q[bad].tolist(), 60)}")
    x, y, z, w = (q / norm[:, None]).T
    m = np.zeros((k, 4, 4))
    m[:, 0, :3] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1)
    m[:, 1, :3] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1)
    m[:, 2, :3] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1)
    m[:, :3, :3] *= s[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m
