"""Change points: the commits where a measure's series steps, and by how much.

A series is one measure of one scene on one machine over commits, ordered by the first-parent line:
values y_i with standard errors s_i (the noise-free error's standard error, or a timing median's).
It is modelled as piecewise constant plus noise, and the steps are found by PELT (Killick et al.
2012; :func:`pelt` computes what ``ruptures.Pelt`` does, each step's candidates at once) minimizing

    sum over segments S of  sum_{i in S} w_i (y_i - ybar_S)^2  +  beta * (number of steps),

    w_i = 1 / (s_i^2 + tau^2),   ybar_S = sum w_i y_i / sum w_i   (the weighted mean of S)

with tau^2 the part of the noise the standard errors do not carry (machine noise between runs, a
reference re-rendered with another seed): tau is estimated robustly from the successive
differences, sigma_d = 1.4826 MAD(y_{i+1} - y_i) / sqrt(2) (a step moves one difference, not the
median), tau^2 = max(0, sigma_d^2 - median(s^2)). The penalty is BIC-like in these weighted
(unit-variance) units, beta = PENALTY_SIGMAS^2 + 2 log(n): a lone step is kept only when it spans
more than PENALTY_SIGMAS = 4 standard errors, and the 2 log(n) of the Bayesian information
criterion grows with the number of places a step could be (n points: n - 1 candidates).
Segments have at least MIN_SIZE points, so a step at the newest commit is only reported once a
second point confirms it. Without a step PELT prunes nothing and costs O(n^2): a series longer than
EXACT_MAX = 256 points (a history of more runs than that) is fitted by binary segmentation
(:func:`binary_segmentation`) under the same cost and penalty instead, O(n log n): each split the
best of its part, kept where it lowers the part's cost by more than beta.

An isolated point, one that stands apart from the points on both sides of it (more than
OUTLIER_SIGMAS = 4 of its standard errors from the median of itself and its two neighbours), has
its variance inflated by the square of how far beyond that it lies: a whole run slowed by another
process on a shared machine (measured here: one run of eight with every pass 40 % slower, the code
unchanged) is not fitted as a two-point segment, i.e. two steps. A real step moves every point
after it, so no point beside it is isolated.

A step can also be required to be large enough to matter: ``min_ratio`` (after / before beyond
it, either way) and ``min_delta`` (|after - before| beyond it). Timings take compare's rule, a
ratio beyond 1.1 (airspeed velocity's factor) and a change beyond 0.1 ms: on a shared machine a
timing series can step by a few percent, significantly, with the machine's load. A step that
falls short is removed and its two segments merged (the smallest in standard errors first), and
the rest are measured again.

A series that restarts (a run accepted as the new baseline: validation.history.accept) is cut
there: :func:`segment_steps` finds the steps of each part on its own, and never one across a cut.

Each step is reported with its index (the first point after it), the means before and after, and
how many standard errors it spans: (after - before) / sqrt(1 / W_before + 1 / W_after), W the
segments' summed weights. ``direction`` is "worse" when the measure went up (errors and times) and
"better" when it went down, unless the measure is one where up is better (agreement fractions).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruptures

from validation.timings import scaled_mad

__all__ = ["Step", "find_steps", "pelt", "binary_segmentation", "EXACT_MAX", "segment_steps", "noise_scale",
           "penalty", "PENALTY_SIGMAS", "MIN_SIZE",
           "METHOD", "isolated", "OUTLIER_SIGMAS"]

PENALTY_SIGMAS = 4.0
MIN_SIZE = 2
#: the longest series fitted by PELT, exactly (O(n^2) without steps); longer ones by binary segmentation
EXACT_MAX = 256
OUTLIER_SIGMAS = 4.0

#: the method in words, for the pages that show its results
METHOD = (f"PELT (binary segmentation beyond {EXACT_MAX} points), weighted L2 cost: sum w_i (y_i - mean_w)^2 "
          f"per segment, w_i = 1 / (s_i^2 + tau^2), "
          f"tau the noise between runs that the standard errors s_i do not carry (1.4826 MAD of successive "
          f"differences / sqrt 2), a point isolated from both neighbours by more than {OUTLIER_SIGMAS:g} "
          f"standard errors down-weighted; penalty beta = {PENALTY_SIGMAS:g}^2 + 2 ln n per step (a lone step must "
          f"span {PENALTY_SIGMAS:g} standard errors); segments of {MIN_SIZE} points at least")


@dataclass(frozen=True)
class Step:
    index: int              # the first point after the step
    before: float           # weighted mean of the segment before
    after: float            # ... and after
    sigmas: float           # (after - before) / its standard error
    direction: str          # "worse" | "better"


class _WeightedL2(ruptures.base.BaseCost):
    """sum w_i (y_i - ybar_w)^2 over a segment, from prefix sums (O(1) per segment)."""

    model = "weighted_l2"
    min_size = MIN_SIZE

    def __init__(self, weights):
        self.w = np.asarray(weights, dtype=np.float64)

    def fit(self, signal):
        y = np.asarray(signal, dtype=np.float64).reshape(-1)
        self.signal = y.reshape(-1, 1)
        self.W = np.concatenate([[0.0], np.cumsum(self.w)])
        self.S = np.concatenate([[0.0], np.cumsum(self.w * y)])
        self.Q = np.concatenate([[0.0], np.cumsum(self.w * y * y)])
        return self

    def error(self, start, end):
        W, S, Q = self.W[end] - self.W[start], self.S[end] - self.S[start], self.Q[end] - self.Q[start]
        return max(Q - S * S / W, 0.0) if W > 0 else 0.0


def _prefix(y, w):
    return (np.concatenate([[0.0], np.cumsum(w)]), np.concatenate([[0.0], np.cumsum(w * y)]),
            np.concatenate([[0.0], np.cumsum(w * y * y)]))


def _errors(W, S, Q, start, end):
    """_WeightedL2.error of the segments [start, end) (arrays), elementwise: the same operations
    in the same order, so the same float64 values."""
    w, s, q = W[end] - W[start], S[end] - S[start], Q[end] - Q[start]
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.maximum(q - s * s / w, 0.0)
    return np.where(w > 0, e, 0.0)


def pelt(y, w, pen: float) -> list[int]:
    """The change points (first index after each step) of the optimal segmentation under the
    weighted L2 cost and penalty ``pen`` per segment, segments of MIN_SIZE points at least: PELT
    (Killick et al. 2012) as ``ruptures.Pelt(custom_cost=_WeightedL2(w), min_size=MIN_SIZE, jump=1)``
    computes it (the same candidates in the same order, the same sums, the same pruning rule: the
    same change points, bit for bit), each step's candidates evaluated at once with numpy instead
    of a dict per candidate. Without a step the pruning keeps every candidate: O(n^2), hence
    EXACT_MAX."""
    y, w = np.asarray(y, np.float64), np.asarray(w, np.float64)
    n = y.size
    W, S, Q = _prefix(y, w)
    F = np.zeros(n + 1)
    last = np.zeros(n + 1, dtype=np.int64)
    cands = np.zeros(0, dtype=np.int64)
    for b in range(MIN_SIZE, n + 1):
        t_new = b - MIN_SIZE
        if t_new == 0 or t_new >= MIN_SIZE:          # ruptures keeps no partition ending before MIN_SIZE
            cands = np.append(cands, t_new)
        total = F[cands] + (_errors(W, S, Q, cands, b) + pen)
        k = int(np.argmin(total))                    # the first minimum, as min() takes it
        F[b], last[b] = total[k], cands[k]
        cands = cands[total <= F[b] + pen]
    bkps, b = [], n
    while b > 0:
        b = int(last[b])
        if b > 0:
            bkps.append(b)
    return sorted(bkps)


def binary_segmentation(y, w, pen: float) -> list[int]:
    """The change points of binary segmentation under the same cost and penalty: the split of a
    part that lowers its cost most, kept where it lowers it by more than ``pen``, then each half
    again (Scott and Knott 1974); O(n log n), for series longer than EXACT_MAX. Each split is the
    optimum of one step, so a lone step is found where PELT finds it; two steps close together can
    be missed where neither alone lowers the cost of the whole part by ``pen``."""
    y, w = np.asarray(y, np.float64), np.asarray(w, np.float64)
    W, S, Q = _prefix(y, w)
    out, todo = [], [(0, y.size)]
    while todo:
        a, c = todo.pop()
        if c - a < 2 * MIN_SIZE:
            continue
        b = np.arange(a + MIN_SIZE, c - MIN_SIZE + 1)
        whole = _errors(W, S, Q, np.array([a]), c)[0]
        gain = whole - _errors(W, S, Q, np.full(b.size, a), b) - _errors(W, S, Q, b, c)
        k = int(np.argmax(gain))
        if gain[k] > pen:
            out.append(int(b[k]))
            todo += [(a, int(b[k])), (int(b[k]), c)]
    return sorted(out)


def noise_scale(y, s) -> float:
    """tau: the noise between runs that the standard errors s do not carry (module docstring)."""
    y, s = np.asarray(y, np.float64), np.asarray(s, np.float64)
    if y.size < 3:
        return 0.0
    d = np.diff(y)
    sigma_d = scaled_mad(d) / math.sqrt(2.0)
    return math.sqrt(max(0.0, sigma_d ** 2 - float(np.median(s * s))))


def isolated(y, var, k: float = OUTLIER_SIGMAS) -> np.ndarray:
    """The factor each point's variance is inflated by: 1, or (r / (k sigma))^2 for a point far from
    both its neighbours, r = y_i - median(y_{i-1}, y_i, y_{i+1}) beyond k sigma = k sqrt(var_i)
    (module docstring: one run apart from the runs on both sides of it is no step)."""
    y = np.asarray(y, np.float64)
    out = np.ones(y.size)
    if y.size < 3:
        return out
    mid = np.median(np.stack([y[:-2], y[1:-1], y[2:]]), axis=0)
    r = np.abs(y[1:-1] - mid)
    limit = k * np.sqrt(np.asarray(var, np.float64)[1:-1])
    out[1:-1] = np.where(r > limit, (r / np.maximum(limit, 1e-300)) ** 2, 1.0)
    return out


def penalty(n: int, sigmas: float = PENALTY_SIGMAS) -> float:
    """beta = sigmas^2 + 2 log(n) (module docstring)."""
    return sigmas * sigmas + 2.0 * math.log(max(n, 1))


def _describe(y, w, bkps, up_is_worse: bool) -> list[Step]:
    steps, edges = [], [0, *bkps, y.size]
    for a, b, c in zip(edges, edges[1:], edges[2:], strict=False):
        wa, wb = w[a:b].sum(), w[b:c].sum()
        before, after = float(np.dot(w[a:b], y[a:b]) / wa), float(np.dot(w[b:c], y[b:c]) / wb)
        sigmas = (after - before) / math.sqrt(1.0 / wa + 1.0 / wb)
        worse = (after > before) == up_is_worse
        steps.append(Step(b, before, after, float(sigmas), "worse" if worse else "better"))
    return steps


def _matters(st: Step, min_ratio: float, min_delta: float) -> bool:
    if abs(st.after - st.before) <= min_delta:
        return False
    if min_ratio > 1:
        if st.before <= 0 or st.after <= 0:
            return True
        return abs(math.log(st.after / st.before)) > math.log(min_ratio)
    return True


def find_steps(y, s, *, up_is_worse: bool = True, sigmas: float = PENALTY_SIGMAS, min_ratio: float = 1.0,
               min_delta: float = 0.0) -> list[Step]:
    """The steps of a series y with standard errors s (module docstring), oldest point first."""
    y = np.asarray(y, np.float64)
    s = np.asarray(s, np.float64)
    if y.shape != s.shape or y.ndim != 1:
        raise ValueError(f"find_steps: y and s must be 1-D of one length, got {y.shape} and {s.shape}")
    ok = np.isfinite(y) & np.isfinite(s) & (s >= 0)
    if not ok.all():
        raise ValueError("find_steps: y and s must be finite, s >= 0")
    n = y.size
    if n < 2 * MIN_SIZE:
        return []
    tau = noise_scale(y, s)
    var = s * s + tau * tau
    floor = max(float(np.median(var)), 1e-300) * 1e-6          # a point with s = 0 does not get infinite weight
    var = np.maximum(var, floor) * isolated(y, var)
    w = 1.0 / var
    fit = pelt if n <= EXACT_MAX else binary_segmentation
    bkps = fit(y, w, penalty(n, sigmas))
    while True:
        steps = _describe(y, w, bkps, up_is_worse)
        small = [i for i, st in enumerate(steps) if not _matters(st, min_ratio, min_delta)]
        if not small:
            return steps
        del bkps[min(small, key=lambda i: abs(steps[i].sigmas))]


def segment_steps(y, s, cuts=(), **kw) -> list[Step]:
    """:func:`find_steps` of each part of the series between the cuts (indices where a part
    starts), indices of the whole series; never a step at a cut."""
    y, s = np.asarray(y, np.float64), np.asarray(s, np.float64)
    edges = sorted({0, y.size, *(int(c) for c in cuts if 0 < c < y.size)})
    out = []
    for a, b in zip(edges, edges[1:], strict=False):
        out += [Step(st.index + a, st.before, st.after, st.sigmas, st.direction)
                for st in find_steps(y[a:b], s[a:b], **kw)]
    return out
