"""The generated history (validation.perf.history) at a tiny size, 30 runs x 3 scenes, through the
recording API on SQLite and PostgreSQL: what it records (counts per table), that the queries
compare and the dashboard make walk the history's indexes (EXPLAIN), and that the dashboard finds
what was planted, where it was planted."""
from __future__ import annotations

import pytest
import sqlalchemy as sa

from validation.history.dashboard import build
from validation.history.database import open_history
from validation.perf.history import MITSUBA, NATIVE, PASSES, Plan, generate

PLAN = Plan(runs=30, scenes=3)
RENDERS = 1 + len(MITSUBA) + len(NATIVE)


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("generated")
    history = open_history(str(folder / "h.sqlite"))
    made = generate(history, PLAN, folder)
    yield history, made
    history.close()


def _count(history, table) -> int:
    with history.transaction() as conn:
        return conn.execute(sa.select(sa.func.count()).select_from(table)).scalar()


def test_every_run_scene_render_sample_and_rung_is_recorded(made):
    from validation.history import schema
    history, m = made
    runs = PLAN.runs - 1                           # one commit failed: a row, no scenes
    assert len(m.shas) == len(set(m.shas)) == PLAN.runs and len(m.run_ids) == PLAN.runs
    assert _count(history, schema.runs) == PLAN.runs
    assert _count(history, schema.scenes) == runs * PLAN.scenes
    assert _count(history, schema.renders) == runs * PLAN.scenes * RENDERS
    assert _count(history, schema.rungs) == runs * PLAN.scenes * RENDERS
    assert _count(history, schema.checks) == runs * PLAN.scenes * 2
    assert _count(history, schema.timing_samples) == runs * PLAN.scenes * len(NATIVE) * (len(PASSES) + 1) * \
        PLAN.timing_runs
    with history.transaction() as conn:
        failed = conn.execute(sa.select(schema.runs.c.id).where(schema.runs.c.failure.is_not(None))).scalars().all()
    assert failed == [m.run_ids[m.planted.fail_at]]


def test_the_dashboard_finds_what_was_planted_where_it_was(made):
    history, m = made
    doc = build(history, m.repo)
    assert len(doc["runs"]) == PLAN.runs
    assert len(doc["series"]) == PLAN.scenes * len(NATIVE) * (2 + len(PASSES) + 1)
    at = {(c["scene"], c["measure"]): c["commit"] for c in doc["change_points"]}
    assert at[("scene-000", "noise_free/native_phong")] == m.shas[m.planted.kd_at]
    assert at[("scene-001", "timing/native_phong/shade")] == m.shas[m.planted.slow_at]
    # the Phong render's own pass, nowhere else: the other scenes and passes are steady
    timing = {k for k in at if k[1].startswith("timing/")}
    assert timing <= {("scene-001", "timing/native_phong/shade"), ("scene-001", "timing/native_phong/total")}
    assert all(scene == "scene-000" for scene, measure in at if not measure.startswith("timing/"))


HISTORY_TABLES = ("scenes", "renders", "rungs", "checks", "timing_samples")


def test_compare_and_the_dashboard_walk_the_indexes(made):
    """EXPLAIN QUERY PLAN of every SELECT they execute: compare looks each row up by an index (never
    a SCAN of a table below runs), the dashboard reads the samples in the index's order (no sort)."""
    from validation.history.compare import compare
    from validation.history.refs import resolve
    from validation.history.series import _scene_rows
    from validation.perf.history_bench import caught_selects, query_plans
    history, m = made
    with caught_selects(history.engine) as got:
        new = resolve(str(m.run_ids[-1]), history)
        compare(resolve(str(m.run_ids[-2]), history, prefer_machine=new.machine_key), new)
        resolve(m.shas[-1][:10], history)
    plans = query_plans(history, got)
    lines = [line for p in plans for line in p["plan"]]
    below = [line for line in lines if any(f" {t} " in f" {line} " for t in HISTORY_TABLES)]
    assert len(below) >= 5 and all(line.startswith("SEARCH") and "USING INDEX" in line for line in below), lines
    assert any("ix_runs_commit_sha (commit_sha>? AND commit_sha<?)" in line for line in lines), lines
    with caught_selects(history.engine) as got:
        _scene_rows(history)
    samples = next(p for p in query_plans(history, got) if "FROM timing_samples" in p["sql"])
    assert samples["plan"] == ["SCAN timing_samples USING INDEX ix_timing_samples_render_id_i"]


def test_generated_on_postgresql(postgres_url, tmp_path):
    from validation.history import schema
    plan = Plan(runs=6, scenes=2)
    history = open_history(postgres_url)
    try:
        m = generate(history, plan, tmp_path)
        assert _count(history, schema.runs) == 6
        assert _count(history, schema.timing_samples) == 5 * 2 * len(NATIVE) * (len(PASSES) + 1) * plan.timing_runs
        with history.engine.connect() as conn:
            conn.exec_driver_sql("SET enable_seqscan = off")      # six runs: the planner would rather scan
            got = [r[0] for r in conn.exec_driver_sql(
                "EXPLAIN SELECT render_id, pass, seconds FROM timing_samples ORDER BY render_id, i")]
        assert any("ix_timing_samples_render_id_i" in line for line in got) and not any("Sort" in x for x in got), got
        # the keys the series read out of the JSON columns (json_extract on SQLite, #>> on PostgreSQL)
        from validation.history.series import measure_series, read_history
        from validation.perf.history import MACHINE
        every = measure_series(history, read_history(history, m.repo))
        assert len(every) == plan.scenes * len(NATIVE) * (2 + len(PASSES) + 1)
        timing = [p for s in every if s.measure.startswith("timing/") for p in s.points if p.value is not None]
        assert timing and all(p.probe and p.timed_on == MACHINE["key"] for p in timing)
        noise = [p for s in every if s.measure.startswith("noise_free/") for p in s.points if p.value is not None]
        with history.transaction() as conn:
            metrics = conn.execute(sa.select(schema.rungs.c.metrics)).scalars().all()
        want = {x["noise_free"]["rel_mse_noise_stderr"] for x in metrics if x and "noise_free" in x}
        assert noise and {p.stderr for p in noise} <= want
    finally:
        history.close()


def test_a_long_series_is_thinned_to_what_a_chart_draws():
    """5,000 points: at most CHART_POINTS plus the kept ones, every bucket's extremes (so the one
    spike of the old part is there), every gap's break, the kept runs and the newest runs whole."""
    from validation.history.decimation import CHART_POINTS, decimate
    points = [{"run": i, "value": 1.0 + 1e-3 * (i % 10), "busy": None} for i in range(5000)]
    points[1234]["value"] = 9.0                      # one spike in the old part
    points[2000]["value"] = None                     # a failed commit
    points[3001]["busy"] = "the speed probe took x 1.40"
    shown = decimate(points, CHART_POINTS, keep={4321, 4322}, newest=100)
    runs = [p["run"] for p in shown]
    assert len(shown) <= CHART_POINTS + 3 + 1 and runs == sorted(runs)      # + the kept ones, + the gap
    assert {1234, 2000, 3001, 4321, 4322} <= set(runs)
    assert runs[-100:] == list(range(4900, 5000))
    assert max(p["value"] for p in shown if p["value"] is not None) == 9.0
    assert decimate(points[:CHART_POINTS], CHART_POINTS) == points[:CHART_POINTS]     # short: as it is
