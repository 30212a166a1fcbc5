"""A history as series: one measure of one scene on one machine and branch, run after run.

    runs = read_history(history, repo)            # every run, ordered along the commit graph
    for s in measure_series(history, runs): ...   # Series(scene, measure, machine, branch, points)

Measures (a measure's name is its family, the rung or render, and for timings the pass):

* ``noise_free/RUNG``: the relative noise-free error of a native rung against the truth
  (validation.measure.metrics.noise_free: mean(e^2 - s^2) / mean(m^2 + eps), the squared bias
  without the references' noise) and its standard error; up is worse.
* ``agreement/RUNG``: the fraction of the pixels the truth lights (mean > 0 in a channel) where
  the rung's image agrees with the truth within its noise (validation.measure.agreement's per-pixel
  z-test, Sidak-corrected over those pixels; the classic rung scaled by its recorded exposure scale
  first), from the images of the history's store; its standard error is the binomial one with one
  pixel added to each side, sqrt((k + 1)(N - k + 1) / (N + 2)^3), never 0; down is worse.
* ``timing/RENDER/PASS``: the median of a native render's warm frames for one pass (vertex, setup,
  fragments, shade, resolve, total), its band the interquartile range of the samples and its
  standard error that of a median, 1.2533 sigma / sqrt(n), with sigma = 1.4826 MAD (the normal
  value of the median absolute deviation: on a shared machine a quarter of the frames or more can
  be 5 times slower, which would blow the IQR's estimate of sigma up, not the MAD's; both from
  validation.timings); up is worse.
  A timing taken while the machine itself ran at another speed (:func:`mark_busy`: the speed probe
  beside its frames unsteady, or off the series' typical speed, by more than compare's limit, 5 %
  for the factor 1.1), or one where the render's other passes moved with it
  (:func:`mark_moved_together`), is shown, marked busy, and left out of the change detection.

Order. A series follows its branch's first-parent line (validation.history.commits) in the code's
repository, oldest first, and runs of one commit follow their time. A run whose commit is not on the
line is placed at its fork point (the newest common ancestor with the line); a run whose commit git
does not know (a history written from another checkout) right after the runs recorded before it.
Without git the order is the runs' time.

A run recorded as failed (``phong-validate history``: the commit did not install, or its run
crashed) is a gap: a point without a value in every series of its machine and branch.
"""
from __future__ import annotations

import bisect
import math
from collections import defaultdict
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path

import numpy as np
import sqlalchemy as sa

from validation.history import commits, schema
from validation.history.record import resolve_same_as
from validation.measure.agreement import agreement
from validation.timings import median, median_and_stderr_rows, relative_mad

__all__ = ["RunInfo", "Point", "Series", "read_history", "measure_series", "family", "up_is_worse",
           "FAMILIES", "mark_busy", "mark_moved_together", "others_moved"]

FAMILIES = ("noise_free", "agreement", "timing")
SAME_AS = itemgetter("same_as")      # a render row's: the render whose image it is


def family(measure: str) -> str:
    return measure.split("/", 1)[0]


def up_is_worse(measure: str) -> bool:
    """Errors and times: up is worse; agreement fractions: down is."""
    return family(measure) != "agreement"


@dataclass
class RunInfo:
    """A run's row, with where it sits along its branch's line."""
    id: int
    created: str
    commit: str | None
    branch: str | None
    machine_key: str
    machine: dict
    exit_status: int
    failure: str | None
    subject: str = ""
    date: str = ""
    author: str = ""
    key: tuple = ()
    on_line: bool = False

    def as_dict(self) -> dict:
        return {"run": self.id, "created": self.created, "commit": self.commit, "branch": self.branch,
                "machine": self.machine_key, "exit_status": self.exit_status, "failure": self.failure,
                "subject": self.subject, "date": self.date, "author": self.author, "on_line": self.on_line}


@dataclass
class Point:
    run: int
    value: float | None                 # None: a gap (the run failed, or the measure is missing there)
    stderr: float | None = None
    lo: float | None = None             # timings: the interquartile band
    hi: float | None = None
    n: int | None = None                # samples (timings) or pixels (agreement)
    probe: float | None = None          # timings: the median of the speed probe beside the frames (seconds)
    probe_spread: float | None = None   # ... and its relative spread (median absolute deviation / median)
    busy: str | None = None             # why the machine's speed makes this timing unfit for change detection
    timed_on: str | None = None         # timings: the machine key of the process that timed the frames


@dataclass
class Series:
    scene: str
    measure: str
    machine: str
    branch: str | None
    points: list[Point] = field(default_factory=list)

    @property
    def key(self) -> tuple:
        return self.scene, self.measure, self.machine, self.branch or ""


# --------------------------------------------------------------------------- runs, in order

def _line_keys(runs: list[RunInfo], ref: str, repo: Path | None) -> None:
    """Set ``key`` and ``on_line`` of runs of one branch (module docstring: order)."""
    line = commits.first_parent_line(ref, repo) or []
    where = {c: i for i, c in enumerate(line)}
    tip = line[-1] if line else None
    forks: dict[str, float | None] = {}
    known = [r for r in runs if r.commit in where]
    for r in runs:
        if r.commit in where:
            r.key, r.on_line = (where[r.commit], 0, r.created, r.id), True
            continue
        if tip is not None and r.commit and r.commit not in forks:
            fp = commits.fork_point(tip, r.commit, repo)
            forks[r.commit] = where.get(fp) if fp else None
        pos = forks.get(r.commit) if r.commit else None
        if pos is None:      # unknown to git: after what was recorded before it
            before = [where[k.commit] for k in known if k.created <= r.created]
            pos = max(before) if before else -1
        r.key = (pos, 1, r.created, r.id)


def read_history(history, repo: Path | None = None, ref: str | None = None) -> list[RunInfo]:
    """Every run of the history, with its commit's subject and date where git knows it, in the
    order of the module docstring (per branch: its own first-parent line, else ``ref``'s, else HEAD's)."""
    with history.transaction() as conn:
        c = schema.runs.c
        rows = conn.execute(sa.select(c.id, c.created, c.commit_sha, c.branch, c.machine_key, c.machine,
                                      c.exit_status, c.failure).order_by(c.id)).all()
    runs = [RunInfo(id=int(r[0]), created=r[1], commit=r[2], branch=r[3], machine_key=r[4], machine=r[5] or {},
                    exit_status=r[6], failure=r[7]) for r in rows]
    info = commits.commit_info([r.commit for r in runs], repo)
    for r in runs:
        c = info.get(r.commit)
        if c is not None:
            r.subject, r.date, r.author = c.subject, c.date, c.author
    by_branch: dict[str | None, list[RunInfo]] = defaultdict(list)
    for r in runs:
        by_branch[r.branch].append(r)
    for branch, rs in by_branch.items():
        line_ref = next((x for x in (branch, ref, "HEAD") if x and commits.first_parent_line(x, repo)), None)
        if line_ref is None:
            for r in rs:
                r.key = (0, 1, r.created, r.id)
        else:
            _line_keys(rs, line_ref, repo)
    return sorted(runs, key=lambda r: ((r.branch or ""), r.key))


# --------------------------------------------------------------------------- the measures

def _binomial(k: int, n: int) -> float:
    return math.sqrt((k + 1) * (n - k + 1) / (n + 2) ** 3)


class _Agreement:
    """Agreement fractions from the image store, each (image, truth, stderr, scale) computed once."""

    def __init__(self, images):
        self.images = images
        self.memo: dict = {}

    def __call__(self, image: str, truth: str, stderr: str, scale: float | None) -> tuple[float, int, int] | None:
        key = (image, truth, stderr, scale)
        if key not in self.memo:
            self.memo[key] = self._compute(*key)
        return self.memo[key]

    def _compute(self, image, truth, stderr, scale):
        x, m, s = (self.images.get(d) for d in (image, truth, stderr))
        if x is None or m is None or s is None or x.shape != m.shape:
            return None
        if scale:
            x = x * np.float32(scale)
        lit = np.asarray(m).max(axis=2) > 0
        a = agreement(x, m, s, mask=lit)
        if a.pixels_tested == 0:
            return None
        return a.fraction_passed, a.pixels_tested - a.pixels_failed, a.pixels_tested


def _scene_rows(history):
    """{scene row id: (run id, name)}, {scene id: {render id: row}}, {scene id: [rung rows]}, and
    {render row id: {pass: (median, stderr, q25, q75, n)}} of its samples."""
    with history.transaction() as conn:
        c = schema.scenes.c
        scenes = {r.id: (r.run_id, r.name) for r in conn.execute(sa.select(c.id, c.run_id, c.name))}
        renders: dict[int, dict] = defaultdict(dict)
        c = schema.renders.c
        # of the JSON columns only the keys used, extracted by the database (json_extract, #>>): parsing
        # every render's meta and every rung's metrics in Python was most of the reading's time
        for r in conn.execute(sa.select(c.id, c.scene_id, c.render, c.side, c.same_as, c.image_digest,
                                        c.stderr_digest, c.meta["speed_probe"].label("speed_probe"),
                                        c.meta["machine_key"].as_string().label("machine_key"))).mappings():
            renders[r["scene_id"]][r["render"]] = dict(r)
        rungs: dict[int, list] = defaultdict(list)
        c = schema.rungs.c
        for r in conn.execute(sa.select(c.scene_id, c.rung, c.render, c.against, c.noise_free_rel_mse,
                                        c.noise_free_rel_mse_stderr, c.scale,
                                        c.metrics[("noise_free", "rel_mse_noise_stderr")].as_float()
                                        .label("noise_stderr"))).mappings():
            rungs[r["scene_id"]].append(dict(r))
        samples: dict[int, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        c = schema.timing_samples.c
        for r in conn.execute(sa.select(c.render_id, c["pass"], c.seconds).order_by(c.render_id, c.i)):
            samples[r[0]][r[1]].append(float(r[2]))
    return scenes, renders, rungs, _timing_stats(samples)


def _noise_stderr(g) -> float | None:
    """A rung's noise-free error's standard error: the reference's noise alone, given the image
    (validation.measure.metrics.noise_free), where the run recorded it; else the pixels' spread,
    which also holds the image's own bias from pixel to pixel (larger: runs before it was recorded)."""
    s = g["noise_stderr"]
    return s if s is not None else g["noise_free_rel_mse_stderr"]


def _points(history, agree: _Agreement) -> dict[int, dict[tuple[str, str], Point]]:
    """{run id: {(scene, measure): Point}} of every recorded measure."""
    scenes, renders, rungs, samples = _scene_rows(history)
    out: dict[int, dict] = defaultdict(dict)
    for sid, (run_id, name) in scenes.items():
        rs = renders.get(sid, {})
        truth = resolve_same_as(rs, "truth", SAME_AS)
        for g in rungs.get(sid, []):
            r = resolve_same_as(rs, g["render"], SAME_AS)
            if r is None or r["side"] != "native" or g["against"] != "truth":
                continue
            v, s = g["noise_free_rel_mse"], _noise_stderr(g)
            if v is not None and s is not None and math.isfinite(v) and math.isfinite(s):
                out[run_id][(name, f"noise_free/{g['rung']}")] = Point(run_id, float(v), float(s))
            if truth is not None and r["image_digest"] and truth["image_digest"] and truth["stderr_digest"]:
                a = agree(r["image_digest"], truth["image_digest"], truth["stderr_digest"], g["scale"])
                if a is not None:
                    frac, k, n = a
                    out[run_id][(name, f"agreement/{g['rung']}")] = Point(run_id, frac, _binomial(k, n), n=n)
        for rid, r in rs.items():
            if r["side"] != "native" or r["same_as"]:
                continue
            probe = [float(x) for x in r["speed_probe"] or [] if x and x > 0]
            timed_on = r["machine_key"]                           # a cluster worker's; None: the run's
            pm = median(probe) if probe else None
            ps = relative_mad(probe) if probe else None
            for p, stats in samples.get(r["id"], {}).items():
                med, se, q25, q75, n = stats
                out[run_id][(name, f"timing/{rid}/{p}")] = Point(run_id, med, se, q25, q75, n, pm, ps,
                                                                 timed_on=timed_on)
    return out


def _timing_stats(groups: dict[int, dict[str, list[float]]]) -> dict[int, dict[str, tuple]]:
    """{render: {pass: (median, stderr, q25, q75, n)}} of the samples, the groups of one size at a
    time (validation.timings.median_and_stderr_rows: the values median_and_stderr gives each)."""
    by_size: dict[int, list[tuple[int, str]]] = defaultdict(list)
    for rid, passes in groups.items():
        for p, xs in passes.items():
            if xs:
                by_size[len(xs)].append((rid, p))
    out: dict[int, dict[str, tuple]] = defaultdict(dict)
    for n, keys in by_size.items():
        med, se, q25, q75 = median_and_stderr_rows([groups[rid][p] for rid, p in keys])
        for k, (rid, p) in enumerate(keys):
            out[rid][p] = (float(med[k]), float(se[k]), float(q25[k]), float(q75[k]), n)
    return out


def measure_series(history, runs: list[RunInfo]) -> list[Series]:
    """Every (scene, measure, machine, branch) series of the history, its points in the runs'
    order; a failed run is a gap in each series of its machine and branch. A timing's machine is
    the key of the process that timed its frames (a cluster worker's, in a distributed run), so a
    series holds the timings of one kind of machine only."""
    points = _points(history, _Agreement(history.images))
    series: dict[tuple, Series] = {}
    for r in runs:
        for (scene, measure), p in points.get(r.id, {}).items():
            key = (scene, measure, p.timed_on or r.machine_key, r.branch or "")
            series.setdefault(key, Series(scene, measure, key[2], r.branch)).points.append(p)
    for s in series.values():
        have = {p.run for p in s.points}
        gaps = [Point(r.id, None) for r in runs if r.failure is not None and r.id not in have
                and r.machine_key == s.machine and (r.branch or "") == (s.branch or "")]
        if gaps:
            order = {r.id: i for i, r in enumerate(runs)}
            s.points = sorted(s.points + gaps, key=lambda p: order[p.run])
    return sorted(series.values(), key=lambda s: s.key)


def mark_busy(points: list[Point], limit: float) -> None:
    """Set ``busy`` on the timing points whose machine ran at another speed: the speed probe beside
    their frames (validation.machine.speed_probe) spread by more than ``limit`` (relative median
    absolute deviation), or its median more than ``limit`` from the median over the series' points.
    compare's rule for one pair of runs (validation.history.compare), over a whole series."""
    probes = [p.probe for p in points if p.value is not None and p.probe]
    if not probes:
        return
    typical = median(probes)
    for p in points:
        if p.value is None or not p.probe:
            continue
        ratio = p.probe / typical
        if (p.probe_spread or 0.0) > limit:
            p.busy = f"the speed probe spread +-{100 * p.probe_spread:.0f} % during its frames"
        elif not 1 / (1 + limit) <= ratio <= 1 + limit:
            p.busy = f"the speed probe took x {ratio:.2f} the series' typical time"


def mark_moved_together(series: list[Series], factor: float, window: int = 6) -> None:
    """Set ``busy`` on the timing points of a run where the render's *other* passes moved too:
    compare's rule (validation.history.compare._moved_together) over a series. A pass's value at
    a run counts as an excursion where it lies beyond the median of the ``window`` valued points
    before it and of the ``window`` after it, on the same side of both (``_excursions``): a lasting
    change of code is beyond one side only, and keeps its points (so does the newest run, which has
    no side after it). Where the median of the other passes' excursions (of every pass, for the
    total) lies beyond ``factor``, the render ran at another speed in that run: a stretch of up to
    four runs slowed throughout, every pass of them, the speed probe steady, is what this leaves out
    of the change detection."""
    renders: dict[tuple, dict[str, Series]] = defaultdict(dict)
    for s in series:
        if family(s.measure) == "timing":
            _, rid, p = s.measure.split("/", 2)
            renders[(s.scene, rid, s.machine, s.branch or "")][p] = s
    for passes in renders.values():
        first = _moved_runs(passes, window, factor, skip=set())
        # again, each run's neighbours without the runs that moved: a run beside a stretch of slowed
        # runs would take their speed into its medians and seem to move itself
        skip = {run for runs in first.values() for run in runs}
        for p, runs in _moved_runs(passes, window, factor, skip).items():
            which = "every pass" if p == "total" else "the other passes"
            for pt in passes[p].points:
                if pt.run in runs and pt.value is not None and not pt.busy:
                    pt.busy = f"{which} of the render took x {runs[pt.run]:.2f} the time of the runs around it"


def others_moved(p: str, ratios: dict[str, float], factor: float) -> float | None:
    """The median of a render's other passes' ``ratios`` (of every pass but the total, for the
    total), where it lies beyond ``factor`` either way; None within it, or with fewer than two:
    compare's rule for a pair of runs (validation.history.compare) and :func:`mark_moved_together`'s
    over a series."""
    others = [x for q, x in ratios.items() if q not in (p, "total")]
    if len(others) < 2:
        return None
    control = median(others)
    return None if 1 / factor <= control <= factor else control


def _moved_runs(passes: dict[str, Series], window: int, factor: float, skip: set) -> dict[str, dict[int, float]]:
    """{pass: {run: the median excursion of the render's other passes there}} beyond ``factor``."""
    moved = {p: _excursions(s.points, window, skip) for p, s in passes.items()}
    out: dict[str, dict[int, float]] = {}
    for p, s in passes.items():
        for pt in s.points:
            c = others_moved(p, {q: m.get(pt.run, 1.0) for q, m in moved.items()}, factor)
            if c is not None:
                out.setdefault(p, {})[pt.run] = c
    return out


def _excursions(points: list[Point], window: int, skip: set) -> dict[int, float]:
    """{run: value / the median on the nearer side} for the valued points beyond the medians of up
    to ``window`` valued points (not of the runs in ``skip``) on both sides, on the same side of
    both (two at least a side)."""
    valued = [p for p in points if p.value is not None and p.value > 0]
    kept = [i for i, q in enumerate(valued) if q.run not in skip]     # the neighbours a point may have
    out = {}
    for i, p in enumerate(valued):
        at = bisect.bisect_left(kept, i)                              # kept[:at] lie before i
        after_at = at + 1 if at < len(kept) and kept[at] == i else at
        before = [valued[j].value for j in kept[max(0, at - window):at]]
        after = [valued[j].value for j in kept[after_at:after_at + window]]
        if len(before) < 2 or len(after) < 2:
            continue
        rl, rr = p.value / median(before), p.value / median(after)
        if (rl > 1) == (rr > 1):
            out[p.run] = min(rl, rr) if rl > 1 else max(rl, rr)
    return out


def latest(points: list[Point]) -> Point | None:
    return next((p for p in reversed(points) if p.value is not None), None)
