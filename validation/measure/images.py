"""Image arrays as the measures take them: validated, and their Rec. 709 luminance.

Every image is a numpy array (H, W, 3) of linear Rec. 709 radiance (HDR: values may exceed 1).
Bad input (a wrong shape, NaN / Inf, negative radiance where it is not allowed, an empty image)
raises :class:`ValueError` with a message that names the argument and the problem; the command
line turns it into exit status 2.

Luminance: Y = 0.2126 R + 0.7152 G + 0.0722 B.
"""
from __future__ import annotations

import numpy as np

__all__ = ["as_image", "as_pair", "as_mask", "check_finite", "check_non_negative", "luminance", "masked_mean",
           "masked_percentile", "bright_level", "F32_EPS", "F32_MAX"]

REC709_Y = np.array([0.2126, 0.7152, 0.0722])
F32_EPS = float(np.finfo(np.float32).eps)
F32_MAX = float(np.finfo(np.float32).max)


def as_image(x, name: str) -> np.ndarray:
    """``x`` as a C-contiguous float32 (H, W, 3) array of finite values, else ValueError."""
    try:
        a = np.asarray(x)
    except Exception as e:  # pragma: no cover - exotic inputs
        raise ValueError(f"{name}: not an array ({e})") from None
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"{name}: expected a real numeric array, got dtype {a.dtype}")
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"{name}: expected shape (H, W, 3), got {a.shape}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"{name}: empty image, shape {a.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        a = np.ascontiguousarray(a, dtype=np.float32)
    check_finite(a, name)
    return a


def check_finite(a: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name}: {int(bad.sum())} non-finite value(s) (NaN/Inf, or beyond float32 range), "
            f"first at index {idx}"
        )


def check_non_negative(a: np.ndarray, name: str, why: str = "") -> None:
    neg = a < 0
    if neg.any():
        idx = tuple(int(i) for i in np.argwhere(neg)[0])
        raise ValueError(
            f"{name}: {int(neg.sum())} negative value(s) (min {float(a.min()):.6g}, first at index {idx})"
            + (f"; {why}" if why else "")
        )


def as_pair(img, ref) -> tuple[np.ndarray, np.ndarray]:
    """Validated (img, ref): same (H, W, 3) shape, finite, ref non-negative."""
    ref = as_image(ref, "reference")
    img = as_image(img, "image")
    if img.shape != ref.shape:
        raise ValueError(f"image shape {img.shape} does not match reference shape {ref.shape}")
    check_non_negative(ref, "reference", "radiance cannot be negative")
    return img, ref


def as_mask(mask, shape: tuple[int, int]) -> np.ndarray | None:
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.dtype != bool:
        raise ValueError(f"mask: expected a bool array, got dtype {m.dtype}")
    if m.shape != shape:
        raise ValueError(f"mask: shape {m.shape} does not match the image's (H, W) = {shape}")
    return m


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` of (..., 3) linear RGB, in float64."""
    return np.asarray(rgb, dtype=np.float64) @ REC709_Y


def masked_mean(pixel_map: np.ndarray, mask: np.ndarray | None) -> float | None:
    v = pixel_map if mask is None else pixel_map[mask]
    return float(np.mean(v, dtype=np.float64)) if v.size else None


def masked_percentile(pixel_map: np.ndarray, mask: np.ndarray | None, q: float) -> float | None:
    v = pixel_map if mask is None else pixel_map[mask]
    return float(np.percentile(v.astype(np.float64), q)) if v.size else None


def bright_level(image, foreground) -> float:
    """An image's level: the 99th percentile of its luminance over the lit pixels of ``foreground``
    ((H, W) bool), 1 when none is lit; the scale below which a pixel counts as dark."""
    y = luminance(image)[foreground]
    y = y[y > 0]
    return float(np.percentile(y, 99)) if y.size else 1.0
