"""Numeric image comparison with OpenImageIO ``idiff`` semantics.

Implemented in numpy (not through ``ImageBufAlgo.compare``) so that it works
on in-memory arrays; ``tests/test_diff.py`` checks it against
``ImageBufAlgo.compare`` on the same data.

Semantics (as idiff / ``ImageBufAlgo.compare``):

* the error of a value is ``|a - b|`` per channel, computed in float64 from
  the (float32) pixel values;
* a pixel *warns* if any of its channels has an error > ``warn``, and
  *fails* if any has an error > ``fail`` (thresholds are rounded to float32
  first, as idiff parses them as float);
* mean error = sum of errors / (pixels * channels); RMS error =
  sqrt(sum of squared errors / (pixels * channels));
* max error is the largest single-channel error; the worst location is its
  first occurrence in scan order (row by row from the top, then channel);
* verdict: FAIL if ``n_fail > failpercent/100 * pixels`` or
  ``max_error > hardfail``; otherwise WARN if
  ``n_warn > warnpercent/100 * pixels`` or ``max_error > hardwarn``;
  otherwise PASS.  Defaults: fail = warn = 1e-6, failpercent =
  warnpercent = 0, hardfail = hardwarn = inf.

Where this module deliberately differs from OIIO:

* PSNR uses a fixed peak of 1.0: ``20*log10(1/rms)`` (inf for identical
  images).  OIIO uses ``max(1, largest |value| in either image)`` as peak,
  which is the same for images with values in [0, 1].
* Non-finite values: NaN matches NaN and an infinity matches an infinity of
  the *same sign* (error 0).  Any other non-finite pair is a mismatch with
  error +inf: it sets max error to inf, the worst location to its first
  occurrence, and counts its pixel as over both thresholds; it is left out
  of the mean/RMS sums (counted in ``nonfinite``) so those stay finite.
  OIIO counts only some of these mismatches (order dependent) and treats
  +inf vs -inf as a match.
* Both arrays must have the same shape (``ImageMismatch`` otherwise); OIIO
  would pad the smaller image with black.  ``align_channels`` implements
  the one reconciliation allowed: an image with an extra trailing alpha
  channel (RGBA vs RGB, YA vs Y) has that alpha ignored.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "DEFAULT_FAIL",
    "DEFAULT_WARN",
    "DEFAULT_SCALE",
    "ImageMismatch",
    "Verdict",
    "Thresholds",
    "DiffResult",
    "compare",
    "diff_image",
    "align_channels",
]

DEFAULT_FAIL = 1e-6
DEFAULT_WARN = 1e-6
DEFAULT_SCALE = 10.0

_ALPHA_NAMES = ("a", "alpha")


class ImageMismatch(ValueError):
    """The two images cannot be compared (size or channel mismatch)."""


class Verdict(enum.IntEnum):
    """Comparison outcome; the value is the ``ssao diff`` exit code."""

    PASS = 0
    WARN = 1
    FAIL = 2


def _f32(value: float) -> float:
    """Round to float32 like idiff's float option parsing (inf stays inf)."""
    return float(np.float32(value))


@dataclass(frozen=True)
class Thresholds:
    """idiff-style thresholds (absolute errors; percentages of pixels)."""

    fail: float = DEFAULT_FAIL
    warn: float = DEFAULT_WARN
    failpercent: float = 0.0
    hardfail: float = math.inf
    warnpercent: float = 0.0
    hardwarn: float = math.inf

    def __post_init__(self):
        for name in ("fail", "warn", "failpercent", "hardfail", "warnpercent", "hardwarn"):
            value = getattr(self, name)
            if math.isnan(value) or value < 0:
                raise ValueError(f"threshold {name} must be >= 0, got {value}")


@dataclass(frozen=True)
class DiffResult:
    """Statistics of one comparison, plus the verdict for its thresholds."""

    width: int
    height: int
    channels: int
    mean_error: float
    rms_error: float
    psnr: float
    max_error: float
    max_x: int
    max_y: int
    max_c: int
    n_warn: int
    n_fail: int
    nonfinite: int
    verdict: Verdict
    thresholds: Thresholds = field(default_factory=Thresholds)

    @property
    def n_pixels(self) -> int:
        return self.width * self.height

    @property
    def percent_warn(self) -> float:
        return 100.0 * self.n_warn / max(self.n_pixels, 1)

    @property
    def percent_fail(self) -> float:
        return 100.0 * self.n_fail / max(self.n_pixels, 1)

    @property
    def identical(self) -> bool:
        return self.max_error == 0.0

    def reason(self) -> str:
        """One-line explanation of the verdict."""
        t = self.thresholds
        npix = max(self.n_pixels, 1)
        if self.verdict is Verdict.FAIL:
            if self.n_fail > t.failpercent / 100.0 * npix:
                return (f"{self.n_fail} pixels over fail threshold {t.fail:g} "
                        f"(allowed: {t.failpercent:g}%)")
            return f"max error {self.max_error:g} over hardfail {t.hardfail:g}"
        if self.verdict is Verdict.WARN:
            if self.n_warn > t.warnpercent / 100.0 * npix:
                return (f"{self.n_warn} pixels over warn threshold {t.warn:g} "
                        f"(allowed: {t.warnpercent:g}%)")
            return f"max error {self.max_error:g} over hardwarn {t.hardwarn:g}"
        if self.identical:
            return "images are identical"
        return "differences within thresholds"


def _as_hwc(array, which: str) -> np.ndarray:
    arr = np.asarray(array)
    if arr.ndim == 2:
        arr = arr[:, :, np.newaxis]
    if arr.ndim != 3:
        raise ImageMismatch(f"image {which} must be HxW or HxWxC, got shape {np.shape(array)}")
    return arr


def _size_str(arr: np.ndarray) -> str:
    h, w, c = arr.shape
    return f"{w}x{h}, {c} channel{'s' if c != 1 else ''}"


def align_channels(
    a,
    b,
    names_a: Sequence[str] | None = None,
    names_b: Sequence[str] | None = None,
) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Make two images comparable channel-wise.

    Returns ``(a, b, note)``.  If the channel counts are equal nothing
    changes (note None).  If one image has exactly one channel more and
    that last channel is alpha (named ``A``/``alpha``, or unnamed), it is
    dropped and ``note`` says so.  Anything else, or differing sizes, raises
    ImageMismatch.
    """
    a = _as_hwc(a, "A")
    b = _as_hwc(b, "B")
    if a.shape[:2] != b.shape[:2]:
        raise ImageMismatch(f"image sizes differ: A is {_size_str(a)}, B is {_size_str(b)}")
    ca, cb = a.shape[2], b.shape[2]
    if ca == cb:
        return a, b, None

    def is_alpha(names, count):
        if names is None or len(names) != count:
            return True
        return str(names[-1]).lower() in _ALPHA_NAMES

    if ca == cb + 1 and is_alpha(names_a, ca):
        return a[:, :, :cb], b, "alpha channel of A ignored (B has none)"
    if cb == ca + 1 and is_alpha(names_b, cb):
        return a, b[:, :, :ca], "alpha channel of B ignored (A has none)"

    def describe(arr, names):
        label = _size_str(arr).split(", ")[1]
        if names is not None and len(names) == arr.shape[2]:
            label += f" ({','.join(map(str, names))})"
        return label

    raise ImageMismatch(
        f"channel counts differ: A has {describe(a, names_a)}, B has {describe(b, names_b)}"
    )


def _error_array(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-value absolute errors (float64) and the mask of non-finite mismatches."""
    a64 = a.astype(np.float64, copy=False)
    b64 = b.astype(np.float64, copy=False)
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.abs(a64 - b64)
    same = (a64 == b64) | (np.isnan(a64) & np.isnan(b64))
    err[same] = 0.0
    bad = ~np.isfinite(err)
    err[bad] = math.inf
    return err, bad


def compare(
    a,
    b,
    *,
    fail: float = DEFAULT_FAIL,
    warn: float = DEFAULT_WARN,
    failpercent: float = 0.0,
    hardfail: float = math.inf,
    warnpercent: float = 0.0,
    hardwarn: float = math.inf,
) -> DiffResult:
    """Compare two images (HxW or HxWxC arrays of the same shape).

    See the module docstring for the exact semantics.  Raises ImageMismatch
    if the shapes differ (use ``align_channels`` first to allow RGB vs
    RGBA), ValueError for negative or NaN thresholds.
    """
    thresholds = Thresholds(fail, warn, failpercent, hardfail, warnpercent, hardwarn)
    a = _as_hwc(a, "A")
    b = _as_hwc(b, "B")
    if a.shape != b.shape:
        if a.shape[:2] != b.shape[:2]:
            raise ImageMismatch(f"image sizes differ: A is {_size_str(a)}, B is {_size_str(b)}")
        raise ImageMismatch(f"channel counts differ: A has {a.shape[2]}, B has {b.shape[2]}")
    height, width, nchan = a.shape
    npix = height * width
    nvals = max(npix * nchan, 1)

    err, bad = _error_array(a, b)
    nonfinite = int(np.count_nonzero(bad))
    finite_err = np.where(bad, 0.0, err)
    total = float(finite_err.sum())
    total_sq = float(np.square(finite_err).sum())
    mean_error = total / nvals
    rms_error = math.sqrt(total_sq / nvals)
    psnr = math.inf if rms_error == 0.0 else 20.0 * math.log10(1.0 / rms_error)

    if err.size:
        flat = int(np.argmax(bad)) if nonfinite else int(np.argmax(err))
        max_y, rem = divmod(flat, width * nchan)
        max_x, max_c = divmod(rem, nchan)
        max_error = float(err.flat[flat])
    else:  # pragma: no cover - empty images cannot come from files
        max_x = max_y = max_c = 0
        max_error = 0.0

    per_pixel_max = err.max(axis=2) if err.size else np.zeros((height, width))
    n_warn = int(np.count_nonzero(per_pixel_max > _f32(warn)))
    n_fail = int(np.count_nonzero(per_pixel_max > _f32(fail)))

    pct_base = max(npix, 1)
    if n_fail > _f32(failpercent) / 100.0 * pct_base or max_error > _f32(hardfail):
        verdict = Verdict.FAIL
    elif n_warn > _f32(warnpercent) / 100.0 * pct_base or max_error > _f32(hardwarn):
        verdict = Verdict.WARN
    else:
        verdict = Verdict.PASS

    return DiffResult(
        width=width,
        height=height,
        channels=nchan,
        mean_error=mean_error,
        rms_error=rms_error,
        psnr=psnr,
        max_error=max_error,
        max_x=max_x,
        max_y=max_y,
        max_c=max_c,
        n_warn=n_warn,
        n_fail=n_fail,
        nonfinite=nonfinite,
        verdict=verdict,
        thresholds=thresholds,
    )


def diff_image(a, b, *, scale: float = DEFAULT_SCALE) -> np.ndarray:
    """Magnified difference image: ``clip(|a - b| * scale, 0, 1)`` as float32.

    Same shape as the (HxWxC) inputs.  Matching non-finite values give 0, a
    non-finite mismatch gives 1.
    """
    if not (scale > 0 and math.isfinite(scale)):
        raise ValueError(f"scale must be a positive finite number, got {scale}")
    a = _as_hwc(a, "A")
    b = _as_hwc(b, "B")
    if a.shape != b.shape:
        raise ImageMismatch(f"image shapes differ: {a.shape} vs {b.shape}")
    err, _ = _error_array(a, b)
    with np.errstate(over="ignore", invalid="ignore"):
        out = np.clip(err * scale, 0.0, 1.0)
    return out.astype(np.float32)
