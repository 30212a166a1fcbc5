"""References that stop when they are precise enough: ``[reference] spp = "auto"``.

The reference renders in batches, each with seeds of its own, until the agreement test, given the
reference's own standard errors, detects a 2 % change of kd with power 0.99 over the foreground
(validation/measure/power.py derives it from the test's statistics), or the cap ``max_spp`` is
reached:

    batch sizes   64, 64, 128, 256, ...     (the spp so far doubles: 64, 128, 256, ...; the last batch
                                             is cut so that the total is max_spp at most)
    stop when     P(F >= f0) >= 0.99        (validation.measure.power.power_of: F the pixels that fail
                                             under the change, f0 the fewest that fail the image)

64 samples first: with N >= 64 the agreement test may treat the estimated variance as exact
(validation/mitsuba/reference.py). The spp reached is always such a boundary (or max_spp).

Merging batches: Chan et al.'s parallel formula over per-pixel moments, in float64. A batch (a, b)
of n_a and n_b samples, means x_a, x_b and sums of squared deviations M_a, M_b, merges to

    n = n_a + n_b,   d = x_b - x_a,   x = x_a + d n_b / n,   M = M_a + M_b + d^2 n_a n_b / n
    s^2 = M / (n - 1)    (the sample variance of one camera sample),   stderr = sqrt(s^2 / n)

which keeps the variance accurate where the raw second moment M2 - M1^2 would cancel. Within one
pass of n samples the film gives m1 = mean(L) and m2 = mean(L^2): M = n max(m2 - m1^2, 0).

The foreground: the pixels whose every camera sample hits the same shape, found by one coverage pass
(``coverage`` integrator, 64 spp: per sample, 1 for a hit and the bits of the shape's index; a pixel
whose average hit is 1 and whose average bits are each 0 or 1 saw one shape only), less a ring of one
pixel (a pixel counts when it and its 8 neighbours saw one shape each: 64 samples can all miss the
sliver of background at the edge of a silhouette pixel). Silhouettes (the background or a second
object in the footprint) are left out, as the agreement test leaves them out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import drjit as dr
import mitsuba as mi
import numpy as np
from scipy import ndimage

from validation.measure import power

__all__ = ["Moments", "Precision", "batches", "foreground", "render", "FIRST_BATCH", "COVERAGE_SPP", "RULE"]

FIRST_BATCH = 64      # samples per pixel of the first batch (and the least an auto reference has)
COVERAGE_SPP = 64     # camera samples per pixel of the coverage pass
RULE = 1              # version of the rule (schedule, foreground, power): a change re-renders


def batches(max_spp: int) -> list[int]:
    """The batch sizes: FIRST_BATCH, then each as large as all before it, the total at most max_spp."""
    out, done = [], 0
    while done < max_spp:
        n = min(FIRST_BATCH if not out else done, max_spp - done)
        out.append(n)
        done += n
    return out


@dataclass
class Moments:
    """Per-pixel sample count n, mean and sum of squared deviations (float64 (H, W, 3))."""
    n: int
    mean: np.ndarray
    m2: np.ndarray

    @classmethod
    def of_pass(cls, n: int, m1: np.ndarray, m2: np.ndarray) -> "Moments":
        """The film's averages of one pass of n samples: m1 = mean(L), m2 = mean(L^2)."""
        m1 = np.asarray(m1, np.float64)
        return cls(int(n), m1, n * np.maximum(np.asarray(m2, np.float64) - m1 * m1, 0.0))

    def merge(self, other: "Moments") -> "Moments":
        """Chan's parallel formula (module docstring)."""
        n = self.n + other.n
        d = other.mean - self.mean
        return Moments(n, self.mean + d * (other.n / n), self.m2 + other.m2 + d * d * (self.n * other.n / n))

    @property
    def stderr(self) -> np.ndarray:
        """sqrt(s^2 / n), s^2 = M / (n - 1): the standard error of the pixel mean."""
        return np.sqrt(self.m2 / max(self.n - 1, 1) / self.n)


@dataclass(frozen=True)
class Precision:
    """How precise an auto reference got (validation.measure.power.summary of its last batch) and the
    power after each batch."""
    summary: dict                                 # target, reached (the power), level, at_level, ...
    spp: int
    max_spp: int
    steps: list = field(default_factory=list)     # [[spp, power], ...] after each batch

    @property
    def capped(self) -> bool:
        return self.summary["reached"] < self.summary["target"]

    @property
    def message(self) -> str:
        """"" when precise enough, else what the cap left (one line, for the page and the summary)."""
        if not self.capped:
            return ""
        return (f"reference stopped at its cap max_spp = {self.max_spp} before it was precise enough: the agreement "
                f"test detects a {100 * power.KD_CHANGE:g} % change of kd with power {self.summary['reached']:.3f} "
                f"< {self.summary['target']:g}")

    def as_dict(self) -> dict:
        return {"rule": "auto", **self.summary, "spp": int(self.spp), "max_spp": int(self.max_spp),
                "capped": bool(self.capped), "steps": [list(s) for s in self.steps], "message": self.message}


# --------------------------------------------------------------------------- the foreground

_coverage: dict[tuple[str, int], object] = {}


def _coverage_integrator(bits: int):
    """A ``coverage`` integrator of ``bits`` index bits for the current variant."""
    key = (mi.variant(), bits)
    if key in _coverage:
        return _coverage[key]

    class Coverage(mi.SamplingIntegrator):
        """Per camera sample: black radiance, AOV cov.hit (1 on a hit) and cov.bJJ (bit j of the shape's index)."""

        def sample(self, scene, sampler, ray, medium=None, active=True):
            si = scene.ray_intersect(mi.Ray3f(ray), active)
            index = dr.reinterpret_array(mi.UInt32, si.shape)
            aovs = [dr.select(si.is_valid(), 1.0, 0.0)] + [mi.Float((index >> j) & 1) for j in range(bits)]
            return mi.Spectrum(0.0), mi.Bool(active), aovs

        def aov_names(self):
            return ["cov.hit"] + [f"cov.b{j:02d}" for j in range(bits)]

    integrator = Coverage(mi.Properties())
    _coverage[key] = integrator
    return integrator


def foreground(mscene, seed: int) -> np.ndarray:
    """(H, W) bool: the pixels whose every coverage sample, and every one of their 8 neighbours', hit one
    and the same shape (module docstring)."""
    ids = dr.reinterpret_array(mi.UInt32, mscene.shapes_dr()).numpy() if mscene.shapes() else np.zeros(1)
    bits = max(1, int(math.ceil(math.log2(int(np.max(ids)) + 1))))
    mi.render(mscene, integrator=_coverage_integrator(bits), spp=COVERAGE_SPP, seed=seed)
    dr.sync_thread()
    bitmap = mscene.sensors()[0].film().bitmap()      # R, G, B, the AOVs (by name: not split(), whose
    struct = bitmap.struct_()                         # grouping of a two-channel layer differs)
    channels = {struct[i].name: i for i in range(bitmap.channel_count())}
    a = np.asarray(bitmap, dtype=np.float32)
    fg = a[..., channels["cov.hit"]] == 1.0
    for j in range(bits):
        b = a[..., channels[f"cov.b{j:02d}"]]
        fg &= (b == 0.0) | (b == 1.0)
    return ndimage.binary_erosion(fg, np.ones((3, 3), bool), border_value=0)


# --------------------------------------------------------------------------- the batches

def render(batch: Callable[[int, int], Moments], fg: np.ndarray, max_spp: int, progress) -> tuple[Moments, Precision]:
    """The merged moments and the precision of batches ``batch(n, index)`` (n spp, seeds of their own)
    until the test's power over the foreground ``fg`` reaches power.POWER or ``max_spp`` is reached;
    ``progress`` a validation.progress.Bar (advanced to the spp done, then to its total)."""
    total: Moments | None = None
    steps = []
    for i, n in enumerate(batches(max_spp)):
        part = batch(n, i)
        total = part if total is None else total.merge(part)
        reached = power.power_of(total.mean, total.stderr, fg) if total.n >= 2 else 0.0
        steps.append([total.n, reached])
        progress.advance(total.n)
        if reached >= power.POWER:
            break
    progress.advance(progress.total)
    return total, Precision(power.summary(total.mean, total.stderr, fg), total.n, int(max_spp), steps)
