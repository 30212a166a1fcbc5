"""The regression dashboard: a static site of every series of a history, its change points found
and explained.

    doc = build(history, repo)                 # what the pages show (SITE/dashboard.json)
    write_site(doc, history, "reports/dashboard")

``SITE/index.html`` opens on what changed: each series' last change point, the worse first, the
newest first among them (scene, measure, commit linked to the scene's page, the step before ->
after with its ratio and size in standard errors; for accuracy the rung's native image before and
after the step and the map of what changed, for a timing the medians before and after); then a
scene x measure-family grid of the latest state (worse / better / steady since the last accepted
baseline); then the full table,
paged (PAGE_ROWS rows a page) and filterable: one row per scene x measure x machine x branch with its
latest value, a sparkline and the last change point (when, which commit, how much, which way),
filters for regressions only, a machine, a branch and a family, and a name search.
``SITE/scenes/<scene>.html`` has the scene's charts (Plotly, ``SITE/plotly.min.js``, copied from
the ``plotly`` package: no network): the noise-free error and the agreement fraction of each
native rung, and per native render the median frame time of each pass with its interquartile
band, over the runs in the order of validation.history.series; each change point is marked with
its commit, size and standard errors, each accepted run with its note, each failed commit as a
gap; the A/B remeasurements the history keeps (validation.history.pairs), newest first, with
their slower and faster passes. Hovering a point shows its commit, message, date and value; clicking it shows that run's
native image beside the previous run's and the truth, with a map of what changed.

Change points (validation.history.changepoints) are found per series, cut at the accepted runs
(validation.history.accept); timings count a step only beyond compare's factor (x 1.1) and
0.1 ms, and leave out the points taken while the machine ran at another speed (the speed probe:
validation.history.series.mark_busy), which the chart shows hollow. Every change point is in
``dashboard.json``'s ``change_points`` as
``{scene, measure, machine, branch, commit, run, before, after, direction, sigmas, ...}``.

Images: PNG previews of the history's EXRs (validation.report.figures), one exposure per scene
(EV = log2(1 / Y99) of its newest truth), for the newest IMAGES runs of each machine and branch
(the default 100): older points say that no preview was kept. The map of what changed is the
luminance of the run's image minus the previous run's, in units of the preview's white (2^-EV),
blue darker, red brighter, over a symmetric range rounded up to 1, 2 or 5 x 10^n.
"""
from __future__ import annotations

import shutil
from collections import OrderedDict, defaultdict
from pathlib import Path

import numpy as np
from markupsafe import Markup

from validation.clock import utc_now
from validation.history.accept import accepted, covers
from validation.history.changepoints import METHOD, MIN_SIZE, PENALTY_SIGMAS, segment_steps
from validation.history.decimation import CHART_POINTS, decimate, min_max
from validation.history.pairs import read_pairs
from validation.history.record import load_run, resolve_same_as
from validation.history.series import (
    FAMILIES,
    Series,
    family,
    mark_busy,
    mark_moved_together,
    measure_series,
    read_history,
    up_is_worse,
)
from validation.history.settings import FACTOR, TIMING_RESOLUTION_S
from validation.measure.images import luminance
from validation.names import folder_name
from validation.report import figures
from validation.report.pages import environment
from validation.store import Staging, finite, write_json, write_text

__all__ = ["build", "write_site", "plotly_js", "latest_changes", "grid", "change_images", "SCHEMA", "IMAGES",
           "PAGE_ROWS"]

#: rows of the front page's full table shown a page
PAGE_ROWS = 100

SCHEMA = "phong-validation/dashboard"
IMAGES = 100
TEMPLATES = Path(__file__).parent / "templates"

UNITS = {"noise_free": "relative noise-free error", "agreement": "fraction of pixels within noise",
         "timing": "seconds"}


def plotly_js() -> Path:
    """plotly.min.js of the installed ``plotly`` package (CliError-free: ImportError when missing)."""
    import plotly
    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the plotly package holds no plotly.min.js")
    return path


def _thresholds(measure: str) -> dict:
    return {"min_ratio": FACTOR, "min_delta": TIMING_RESOLUTION_S} if family(measure) == "timing" else {}


def _cut(valued, a, runs) -> int | None:
    """The index in ``valued`` where an acceptance cuts the series: its commit's first point, else
    (same branch) the first point after the accepted run."""
    for i, p in enumerate(valued):
        if a.commit and runs[p.run].commit == a.commit:
            return i
    acc = runs.get(a.run)
    if acc is None:
        return None
    for i, p in enumerate(valued):
        r = runs[p.run]
        if (r.branch or "") == (acc.branch or "") and r.key > acc.key:
            return i
    return None


def _since(points, prev, first):
    """The first point after the fitted point before a step: the step lies between it and the first
    fitted point after the step (they differ where a timing left out as busy, or a failed commit's
    gap, stands between the two fitted points)."""
    return points[points.index(prev) + 1] if points.index(prev) + 1 < points.index(first) else first


def _series_doc(s: Series, runs: dict, acceptances) -> tuple[dict, list[dict]]:
    if family(s.measure) == "timing":
        mark_busy(s.points, (FACTOR - 1) / 2)
    valued = [p for p in s.points if p.value is not None and p.busy is None]
    cuts = []
    for a in acceptances:
        if a.scene == s.scene and covers(a.measure, s.measure):
            i = _cut(valued, a, runs)
            if i is not None:
                cuts.append({"index": i, "run": valued[i].run, "note": a.note, "who": a.who, "created": a.created,
                             "accepted_run": a.run, "measure": a.measure})
    y = np.array([p.value for p in valued], np.float64)
    se = np.array([p.stderr or 0.0 for p in valued], np.float64)
    steps = segment_steps(y, se, [c["index"] for c in cuts], up_is_worse=up_is_worse(s.measure),
                          **_thresholds(s.measure)) if valued else []
    changes = []
    for st in steps:
        p, prev = valued[st.index], valued[st.index - 1]
        since = _since(s.points, prev, p)
        r = runs[p.run]
        changes.append({"scene": s.scene, "measure": s.measure, "machine": s.machine, "branch": s.branch,
                        "commit": r.commit, "run": p.run, "before": st.before, "after": st.after,
                        "direction": st.direction, "sigmas": st.sigmas,
                        "ratio": st.after / st.before if st.before else None, "previous_run": prev.run,
                        "previous_commit": runs[prev.run].commit, "since_run": since.run,
                        "since_commit": runs[since.run].commit, "subject": r.subject, "date": r.date or r.created})
    last = valued[-1] if valued else None
    doc = {"scene": s.scene, "measure": s.measure, "family": family(s.measure), "machine": s.machine,
           "branch": s.branch, "up_is_worse": up_is_worse(s.measure), "unit": UNITS[family(s.measure)],
           "points": [{"run": p.run, "value": p.value, "stderr": p.stderr, "lo": p.lo, "hi": p.hi, "n": p.n,
                       "busy": p.busy} for p in s.points],
           "latest": None if last is None else {"run": last.run, "value": last.value, "stderr": last.stderr,
                                                 "commit": runs[last.run].commit},
           "change_points": changes, "last_change": changes[-1] if changes else None, "cuts": cuts}
    return doc, changes


def build(history, repo: Path | None = None, ref: str | None = None) -> dict:
    """Everything the pages show (module docstring), as one JSON-able document."""
    runs = read_history(history, repo, ref)
    by_id = {r.id: r for r in runs}
    acceptances = accepted(history)
    series, changes = [], []
    every = measure_series(history, runs)
    mark_moved_together(every, FACTOR)
    for s in every:
        d, c = _series_doc(s, by_id, acceptances)
        series.append(d)
        changes += c
    groups: dict[str, list[int]] = defaultdict(list)     # "machine|branch": run ids in order
    for r in runs:
        groups[f"{r.machine_key}|{r.branch or ''}"].append(r.id)
    machines = {}
    for r in runs:
        machines.setdefault(r.machine_key, {k: r.machine.get(k) for k in ("processor", "cpu_count",
                                                                           "drjit_threads", "platform")})
    for s in series:                      # timings of a distributed run: the keys of the workers that timed them
        machines.setdefault(s["machine"], {"processor": "a cluster worker", "cpu_count": None,
                                           "drjit_threads": None, "platform": None})
    return finite({
        "schema": SCHEMA, "schema_version": 1,
        "created": utc_now(),
        "history": history.where,
        "method": {"text": METHOD, "penalty_sigmas": PENALTY_SIGMAS, "penalty": "sigmas^2 + 2 ln n",
                   "min_size": MIN_SIZE, "timing_factor": FACTOR, "timing_resolution_s": TIMING_RESOLUTION_S},
        "runs": {str(r.id): r.as_dict() for r in runs},
        "groups": groups, "machines": machines,
        "branches": sorted({r.branch or "" for r in runs}),
        "scenes": [{"name": n, "page": f"scenes/{folder_name(n)}.html"} for n in sorted({s["scene"] for s in series})],
        "families": list(FAMILIES),
        "series": series, "change_points": changes,
        "accepted": [a.as_dict() for a in acceptances],
        "failed": [r.as_dict() for r in runs if r.failure is not None],
        "pairs": read_pairs(history),
        "latest_changes": latest_changes(series), "grid": grid(series),
    })


def latest_changes(series: list[dict]) -> list[dict]:
    """Each series' last change point, the worse ones first, the newest first among them: what
    the front page opens on."""
    last = [s["last_change"] for s in series if s["last_change"]]
    return sorted(last, key=lambda c: (c["direction"] != "worse", -c["run"], c["scene"], c["measure"]))


def grid(series: list[dict]) -> list[dict]:
    """Per scene, the state of each measure family since its last accepted baseline (the series
    restart there): "worse" where a series' last change point is worse, else "better" where one is
    better, else "steady"; "" where the scene has no series of the family."""
    cells: dict[str, dict[str, set]] = defaultdict(lambda: defaultdict(set))
    for s in series:
        c = s["last_change"]
        cells[s["scene"]][s["family"]].add(c["direction"] if c else "steady")
    out = []
    for scene in sorted(cells):
        row = {}
        for f in FAMILIES:
            got = cells[scene].get(f, set())
            row[f] = next((d for d in ("worse", "better", "steady") if d in got), "")
        out.append({"scene": scene, "page": f"scenes/{folder_name(scene)}.html", "cells": row})
    return out


# --------------------------------------------------------------------------- images

class _Previews:
    """PNG previews and change maps written into SITE/images/, each digest (pair) once."""

    KEEP = 64

    def __init__(self, store, folder: Path):
        self.store, self.folder, self.done, self.arrays = store, folder, {}, OrderedDict()

    def _array(self, digest):
        """The image of a digest; the last KEEP read stay in memory (a run and the one before it)."""
        if digest in self.arrays:
            self.arrays.move_to_end(digest)
        else:
            self.arrays[digest] = self.store.get(digest)
            while len(self.arrays) > self.KEEP:
                self.arrays.popitem(last=False)
        return self.arrays[digest]

    def preview(self, digest: str | None, ev: float) -> str | None:
        key = ("p", digest, ev)
        if digest and key not in self.done:
            a = self._array(digest)
            name = f"images/{digest[:16]}.png"
            if a is not None:
                figures.preview(self.folder / name, a, ev)
            self.done[key] = name if a is not None else None
        return self.done.get(key)

    def change(self, new: str, old: str, truth: str | None, ev: float) -> dict | None:
        key = ("d", new, old, ev)
        if key not in self.done:
            x1, x0 = self._array(new), self._array(old)
            if x1 is None or x0 is None or x1.shape != x0.shape:
                self.done[key] = None
            else:
                d = (luminance(x1).astype(np.float64) - luminance(x0)) * 2.0 ** ev
                m = self._array(truth) if truth else None
                bg = None if m is None or m.shape != x1.shape else (np.asarray(m).max(axis=2) <= 0) & (d == 0)
                lim = figures.symmetric_limit(d, floor=1e-4)
                name = f"images/change-{new[:12]}-{old[:12]}.png"
                figures.false_colour(self.folder / name, d, -lim, lim, figures.SIGNED_CMAP, background=bg)
                self.done[key] = {"file": name, "limit": lim, "pixels_changed": int(np.count_nonzero(d))}
        return self.done[key]


def _scene_images(history, scene: str, doc: dict, previews: _Previews, limit: int, runs: dict) -> dict:
    """{"ev", "runs": {run: {"truth": file, "renders": {render: {"file", "digest", "change": {...}}}}}};
    ``runs`` caches the loaded runs across scenes."""
    out: dict = {"ev": 0.0, "runs": {}}
    loaded = {}
    for ids in doc["groups"].values():
        for rid in ids[-limit:]:
            if doc["runs"][str(rid)]["failure"] is None and rid not in loaded:
                if rid not in runs:
                    runs[rid] = load_run(history, rid)
                if scene in runs[rid].scenes:
                    loaded[rid] = runs[rid].scenes[scene]
    if not loaded:
        return out
    newest = loaded[max(loaded)]
    truth = _digest(newest, "truth")
    out["ev"] = ev = figures.exposure_for(history.images.get(truth)) if truth and history.images.get(truth) \
        is not None else 0.0
    for ids in doc["groups"].values():
        previous: dict[str, str] = {}
        for rid in ids:
            s = loaded.get(rid)
            if s is None:
                continue
            t_digest = _digest(s, "truth")
            entry = {"truth": previews.preview(t_digest, ev), "renders": {}}
            for name, r in s.renders.items():
                if r.side != "native":
                    continue
                d = _digest(s, name)
                if d is None:
                    continue
                e = {"file": previews.preview(d, ev), "digest": d[:12]}
                if name in previous:
                    e["previous_digest"] = previous[name][:12]
                    e["change"] = ({"identical": True} if previous[name] == d
                                   else previews.change(d, previous[name], t_digest, ev))
                previous[name] = d
                entry["renders"][name] = e
            out["runs"][str(rid)] = entry
    return out


def change_images(pics: dict, change: dict) -> dict | None:
    """The front page's pictures of an accuracy change point (noise_free/RUNG, agreement/RUNG): the
    rung's native image in the run before the step and in the run after it, the truth after, and
    the map of what changed between the two (the scene page's, where the two runs are its
    neighbours); None for a timing, or where a run's previews were not kept (``pics``: the scene's
    _scene_images)."""
    if family(change["measure"]) == "timing":
        return None
    render = change["measure"].split("/", 1)[1]
    runs = pics["runs"]
    before = runs.get(str(change["previous_run"]), {}).get("renders", {}).get(render)
    after_run = runs.get(str(change["run"]))
    after = (after_run or {}).get("renders", {}).get(render)
    if not before or not after or not before["file"] or not after["file"]:
        return None
    neighbours = after.get("previous_digest") == before["digest"]
    return {"render": render, "before": before["file"], "after": after["file"], "truth": after_run["truth"],
            "change": after.get("change") if neighbours else None}


def _digest(scene, rid):
    r = resolve_same_as(scene.renders, rid)
    return None if r is None else r.image


# --------------------------------------------------------------------------- pages

def _thinned(s: dict, images: int) -> dict:
    """The series as its scene page draws it (validation.history.decimation): every point up to
    CHART_POINTS; beyond, the older ones thinned, its change points, cuts, busy points and newest
    runs kept (``points_total`` then says how many it has)."""
    if len(s["points"]) <= CHART_POINTS:
        return s
    keep = {c[k] for c in s["change_points"] for k in ("run", "previous_run", "since_run")}
    keep |= {c["run"] for c in s["cuts"]}
    return dict(s, points=decimate(s["points"], CHART_POINTS, keep, newest=max(images, 1)),
                points_total=len(s["points"]))


def _sparkline(points, width: int = 120, height: int = 24) -> Markup:
    """An SVG polyline of the series' values; a long one as the least and greatest value of
    width / 4 buckets (validation.history.decimation.min_max): a sparkline of 5,000 runs is 60
    points, not 5,000."""
    vals = [p["value"] for p in points if p["value"] is not None]
    vals = [vals[i] for i in min_max(vals, width // 4)]
    if len(vals) < 2:
        return Markup("")
    lo, hi = min(vals), max(vals)
    span = hi - lo or 1.0
    xs = np.linspace(2, width - 2, len(vals))
    pts = " ".join(f"{x:.1f},{height - 2 - (v - lo) / span * (height - 4):.1f}" for x, v in zip(xs, vals, strict=True))
    return Markup(f'<svg class="spark" width="{width}" height="{height}" viewBox="0 0 {width} {height}">'
                  f'<polyline fill="none" stroke="currentColor" stroke-width="1.2" points="{pts}"/></svg>')


def _ms3(x) -> str:
    """Seconds as milliseconds in 3 significant digits."""
    return "–" if x is None else f"{1e3 * x:.3g} ms"


def _env():
    """The dashboard's templates before the report's (its style sheet), with the dashboard's filters."""
    env = environment(TEMPLATES)
    env.filters.update(sparkline=_sparkline, short=lambda c: (c or "–")[:10], slug=folder_name, ms3=_ms3)
    return env


def write_site(doc: dict, history, outdir, images: int = IMAGES) -> Path:
    """SITE/index.html, SITE/scenes/*.html, SITE/dashboard.json, SITE/plotly.min.js and the
    images (module docstring), staged and moved into place when all is written."""
    outdir = Path(outdir)
    env = _env()
    with Staging(outdir, last=("dashboard.json", "index.html")) as staging:
        root = staging.root
        shutil.copyfile(plotly_js(), root / "plotly.min.js")
        previews, runs = _Previews(history.images, root), {}
        by_scene = defaultdict(list)
        for s in doc["series"]:
            by_scene[s["scene"]].append(s)
        for sc in doc["scenes"]:
            own = by_scene[sc["name"]]
            pics = (_scene_images(history, sc["name"], doc, previews, images, runs) if images > 0
                    else {"ev": 0.0, "runs": {}})
            for c in doc["latest_changes"]:
                if c["scene"] == sc["name"]:
                    c["images"] = change_images(pics, c)
            shown = [_thinned(s, images) for s in own]
            page = {"scene": sc["name"], "series": shown, "runs": doc["runs"], "groups": doc["groups"],
                    "machines": doc["machines"], "images": pics, "method": doc["method"],
                    "images_kept": images}
            html = env.get_template("dashboard_scene.html").render(
                doc=doc, scene=sc, data=finite(page), series=own, chart_points=CHART_POINTS, images_kept=images,
                thinned=sum(1 for s in shown if "points_total" in s))
            write_text(root / sc["page"], html)
        write_json(root / "dashboard.json", doc)
        write_text(root / "index.html", env.get_template("dashboard_index.html").render(doc=doc, page_rows=PAGE_ROWS))
        staging.commit()
    return outdir
