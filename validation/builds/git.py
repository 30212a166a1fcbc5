"""Running git: the one way the harness calls it.

    git(["rev-parse", "HEAD"])                    # '3f2a...' (stripped stdout), or None
    run_git(["worktree", "add", ...], repo)       # the CompletedProcess, stderr for the message
    code_repository()                             # the work tree the harness runs from

git runs in ``repo``, by default the code's repository (:func:`code_repository`: the git work tree
the harness's own files are in, else the current folder). A missing git, a folder that is no
repository or an unknown ref is never an exception here: :func:`git` answers None and
:func:`run_git` a CompletedProcess whose non-zero status and stderr say why (127: no git; 124: it
ran past ``timeout``).
"""
from __future__ import annotations

import functools
import subprocess
from pathlib import Path

__all__ = ["git", "run_git", "code_repository", "is_work_tree"]


def run_git(args: list[str], repo: Path | str | None = None, *, input: str | None = None,  # noqa: A002
            timeout: float = 300) -> subprocess.CompletedProcess:
    """``git ARGS`` in ``repo`` (default: the code's repository), ``input`` on its stdin."""
    cwd = Path(repo) if repo is not None else code_repository()
    cmd = ["git", *args]
    try:
        return subprocess.run(cmd, cwd=cwd, input=input, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return subprocess.CompletedProcess(cmd, 124, "", f"git {args[0] if args else ''} took over {timeout:g} s")
    except OSError as e:                  # no git, or no such folder
        return subprocess.CompletedProcess(cmd, 127, "", f"cannot run git in {cwd}: {e.strerror or e}")


def git(args: list[str], repo: Path | str | None = None, *, input: str | None = None,  # noqa: A002
        timeout: float = 60) -> str | None:
    """``git ARGS`` in ``repo``: its stripped stdout, or None (no git, not a repository, an
    unknown ref: any non-zero status)."""
    p = run_git(args, repo, input=input, timeout=timeout)
    return p.stdout.strip() if p.returncode == 0 else None


def is_work_tree(folder: Path | str) -> bool:
    """Whether ``folder`` is inside a git work tree."""
    return git(["rev-parse", "--is-inside-work-tree"], folder) == "true"


@functools.cache
def code_repository() -> Path:
    """The git work tree the harness's own files are in, else the current folder."""
    here = Path(__file__).resolve().parents[2]
    return here if is_work_tree(here) else Path.cwd()
