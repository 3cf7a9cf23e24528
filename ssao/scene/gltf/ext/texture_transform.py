"""KHR_texture_transform: offset, rotation and scale of a texture's coordinates (and an
optional texCoord set), applied to the coordinates once at load time."""
from __future__ import annotations

import math

import numpy as np

from ..validation import Checker

NAME = "KHR_texture_transform"


def parse(ck: Checker, info: dict, what: str) -> tuple[np.ndarray | None, int | None]:
    """(3x3 uv matrix or None for identity, texCoord override or None) of a textureInfo."""
    ext = info.get("extensions")
    if not isinstance(ext, dict) or NAME not in ext:
        return None, None
    what = f"{what} {NAME}"
    obj = ck.obj(ext[NAME], what)
    ox, oy = ck.numbers(obj, "offset", 2, f"{what} offset") or (0.0, 0.0)
    rot = ck.number(obj, "rotation", f"{what} rotation", default=0.0)
    sx, sy = ck.numbers(obj, "scale", 2, f"{what} scale") or (1.0, 1.0)
    tc = ck.integer(obj, "texCoord", f"{what} texCoord", hi=31)
    c, s = math.cos(rot), math.sin(rot)
    # The extension's T * R * S (its GLSL builds R column by column: (c, s), (-s, c)).
    m = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) \
        @ np.diag([sx, sy, 1.0])
    return m, tc


def apply(m: np.ndarray | None, uv: np.ndarray) -> np.ndarray:
    """uv (N, 2) float32 through the 3x3 matrix m."""
    if m is None:
        return uv
    u = uv.astype(np.float64)
    out = u @ m[:2, :2].T + m[:2, 2]
    return np.ascontiguousarray(out, dtype=np.float32)
