"""The commit graph as the dashboard and the backfill read it (git, in the code's repository or
another one).

    line = first_parent_line("main", repo)       # [oldest, ..., main's tip]: the first-parent line
    info = commit_info(["3f2a...", ...], repo)   # {sha: CommitInfo(subject, date, author)}; unknown ones left out
    commits_of_range("v1..main", repo)           # the range's first-parent commits, oldest first
    branch_of_range("v1..main", repo)            # 'main': B of A..B where it is a branch, else None

The first-parent line is what a branch's own history is: on main, one commit per merge (the merge
itself, never the commits of the merged branch), as ``git log --first-parent`` shows it. A series
over commits is ordered along it (validation.history.series). Every function answers None or
leaves a commit out where git is missing, the folder is no repository or a commit is unknown.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from validation.builds.git import git
from validation.errors import HistoryError

__all__ = ["CommitInfo", "first_parent_line", "commit_info", "commits_of_range", "branch_of_range", "fork_point"]

_SEP = "\x1f"


@dataclass(frozen=True)
class CommitInfo:
    sha: str
    subject: str
    date: str           # the committer date, ISO 8601
    author: str


def first_parent_line(ref: str, repo: Path | None = None) -> list[str] | None:
    """The first-parent line ending at ``ref``, oldest commit first (None: no such ref, no git)."""
    out = git(["rev-list", "--first-parent", "--reverse", f"{ref}^{{commit}}", "--"], repo)
    return None if out is None else out.split()


def fork_point(ref: str, sha: str, repo: Path | None = None) -> str | None:
    """The newest common ancestor of ``ref`` and ``sha`` (where a branch left the line), or None."""
    return git(["merge-base", ref, sha], repo)


def _known(shas: list[str], repo: Path | None) -> dict[str, str]:
    """{given: full sha} of the given names that are commits of the repository."""
    if not shas:
        return {}
    out = git(["cat-file", "--batch-check=%(objectname) %(objecttype)"], repo,
              input="".join(f"{s}^{{commit}}\n" for s in shas))
    known = {}
    for given, line in zip(shas, (out or "").splitlines(), strict=False):
        parts = line.split()
        if len(parts) == 2 and parts[1] == "commit":
            known[given] = parts[0]
    return known


def commit_info(shas, repo: Path | None = None) -> dict[str, CommitInfo]:
    """{sha as given: its subject, committer date and author} for the commits git knows."""
    shas = sorted({s for s in shas if s})
    known = _known(shas, repo)
    if not known:
        return {}
    fmt = _SEP.join(("%H", "%s", "%cI", "%an"))
    out = git(["show", "-s", "--no-walk=unsorted", f"--format={fmt}", *sorted(set(known.values())), "--"], repo)
    by_full = {}
    for line in (out or "").splitlines():
        parts = line.split(_SEP)
        if len(parts) == 4:
            by_full[parts[0]] = CommitInfo(*parts)
    return {given: by_full[full] for given, full in known.items() if full in by_full}


def commits_of_range(spec: str, repo: Path | None = None) -> list[str]:
    """The first-parent commits of ``A..B`` (or of a single commit), oldest first; HistoryError
    when git does not know the range."""
    if ".." in spec:
        a, b = spec.split("..", 1)
        if not a or not b or b.startswith("."):
            raise HistoryError(f"{spec}: expected a range A..B (or one commit)")
        for end in (a, b):
            if git(["rev-parse", "--verify", "--quiet", f"{end}^{{commit}}"], repo) is None:
                raise HistoryError(f"{spec}: {end} is not a commit of {repo or 'this repository'}")
        out = git(["rev-list", "--first-parent", "--reverse", f"{a}..{b}", "--"], repo)
    else:
        out = git(["rev-parse", "--verify", "--quiet", f"{spec}^{{commit}}"], repo)
        if out is None:
            raise HistoryError(f"{spec}: not a commit of {repo or 'this repository'}")
    return (out or "").split()


def branch_of_range(spec: str, repo: Path | None = None) -> str | None:
    """B of ``A..B`` where it names a branch of the repository (the branch a backfill records its
    runs under), else None (a SHA, a tag, ``HEAD~3``, or one commit alone)."""
    if ".." not in spec:
        return None
    b = spec.split("..", 1)[1]
    return b if git(["show-ref", "--verify", "--quiet", f"refs/heads/{b}"], repo) is not None else None
