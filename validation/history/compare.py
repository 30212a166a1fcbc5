"""Two runs compared, each measure with the statistics that fit it; a regression fails the compare.

measure, subject: test (regression when ...)

* verdict, a scene: its verdict, pass / diverges / untested / fail (it turns to fail).
* check, an agreement test: its verdict (one that must pass turns from pass to fail).
* image, a native render: the SHA-256 of its pixels, identical or changed (never by itself: the
  noise-free error judges what the change did).
* noise_free, a rung: the change of its noise-free error (validation.measure.metrics.noise_free)
  against the standard error of that change, a two-sided z-test, Sidak-corrected over the
  comparison's rungs at NOISE_FREE_SIGNIFICANCE (it grows significantly). Paired pixel by pixel
  where both runs' images are at hand (below); else from the recorded values, z = (D_new -
  D_base) / sqrt(se_base^2 + se_new^2), far less sensitive: each standard error holds the
  spread of the native image's own bias over the pixels, which both runs share.
* reference, a Mitsuba render: the per-pixel z-test of validation.measure.agreement, the new mean
  against the old with the standard error sqrt(s_base^2 + s_new^2) (it fails while the scene file
  is unchanged; with the scene file changed it is reported).
* timing, a pass of a native render: Mann-Whitney U of the warm frames' samples, two-sided,
  p < TIMING_SIGNIFICANCE, the ratio of the medians beyond ``factor`` (new / base > factor) and
  their difference beyond TIMING_RESOLUTION_S (0.1 ms); judged only where both sides' samples are
  steady enough to resolve the factor: their median absolute deviation within (factor - 1) / 2 of
  their median (5 % for 1.1), and where the machine itself ran at one speed in both runs: the
  samples of validation.machine.speed_probe taken beside the frames steady by the same rule and
  their medians within that fraction of each other, and where the render's other passes did not
  move together with it beyond the factor (_moved_together). A median that moved beyond the factor
  without Mann-Whitney U's say-so (a few frames hit by another process overlap the others: with
  10 samples a side one such frame is enough to keep p above 0.002, with 20 three are) is
  "untested", inconclusive, not "unchanged". Every untested timing says what would make it
  testable (``remedy``: --timing-runs, the same settings, or ``--remeasure``: validation.remeasure).
* mitsuba_seconds, a Mitsuba render: not tested, one sample a side (a cached reference's seconds
  are the original render's, not a new sample): reported only.

The paired test of the noise-free error. With c_p = d_p(new) - d_p(base), the change of the
pixel's term of the absolute noise-free error (mean_c (e^2 - s^2): unbiased, where the relative
version is biased by the noise of its divisor), and w_p = 1 / (V_p + NOISE_FLOOR (m_p^2 + eps)),
V_p = mean_c (s_base^2 + s_new^2) the two references' variance there, the statistic is

    z = sum_p w_p c_p / sqrt(sum_p w_p^2 c_p^2)          (positive: the error grew)

When the native image did not change and the two references are independent estimates of one
image (different seeds) or the same one, c_p is the difference of two exchangeable terms: its sign
is that of a fair coin, independently from pixel to pixel (validation.measure.metrics: the pixels
are independent), and w_p is symmetric in the two runs, so z is a sum of randomly signed terms over
its own root sum of squares, standard normal for many pixels (a sign-flip test; no variance model
needed; with references of different spp the terms keep mean zero and z stays close to normal).
The error both runs share, the native image's own bias where it did not change, cancels pixel by
pixel; the weights let the pixels where the references are noisy (silhouettes, penumbrae, where a
16-spp estimate swings by tens of percent) count less than the ones that resolve a small change.
"weighted_change" is sum w c / sum w. The classic rung is scaled on both sides to one common
target, the mean of the two truths: its own scale, fitted to one noisy truth, moves with that
truth's noise, which would change the scaled image by nothing but noise.

The noise-free error removes the references' Monte Carlo noise from the error, so runs with
references of different seeds or spp compare; the image digests say whether the native side
changed at all (identical images against identical references: no test needed). Timings
compare only between renders timed on one machine key (validation.machine.machine_key; each native
render records the key of the process that timed it, a cluster worker's in a distributed run, whose
scenes may come from several machines), the same image size and supersampling; Mann-Whitney U
with n samples a side cannot reach p < 0.002 below n = 7 (its smallest two-sided p is
2 / C(2n, n): 0.0022 for n = 6), so fewer samples leave a timing
"untested" with the reason. The warm frames of one run are taken back to back and share the
machine's state: on a busy machine another process's time slice lands in some of them (a 2 ms
frame then takes 10-100 ms) and shifts whole runs, which Mann-Whitney U, taking the frames as
independent, would call significant. The steadiness rule leaves such timings "untested" with
their spread instead of crying wolf. A run can also be steady and slow throughout (another
process held a core for all of it: measured here, one pass at 1.5 ms +-4 % in one run and 5.5 ms
+-4 % in the next, the code unchanged); the speed probe catches that, as it slows with the
machine and not with the renderer's code. On a quiet machine both rules let every measurable
pass through.

Verdicts: identical, unchanged (within noise), changed, worse, better, slower, faster, fails,
fixed, consistent, untested, not judged, added, removed.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import special, stats

from validation.history.record import Run, SceneRun, resolve_same_as
from validation.history.series import others_moved
from validation.history.settings import (
    FACTOR,
    NOISE_FREE_SIGNIFICANCE,
    TIMING_RESOLUTION_S,
    TIMING_SIGNIFICANCE,
)
from validation.measure.agreement import agreement, p_values, sidak
from validation.measure.metrics import REL_MSE_EPS, fit_scale, noise_free_maps
from validation.timings import median, relative_mad

__all__ = ["Finding", "Comparison", "compare", "min_p", "samples_needed", "FACTOR", "TIMING_SIGNIFICANCE",
           "NOISE_FREE_SIGNIFICANCE"]

@dataclass
class Finding:
    """One measure of one scene, judged."""
    scene: str
    measure: str
    subject: str
    verdict: str
    regression: bool = False
    base: object = None
    new: object = None
    statistic: dict = field(default_factory=dict)
    note: str = ""
    reason: str = ""                    # untested: why, in a few words (the note has the numbers)
    remedy: str = ""                    # untested: the flag or setting that would make it testable

    @property
    def name(self) -> str:
        return f"{self.scene}: {self.measure} {self.subject}".rstrip()

    def as_dict(self) -> dict:
        return dict(asdict(self), name=self.name)


@dataclass
class Comparison:
    base: Run
    new: Run
    findings: list[Finding]
    notes: list[str]
    settings: dict

    @property
    def regressions(self) -> list[Finding]:
        return [f for f in self.findings if f.regression]

    @property
    def exit_status(self) -> int:
        return 1 if self.regressions else 0

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for f in self.findings:
            out[f.verdict] = out.get(f.verdict, 0) + 1
        return out

    def untested(self) -> dict[str, int]:
        """{"measure: reason": count} of the measures left untested."""
        out: dict[str, int] = {}
        for f in self.findings:
            if f.verdict == "untested":
                key = f"{f.measure}: {f.reason or f.note}" + (f" (testable with {f.remedy})" if f.remedy else "")
                out[key] = out.get(key, 0) + 1
        return out


# --------------------------------------------------------------------------- small statistics

#: the variance added to every pixel's in the paired test's weights, relative to its squared
#: level: a pixel whose references are exact (s = 0: every sample alike) counts as one known to 1e-4
NOISE_FLOOR = 1e-8


def min_p(n_a: int, n_b: int) -> float:
    """The smallest two-sided p-value Mann-Whitney U can give with n_a and n_b samples: 2 / C(n_a + n_b, n_a)."""
    return min(1.0, 2.0 / math.comb(n_a + n_b, n_a)) if n_a and n_b else 1.0


def samples_needed(significance: float = TIMING_SIGNIFICANCE) -> int:
    """The fewest samples a side with which Mann-Whitney U can reach p < significance."""
    n = 1
    while min_p(n, n) >= significance:
        n += 1
    return n


def _steady(factor: float) -> float:
    """The largest relative spread of samples (MAD / median) with which a timing is judged."""
    return (factor - 1) / 2


# --------------------------------------------------------------------------- the measures

def _digest(scene: SceneRun, rid: str | None, kind: str = "image") -> str | None:
    r = resolve_same_as(scene.renders, rid)
    return None if r is None else (r.image if kind == "image" else r.stderr)


def _verdict(name, b: SceneRun, n: SceneRun) -> Finding:
    if b.verdict == n.verdict:
        return Finding(name, "verdict", "", "unchanged", base=b.verdict, new=n.verdict)
    if n.verdict == "fail":
        failed = [c.id for c in n.checks.values() if c.must_pass and c.verdict == "fail"]
        why = f"the tests that must pass and failed: {', '.join(failed)}" if failed else "its stability table failed"
        return Finding(name, "verdict", "", "fails", True, b.verdict, n.verdict, note=why)
    return Finding(name, "verdict", "", "fixed" if b.verdict == "fail" else "changed", base=b.verdict, new=n.verdict)


def _checks(name, b: SceneRun, n: SceneRun) -> list[Finding]:
    out = []
    for cid, c in n.checks.items():
        old = b.checks.get(cid)
        if old is None:
            continue
        stat = {"fraction_passed": c.agreement.get("fraction_passed"), "worst_z": c.agreement.get("worst_z")}
        if old.verdict == c.verdict:
            out.append(Finding(name, "check", cid, "unchanged", base=old.verdict, new=c.verdict, statistic=stat))
        elif c.verdict == "fail" and old.verdict == "pass":
            out.append(Finding(name, "check", cid, "fails", c.must_pass, old.verdict, c.verdict, stat,
                               "it must pass" if c.must_pass else "not required: reported"))
        else:
            out.append(Finding(name, "check", cid, "fixed" if c.verdict == "pass" else "changed", base=old.verdict,
                               new=c.verdict, statistic=stat))
    return out


def _images(name, b: SceneRun, n: SceneRun) -> list[Finding]:
    out = []
    for rid, r in n.renders.items():
        if r.side != "native" or r.same_as or rid not in b.renders:
            continue
        old, new = _digest(b, rid), _digest(n, rid)
        if old is None or new is None:
            continue
        out.append(Finding(name, "image", rid, "identical" if old == new else "changed", base=old[:12], new=new[:12]))
    return out


class _Images:
    """Both runs' images, each read once."""

    def __init__(self, base: Run, new: Run):
        self.runs = {"base": base, "new": new}
        self.memo: dict = {}

    def get(self, side: str, scene: SceneRun, rid: str | None, kind: str = "image") -> np.ndarray | None:
        key = (side, _digest(scene, rid, kind))
        if key[1] is None:
            return None
        if key not in self.memo:
            self.memo[key] = self.runs[side].image(key[1])
        return self.memo[key]


def _side(images: _Images, side: str, scene: SceneRun, g):
    """(x, m, s) of a rung on one side, as metrics.compare measured it: the rung's image, the
    truth's (or its base's) mean and the combined standard error; None when an image is missing."""
    x, m, s_ref = (images.get(side, scene, g.render), images.get(side, scene, g.reference),
                   images.get(side, scene, g.reference, "stderr"))
    if x is None or m is None or s_ref is None:
        return None
    s_own = images.get(side, scene, g.render, "stderr")
    s = s_ref if s_own is None else np.hypot(s_own.astype(np.float64), s_ref.astype(np.float64))
    return x, m, s


def _paired(images: _Images, b: SceneRun, n: SceneRun, old, g) -> tuple[float, float, int] | None:
    """(weighted mean change of d_p, z, pixels that moved) of a rung between the runs, pixel by pixel,
    or None when the images are not at hand or differ in size (the module docstring's paired test)."""
    sides = _side(images, "base", b, old), _side(images, "new", n, g)
    if None in sides or sides[0][0].shape != sides[1][0].shape:
        return None
    (x0, m0, s0), (x1, m1, s1) = sides
    if old.scale or g.scale:             # the classic model: both scaled to one common target
        target = 0.5 * (m0.astype(np.float64) + m1.astype(np.float64))
        everywhere = np.ones(target.shape[:2], bool)
        x0 = x0 * np.float32(fit_scale(x0, target, everywhere))
        x1 = x1 * np.float32(fit_scale(x1, target, everywhere))
    d0, d1 = noise_free_maps(x0, m0, s0)[0], noise_free_maps(x1, m1, s1)[0]
    var = np.mean(np.square(np.asarray(s0, np.float64)) + np.square(np.asarray(s1, np.float64)), axis=2)
    level = np.mean(0.5 * (np.square(m0.astype(np.float64)) + np.square(m1.astype(np.float64))), axis=2)
    w = 1.0 / (var + NOISE_FLOOR * (level + REL_MSE_EPS))
    change = d1 - d0
    moved = int(np.count_nonzero(change))
    wd = w * change
    norm = math.sqrt(float(np.sum(wd * wd)))
    if norm == 0:
        return 0.0, 0.0, moved
    return float(np.sum(wd) / np.sum(w)), float(np.sum(wd)) / norm, moved


def _noise_free(name, images: _Images, b: SceneRun, n: SceneRun) -> list[Finding]:
    """The rungs' noise-free errors and the test of their change (verdicts are set by
    _judge_noise_free, once the number of tests is known)."""
    out = []
    for gid, g in n.rungs.items():
        old = b.rungs.get(gid)
        if old is None or not g.noise_free or not old.noise_free:
            continue
        x0, s0 = old.noise_free.get("mse"), old.noise_free.get("mse_stderr")
        x1, s1 = g.noise_free.get("mse"), g.noise_free.get("mse_stderr")
        f = Finding(name, "noise_free", gid, "untested", base=x0, new=x1)
        out.append(f)
        if None in (x0, s0, x1, s1):
            f.note = f.reason = "no noise-free error (fewer than two pixels)"
            continue
        ref = g.reference
        same = (None not in (_digest(n, g.render), _digest(n, ref))
                and all(_digest(b, r, k) == _digest(n, r, k)
                        for r, k in ((g.render, "image"), (g.render, "stderr"), (ref, "image"), (ref, "stderr"))))
        paired = None if same else _paired(images, b, n, old, g)
        if paired is not None:
            d, z, moved = paired
            f.statistic = {"method": "paired", "weighted_change": d, "pixels_changed": moved}
        else:
            d, se = x1 - x0, math.hypot(s0, s1)
            z = 0.0 if d == 0 else (d / se if se > 0 else math.copysign(math.inf, d))
            f.statistic = {"method": "recorded", "difference": d, "stderr": se}
        f.statistic.update(z=z, p=float(p_values(z)), identical_images=same, against=ref,
                           base_relative=old.noise_free.get("rel_mse"), new_relative=g.noise_free.get("rel_mse"))
    return out


def _judge_noise_free(found: list[Finding], significance: float) -> dict:
    tested = [f for f in found if f.statistic]
    alpha = sidak(significance, len(tested))
    z_crit = float(-special.ndtri(alpha / 2)) if tested else None
    for f in tested:
        st = f.statistic
        if st["identical_images"]:
            f.verdict, f.note = "identical", "the same native image against the same reference"
        elif st["p"] < alpha:
            f.verdict = "worse" if st["z"] > 0 else "better"
            f.regression = st["z"] > 0
            f.note = f"z = {st['z']:.3g} beyond {z_crit:.3g}"
        else:
            f.verdict, f.note = "unchanged", f"within noise: |z| = {abs(st['z']):.3g} < {z_crit:.3g}"
    return {"tests": len(tested), "alpha": alpha, "z_critical": z_crit}


def _references(name, images: _Images, b: SceneRun, n: SceneRun) -> list[Finding]:
    out = []
    scene_changed = b.source_digest is not None and n.source_digest is not None and b.source_digest != n.source_digest
    for rid, r in n.renders.items():
        if r.side != "mitsuba" or r.same_as or rid not in b.renders:
            continue
        old = (_digest(b, rid), _digest(b, rid, "stderr"))
        cur = (_digest(n, rid), _digest(n, rid, "stderr"))
        f = Finding(name, "reference", rid, "untested", base=(old[0] or "")[:12], new=(cur[0] or "")[:12])
        if old == cur and None not in cur:
            f.verdict, f.note = "identical", "the same image (a cached reference, or the same seed)"
            out.append(f)
            continue
        imgs = [images.get("base", b, rid), images.get("base", b, rid, "stderr"), images.get("new", n, rid),
                images.get("new", n, rid, "stderr")]
        if any(a is None for a in imgs):
            f.note = f.reason = "an image is missing from the store"
        elif imgs[0].shape != imgs[2].shape:
            f.reason = "the image size changed"
            f.note = (f"the image size changed ({imgs[0].shape[1]}x{imgs[0].shape[0]} -> "
                      f"{imgs[2].shape[1]}x{imgs[2].shape[0]})")
        else:
            s = np.hypot(imgs[1].astype(np.float64), imgs[3].astype(np.float64))
            a = agreement(imgs[2], imgs[0], s)
            f.statistic = {"fraction_passed": a.fraction_passed, "pixels_tested": a.pixels_tested,
                           "pixels_failed": a.pixels_failed, "worst_z": a.worst_z, "z_critical": a.z_critical,
                           "required": a.required}
            if a.passed:
                f.verdict, f.note = "consistent", f"the same image within noise ({a.fraction_passed:.2%} of pixels)"
            else:
                f.verdict = "changed"
                f.regression = not scene_changed
                f.note = (f"{a.pixels_failed} of {a.pixels_tested} pixels beyond noise (worst z {a.worst_z:.3g}); "
                          + ("the scene file changed" if scene_changed else "the scene file is the same"))
        out.append(f)
    return out


def _timing(name, b: SceneRun, n: SceneRun, keys: tuple[str, str], factor: float,
            significance: float) -> list[Finding]:
    out = []
    for rid, r in n.renders.items():
        old = b.renders.get(rid)
        if r.side != "native" or r.same_as or old is None or not r.samples or not old.samples:
            continue
        why = ("different machine keys" if old.timed_on(keys[0]) != r.timed_on(keys[1]) else
               "different supersampling" if r.supersample != old.supersample else
               "different image size" if (b.width, b.height) != (n.width, n.height) else "")
        speed = _machine_speed(old.meta.get("speed_probe"), r.meta.get("speed_probe"), factor)
        ratios = _pass_ratios(old.samples, r.samples)
        for p in [k for k in r.samples if k in old.samples]:
            xs, ys = old.samples[p], r.samples[p]
            f = Finding(name, "timing", f"{rid} {p}", "untested", base=median(xs),
                        new=median(ys), statistic={"n_base": len(xs), "n_new": len(ys)})
            reach = min_p(len(xs), len(ys))
            if why:
                f.reason = why
                f.note = f"not comparable: {why}"
            elif speed:
                f.reason = "the machine ran at another speed (a busy machine)"
                f.note = speed
            elif together := _moved_together(p, ratios, factor):
                f.reason = "the render's other passes moved as much (a busy machine)"
                f.note = together
            elif reach >= significance:
                f.reason = f"too few samples (fewer than {samples_needed(significance)} a side)"
                f.note = (f"{len(xs)} and {len(ys)} samples: Mann-Whitney U cannot reach p < {significance:g} "
                          f"(its smallest p is {reach:.3g}; {samples_needed(significance)} a side are needed: "
                          f"--timing-runs)")
            elif f.base <= 0:
                f.note = f.reason = "the base median is 0"
            elif max(spread_base := relative_mad(xs), spread_new := relative_mad(ys)) > _steady(factor):
                f.statistic.update(spread_base=spread_base, spread_new=spread_new)
                f.reason = "unsteady samples (a busy machine)"
                f.note = (f"too unsteady to resolve x {factor:g}: the samples spread +-{100 * spread_base:.0f} % "
                          f"(base) and +-{100 * spread_new:.0f} % (new), more than +-{100 * _steady(factor):.0f} % "
                          f"(a busy machine)")
            else:
                p_value = float(stats.mannwhitneyu(ys, xs, alternative="two-sided").pvalue)
                ratio = f.new / f.base
                f.statistic.update(p=p_value, ratio=ratio)
                big = abs(f.new - f.base) > TIMING_RESOLUTION_S
                moved = big and not 1 / factor <= ratio <= factor
                f.note = f"median x {ratio:.3g}, p = {p_value:.2g}" + (
                    "" if big else f", a change below {1e3 * TIMING_RESOLUTION_S:g} ms")
                if moved and p_value < significance:
                    f.verdict, f.regression = ("slower", True) if ratio > factor else ("faster", False)
                elif moved:
                    f.reason = "inconclusive: the median moved, the samples overlap (a busy machine)"
                    f.note += ": the median moved beyond the factor, but outliers among the samples keep the test " \
                              "from saying so"
                else:
                    f.verdict = "unchanged"
            if f.verdict == "untested":
                f.remedy = remedy(f.reason)
            out.append(f)
    return out


#: what makes an untested timing testable, by the start of its reason
REMEASURE = "compare BASE NEW --remeasure: both builds timed side by side, frame by frame, on this machine"
_REMEDIES = (("different machine keys", REMEASURE), ("different supersampling", "the same --supersample in both runs"),
             ("different image size", "the same image size in both runs"), ("too few samples", "--timing-runs 10"),
             ("the machine ran at another speed", REMEASURE), ("the render's other passes", REMEASURE),
             ("unsteady samples", REMEASURE), ("inconclusive", f"--timing-runs 20, or {REMEASURE}"))


def remedy(reason: str) -> str:
    """The flag or setting that would make a timing untested for ``reason`` testable, or ""."""
    return next((fix for start, fix in _REMEDIES if reason.startswith(start)), "")


def _pass_ratios(base: dict, new: dict) -> dict[str, float]:
    """The ratio of medians, new / base, of every pass both renders timed (not their total)."""
    out = {}
    for p in base.keys() & new.keys() - {"total"}:
        b, n = median(base[p]), median(new[p])
        if b > 0 and n > 0:
            out[p] = n / b
    return out


def _moved_together(p: str, ratios: dict[str, float], factor: float) -> str:
    """Why pass ``p``'s change is the machine's, seen in the render's other passes
    (validation.history.series.others_moved), or "".

    The passes of one render are timed frame by frame in turn, so a machine that slowed for the
    render slows them all; a change of code changes the passes it touches. The median ratio of the
    other passes (of every pass, for the total) beyond the factor itself says that the render as a
    whole ran at another speed: measured on a shared machine, every pass of one render 1.13 to 1.9
    times slower, steady within 5 %, the code and the speed probe unchanged, and the same passes of
    the next render of that run at their usual speed. A change common to every pass (a Dr.Jit
    upgrade) is therefore untested here; the dashboard's series shows whether it persists."""
    control = others_moved(p, ratios, factor)
    if control is None:
        return ""
    which = "every pass" if p == "total" else "the other passes"
    return (f"{which} of the render moved too: their median ratio is x {control:.3g}, beyond x {factor:g} "
            f"(the machine ran at another speed, not one pass's code)")


def _machine_speed(base, new, factor: float) -> str:
    """Why the two runs' speed probes (validation.machine.speed_probe, beside every warm frame)
    say that the machine ran at another speed, or "" (also where a run has none): the probes'
    medians apart, or either side unsteady, by more than the steadiness limit."""
    if not base or not new:
        return ""
    limit = _steady(factor)
    ratio = median(new) / median(base)
    if max(relative_mad(base), relative_mad(new)) > limit or not 1 / (1 + limit) <= ratio <= 1 + limit:
        return (f"the machine's own speed differed: its speed probe took x {ratio:.3g} as long (spread "
                f"+-{100 * relative_mad(base):.0f} % and +-{100 * relative_mad(new):.0f} %; the limit is "
                f"+-{100 * limit:.0f} %)")
    return ""


def _mitsuba_seconds(name, b: SceneRun, n: SceneRun) -> list[Finding]:
    out = []
    for rid, r in n.renders.items():
        old = b.renders.get(rid)
        if r.side != "mitsuba" or r.same_as or old is None:
            continue
        f = Finding(name, "mitsuba_seconds", rid, "not judged", base=old.seconds, new=r.seconds)
        cached = [w for w, x in (("base", old), ("new", r)) if x.cached]
        if cached:
            f.note = f"cached on the {' and '.join(cached)} side: the original render's time, not a new sample"
        else:
            ratio = r.seconds / old.seconds if old.seconds else None
            f.statistic = {"ratio": ratio}
            f.note = "one sample a side: reported, not tested" + (f" (x {ratio:.3g})" if ratio else "")
        out.append(f)
    return out


def _notes(base: Run, new: Run) -> list[str]:
    notes = []
    timed = [sorted({r.timed_on(run.machine_key) for s in run.scenes.values() for r in s.renders.values()
                     if r.side == "native"} or {run.machine_key}) for run in (base, new)]
    if timed[0] != timed[1]:
        notes.append(f"different machine keys ({', '.join(timed[0])}; {', '.join(timed[1])}): timings are compared "
                     f"only between renders timed on one key")
    for key in ("spp", "supersample", "seed", "backend", "must_pass", "timing_runs"):
        if base.settings.get(key) != new.settings.get(key):
            notes.append(f"settings differ: {key} {base.settings.get(key)} -> {new.settings.get(key)}")
    for key in sorted(set(base.versions) | set(new.versions)):
        if base.versions.get(key) != new.versions.get(key):
            notes.append(f"versions differ: {key} {base.versions.get(key)} -> {new.versions.get(key)}")
    for run, side in ((base, "BASE"), (new, "NEW")):
        if run.dirty:
            notes.append(f"{side} ran with uncommitted changes (a dirty work tree)")
    return notes


def compare(base: Run, new: Run, factor: float = FACTOR, timing_significance: float = TIMING_SIGNIFICANCE,
            noise_free_significance: float = NOISE_FREE_SIGNIFICANCE) -> Comparison:
    """Every measure of every scene the two runs share, judged (module docstring)."""
    if not factor >= 1:
        raise ValueError(f"factor: expected a number >= 1, got {factor}")
    findings: list[Finding] = []
    noise: list[Finding] = []
    images = _Images(base, new)
    for name in sorted(set(base.scenes) | set(new.scenes)):
        b, n = base.scenes.get(name), new.scenes.get(name)
        if b is None or n is None:
            findings.append(Finding(name, "scene", "", "added" if b is None else "removed",
                                    note="only in NEW" if b is None else "only in BASE"))
            continue
        findings.append(_verdict(name, b, n))
        findings += _checks(name, b, n)
        findings += _images(name, b, n)
        nf = _noise_free(name, images, b, n)
        noise += nf
        findings += nf
        findings += _references(name, images, b, n)
        findings += _timing(name, b, n, (base.machine_key, new.machine_key), factor, timing_significance)
        findings += _mitsuba_seconds(name, b, n)
    judged = _judge_noise_free(noise, noise_free_significance)
    settings = {"factor": factor, "timing_significance": timing_significance,
                "timing_samples_needed": samples_needed(timing_significance),
                "noise_free_significance": noise_free_significance, "noise_free_tests": judged["tests"],
                "noise_free_alpha": judged["alpha"], "noise_free_z_critical": judged["z_critical"]}
    return Comparison(base, new, findings, _notes(base, new), settings)
