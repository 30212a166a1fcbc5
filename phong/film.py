"""The film: a pixel's value from the samples of the supersampled image, reconstructed with the
camera's filter (phong.scene.PixelFilter), as Mitsuba's ``hdrfilm`` weighs samples by its ``rfilter``.

Sample (a, b) of pixel (i, j) sits at (x, y) = (i + (a + 0.5) / k, j + (b + 0.5) / k) in pixels
(phong.camera.view), pixel (i, j)'s centre at (i + 0.5, j + 0.5). With f the filter's 1-D weight
(the filter is separable, as Mitsuba evaluates it):

    L(i, j) = sum_s f(x_s - i - 0.5) f(y_s - j - 0.5) L_s / sum_s f(x_s - i - 0.5) f(y_s - j - 0.5)

over the samples s of the image (a pixel at the border has fewer: the film holds no sample
beyond it, nor does Mitsuba's), where, in pixels,

    box:       f(x) = 1 for |x| < 1/2, else 0          (the mean of the pixel's own k x k samples)
    tent:      f(x) = max(0, 1 - |x| / r)               (r = radius)
    gaussian:  f(x) = max(0, exp(-x^2 / (2 s^2)) - exp(-r^2 / (2 s^2))),   r = 4 s   (s = stddev)

As k grows the sums tend to the filter's integrals over the continuous image, the ratio Mitsuba's
random samples estimate. The box filter runs in the renderer's pixel pass (a block sum on the
device); the others run here on the host: two 1-D passes over the float32 image of samples, one tap
(a sample offset, 2 ceil(r) + 1 pixels x k of them per axis) at a time over the whole image. A
filter narrower than the samples' spacing (no weight on a pixel's own samples) is the box.
"""
from __future__ import annotations

import math

import numpy as np

from .scene import PIXEL_FILTERS, PixelFilter

__all__ = ["weight", "radius", "reconstruct", "is_box"]


def is_box(f: PixelFilter) -> bool:
    return f.name == "box"


def radius(f: PixelFilter) -> float:
    """The filter's support: |x| < radius pixels."""
    if f.name not in PIXEL_FILTERS:
        raise ValueError(f"filter: expected one of {', '.join(PIXEL_FILTERS)}, got {f.name!r}")
    return {"box": 0.5, "tent": float(f.radius), "gaussian": 4.0 * float(f.stddev)}[f.name]


def weight(f: PixelFilter, x) -> np.ndarray:
    """f(x) of the module docstring, x in pixels from the pixel's centre (float64)."""
    x = np.abs(np.asarray(x, dtype=np.float64))
    r = radius(f)
    if f.name == "box":
        return (x < r).astype(np.float64)
    if f.name == "tent":
        return np.maximum(0.0, 1.0 - x / r)
    s2 = 2.0 * float(f.stddev) ** 2
    return np.maximum(0.0, np.exp(-x * x / s2) - math.exp(-r * r / s2))


def _taps(f: PixelFilter, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(offsets o, weights w) along one axis: pixel i's sample i k + o lies (o + 0.5) / k - 0.5
    pixels from its centre; only the taps of positive weight."""
    reach = int(math.ceil(radius(f))) + 1
    o = np.arange(-reach * k, (reach + 1) * k)
    w = weight(f, (o + 0.5) / k - 0.5)
    keep = w > 0
    return o[keep], w[keep]


def _pass(samples: np.ndarray, n: int, k: int, offsets, weights) -> tuple[np.ndarray, np.ndarray]:
    """(sum_o w_o S[i k + o], sum_o w_o) for the n pixels along axis 1 of S (n k samples), samples
    beyond the border left out."""
    out = np.zeros((samples.shape[0], n) + samples.shape[2:], dtype=np.float32)
    norm = np.zeros(n, dtype=np.float64)
    base = np.arange(n) * k
    for o, w in zip(offsets, weights, strict=True):
        idx = base + o
        ok = (idx >= 0) & (idx < n * k)
        out[:, ok] += np.float32(w) * samples[:, idx[ok]]
        norm[ok] += w
    return out, norm


def reconstruct(samples, width: int, height: int, k: int, f: PixelFilter) -> np.ndarray:
    """(H, W, 3) float32 pixels of the samples (H W k k x 3, each pixel's k x k samples contiguous,
    row by row: the renderer's block layout) reconstructed with ``f`` (module docstring)."""
    s = np.asarray(samples, dtype=np.float32).reshape(height, width, k, k, 3)
    s = s.transpose(0, 2, 1, 3, 4).reshape(height * k, width * k, 3)       # the image of samples
    offsets, weights = _taps(f, k)
    if is_box(f) or not np.any(np.abs((offsets + 0.5) / k - 0.5) < 0.5):
        return s.reshape(height, k, width, k, 3).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
    rows, wx = _pass(s, width, k, offsets, weights)                          # (H k, W, 3)
    cols, wy = _pass(rows.transpose(1, 0, 2), height, k, offsets, weights)   # (W, H, 3)
    norm = (wy[None, :] * wx[:, None]).astype(np.float32)[..., None]        # both > 0: the pixel's own taps
    return np.ascontiguousarray((cols / norm).transpose(1, 0, 2))
