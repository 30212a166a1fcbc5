"""What BASE and NEW of ``phong-validate compare`` name, and the commit a run records.

A name is tried as, in order:

1. a report folder (it holds metrics.json): the run it reports, images from its EXR files;
2. a run id of the history (digits, where the history has that run; a failed commit's run, a
   backfill's gap, is refused);
3. a git ref of the code's repository (``main``, ``HEAD~1``, a SHA, a tag): the newest run recorded
   for that commit, else for its nearest ancestor with one (up to ANCESTORS commits back), runs of
   the other side's machine first, then runs of a clean work tree;
4. a commit SHA prefix or a branch name as the history recorded them (``--commit`` / ``--branch``
   of a run made elsewhere): the newest such run, the other side's machine first.

A name that is none of these is a HistoryError (exit status 2) that says what was tried.
The code's repository is the git work tree the harness runs from (else the current folder's:
validation.builds.git.code_repository).
"""
from __future__ import annotations

import re
from pathlib import Path

import sqlalchemy as sa

from validation.builds.git import git
from validation.errors import HistoryError
from validation.history import schema
from validation.history.record import Run, load_run, read_report

__all__ = ["resolve", "code_source", "ANCESTORS"]

ANCESTORS = 200
_HEX = re.compile(r"[0-9a-fA-F]{4,64}")


def code_source(commit: str | None = None, branch: str | None = None) -> dict:
    """{"commit", "branch", "dirty"} of the code that runs: as given (a commit git knows is written
    in full), else git's HEAD, its branch and whether tracked files have uncommitted changes
    (None where unknown: no git, or a given commit that is not HEAD)."""
    head = git(["rev-parse", "HEAD"])
    full = git(["rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}"]) if commit else head
    commit = full or commit
    if branch is None and head is not None:
        name = git(["rev-parse", "--abbrev-ref", "HEAD"])
        branch = name if name and name != "HEAD" else None
    dirty = None
    if head is not None and commit == head:
        status = git(["status", "--porcelain", "--untracked-files=no"])
        dirty = None if status is None else bool(status)
    return {"commit": commit, "branch": branch, "dirty": dirty}


def _order(prefer_machine: str | None):
    first = sa.case((schema.runs.c.machine_key == prefer_machine, 0), else_=1) if prefer_machine else sa.literal(0)
    clean = sa.case((schema.runs.c.dirty.is_(True), 1), else_=0)
    return [first, clean, schema.runs.c.id.desc()]


def _newest(history, where, prefer_machine) -> int | None:
    """The newest run that ``where`` selects (a failed run, a backfill's gap, is no run to compare)."""
    where = sa.and_(where, schema.runs.c.failure.is_(None))
    with history.transaction() as conn:
        row = conn.execute(sa.select(schema.runs.c.id).where(where).order_by(*_order(prefer_machine)).limit(1)).first()
    return None if row is None else int(row[0])


def _by_git(name: str, history, prefer_machine) -> tuple[int | None, str | None]:
    """(run id, the commit it was recorded for) of a git ref, or (None, None)."""
    sha = git(["rev-parse", "--verify", "--quiet", f"{name}^{{commit}}"])
    if sha is None:
        return None, None
    commits = (git(["rev-list", f"--max-count={ANCESTORS}", sha]) or sha).split()
    with history.transaction() as conn:
        runs = schema.runs.c
        found = {c for (c,) in conn.execute(sa.select(runs.commit_sha).distinct()
                                            .where(runs.commit_sha.in_(commits), runs.failure.is_(None)))}
    for c in commits:
        if c in found:
            return _newest(history, schema.runs.c.commit_sha == c, prefer_machine), c
    return None, sha


def resolve(name: str, history=None, prefer_machine: str | None = None) -> Run:
    """The Run that ``name`` stands for (module docstring); ``history`` may be None for folders."""
    path = Path(name)
    if path.is_dir() and (path / "metrics.json").is_file():
        return read_report(path)
    if history is None:
        raise HistoryError(f"{name}: not a report folder (no {path / 'metrics.json'}), and no --history to "
                           f"look a run id or git ref up in")
    if name.isdigit() and _newest(history, schema.runs.c.id == int(name), None) is not None:
        return load_run(history, int(name))
    if name.isdigit():
        with history.transaction() as conn:
            failure = conn.execute(sa.select(schema.runs.c.failure).where(schema.runs.c.id == int(name))).scalar()
        if failure:
            raise HistoryError(f"{name}: run {name} of {history.where} records a commit that failed ({failure}): "
                               f"nothing to compare")
    run_id, commit = _by_git(name, history, prefer_machine)
    if run_id is not None:
        run = load_run(history, run_id)
        if commit != git(["rev-parse", "--verify", "--quiet", f"{name}^{{commit}}"]):
            run.where += f" (for {commit[:12]}, the nearest ancestor of {name} with a recorded run)"
        return run
    where = schema.runs.c.branch == name
    if _HEX.fullmatch(name):
        prefix = name.lower()
        sha = schema.runs.c.commit_sha
        # on SQLite a range as well: its LIKE is case-insensitive and so walks no index, and its
        # strings compare byte by byte (a SHA's hex digits all lie below "~"); a server's collation
        # may order "~" otherwise, so there the prefix alone
        prefixed = sa.and_(sha >= prefix, sha < prefix + "~", sha.startswith(prefix)) if history.is_sqlite \
            else sha.startswith(prefix)
        where = sa.or_(where, prefixed)
    run_id = _newest(history, where, prefer_machine)
    if run_id is not None:
        return load_run(history, run_id)
    tried = (f"git ref {name} is commit {commit[:12]}, but neither it nor its {ANCESTORS} nearest ancestors "
             f"have a run in {history.where}" if commit else
             f"not a report folder, a run id, a git ref, nor a commit or branch recorded in {history.where}")
    raise HistoryError(f"{name}: {tried}")
