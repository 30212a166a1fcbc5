"""``history A..B --workers N | --cluster ADDRESS``: the backfilled commits as Dask tasks.

    with connect(workers=2) as pool:
        result = backfill_on(pool, commits, work)     # work: validation.history.backfill.CommitRun

A commit is one task: on a worker, ``CommitRun(collect=True)`` checks the commit out as a build
(validation.builds): a git worktree of the repository (at the client's path: shared storage, or the
same clone in the same place on every machine) with its environment, made or reused; it runs the
suite with the commit's own code, and returns the report's metrics.json and EXR files, or why it
failed. The workers write no database: the client records each commit as its task finishes, one
transaction a commit (the report's rows with its own reader: validation.history.record.record_run; a
failure as a gap), so an SQLite history needs no shared storage and a server's sees one writer. A
commit already recorded on the machine of one of the cluster's workers (CPU model, core count,
backend) is skipped before anything is submitted. Ctrl-C, or losing the scheduler, stops the
backfill: what was recorded stays, nothing of the commits in flight.

On a LocalCluster of N workers the N commits that run at once share the machine's cores; their
runs' machine key says so (validation.machine.shared_by), so their timings compare with each
other's and not with a lone backfill's.
"""
from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

from validation.errors import HistoryError
from validation.history.backfill import Backfill, CommitRun, Outcome, line, report_of
from validation.machine import environment
from validation.names import is_relative_path

__all__ = ["backfill_on", "run_commit"]


def run_commit(work: CommitRun, sha: str) -> Outcome:
    """The task: ``work(sha)`` collecting its report, with the worker's environment on a failure."""
    return dataclasses.replace(work, collect=True)(sha)


def _machines(pool) -> list[dict]:
    """The distinct machines (validation.machine.environment()["machine"]) of the pool's workers."""
    seen = pool.client.run(lambda: environment()["machine"])
    return list({(m["processor"], m["cpu_count"]): m for m in seen.values()}.values())


def _record(work: CommitRun, o: Outcome) -> Outcome:
    """The client's part of a finished task: the report's rows, or the failure's gap."""
    if o.status == "failed":
        run = work.record_failure(o.commit, o.message, o.exit_status or -1, o.seconds, o.command or [], o.env)
        return dataclasses.replace(o, run=run, files=None)
    outside = [rel for rel in (o.files or {}) if not is_relative_path(rel)]
    if outside:                        # a worker's file names are never followed out of the folder
        why = f"its report names a file that is not in its folder: {outside[0]!r}"
        return _record(work, dataclasses.replace(o, status="failed", message=why, exit_status=-1))
    with tempfile.TemporaryDirectory(prefix=f"phong-history-{o.commit[:12]}-") as tmp:
        folder = Path(tmp)
        for rel, data in (o.files or {}).items():
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / rel).write_bytes(data)
        try:
            doc = report_of(folder)               # a report this version cannot read is the commit's gap
        except HistoryError as e:
            return _record(work, dataclasses.replace(o, status="failed", message=str(e), exit_status=-1))
        run = work.record_report(doc, folder)
    return dataclasses.replace(o, status="recorded", run=run, files=None)


def backfill_on(pool, commits: list[str], work: CommitRun, echo=print) -> Backfill:
    """Every commit of ``commits`` as a task of ``pool`` (module docstring); Ctrl-C returns what
    was recorded, ``interrupted`` set."""
    result = Backfill(total=len(commits))
    machines = _machines(pool)
    done = 0

    def say(o: Outcome) -> None:
        nonlocal done
        done += 1
        result.outcomes.append(o)
        if echo:
            echo(line(done, len(commits), o), flush=True)

    todo = []
    for sha in commits:
        skipped = next((o for m in machines if (o := work.skipped(sha, m)) is not None), None)
        say(skipped) if skipped else todo.append(sha)
    futures = [pool.submit(run_commit, work, sha, label=sha[:12], tag=sha) for sha in todo]
    try:
        for out in pool.results(futures, "commits", lines=False):
            if out.error is not None:         # the task itself raised (its worker died too often, ...)
                o = Outcome(out.tag, "failed", None, f"the task failed on {out.worker.get('worker') or '?'}: "
                            f"{out.error}", out.seconds, work._subject(out.tag), exit_status=-1)
            else:
                o = out.value
            say(_record(work, o))
    except KeyboardInterrupt:
        result.interrupted = True
        print("phong-validate: interrupted: the commits recorded so far stay", file=sys.stderr, flush=True)
    return result
