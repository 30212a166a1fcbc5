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
2. ``git worktree add --detach`` the commit into a temporary folder;
3. its environment (:func:`environment`): a virtual environment per distinct set of dependencies
   (``[project] dependencies`` and ``requires-python`` of the commit's pyproject.toml), made once
   under ``env_dir`` and reused by every commit with the same set, as ``asv run A..B`` does. In
   the default mode, ``shared``, the environment sees the packages of the one running the backfill
   (a .pth file naming its site-packages), so a commit whose dependencies are this checkout's
   installs nothing; where they differ, ``pip install`` puts that commit's dependencies into its
   environment, ahead of the shared ones (that needs the package index). ``isolated`` shares
   nothing: every environment installs all of its dependencies. The commit's own code is never
   installed: the run starts in its worktree (``python -m validation``), whose packages come first;
4. ``python -m validation run RUN_OPTIONS -o TMP --history DB --commit SHA --branch B`` in a
   subprocess, in the worktree (relative scene paths are the commit's own files);
5. a commit whose environment cannot be made, or whose run exits with neither 0 nor 1 (a crash,
   an option that code does not know) or records nothing, is recorded as a failed run: a row with
   the reason in ``failure`` and no scenes (the dashboard's gap), never fatal to the backfill;
6. the worktree is removed, whatever happened (a killed run too: ``git worktree prune``).

A run is recorded by the commit's own code in one transaction, so Ctrl-C (the child is killed with
the parent) leaves the commits done before it recorded and nothing of the one it interrupted.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import sqlalchemy as sa

from validation.clock import utc_now
from validation.errors import HistoryError
from validation.history import schema
from validation.history.database import open_history
from validation.history.record import read_document, report_files
from validation.history.settings import ENV_MODES, RESERVED_OPTIONS
from validation.machine import SHARED_BY_ENV, machine_key, shared_by
from validation.machine import environment as machine_environment
from validation.progress import rich_progress
from validation.store import cache_dir, json_digest

__all__ = ["Outcome", "Backfill", "CommitRun", "backfill", "line", "remove_worktrees", "environment", "dependencies",
           "ENV_MODES", "RESERVED_OPTIONS"]

_RECORDED = re.compile(r"history: recorded run (\d+)")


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


# --------------------------------------------------------------------------- environments

def dependencies(pyproject: Path) -> dict:
    """{"requires_python", "dependencies"} of a pyproject.toml (HistoryError when unreadable)."""
    try:
        doc = tomllib.loads(pyproject.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise HistoryError(f"{pyproject.name}: cannot read it ({e})") from None
    project = doc.get("project") or {}
    deps = project.get("dependencies") or []
    if not isinstance(deps, list) or not all(isinstance(d, str) for d in deps):
        raise HistoryError(f"{pyproject.name}: [project] dependencies is not a list of strings")
    return {"requires_python": project.get("requires-python"), "dependencies": sorted(deps)}


def _own_dependencies() -> dict | None:
    """The dependencies of the checkout running the backfill (its pyproject.toml), if it has one."""
    here = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        return dependencies(here) if here.is_file() else None
    except HistoryError:
        return None


def _site_packages() -> list[str]:
    """The running environment's site-packages folders (shared with the backfill's environments)."""
    paths = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    return list(dict.fromkeys(p for p in paths if os.path.isdir(p)))


def _pip(env: Path, args: list[str], log) -> None:
    cmd = [sys.executable, "-m", "pip", "--python", str(env / "bin" / "python"), "--disable-pip-version-check",
           "install", "-q", *args]
    p = subprocess.run(cmd, capture_output=True, text=True)
    log.write(f"$ {' '.join(cmd)}\n{p.stdout}{p.stderr}\n")
    if p.returncode != 0:
        last = next((ln for ln in reversed((p.stderr or p.stdout).splitlines()) if ln.strip()), "")
        raise HistoryError(f"pip install exited {p.returncode}: {last.strip()}")


def environment(worktree: Path, env_dir: Path, mode: str = "shared", log=None) -> tuple[Path, str]:
    """(the environment's python, how it was got: "reused" | "made" | "made, N dependencies
    installed") for the commit checked out in ``worktree`` (module docstring); HistoryError when
    it cannot be made (the half-made one is removed)."""
    if mode not in ENV_MODES:
        raise ValueError(f"mode: expected one of {ENV_MODES}, got {mode!r}")
    deps = dependencies(worktree / "pyproject.toml")
    py = f"{sys.version_info.major}.{sys.version_info.minor}"
    own = _own_dependencies() if mode == "shared" else None
    install = [] if own is not None and own["dependencies"] == deps["dependencies"] else deps["dependencies"]
    key = json_digest([mode, py, sys.prefix if mode == "shared" else "", install])[:16]
    env = env_dir / f"{mode}-py{py}-{key}"
    python = env / "bin" / "python"
    env_dir.mkdir(parents=True, exist_ok=True)
    log = log or open(os.devnull, "w")  # noqa: SIM115 - closed with the process; a sink when no log is kept
    with open(env_dir / f"{env.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)               # two backfills (or workers) make one environment once
        if (env / ".ready").is_file():
            return python, "reused"
        shutil.rmtree(env, ignore_errors=True)
        try:
            subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True,
                           capture_output=True, text=True)
            site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                       check=True, capture_output=True, text=True).stdout.strip())
            if mode == "shared":
                (site / "_phong_validate_shared.pth").write_text("".join(f"{p}\n" for p in _site_packages()))
            if install:
                _pip(env, install, log)
        except (OSError, subprocess.CalledProcessError, HistoryError) as e:
            shutil.rmtree(env, ignore_errors=True)
            why = e.stderr.strip().splitlines()[-1] if isinstance(e, subprocess.CalledProcessError) and e.stderr \
                else str(e)
            raise HistoryError(f"cannot make the environment: {why}") from None
        (env / ".ready").write_text(json.dumps({"mode": mode, "python": py, "installed": install}, indent=1))
    return python, "made" + (f", {len(install)} dependencies installed" if install else "")


# --------------------------------------------------------------------------- one commit

def _git(repo: Path, args: list[str], check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=check, timeout=300)


def _last_line(text: str) -> str:
    return next((ln.strip() for ln in reversed(text.splitlines()) if ln.strip()), "")


@dataclass
class CommitRun:
    """The work of one commit (module docstring), a callable ``work(sha) -> Outcome``.

    repo: the git repository; history: the DB as ``--history`` takes it; run_options: what
    ``phong-validate run`` gets besides -o / --history / --commit / --branch (scenes included);
    branch: recorded as the runs' branch (None: the commit's own branch is unknown, none recorded);
    env_dir / env_mode: the environments (:func:`environment`); retry_failed: run again a commit
    recorded as failed; timeout_s: a commit's run is stopped (and recorded as failed) after it;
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
                    settings={"backend": backend, "run_options": self.run_options}, command=command, report=None,
                    exit_status=status, seconds=seconds, failure=why[:2000])).inserted_primary_key[0])
        finally:
            h.close()

    # ---- the work
    def _subject(self, sha: str) -> str:
        p = _git(Path(self.repo), ["show", "-s", "--format=%s", sha], check=False)
        return p.stdout.strip() if p.returncode == 0 else ""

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
        with (open(log_path, "w") if log_path else open(os.devnull, "w")) as log, \
                tempfile.TemporaryDirectory(prefix=_tmp_prefix(sha)) as tmp:
            return self._run(sha, Path(tmp), log, t0, subject)

    def _run(self, sha: str, tmp: Path, log, t0: float, subject: str) -> Outcome:
        repo, tree = Path(self.repo), tmp / "tree"
        record = [] if self.collect else ["--history", self.history]
        command = [sys.executable, "-m", "validation", "run", *self.run_options, "-o", str(tmp / "report"),
                   *record, "--commit", sha, *(["--branch", self.branch] if self.branch else [])]
        try:
            with _worktrees_locked(repo):
                add = _git(repo, ["worktree", "add", "--detach", "--force", str(tree), sha], check=False)
            if add.returncode != 0:
                return self._failed(sha, f"git worktree add failed: {_last_line(add.stderr)}", -1, t0, [], subject)
            try:
                env_dir = Path(self.env_dir) if self.env_dir else _default_env_dir()
                python, how = environment(tree, env_dir, self.env_mode, log)
            except HistoryError as e:
                return self._failed(sha, f"install failed: {e}", -1, t0, [], subject)
            command[0] = str(python)
            log.write(f"environment {python.parent.parent} ({how})\n$ {' '.join(command)}\n")
            log.flush()
            env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PHONG_CACHE": str(cache_dir())}
            if shared_by():                  # a LocalCluster's worker: the run's machine key must say so
                env[SHARED_BY_ENV] = str(shared_by())
            try:
                p = subprocess.run(command, cwd=tree, capture_output=True, text=True, env=env, timeout=self.timeout_s)
            except subprocess.TimeoutExpired:
                return self._failed(sha, f"the run took longer than {self.timeout_s:g} s", -1, t0, command, subject)
            log.write(p.stdout + p.stderr)
            if self.collect and p.returncode in (0, 1) and (tmp / "report" / "metrics.json").is_file():
                return Outcome(sha, "collected", None, f"exit status {p.returncode}", time.perf_counter() - t0,
                               subject, files=_report_bytes(tmp / "report"), exit_status=p.returncode)
            m = _RECORDED.search(p.stdout)
            if p.returncode in (0, 1) and m:
                return Outcome(sha, "recorded", int(m.group(1)), f"exit status {p.returncode}",
                               time.perf_counter() - t0, subject)
            why = _last_line(p.stderr) or _last_line(p.stdout) or "no output"
            return self._failed(sha, f"the run exited {p.returncode}: {why}", p.returncode, t0, command, subject)
        finally:
            _remove_trees(repo, [tree])

    def _failed(self, sha, why, status, t0, command, subject) -> Outcome:
        seconds = time.perf_counter() - t0
        command = [str(c) for c in command]
        if self.collect:
            return Outcome(sha, "failed", None, why, seconds, subject, env=machine_environment(), command=command,
                           exit_status=status)
        run_id = self.record_failure(sha, why, status, seconds, command)
        return Outcome(sha, "failed", run_id, why, seconds, subject)


@contextlib.contextmanager
def _worktrees_locked(repo: Path):
    """Adding, removing and pruning worktrees of ``repo`` one process at a time (the backfills or
    cluster workers of one machine): a prune beside a half-made worktree could drop it."""
    common = _git(repo, ["rev-parse", "--git-common-dir"], check=False).stdout.strip()
    folder = (repo / common) if common else repo
    try:
        lock = open(folder / "phong-worktrees.lock", "w")  # noqa: SIM115 - held for the block
    except OSError:                       # a read-only repository: git's own locks are all there is
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _tmp_prefix(sha: str) -> str:
    """The name of a commit's temporary folder (its worktree is ``tree`` inside) begins so."""
    return f"phong-history-{sha[:12]}-"


def _remove_trees(repo: Path, trees) -> None:
    """``git worktree remove --force`` each of ``trees``, then prune, under the worktree lock."""
    with contextlib.suppress(OSError, subprocess.SubprocessError), _worktrees_locked(repo):
        for tree in trees:
            _git(repo, ["worktree", "remove", "--force", str(tree)], check=False)
        _git(repo, ["worktree", "prune"], check=False)


def remove_worktrees(repo, shas) -> int:
    """Remove the worktrees that runs of ``shas`` left in ``repo`` (a worker killed inside
    :class:`CommitRun`, its ``finally`` never run: a LocalCluster closed on Ctrl-C), their
    temporary folders too where they are on this machine; how many."""
    repo = Path(repo)
    prefixes = tuple(_tmp_prefix(sha) for sha in shas)
    if not prefixes:
        return 0
    try:
        listing = _git(repo, ["worktree", "list", "--porcelain"], check=False).stdout
    except (OSError, subprocess.SubprocessError):
        return 0
    trees = [Path(ln[len("worktree "):]) for ln in listing.splitlines() if ln.startswith("worktree ")]
    trees = [t for t in trees if t.parent.name.startswith(prefixes)]
    _remove_trees(repo, trees)
    for t in trees:
        shutil.rmtree(t.parent, ignore_errors=True)
    return len(trees)


def _report_bytes(folder: Path) -> dict[str, bytes]:
    """A report's metrics.json and the EXR files the history records, by path relative to ``folder``."""
    doc = read_document(folder)
    paths = [folder / "metrics.json", *report_files(doc, folder).values()]
    return {str(p.relative_to(folder)): p.read_bytes() for p in paths if p.is_file()}


def _default_env_dir() -> Path:
    return cache_dir() / "history-envs"
