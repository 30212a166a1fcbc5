"""Backfill: the suite run at each first-parent commit of a range, each commit's own code in its own
git worktree, every run recorded in the history (``phong-validate history A..B``).

    commits = commits_of_range("v1..main", repo)
    work = CommitRun(repo=repo, history="reports/history.sqlite", run_options=["scenes", "--timing-runs", "10"])
    result = backfill(commits, work)              # the plain loop: one call of work(sha) per commit

:func:`backfill` is the loop and nothing else: it calls ``work(sha)`` for each commit in order and
collects the :class:`Outcome` of each, draws a progress bar over the commits (on a terminal) and
prints one line per commit; Ctrl-C stops it and it returns what was done, ``interrupted`` set.
:class:`CommitRun` is the work of one commit, self-contained and picklable (plain fields; it opens
the history itself), so a scheduler can run commits elsewhere (Dask: ``client.map(work, commits)``)
and collect the outcomes:

1. skip the commit if the history already has a run of it on this machine (the CPU model, its
   core count and the Dr.Jit backend; a failed one too, unless ``retry_failed``);
2. check it out with its environment, a build (validation.builds: a git worktree in a temporary
   folder; a virtual environment per distinct set of dependencies, made once under ``env_dir``
   and reused, ``shared`` or ``isolated``);
3. ``python -m validation run RUN_OPTIONS -o TMP --commit SHA --branch B`` in the build, in its
   worktree (relative scene paths are the commit's own files). The history reaches the run
   through the environment, never its command line (a password in a URL would show in ``ps``):
   PHONG_VALIDATE_HISTORY (validation.history.database.HISTORY_ENV) is the history, and the run
   writes the id of the run it recorded, as JSON, to the file PHONG_VALIDATE_RUN_ID_FILE names
   (:func:`hand_back_run_id`). A commit whose code is older than that records nothing itself: its
   report is recorded here, by this version's reader (:func:`report_of`);
4. a commit that cannot be checked out, whose environment cannot be made, or whose run exits with
   neither 0 nor 1 (a crash, an option that code does not know) or records nothing, is recorded
   as a failed run: a row with the reason in ``failure`` and no scenes (the dashboard's gap),
   never fatal to the backfill;
5. the worktree is removed, whatever happened (a killed run too: ``git worktree prune``).

A run is recorded in one transaction, so Ctrl-C (the child is killed with the parent) leaves the
commits done before it recorded and nothing of the one it interrupted.
"""
from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import sqlalchemy as sa

from validation.builds.build import Build, checked_out
from validation.builds.environment import ENV_MODES
from validation.builds.git import git
from validation.clock import utc_now
from validation.errors import BuildError, HistoryError
from validation.history import schema
from validation.history.database import HISTORY_ENV, open_history
from validation.history.record import from_document, read_document, record_run, report_files
from validation.history.settings import RESERVED_OPTIONS
from validation.machine import SHARED_BY_ENV, machine_key, shared_by
from validation.machine import environment as machine_environment
from validation.masking import masked
from validation.progress import rich_progress
from validation.store import cache_dir, write_json

__all__ = ["Outcome", "Backfill", "CommitRun", "backfill", "line", "report_of", "hand_back_run_id", "RUN_ID_ENV",
           "ENV_MODES", "RESERVED_OPTIONS"]

#: the file a backfilled run writes the id of the run it recorded to ({"run": ID})
RUN_ID_ENV = "PHONG_VALIDATE_RUN_ID_FILE"


@dataclass
class Outcome:
    """What happened to one commit: recorded, failed (recorded as a gap) or skipped; with
    ``CommitRun(collect=True)`` (a cluster worker, which writes no database), "collected": the
    report's ``files`` for the client to record, or "failed" with what the client records of it
    (``env``, the worker's validation.machine.environment(); ``command``; ``exit_status``)."""
    commit: str
    status: str                          # recorded | failed | skipped | collected
    run: int | None = None
    message: str = ""
    seconds: float = 0.0
    subject: str = ""
    files: dict[str, bytes] | None = None    # collected: metrics.json and the EXR files, by relative path
    env: dict | None = None
    command: list[str] | None = None
    exit_status: int | None = None

    def as_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if k not in ("files", "env")}


@dataclass
class Backfill:
    outcomes: list[Outcome] = field(default_factory=list)
    interrupted: bool = False
    total: int = 0

    def count(self, status: str) -> int:
        return sum(1 for o in self.outcomes if o.status == status)


# --------------------------------------------------------------------------- the loop

def line(i: int, n: int, o: Outcome) -> str:
    """The console's line for the i-th of n commits."""
    what = {"recorded": f"recorded run {o.run}", "skipped": f"skipped ({o.message})",
            "failed": f"failed, recorded as a gap{f' (run {o.run})' if o.run else ''}: {o.message}"}[o.status]
    return f"[{i}/{n}] {o.commit[:12]} {what} ({o.seconds:.1f} s){f'  {o.subject}' if o.subject else ''}"


def backfill(commits: list[str], work, echo=print) -> Backfill:
    """``work(sha)`` for each commit in order, with a progress bar; Ctrl-C stops the loop and what
    was done is returned (module docstring)."""
    result = Backfill(total=len(commits))
    with rich_progress(transient=True) as bar:
        task = bar.add_task("commits", total=len(commits))
        try:
            for i, sha in enumerate(commits, 1):
                bar.update(task, description=f"commit {sha[:10]}")
                outcome = work(sha)
                result.outcomes.append(outcome)
                bar.update(task, advance=1)
                if echo:
                    bar.console.print(line(i, len(commits), outcome), markup=False, highlight=False) \
                        if bar.console.is_terminal else echo(line(i, len(commits), outcome), flush=True)
        except KeyboardInterrupt:
            result.interrupted = True
    return result


# --------------------------------------------------------------------------- the run id, handed back

def hand_back_run_id(run_id: int) -> None:
    """Where this process is a backfilled run (PHONG_VALIDATE_RUN_ID_FILE is set), write the id of
    the run it recorded to that file for the backfill (module docstring)."""
    path = os.environ.get(RUN_ID_ENV)
    if path:
        write_json(path, {"run": int(run_id)})


def _handed_back(path: Path) -> int | None:
    """The run id a child wrote to ``path`` (:func:`hand_back_run_id`), or None."""
    try:
        return int(json.loads(path.read_text())["run"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def report_of(folder: Path) -> dict:
    """The metrics.json of a report folder, as this version records it; HistoryError ("its report
    cannot be recorded by this version ...") when it cannot read it."""
    try:
        doc = read_document(folder)
        from_document(doc, {}, "")
    except (HistoryError, KeyError, TypeError, ValueError) as e:
        raise HistoryError(f"its report cannot be recorded by this version ({type(e).__name__}: {e})") from None
    return doc


# --------------------------------------------------------------------------- one commit



def _last_line(text: str) -> str:
    return next((ln.strip() for ln in reversed(text.splitlines()) if ln.strip()), "")


@dataclass
class CommitRun:
    """The work of one commit (module docstring), a callable ``work(sha) -> Outcome``.

    repo: the git repository; history: the DB as ``--history`` takes it; run_options: what
    ``phong-validate run`` gets besides -o / --history / --commit / --branch (scenes included);
    branch: recorded as the runs' branch (None: the commit's own branch is unknown, none recorded);
    env_dir / env_mode: the builds' environments (validation.builds.environment); retry_failed:
    run again a commit recorded as failed; timeout_s: a commit's run is stopped (and recorded as failed) after it;
    logs: a folder for each commit's log (install and run output), or None; collect: run without
    ``--history`` and return the report's files (validation.cluster.backfill records them)."""
    repo: str
    history: str
    run_options: list[str]
    branch: str | None = None
    env_dir: str | None = None
    env_mode: str = "shared"
    retry_failed: bool = False
    timeout_s: float | None = None
    logs: str | None = None
    collect: bool = False                # a cluster worker's: return the report, record nothing (Outcome)

    # ---- which machine this is
    def _backend(self) -> str:
        opts = self.run_options
        for i, o in enumerate(opts):
            if o == "--backend" and i + 1 < len(opts):
                return opts[i + 1]
            if o.startswith("--backend="):
                return o.split("=", 1)[1]
        return "llvm"

    def _machine(self) -> dict:
        return machine_environment()["machine"]

    def recorded(self, sha: str, machine: dict | None = None) -> tuple[int, str | None] | None:
        """(run id, failure) of this commit's newest run on this machine (or ``machine``), or None."""
        mine = machine or self._machine()
        h = open_history(self.history)
        try:
            with h.transaction() as conn:
                runs = schema.runs.c
                rows = conn.execute(sa.select(runs.id, runs.machine, runs.settings, runs.failure)
                                    .where(runs.commit_sha == sha).order_by(runs.id.desc())).all()
        finally:
            h.close()
        for rid, machine, settings, failure in rows:
            machine, settings = machine or {}, settings or {}
            if (machine.get("processor"), machine.get("cpu_count")) == (mine["processor"], mine["cpu_count"]) \
                    and settings.get("backend", "llvm") == self._backend():
                return int(rid), failure
        return None

    def record_failure(self, sha: str, why: str, status: int, seconds: float, command: list[str],
                       env: dict | None = None) -> int:
        """A failed run of ``sha`` (on the machine of ``env``, default this one's): a row with
        ``failure`` and no scenes (a gap)."""
        env = env or machine_environment()
        backend = self._backend()
        h = open_history(self.history)
        try:
            with h.transaction() as conn:
                return int(conn.execute(sa.insert(schema.runs).values(
                    created=utc_now(), recorded=utc_now(), commit_sha=sha, branch=self.branch, dirty=False,
                    machine_key=machine_key(env, backend), machine=env["machine"], versions=env["versions"],
                    settings={"backend": backend, "run_options": masked(self.run_options)},
                    command=masked(command), report=None,
                    exit_status=status, seconds=seconds, failure=why[:2000])).inserted_primary_key[0])
        finally:
            h.close()

    # ---- the work
    def _subject(self, sha: str) -> str:
        return git(["show", "-s", "--format=%s", sha], self.repo) or ""

    def record_report(self, doc: dict, folder: Path) -> int:
        """A report (:func:`report_of`) recorded into the history: its run id."""
        history = open_history(self.history)
        try:
            return record_run(history, doc, folder)
        finally:
            history.close()

    def skipped(self, sha: str, machine: dict | None = None, t0: float | None = None,
                subject: str | None = None) -> Outcome | None:
        """The "skipped" outcome of a commit recorded on this machine (or ``machine``) before,
        a failed one too unless ``retry_failed``; None when it is to run."""
        done = self.recorded(sha, machine)
        if done is None or (done[1] is not None and self.retry_failed):
            return None
        what = "already recorded" if done[1] is None else "recorded as failed before"
        return Outcome(sha, "skipped", done[0], f"{what}: run {done[0]}",
                       time.perf_counter() - t0 if t0 is not None else 0.0,
                       self._subject(sha) if subject is None else subject)

    def __call__(self, sha: str) -> Outcome:
        t0 = time.perf_counter()
        subject = self._subject(sha)
        skipped = None if self.collect else self.skipped(sha, t0=t0, subject=subject)   # collecting: the client looked
        if skipped is not None:
            return skipped
        log_path = Path(self.logs) / f"{sha[:12]}.log" if self.logs else None
        if log_path is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
        env_dir = Path(self.env_dir) if self.env_dir else _default_env_dir()
        with open(log_path, "w") if log_path else open(os.devnull, "w") as log:
            try:
                with checked_out(self.repo, sha, env_dir, self.env_mode, log) as build:
                    return self._run(build, t0, subject)
            except BuildError as e:             # not checked out, or no environment
                return self._failed(sha, str(e), -1, t0, [], subject)

    def _run(self, build: Build, t0: float, subject: str) -> Outcome:
        sha, report, handed = build.commit, build.scratch / "report", build.scratch / "run-id.json"
        args = ["-m", "validation", "run", *self.run_options, "-o", str(report), "--commit", sha,
                *(["--branch", self.branch] if self.branch else [])]
        command = [str(build.python), *args]
        env = {"PHONG_CACHE": str(cache_dir())}
        if shared_by():                      # a LocalCluster's worker: the run's machine key must say so
            env[SHARED_BY_ENV] = str(shared_by())
        if not self.collect:                 # the history through the environment, never argv (module docstring)
            env |= {HISTORY_ENV: self.history, RUN_ID_ENV: str(handed)}
        try:
            p = build.run(args, env=env, hidden=(HISTORY_ENV, RUN_ID_ENV), timeout=self.timeout_s)
        except subprocess.TimeoutExpired:
            return self._failed(sha, f"the run took longer than {self.timeout_s:g} s", -1, t0, command, subject)
        reported = p.returncode in (0, 1) and (report / "metrics.json").is_file()
        if self.collect and reported:
            return Outcome(sha, "collected", None, f"exit status {p.returncode}", time.perf_counter() - t0,
                           subject, files=_report_bytes(report), exit_status=p.returncode)
        run_id = _handed_back(handed) if p.returncode in (0, 1) and not self.collect else None
        if run_id is None and reported and not self.collect:   # code older than the hand-back: recorded here
            try:
                doc = report_of(report)
            except HistoryError as e:
                return self._failed(sha, str(e), -1, t0, command, subject)
            run_id = self.record_report(doc, report)
        if run_id is not None:
            return Outcome(sha, "recorded", run_id, f"exit status {p.returncode}", time.perf_counter() - t0, subject)
        why = _last_line(p.stderr) or _last_line(p.stdout) or "no output"
        return self._failed(sha, f"the run exited {p.returncode}: {why}", p.returncode, t0, command, subject)

    def _failed(self, sha, why, status, t0, command, subject) -> Outcome:
        seconds = time.perf_counter() - t0
        command = masked([str(c) for c in command])
        if self.collect:
            return Outcome(sha, "failed", None, why, seconds, subject, env=machine_environment(), command=command,
                           exit_status=status)
        run_id = self.record_failure(sha, why, status, seconds, command)
        return Outcome(sha, "failed", run_id, why, seconds, subject)


def _report_bytes(folder: Path) -> dict[str, bytes]:
    """A report's metrics.json and the EXR files the history records, by path relative to ``folder``."""
    doc = read_document(folder)
    paths = [folder / "metrics.json", *report_files(doc, folder).values()]
    return {str(p.relative_to(folder)): p.read_bytes() for p in paths if p.is_file()}


def _default_env_dir() -> Path:
    return cache_dir() / "history-envs"
