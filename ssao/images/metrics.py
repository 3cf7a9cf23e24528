"""Image fidelity metrics of a candidate AO image against a ground truth, over a mask of
surface pixels: MAE, RMSE, PSNR, SSIM, Pearson correlation, and the same after the best
affine fit a*x + b of candidate to truth (least squares). Pure numpy."""
from __future__ import annotations

import math

import numpy as np

METRIC_NAMES = ("mae", "rmse", "psnr", "ssim", "pearson")

# SSIM constants of Wang, Bovik, Sheikh & Simoncelli 2004 (dynamic range L = 1).
SSIM_SIGMA = 1.5
SSIM_RADIUS = 5          # 11-tap Gaussian window
SSIM_K1, SSIM_K2 = 0.01, 0.03


def _masked(candidate, truth, mask):
    x = np.asarray(candidate, dtype=np.float64)
    y = np.asarray(truth, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"candidate {x.shape} and truth {y.shape} differ in shape")
    m = np.ones(x.shape, bool) if mask is None else np.asarray(mask, bool)
    if m.shape != x.shape:
        raise ValueError(f"mask {m.shape} and images {x.shape} differ in shape")
    return x, y, m


def affine_fit(candidate, truth, mask=None) -> tuple[float, float]:
    """(a, b) minimising sum over the mask of (a*x + b - y)^2. A constant candidate gets
    a = 0, b = mean(truth)."""
    x, y, m = _masked(candidate, truth, mask)
    xs, ys = x[m], y[m]
    if xs.size == 0:
        return 1.0, 0.0
    xm, ym = xs.mean(), ys.mean()
    var = np.mean((xs - xm) ** 2)
    if var <= 1e-20:
        return 0.0, float(ym)
    a = float(np.mean((xs - xm) * (ys - ym)) / var)
    return a, float(ym - a * xm)


def pearson(candidate, truth, mask=None) -> float:
    """Pearson correlation over the mask; 0 when either image is constant there."""
    x, y, m = _masked(candidate, truth, mask)
    xs, ys = x[m] - x[m].mean(), y[m] - y[m].mean()
    vx, vy = float(np.mean(xs * xs)) if xs.size else 0.0, float(np.mean(ys * ys)) if ys.size else 0.0
    if vx <= 1e-20 or vy <= 1e-20:  # constant up to rounding
        return 0.0
    return float(np.mean(xs * ys) / math.sqrt(vx * vy))


def _gaussian_kernel(sigma=SSIM_SIGMA, radius=SSIM_RADIUS) -> np.ndarray:
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    return k / k.sum()


def _blur(img: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Separable convolution with edge-reflected borders, vectorized over shifted slices."""
    r = len(kernel) // 2
    h, w = img.shape
    p = np.pad(img, r, mode="reflect") if min(h, w) > r else np.pad(img, r, mode="edge")
    tmp = sum(kernel[i] * p[:, i:i + w] for i in range(len(kernel)))
    return sum(kernel[i] * tmp[i:i + h, :] for i in range(len(kernel)))


def ssim_map(candidate, truth, data_range: float = 1.0) -> np.ndarray:
    """Per-pixel SSIM with an 11-tap Gaussian window, sigma 1.5 (Wang et al. 2004)."""
    x = np.asarray(candidate, dtype=np.float64)
    y = np.asarray(truth, dtype=np.float64)
    k = _gaussian_kernel()
    c1, c2 = (SSIM_K1 * data_range) ** 2, (SSIM_K2 * data_range) ** 2
    mx, my = _blur(x, k), _blur(y, k)
    sxx = _blur(x * x, k) - mx * mx
    syy = _blur(y * y, k) - my * my
    sxy = _blur(x * y, k) - mx * my
    return ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))


def ssim(candidate, truth, mask=None) -> float:
    """Mean SSIM over the mask. Pixels outside it are set to the truth in both images first,
    so windows that straddle the background compare surface pixels only."""
    x, y, m = _masked(candidate, truth, mask)
    if not m.any():
        return 1.0
    x = np.where(m, x, y)
    return float(ssim_map(x, y)[m].mean())


def compute(candidate, truth, mask=None) -> dict:
    """Every metric of candidate vs truth over the mask: {mae, rmse, psnr, ssim, pearson}.
    PSNR uses a peak of 1 (AO range) and is capped at 100 dB for identical images."""
    x, y, m = _masked(candidate, truth, mask)
    d = (x - y)[m]
    if d.size == 0:
        return {"mae": 0.0, "rmse": 0.0, "psnr": 100.0, "ssim": 1.0, "pearson": 0.0, "pixels": 0}
    mse = float(np.mean(d * d))
    return {
        "mae": float(np.mean(np.abs(d))),
        "rmse": math.sqrt(mse),
        "psnr": min(100.0, 10.0 * math.log10(1.0 / mse)) if mse > 0 else 100.0,
        "ssim": ssim(x, y, m),
        "pearson": pearson(x, y, m),
        "pixels": int(d.size),
    }


def compare(candidate, truth, mask=None) -> dict:
    """{"raw": metrics, "fit": metrics of a*candidate + b, "a": a, "b": b}."""
    x, y, m = _masked(candidate, truth, mask)
    a, b = affine_fit(x, y, m)
    return {"raw": compute(x, y, m), "fit": compute(a * x + b, y, m), "a": a, "b": b}
