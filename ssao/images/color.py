"""Colour spaces and the background. Scene3D shades in linear light: base colour textures are
sRGB-decoded once, by the GL sampler (an SRGB8_ALPHA8 texture), and the picture written to an
8- or 16-bit file is sRGB-encoded once, here (encode_srgb). Float files (EXR) stay linear.

A background is opaque (a colour, given in sRGB as CSS gives it) or transparent: then the
picture carries the coverage of the resolved MSAA samples as alpha, premultiplied in EXR and
straight (un-premultiplied, as PNG and TIFF store it) in the display formats."""
from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np

from ..errors import UserError

TRANSPARENT = "transparent"


def srgb_to_linear(c):
    """The sRGB transfer function's inverse (IEC 61966-2-1), on values in [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _encode_exact(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


# encode_srgb looks values up by their float32 bits less the 12 lowest: the buckets are 2^-11
# of a value wide, so the table's midpoints are within 1e-4 of the encoded value (the RGBA16F
# colour they come from has 2^-11 of its own). np.power on a 1600x1200 picture took twice as long.
_DROP = 12
_TABLE: np.ndarray | None = None


def _table() -> np.ndarray:
    global _TABLE
    if _TABLE is None:
        top = int(np.float32(1.0).view(np.uint32)) >> _DROP
        mid = ((np.arange(top + 1, dtype=np.uint32) << _DROP) | (1 << (_DROP - 1))).view(np.float32)
        mid[-1] = 1.0
        _TABLE = _encode_exact(np.minimum(mid, np.float32(1.0))).astype(np.float32)
        _TABLE[0] = 0.0
    return _TABLE


def _index(linear: np.ndarray) -> np.ndarray:
    # fmax/fmin, not nan_to_num and clip: NaN to 0 and +-inf to 1 / 0 in two passes (nan_to_num
    # alone took five, half of a 640x480 picture's encode); the same indices.
    x = np.fmax(np.asarray(linear, dtype=np.float32), np.float32(0.0))
    np.fmin(x, np.float32(1.0), out=x)
    x += np.float32(0.0)  # -0.0 to +0.0: its sign bit would index past the table
    return x.view(np.uint32) >> _DROP


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] values to sRGB-encoded ones (IEC 61966-2-1), float32, within 1e-4;
    out-of-range values are clipped first (NaN becomes 0)."""
    return _table()[_index(linear)]


def quantize8(values: np.ndarray) -> np.ndarray:
    """[0, 1] values as an 8-bit file stores them: round(v * 255), clipped, NaN 0 (what
    ssao.images.io writes for a float array)."""
    v = np.asarray(values, dtype=np.float64)
    v = np.clip(v, 0.0, 1.0)
    v *= 255.0
    np.rint(v, out=v)
    v[np.isnan(v)] = 0.0
    return v.astype(np.uint8)


_TABLE8: np.ndarray | None = None


def srgb8_table() -> np.ndarray:
    """encode_srgb8's table (uint8): entry i is the byte of the values whose float32 bits,
    after NaN -> 0 and a clip to [0, 1], shifted right by 12 are i (ssao view's GPU encode)."""
    global _TABLE8
    if _TABLE8 is None:
        _TABLE8 = quantize8(_table())
    return _TABLE8


def encode_srgb8(linear: np.ndarray) -> np.ndarray:
    """quantize8(encode_srgb(linear)), the same bytes, by one look-up in a table of them
    (a 1600x1200 picture: no float64 pass)."""
    return srgb8_table()[_index(linear)]


@dataclass(frozen=True)
class Background:
    """A parsed --background: `rgb` linear (0 for transparent), `transparent`."""

    rgb: tuple[float, float, float]
    transparent: bool

    @property
    def premultiplied(self) -> tuple[float, float, float, float]:
        """Linear premultiplied RGBA: what the composite adds where the coverage is short of 1."""
        return (*self.rgb, 0.0 if self.transparent else 1.0)


def _names() -> dict[str, str]:
    from PIL import ImageColor

    return ImageColor.colormap


# CSS's own values of the two commonest names, so that the default needs no colour table
# (Pillow's takes 20 ms to import).
_BASIC = {"black": (0, 0, 0), "white": (255, 255, 255)}


def parse_background(text) -> Background:
    """`#rrggbb` (or `#rgb`), a CSS colour name (`white`, `steelblue`...; case ignored), or
    `transparent`. Raises UserError with one line naming the forms."""
    forms = "#rrggbb, a CSS colour name such as white or black, or transparent"
    if not isinstance(text, str):
        raise UserError(f"background must be {forms}, got {text!r}")
    t = text.strip().lower()
    if t == TRANSPARENT:
        return Background((0.0, 0.0, 0.0), True)
    rgb = None
    if t.startswith("#"):
        digits = t[1:]
        if len(digits) == 3:
            digits = "".join(d + d for d in digits)
        if len(digits) == 6 and all(d in "0123456789abcdef" for d in digits):
            rgb = tuple(int(digits[k:k + 2], 16) for k in (0, 2, 4))
    elif t in _BASIC:
        rgb = _BASIC[t]
    elif t in _names():
        from PIL import ImageColor

        rgb = ImageColor.getrgb(t)[:3]
    if rgb is None:
        close = difflib.get_close_matches(t, list(_names()) + [TRANSPARENT], n=1)
        hint = f" (did you mean {close[0]!r}?)" if close and not t.startswith("#") else ""
        raise UserError(f"background must be {forms}, got {text!r}{hint}")
    lin = srgb_to_linear(np.array(rgb) / 255.0)
    return Background(tuple(float(v) for v in lin), False)


def display_pixels(rgb: np.ndarray, alpha: np.ndarray | None, *, linear_file: bool,
                   eight_bit: bool = False) -> np.ndarray:
    """The picture as a file stores it, from the composite's linear `rgb` (premultiplied by
    the coverage `alpha`; None: opaque). Float files: linear, RGBA premultiplied (OpenEXR's
    convention). 8/16-bit files: sRGB-encoded, RGBA with straight alpha (PNG's), so a viewer's
    `over` gives the edge its colour at its coverage, without a dark fringe; `eight_bit`: as
    the 8-bit file's bytes (uint8), else as floats in [0, 1]."""
    if linear_file:
        if alpha is None:
            return rgb
        return np.concatenate([rgb, alpha[..., None]], axis=2).astype(np.float32)
    encode = encode_srgb8 if eight_bit else encode_srgb
    if alpha is None:
        return encode(rgb)
    a = alpha[..., None].astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        straight = np.where(a > 0.0, rgb / np.maximum(a, np.float32(1e-30)), np.float32(0.0))
    a = np.clip(a, 0.0, 1.0)
    return np.concatenate([encode(straight), quantize8(a) if eight_bit else a], axis=2)
