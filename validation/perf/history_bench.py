"""The history's own time at scale: ``dashboard``, ``compare`` and ``record`` on a generated
history (validation.perf.history), and the query plans of what they ask the database.

    python -m validation.perf.history_bench DB WORKDIR --site SITE [--repeat 3] [--browser]

WORKDIR is the generator's (its ``generated.json``: the repository, the commits and run ids).
Each figure is the median of ``repeat`` runs:

* ``dashboard``: ``phong-validate dashboard --history DB -o SITE --repo REPO`` as its own process,
  its wall time and peak resident memory (the child's ``ru_maxrss``, os.wait4);
* ``compare``: the newest run against its baseline, the newest run before it of the same branch
  (``phong-validate compare BASE NEW --history DB``), as its own process (wall time, the
  interpreter's start and imports included) and in this process (open, resolve, load both runs,
  judge: the command's own work);
* ``record``: one more run of the generator's plan through record_run (one transaction), in this
  process;
* ``plans``: every SELECT that compare and the dashboard's reading of the series execute (caught
  on the engine as they run), EXPLAINed: ``EXPLAIN QUERY PLAN`` on SQLite, ``EXPLAIN`` on PostgreSQL;
* ``pages`` (``--browser``): each page of SITE loaded in headless Chromium (playwright), the time
  to its ``load`` event and until Plotly has drawn every chart.

Prints the figures and writes them as JSON (``--json``).
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy import event

__all__ = ["timed_process", "caught_selects", "query_plans", "main"]


def timed_process(cmd: list[str], env: dict | None = None) -> tuple[int, float, float]:
    """(exit status, wall seconds, peak resident MB) of ``cmd`` as a process of its own."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if p.returncode:
        print(err[-2000:], file=sys.stderr)
    return p.returncode, wall, usage.ru_maxrss / 1024.0


class caught_selects:
    """``with caught_selects(history.engine) as got: ...``: every SELECT executed, (sql, params)."""

    def __init__(self, engine):
        self.engine, self.got = engine, []

    def _hook(self, conn, cursor, statement, parameters, context, executemany):
        if statement.lstrip().upper().startswith("SELECT") and not executemany:
            self.got.append((statement, parameters))

    def __enter__(self):
        event.listen(self.engine, "before_cursor_execute", self._hook)
        return self.got

    def __exit__(self, *exc):
        event.remove(self.engine, "before_cursor_execute", self._hook)


def query_plans(history, selects) -> list[dict]:
    """[{"sql", "plan"}] of each distinct statement (first parameters), EXPLAINed on the history."""
    seen, out = set(), []
    explain = "EXPLAIN QUERY PLAN " if history.is_sqlite else "EXPLAIN "
    with history.engine.connect() as conn:
        for sql, params in selects:
            if sql in seen or "alembic_version" in sql or "sqlite_master" in sql or "pg_" in sql:
                continue
            seen.add(sql)
            rows = conn.exec_driver_sql(explain + sql, params).all()
            plan = [" ".join(str(x) for x in r[-1:]) for r in rows]
            out.append({"sql": " ".join(sql.split()), "plan": plan})
    return out


def _load(workdir: Path) -> dict:
    return json.loads((workdir / "generated.json").read_text())


def _baseline(gen: dict) -> tuple[int, int]:
    """(baseline, newest) run ids: the newest run and the newest run recorded before it that did not fail."""
    ids = gen["run_ids"]
    fail = gen["planted"]["fail_at"]
    newest = ids[-1]
    base = next(r for i, r in reversed(list(enumerate(ids[:-1]))) if i != fail)
    return base, newest


def compare_in_process(target: str, base: int, new: int) -> float:
    """Seconds of compare's own work (the history opened, both runs resolved and loaded, judged)."""
    from validation.history.accept import rebase
    from validation.history.compare import compare
    from validation.history.database import open_history
    from validation.history.refs import resolve
    t0 = time.perf_counter()
    history = open_history(target)
    try:
        n = resolve(str(new), history)
        b = resolve(str(base), history, prefer_machine=n.machine_key)
        rebase(compare(b, n), history)
    finally:
        history.close()
    return time.perf_counter() - t0


def record_one(target: str, workdir: Path, gen: dict) -> float:
    """Seconds of record_run of one more run of the plan (a new commit's SHA)."""
    from validation.history import schema
    from validation.history.database import open_history
    from validation.history.record import record_run
    from validation.perf.history import Plan, Planted, _Images, run_document
    plan = Plan(**gen["plan"])
    planted = Planted(**gen["planted"])
    reports = workdir / "bench-report"
    images = _Images(plan, reports)
    doc = run_document(plan, plan.runs, "f" * 40, images, planted)     # its images written before the clock
    history = open_history(target)
    try:
        t0 = time.perf_counter()
        run_id = record_run(history, doc, reports)
        seconds = time.perf_counter() - t0
        with history.transaction() as conn:          # gone again (its rows cascade): the history stays the plan's
            conn.execute(sa.delete(schema.runs).where(schema.runs.c.id == run_id))
        return seconds
    finally:
        history.close()


def plans(target: str, gen: dict, base: int, new: int) -> dict:
    from validation.history.compare import compare
    from validation.history.database import open_history
    from validation.history.refs import resolve
    from validation.history.series import _scene_rows, read_history
    history = open_history(target)
    try:
        with caught_selects(history.engine) as got:
            n = resolve(str(new), history)
            compare(resolve(str(base), history, prefer_machine=n.machine_key), n)
            resolve(gen["shas"][-1][:10], history)          # a commit prefix as the history recorded it
        out = {"compare": query_plans(history, got)}
        with caught_selects(history.engine) as got:
            read_history(history, None)
            _scene_rows(history)
        out["dashboard"] = query_plans(history, got)
        return out
    finally:
        history.close()


def pages(site: Path) -> list[dict]:
    """Each page of the site in headless Chromium: seconds to ``load`` and to every chart drawn."""
    import shutil

    from playwright.sync_api import sync_playwright
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    out = []
    files = [site / "index.html", *sorted((site / "scenes").glob("*.html"))]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--headless", "--no-sandbox", "--disable-gpu"])
        for f in files:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            t0 = time.perf_counter()
            page.goto(f.as_uri())
            page.wait_for_load_state("load")
            loaded = time.perf_counter() - t0
            page.wait_for_function("() => Array.from(document.querySelectorAll('.js-plotly-plot, [id^=chart-]'))"
                                   ".every(d => !d.id.startsWith('chart-') || d._fullLayout)", timeout=60_000)
            drawn = time.perf_counter() - t0
            out.append({"page": str(f.relative_to(site)), "load_s": loaded, "drawn_s": drawn,
                        "bytes": f.stat().st_size})
            page.close()
        browser.close()
    return out


def main(argv=None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog="python -m validation.perf.history_bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("history", metavar="DB")
    p.add_argument("workdir", metavar="WORKDIR")
    p.add_argument("--site", required=True, metavar="SITE")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--browser", action="store_true", help="also load each page in headless Chromium")
    p.add_argument("--skip", action="append", default=[], choices=("dashboard", "compare", "record", "plans"))
    p.add_argument("--json", metavar="FILE")
    a = p.parse_args(argv)
    workdir = Path(a.workdir)
    gen = _load(workdir)
    base, new = _baseline(gen)
    exe = Path(sys.executable).with_name("phong-validate")
    fig: dict = {"history": a.history, "plan": gen["plan"], "load_average": os.getloadavg()}
    med = statistics.median
    if "dashboard" not in a.skip:
        got = [timed_process([str(exe), "dashboard", "--history", a.history, "-o", a.site, "--repo", gen["repo"]])
               for _ in range(a.repeat)]
        fig["dashboard"] = {"status": [g[0] for g in got], "wall_s": [g[1] for g in got],
                            "peak_rss_mb": [g[2] for g in got], "median_s": med(g[1] for g in got),
                            "median_rss_mb": med(g[2] for g in got)}
    if "compare" not in a.skip:
        cli = [timed_process([str(exe), "compare", str(base), str(new), "--history", a.history])
               for _ in range(a.repeat)]
        own = [compare_in_process(a.history, base, new) for _ in range(a.repeat)]
        imports = [timed_process([sys.executable, "-c", "import validation.commands, validation.history.compare"])
                   for _ in range(a.repeat)]
        fig["compare"] = {"base": base, "new": new, "status": [c[0] for c in cli],
                          "process_s": [c[1] for c in cli],
                          "own_s": own, "imports_s": [i[1] for i in imports],
                          "median_process_s": med(c[1] for c in cli),
                          "median_own_s": med(own), "median_imports_s": med(i[1] for i in imports)}
    if "record" not in a.skip:
        rec = [record_one(a.history, workdir, gen) for _ in range(a.repeat)]
        fig["record"] = {"seconds": rec, "median_s": med(rec)}
    if "plans" not in a.skip:
        fig["plans"] = plans(a.history, gen, base, new)
    if a.browser:
        fig["pages"] = pages(Path(a.site))
    fig["load_average_after"] = os.getloadavg()
    print(json.dumps(fig, indent=1))
    if a.json:
        from validation.store import write_json
        write_json(a.json, fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
