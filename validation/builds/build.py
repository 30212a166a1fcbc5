"""A build: a commit checked out in a worktree of its own, with its environment, and what runs in it.

    with checked_out(repo, sha, env_dir, log=log) as build:          # BuildError: checkout or environment
        p = build.run(["-m", "validation", "run", "scenes", "-o", str(build.scratch / "report")],
                      env={"PHONG_VALIDATE_HISTORY": url}, timeout=600)

:func:`checked_out` makes a temporary folder (named ``phong-build-<sha>-...``: :func:`remove_leftovers`
finds those a killed process left), checks the commit out into ``tree`` inside it
(validation.builds.worktree), gets its environment (validation.builds.environment) and yields the
:class:`Build`; at the end the worktree and the folder are removed, whatever happened. A build's
``scratch`` folder is the caller's, for the outputs of its runs, removed with it.

:meth:`Build.run` runs the environment's python in the worktree, so the commit's own packages
come first: the caller's PYTHONPATH is left out of the child's environment, ``env`` is added to it,
and ``hidden`` names variables of the caller's that the child must not see. Secrets go to a child
through ``env``, never its arguments (another user's ``ps`` shows those); the command a log gets
is masked all the same (validation.masking). :meth:`Build.start` starts such a child and leaves it
running, to talk to over its stdin and stdout (a long-lived worker: validation.remeasure).
"""
from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from validation.builds.environment import environment
from validation.builds.worktree import remove_worktrees, worktree
from validation.errors import BuildError
from validation.masking import masked

__all__ = ["Build", "checked_out", "remove_leftovers", "folder_prefix"]


def folder_prefix(commit: str) -> str:
    """The name of a build's temporary folder (its worktree is ``tree`` inside) begins so."""
    return f"phong-build-{commit[:12]}-"


@dataclass(frozen=True)
class Build:
    """A checked-out commit with its environment (module docstring)."""
    repo: Path
    commit: str
    tree: Path                  # the worktree: the commit's files
    python: Path                # the environment's interpreter
    how: str                    # how the environment was got: "reused" | "made" | "made, N dependencies installed"
    scratch: Path               # the caller's folder, removed with the build
    log: object = None          # a text file that gets each command and its output, or None

    def _command(self, args: list[str], env: dict[str, str] | None, hidden: tuple[str, ...]):
        """The command line and the child's environment of ``python ARGS`` (module docstring)."""
        command = [str(self.python), *map(str, args)]
        child = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and k not in hidden} | (env or {})
        if self.log is not None:
            self.log.write(f"$ {' '.join(masked(command))}\n")
            self.log.flush()
        return command, child

    def run(self, args: list[str], *, env: dict[str, str] | None = None, hidden: tuple[str, ...] = (),
            timeout: float | None = None) -> subprocess.CompletedProcess:
        """``python ARGS`` in the worktree (module docstring): its CompletedProcess, stdout and
        stderr as text; subprocess.TimeoutExpired after ``timeout`` seconds (the child killed)."""
        command, child = self._command(args, env, hidden)
        p = subprocess.run(command, cwd=self.tree, capture_output=True, text=True, env=child, timeout=timeout)
        if self.log is not None:
            self.log.write(p.stdout + p.stderr)
        return p

    def start(self, args: list[str], *, env: dict[str, str] | None = None, hidden: tuple[str, ...] = (),
              stderr=None) -> subprocess.Popen:
        """``python ARGS`` started in the worktree as :meth:`run` would run it, a long-lived child
        to talk to: its stdin and stdout are text pipes, line-buffered; ``stderr`` a file or None
        (the caller's). The caller ends it."""
        command, child = self._command(args, env, hidden)
        return subprocess.Popen(command, cwd=self.tree, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=stderr, text=True, bufsize=1, env=child)


@contextlib.contextmanager
def checked_out(repo: Path | str, commit: str, env_dir: Path | str, mode: str = "shared", log=None):
    """The :class:`Build` of ``commit`` for the block (module docstring); BuildError when it cannot
    be checked out ("git worktree add failed: ...") or its environment cannot be made ("install
    failed: ...")."""
    repo = Path(repo)
    with tempfile.TemporaryDirectory(prefix=folder_prefix(commit)) as tmp, \
            worktree(repo, commit, Path(tmp) / "tree") as tree:
        try:
            python, how = environment(tree, Path(env_dir), mode, log)
        except BuildError as e:
            raise BuildError(f"install failed: {e}") from None
        if log is not None:
            log.write(f"environment {python.parent.parent} ({how})\n")
        scratch = Path(tmp) / "scratch"
        scratch.mkdir()
        yield Build(repo, commit, tree, python, how, scratch, log)


def remove_leftovers(repo: Path | str, commits) -> int:
    """Remove the builds of ``commits`` that a killed process left in ``repo`` (a cluster worker
    stopped inside :func:`checked_out`, its ``finally`` never run): their worktrees, and their
    folders where they are on this machine; how many."""
    prefixes = tuple(folder_prefix(c) for c in commits)
    if not prefixes:
        return 0
    trees = remove_worktrees(repo, lambda tree: tree.parent.name.startswith(prefixes))
    for t in trees:
        shutil.rmtree(t.parent, ignore_errors=True)
    return len(trees)
