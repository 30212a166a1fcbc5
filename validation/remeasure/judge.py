"""The interleaved frames of two builds judged: every pass and the whole frame, on paired ratios B / A.

For a pass (or ``total``, the wall time of ``Renderer.render``, host work between kernels included:
a slowdown outside the timed passes counts too) of one scene, frame i of A and frame i of B were
rendered one right after the other (validation.remeasure.session), so the machine's state of that
moment hits both. Each side ran several processes (PROCESSES), and a process can stay slow for its
whole life whatever its code; so each side is represented by its fastest process for that pass
(the lowest median): a change of code slows every process of B, a slow process is left out. With
a_i and b_i the frames i of those two processes, the statistic is their log ratio

    r_i = log(b_i / a_i)        ratio = exp(median(r))

Test: Wilcoxon's signed-rank test of r against 0, two-sided (scipy.stats.wilcoxon, exact up to 50
pairs). Why Wilcoxon and not a bootstrap: under "the same code" the order of each pair is a fair coin
drawn by the session, so r_i and -r_i are equally likely, which is exactly the symmetry the signed-rank
test assumes, and nothing more; its p is exact at these sizes, where a bootstrap's tail at p = 0.002
rests on a few resamples of 30 values and understates it. It ranks the ratios, so a pair that another
process hit (one frame of ten times the others) weighs as one rank, not by its size. The ratio is
the median of the pairs' ratios, not the Hodges-Lehmann shift that goes with the test: on this busy
2-core machine a third of the frames or more are hit (a 1.6 ms pass taking 10-20 ms, on either side),
beyond the 29 % that Hodges-Lehmann withstands, within the median's 50 %.

Verdict, with ``factor`` (1.1) and ``significance`` (0.002): "slower" (a regression) where the ratio
is beyond ``factor``, p < significance and the medians differ by more than TIMING_RESOLUTION_S (0.1 ms);
"faster" the same below 1 / factor; "untested" where the ratio lies beyond the factor without the
test's say-so (inconclusive) or the pairs are too few (the smallest two-sided p of n pairs is
2 / 2^n: PAIRS_NEEDED = 10 reach 0.002); else "unchanged". The findings make a
validation.history.compare.Comparison, written by its reporters (--json, --markdown, --junit) and
with its exit status.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from validation.clock import utc_now
from validation.history.compare import Comparison, Finding
from validation.history.record import Run
from validation.history.settings import FACTOR, TIMING_RESOLUTION_S, TIMING_SIGNIFICANCE
from validation.remeasure.session import Measured, Side
from validation.timings import median

__all__ = ["judge", "paired", "pairs_needed", "fastest", "METHOD"]

METHOD = "remeasure"


def pairs_needed(significance: float = TIMING_SIGNIFICANCE) -> int:
    """The fewest pairs with which the two-sided signed-rank test can reach p < significance (2 / 2^n)."""
    n = 1
    while 2.0 ** (1 - n) >= significance:
        n += 1
    return n


def paired(a, b, factor: float = FACTOR, significance: float = TIMING_SIGNIFICANCE) -> dict:
    """The paired judgement of samples ``a`` and ``b`` (frame i with frame i; module docstring):
    {"verdict", "ratio", "p", "n", "base", "new", "reason", "note"}."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ok = np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
    a, b = a[ok], b[ok]
    out = {"n": int(a.size), "base": median(a) if a.size else None, "new": median(b) if b.size else None,
           "ratio": None, "p": None, "reason": "", "verdict": "untested"}
    need = pairs_needed(significance)
    if a.size < need:
        out["reason"] = f"too few frames (fewer than {need} pairs)"
        out["note"] = (f"{a.size} pairs: the signed-rank test cannot reach p < {significance:g} with fewer than "
                       f"{need} (--frames {max(need, 30)})")
        return out
    r = np.log(b / a)
    ratio = math.exp(float(np.median(r)))
    p = 1.0 if not np.any(r) else float(stats.wilcoxon(r, alternative="two-sided").pvalue)
    q25, q75 = (math.exp(x) for x in np.percentile(r, [25, 75]))
    out.update(ratio=ratio, p=p, ratio_q25=q25, ratio_q75=q75)
    big = abs(out["new"] - out["base"]) > TIMING_RESOLUTION_S
    moved = big and not 1 / factor <= ratio <= factor
    out["note"] = f"B / A x {ratio:.3g} (quartiles {q25:.3g}-{q75:.3g}), p = {p:.2g}, {a.size} pairs" + (
        "" if big else f", a change below {1e3 * TIMING_RESOLUTION_S:g} ms")
    if moved and p < significance:
        out["verdict"] = "slower" if ratio > factor else "faster"
    elif moved:
        out["reason"] = "inconclusive: the ratio moved beyond the factor, the test does not say so"
        out["note"] += f": beyond x {factor:g}, but not significant at {significance:g} (more --frames)"
    else:
        out["verdict"] = "unchanged"
    return out


def fastest(series: list[list[dict[str, float]]], p: str) -> list[float]:
    """Pass ``p``'s samples of the side's process with the lowest median of it (module docstring)."""
    timed = [[f[p] for f in frames if p in f] for frames in series]
    timed = [t for t in timed if t]
    return min(timed, key=median) if timed else []


def _findings(m: Measured, factor: float, significance: float) -> list[Finding]:
    out = []
    for scene in m.scenes:
        sa, sb = m.samples["A"].get(scene, []), m.samples["B"].get(scene, [])
        pa = {p for frames in sa for f in frames for p in f}
        pb = {p for frames in sb for f in frames for p in f}
        for p in [q for frames in sb[:1] for q in (frames[0] if frames else {}) if q in pa]:
            xs, ys = fastest(sa, p), fastest(sb, p)
            n = min(len(xs), len(ys))
            j = paired(xs[:n], ys[:n], factor, significance)
            f = Finding(scene, "timing", p, j["verdict"], j["verdict"] == "slower", j["base"], j["new"],
                        {k: j[k] for k in ("n", "ratio", "p", "ratio_q25", "ratio_q75") if k in j},
                        j["note"], j["reason"])
            out.append(f)
        for p in sorted(pa ^ pb):
            only = "A" if p in pa else "B"
            out.append(Finding(scene, "timing", p, "removed" if only == "A" else "added",
                               note=f"a pass only {only} times"))
    return out


def _run(side: Side, m: Measured) -> Run:
    from validation.machine import machine_key
    return Run(where=f"{side.label}: {side.ref}", id=None, created=utc_now(), commit=side.commit, branch=None,
               dirty=None, machine_key=machine_key(None, "llvm"), machine={}, versions={},
               settings={"frames": m.frames, "warmup": m.warmup}, command=[], report=None, exit_status=0,
               seconds=m.seconds, scenes={})


def judge(m: Measured, factor: float = FACTOR, significance: float = TIMING_SIGNIFICANCE) -> Comparison:
    """The comparison of the interleaved frames (module docstring)."""
    if not factor >= 1:
        raise ValueError(f"factor: expected a number >= 1, got {factor}")
    firsts = [x for v in m.first.values() for x in v]
    notes = [f"A and B interleaved on this machine: {m.frames} frames a side per scene after {m.warmup} warm-up "
             f"frames, {m.processes} process(es) a side (the fastest judged), {m.threads or 'all'} Dr.Jit "
             f"thread(s) each, the order drawn per pair (seed {m.seed}; A first in {firsts.count('A')} of "
             f"{len(firsts)}), {m.seconds:.0f} s"]
    for side in (m.a, m.b):
        notes.append(f"{side.label}: {side.ref}" + (f" at {side.commit[:12]}" if side.commit else "")
                     + f" ({side.build.how})")
    settings = {"method": METHOD, "factor": factor, "timing_significance": significance,
                "timing_samples_needed": pairs_needed(significance), "frames": m.frames, "warmup": m.warmup,
                "seed": m.seed, "threads": m.threads, "processes": m.processes,
                "test": "Wilcoxon signed-rank on log(B / A), two-sided; the median ratio"}
    return Comparison(_run(m.a, m), _run(m.b, m), _findings(m, factor, significance), notes, settings)
