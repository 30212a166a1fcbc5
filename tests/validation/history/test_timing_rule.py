"""The timing rule of `compare` on samples made to order: a pass made slower is flagged; a render
whose every pass ran slower (the machine, as recorded on a shared CI machine: every pass of one
render 1.13 to 1.9 times slower, steady, the speed probe unchanged) is untested, not a regression;
and the same rule over a dashboard's series."""
from __future__ import annotations

import numpy as np

from validation.history import compare as C
from validation.history.record import Render, SceneRun
from validation.history.series import Point, Series, mark_moved_together

PASSES = {"vertex": 0.026e-3, "setup": 0.21e-3, "fragments": 0.40e-3, "shade": 1.6e-3, "resolve": 0.03e-3}


def _scene(scale: dict[str, float], seed: int) -> SceneRun:
    rng = np.random.default_rng(seed)
    samples = {p: [float(t * scale.get(p, 1.0) * (1 + 0.01 * rng.standard_normal())) for _ in range(20)]
               for p, t in PASSES.items()}
    samples["total"] = [sum(frame) for frame in zip(*samples.values(), strict=True)]
    probe = [float(0.8e-3 * (1 + 0.01 * rng.standard_normal())) for _ in range(20)]
    render = Render("native_phong", "native", "Phong", float(np.median(samples["total"])), shading="phong",
                    model="phong", supersample=4, samples=samples, meta={"speed_probe": probe})
    return SceneRun("s", None, None, "pass", 64, 64, 32, 4, None, renders={"native_phong": render})


def _verdicts(scale_new: dict[str, float]) -> dict[str, C.Finding]:
    found = C._timing("s", _scene({}, 1), _scene(scale_new, 2), ("k", "k"), C.FACTOR, C.TIMING_SIGNIFICANCE)
    return {f.subject.split()[1]: f for f in found}


def test_unchanged_passes_are_unchanged():
    v = _verdicts({})
    assert {f.verdict for f in v.values()} == {"unchanged"}, v


def test_one_pass_thirty_percent_slower_is_slower_and_the_others_are_not():
    v = _verdicts({"shade": 1.3})
    assert v["shade"].verdict == "slower" and v["shade"].regression
    assert 1.25 < v["shade"].statistic["ratio"] < 1.35
    assert v["total"].verdict == "slower"             # 1.6 of 2.27 ms, 30 % slower: x 1.21
    assert {v[p].verdict for p in ("vertex", "setup", "fragments", "resolve")} == {"unchanged"}


def test_every_pass_slower_together_is_the_machine_and_untested():
    v = _verdicts({"vertex": 1.9, "setup": 1.4, "fragments": 1.3, "shade": 1.13, "resolve": 1.5})
    assert not any(f.regression for f in v.values()), v
    assert {f.verdict for f in v.values()} == {"untested"}
    assert all(f.reason == "the render's other passes moved as much (a busy machine)" for f in v.values())
    assert "their median ratio is x 1.4" in v["total"].note


def test_a_steady_slower_machine_is_caught_by_the_speed_probe():
    base, new = _scene({}, 1), _scene({"shade": 1.3}, 2)
    new.renders["native_phong"].meta["speed_probe"] = [x * 1.2 for x in new.renders["native_phong"].meta["speed_probe"]]
    found = C._timing("s", base, new, ("k", "k"), C.FACTOR, C.TIMING_SIGNIFICANCE)
    assert {f.verdict for f in found} == {"untested"}
    assert all("speed probe took x 1.2" in f.note for f in found)


def test_every_untested_timing_names_what_would_make_it_testable():
    busy = _verdicts({"vertex": 1.9, "setup": 1.4, "fragments": 1.3, "shade": 1.13, "resolve": 1.5})
    assert {f.remedy for f in busy.values()} == {C.REMEASURE}
    few = C._timing("s", _scene({}, 1), _scene({}, 2), ("k", "k"), C.FACTOR, C.TIMING_SIGNIFICANCE)
    assert {f.remedy for f in few} == {""}                      # judged: nothing to say
    assert C.remedy("too few samples (fewer than 7 a side)") == "--timing-runs 10"
    assert C.remedy("different image size") == "the same image size in both runs"
    other = C._timing("s", _scene({}, 1), _scene({}, 2), ("k", "other"), C.FACTOR, C.TIMING_SIGNIFICANCE)
    assert {(f.reason, f.remedy) for f in other} == {("different machine keys", C.REMEASURE)}


# --------------------------------------------------------------------------- the same rule over a series

def _series(scale_at) -> list[Series]:
    """One render's passes over 14 runs, 1 % noise; ``scale_at(run, pass)`` multiplies a value."""
    rng = np.random.default_rng(3)
    out = []
    for p, t in {**PASSES, "total": sum(PASSES.values())}.items():
        s = Series("s", f"timing/native_phong/{p}", "k", "main")
        s.points = [Point(run, float(t * scale_at(run, p) * (1 + 0.01 * rng.standard_normal())), 1e-6)
                    for run in range(14)]
        out.append(s)
    return out


def _busy(series: list[Series]) -> dict[str, list[int]]:
    mark_moved_together(series, C.FACTOR)
    return {s.measure.split("/")[2]: [p.run for p in s.points if p.busy] for s in series}


def test_a_stretch_of_runs_slowed_in_every_pass_is_left_out_of_the_series():
    busy = _busy(_series(lambda run, p: 1.4 if run in (4, 5, 6) else 1.0))
    assert all(runs == [4, 5, 6] for runs in busy.values()), busy


def test_one_pass_slower_from_a_commit_on_stays_in_the_series():
    busy = _busy(_series(lambda run, p: 1.3 if run >= 9 and p in ("shade", "total") else 1.0))
    assert all(runs == [] for runs in busy.values()), busy


def test_every_pass_slower_from_a_commit_on_still_shows_in_the_series():
    """A lasting change of every pass (a slower Dr.Jit) is beyond the runs before it only: every
    point stays, and the change detection sees the step."""
    busy = _busy(_series(lambda run, p: 1.3 if run >= 9 else 1.0))
    assert all(runs == [] for runs in busy.values()), busy


def test_a_stretch_of_four_runs_is_left_out_and_one_at_the_newest_run_is_not():
    busy = _busy(_series(lambda run, p: 1.4 if 4 <= run <= 7 or run == 13 else 1.0))
    assert all(runs == [4, 5, 6, 7] for runs in busy.values()), busy
