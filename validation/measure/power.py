"""The power of the agreement test against a 2 % change of kd, from a reference's own standard errors.

What it models: how likely the agreement test (validation/measure/agreement.py) is to fail a native
image whose kd is 2 % off, given the reference it is tested against. A reference that renders in
batches (``[reference] spp = "auto"``, validation/mitsuba/auto_spp.py) stops once that power is
0.99.

The derivation, from the test's own statistics. A pixel channel of radiance L that is kd-proportional
(diffuse light, and ka La with ka = kd) moves by delta = c L under a change c = 0.02 of kd. The test
scores it

    z = |x - m| / s,   s = sqrt(sigma_ref^2 + sigma_native^2 + (rtol m)^2)

(sigma_native the native side's own standard error, 0 for a deterministic native image:
validation.measure.metrics.combined_stderr; rtol the test's float32 tolerance) and fails the pixel
when any channel has z >= z_c = Phi^-1(1 - alpha / 2), alpha = 1 - (1 - 0.01)^(1 / 3n) (Sidak over
the 3 n channel tests of n tested pixels). Under the change x - m = delta + e, e ~ N(0, sigma_ref^2):

    q = Phi(delta / s - z_c) + Phi(-delta / s - z_c)        (a channel fails)
    p = 1 - prod over channels (1 - q)                      (the pixel fails)

and the image fails when more than 1 - required = 0.25 % of its pixels fail: F >= f0 = floor(0.0025 n)
+ 1, F the sum of the pixels' independent Bernoulli(p) (Poisson binomial, computed exactly). The
power is P(F >= f0); L is estimated by the reference mean m. A rule that asked every pixel for
power 0.99 on its own (s / L <= c / (z_c + 2.326), 0.27 % at 96 x 96 px) is out of reach: the
suite's references at 1024 spp leave 0.25 % of their foreground above 7-14 % (terminators, shadow
and highlight edges: a few samples carry the pixel), so it would stop every render at its cap.
:func:`level` is that per-pixel reading for a uniformly precise image: the relative standard error
at which, were every pixel there, the test would reach the power (0.96 % at 96 x 96 px).

    power_of(mean, stderr, foreground)    # P(the test detects the change), foreground (H, W) bool
    level(pixels)                         # the uniform per-pixel relative standard error for POWER
    relative_error(mean, stderr)          # (H, W, 3) s / m (inf where m = 0 < s, 0 where both are 0)
"""
from __future__ import annotations

import math

import numpy as np
from scipy import optimize, special

from validation.measure.agreement import REQUIRED, RTOL, SIGNIFICANCE, sidak

__all__ = ["KD_CHANGE", "POWER", "z_critical", "failures_needed", "power_of", "level", "relative_error", "summary"]

KD_CHANGE = 0.02      # the relative change of kd the test must catch
POWER = 0.99          # with this probability


def z_critical(pixels: int, significance: float = SIGNIFICANCE) -> float:
    """z_c of the agreement test over ``pixels`` tested pixels (three channels each)."""
    return float(-special.ndtri(sidak(significance, 3 * max(int(pixels), 1)) / 2))


def failures_needed(pixels: int, required: float = REQUIRED) -> int:
    """f0: the fewest failed pixels that fail the image (fraction passed below ``required``)."""
    return int(math.floor((1.0 - required) * max(int(pixels), 1) + 1e-9)) + 1


def _pixel_fail(delta_over_s: np.ndarray, z_c: float) -> np.ndarray:
    """(N,) p of pixels whose channels shift by ``delta_over_s`` (N, 3) standard errors (NaN: a channel
    with no spread and no shift, which z = 0 never fails)."""
    q = special.ndtr(delta_over_s - z_c) + special.ndtr(-delta_over_s - z_c)
    q = np.where(np.isnan(delta_over_s), 0.0, np.clip(q, 0.0, 1.0))
    return 1.0 - np.prod(1.0 - q, axis=-1)


def _at_least(p: np.ndarray, f0: int) -> float:
    """P(sum of independent Bernoulli(p) >= f0), exact (the distribution of F below f0)."""
    f0 -= int((p >= 1.0 - 1e-15).sum())          # certain failures: counted, not convolved
    p = p[(p > 1e-15) & (p < 1.0 - 1e-15)]
    if f0 <= 0:
        return 1.0
    if p.size < f0:
        return 0.0
    below = np.zeros(f0)
    below[0] = 1.0
    for pi in p:           # the count so far, truncated at f0 - 1: what is left is "at least f0"
        below[1:] = below[1:] * (1.0 - pi) + below[:-1] * pi
        below[0] *= 1.0 - pi
    return float(min(1.0, max(0.0, 1.0 - below.sum())))


def _shifts(mean, stderr, native_stderr=None, change: float = KD_CHANGE, rtol: float = RTOL) -> np.ndarray:
    """(..., 3) delta / s (module docstring); NaN where s = 0 (then m = 0 and so is delta)."""
    m = np.asarray(mean, np.float64)
    s2 = np.square(np.asarray(stderr, np.float64)) + np.square(rtol * m)
    if native_stderr is not None:
        s2 = s2 + np.square(np.asarray(native_stderr, np.float64))
    s = np.sqrt(s2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, change * np.abs(m) / np.where(s > 0, s, 1.0), np.nan)


def power_of(mean, stderr, foreground, native_stderr=None, change: float = KD_CHANGE) -> float:
    """The agreement test's power against a change ``change`` of kd, over ``foreground``'s pixels."""
    fg = np.asarray(foreground, bool)
    n = int(fg.sum())
    if n == 0:
        return 0.0
    shift = _shifts(mean, stderr, native_stderr, change)[fg]
    return _at_least(_pixel_fail(shift, z_critical(n)), failures_needed(n))


def level(pixels: int, change: float = KD_CHANGE, power: float = POWER) -> float:
    """The relative standard error s / L at which, with every one of ``pixels`` pixels there, the
    test detects the change with ``power``: c / k, k the shift that gives P(F >= f0) = power."""
    n, z_c, f0 = max(int(pixels), 1), z_critical(pixels), failures_needed(pixels)

    def gap(k):
        p = float(_pixel_fail(np.full((1, 3), k), z_c)[0])
        return float(special.bdtrc(f0 - 1, n, p)) - power if p > 0 else -power
    k = optimize.brentq(gap, 1e-6, z_c + 20.0, xtol=1e-9)
    return float(change / k)


def relative_error(mean, stderr) -> np.ndarray:
    """(..., 3) s / m: inf where m = 0 < s, 0 where both are 0."""
    m, s = np.abs(np.asarray(mean, np.float64)), np.asarray(stderr, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(m > 0, s / np.where(m > 0, m, 1.0), np.where(s > 0, np.inf, 0.0))


def summary(mean, stderr, foreground) -> dict:
    """The reference's precision over ``foreground``: the power reached against the target POWER, the
    uniform level and the share of the foreground at or below it, the median relative error."""
    fg = np.asarray(foreground, bool)
    n = int(fg.sum())
    rel = relative_error(mean, stderr)[fg].max(axis=-1) if n else np.zeros(0)
    lv = level(n) if n else None
    return {"target": POWER, "reached": power_of(mean, stderr, fg) if n else 0.0, "kd_change": KD_CHANGE,
            "pixels": n, "level": lv, "at_level": float(np.mean(rel <= lv)) if n else None,
            "median_relative_error": float(np.median(rel)) if n else None}
