"""Mitsuba's own check of a render against a shipped reference (``test_renders.py`` of Mitsuba 3):
a per-pixel, per-channel z-test against the reference's per-sample variance image.

With x the render's mean of N samples per pixel, r the reference and v its per-sample variance
(floored at VARIANCE_FLOOR, as Mitsuba does, so that a noiseless pixel cannot fail by rounding):

    z = |x - r| sqrt(N / max(v, 1e-4)),    p = 2 (1 - Phi(z))

A channel passes when p > alpha, alpha the Sidak-corrected significance for the P = W H pixels,
alpha = 1 - (1 - 0.01)^(1 / P); the render passes when at least PASS_FRACTION (99.75 %) of the
3 P pixel channels pass.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

__all__ = ["RenderTest", "render_test", "VARIANCE_FLOOR", "SIGNIFICANCE", "PASS_FRACTION"]

VARIANCE_FLOOR = 1e-4
SIGNIFICANCE = 0.01
PASS_FRACTION = 0.9975


@dataclass(frozen=True)
class RenderTest:
    fraction_passed: float      # of the pixel channels
    alpha: float                # the Sidak-corrected significance per pixel
    worst_z: float
    passed: bool

    def as_dict(self) -> dict:
        return {"fraction_passed": self.fraction_passed, "alpha": self.alpha, "worst_z": self.worst_z,
                "passed": self.passed, "required_fraction": PASS_FRACTION}


def render_test(mean: np.ndarray, spp: int, reference: np.ndarray, reference_variance: np.ndarray) -> RenderTest:
    """Mitsuba's z-test of a render ``mean`` (H, W, 3) of ``spp`` samples per pixel (module docstring)."""
    mean, reference = np.asarray(mean, np.float64), np.asarray(reference, np.float64)
    var = np.maximum(np.asarray(reference_variance, np.float64), VARIANCE_FLOOR)
    if not (mean.shape == reference.shape == var.shape and mean.ndim == 3):
        raise ValueError(f"shapes differ: render {mean.shape}, reference {reference.shape}, variance {var.shape}")
    z = np.abs(mean - reference) * np.sqrt(spp / var)
    z = np.where(np.isfinite(z), z, np.inf)
    p = 2.0 * norm.sf(z)
    pixels = mean.shape[0] * mean.shape[1]
    alpha = 1.0 - (1.0 - SIGNIFICANCE) ** (1.0 / pixels)
    fraction = float(np.count_nonzero(p > alpha) / p.size)
    return RenderTest(fraction, float(alpha), float(z.max()), fraction >= PASS_FRACTION)
