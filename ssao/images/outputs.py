"""Turning a Frame into the images users write: the composite, AOVs and debug views.

The picture (the composite, --color-out, --debug-view color) is linear in a float file (EXR)
and sRGB-encoded in the 8- and 16-bit ones (ssao.images.color.display_pixels); over a transparent
background it carries the coverage as alpha. The other buffers are data, written as they are."""
from __future__ import annotations

import numpy as np

from .color import display_pixels
from ..errors import UserError


def is_float_file(path) -> bool:
    return path is not None and str(path).lower().endswith(".exr")


def picture(frame, rgb: np.ndarray, settings, path=None) -> np.ndarray:
    """`rgb` (the composite or the Scene3D colour, linear, over the background) as `path`'s
    format stores a picture (None: as a PNG, which `ssao view` shows): a PNG's as its 8-bit
    bytes (uint8), the others as floats."""
    transparent = settings is not None and settings.background_color.transparent
    alpha = frame.alpha if transparent else None
    return display_pixels(rgb, alpha, linear_file=is_float_file(path),
                          eight_bit=path is None or str(path).lower().endswith(".png"))


def depth_display(depth: np.ndarray) -> np.ndarray:
    """Linear depth scaled to [0, 1] by the farthest surface; background 0."""
    fg = depth > 0
    far = float(depth[fg].max()) if fg.any() else 1.0
    return np.where(fg, depth / far, 0.0).astype(np.float32)


def normal_display(normal: np.ndarray, background: np.ndarray) -> np.ndarray:
    out = (normal * 0.5 + 0.5).astype(np.float32)
    out[background] = 0.0
    return out


def debug_view(frame, name: str, settings=None, path=None) -> np.ndarray:
    """The intermediate buffer named by --debug-view."""
    if name == "color":
        return picture(frame, frame.scene_color, settings, path)
    if name == "depth":
        return depth_display(frame.depth)
    if name == "depth2":
        if frame.depth2 is None:
            raise UserError("--debug-view depth2 needs the second depth layer: add --depth-layers 2")
        return depth_display(frame.depth2)
    if name == "normals":
        return normal_display(frame.normal, frame.background)
    if name == "ao":
        return frame.ao
    if name == "ao-raw":
        if frame.ao_raw is None:
            raise UserError("--debug-view ao-raw needs AO: drop --no-ao / --technique none")
        return frame.ao_raw
    if name == "edges":
        edges = getattr(frame, "edges", None)
        if edges is None:
            raise UserError("--debug-view edges needs MSAA (--msaa 2 or more) and --edge-threshold > 0")
        return edges
    raise UserError(f"unknown debug view {name!r}")


def aov(frame, kind: str, path: str, settings=None) -> np.ndarray:
    """An AOV for --ao-out / --depth-out / --normal-out / --color-out / --bent-normal-out /
    --baked-ao-out. Float formats (EXR) get raw values; display formats get a [0, 1] mapping
    (the colour: sRGB, see picture)."""
    is_float = is_float_file(path)
    if kind == "ao":
        return frame.ao
    if kind == "baked_ao":
        if frame.baked_ao is None:
            raise ValueError("the frame was rendered without baked_ao_out=True")
        return frame.baked_ao
    if kind == "color":
        return picture(frame, frame.scene_color, settings, path)
    if kind == "depth":
        return frame.depth if is_float else depth_display(frame.depth)
    if kind == "normal":
        return frame.normal if is_float else normal_display(frame.normal, frame.background)
    if kind == "bent_normal":
        return frame.bent_normal if is_float else normal_display(frame.bent_normal, frame.background)
    raise ValueError(kind)


def main_image(frame, settings, path=None) -> np.ndarray:
    """The picture `ssao render` writes to OUT (and `ssao view` shows): the composite, or the
    --debug-view buffer, as `path`'s format stores it (None: a PNG's)."""
    if settings.debug_view:
        return debug_view(frame, settings.debug_view, settings, path)
    return picture(frame, frame.color, settings, path)
