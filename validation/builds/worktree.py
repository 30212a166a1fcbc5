"""A commit checked out into a git worktree of its own, removed whatever happens.

    with worktree(repo, sha, folder / "tree"):     # git worktree add --detach; remove + prune at the end
        ...
    remove_worktrees(repo, lambda tree: tree.parent.name.startswith("phong-build-"))   # what killed runs left

Adding, removing and pruning the worktrees of one repository happen one process at a time (the
backfills or cluster workers of one machine take a lock in the repository's git folder): a prune
beside a half-made worktree could drop it. A worktree that cannot be added raises BuildError with
git's last line.
"""
from __future__ import annotations

import contextlib
import fcntl
from pathlib import Path

from validation.builds.git import git, run_git
from validation.errors import BuildError

__all__ = ["worktree", "remove_trees", "remove_worktrees", "worktrees"]


@contextlib.contextmanager
def _locked(repo: Path):
    """The worktrees of ``repo`` changed by one process at a time (module docstring)."""
    common = git(["rev-parse", "--git-common-dir"], repo, timeout=300)
    folder = (repo / common) if common else repo
    try:
        lock = open(folder / "phong-worktrees.lock", "w")  # noqa: SIM115 - held for the block
    except OSError:                       # a read-only repository: git's own locks are all there is
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _last_line(text: str) -> str:
    return next((ln.strip() for ln in reversed(text.splitlines()) if ln.strip()), "")


@contextlib.contextmanager
def worktree(repo: Path | str, commit: str, tree: Path | str):
    """``commit`` of ``repo`` checked out (detached) at ``tree`` for the block, removed after it."""
    repo, tree = Path(repo), Path(tree)
    with _locked(repo):
        add = run_git(["worktree", "add", "--detach", "--force", str(tree), commit], repo)
    if add.returncode != 0:
        raise BuildError(f"git worktree add failed: {_last_line(add.stderr)}")
    try:
        yield tree
    finally:
        remove_trees(repo, [tree])


def remove_trees(repo: Path | str, trees) -> None:
    """``git worktree remove --force`` each of ``trees``, then prune, under the worktree lock."""
    repo = Path(repo)
    with _locked(repo):
        for tree in trees:
            run_git(["worktree", "remove", "--force", str(tree)], repo)
        run_git(["worktree", "prune"], repo)


def worktrees(repo: Path | str) -> list[Path]:
    """The worktrees git lists for ``repo`` (its main work tree first)."""
    listing = git(["worktree", "list", "--porcelain"], Path(repo), timeout=300) or ""
    return [Path(ln[len("worktree "):]) for ln in listing.splitlines() if ln.startswith("worktree ")]


def remove_worktrees(repo: Path | str, which) -> list[Path]:
    """Remove the worktrees of ``repo`` for which ``which(tree)`` is true (those a killed process
    left: its ``finally`` never ran); the ones removed."""
    trees = [t for t in worktrees(repo) if which(t)]
    if trees:
        remove_trees(repo, trees)
    return trees
