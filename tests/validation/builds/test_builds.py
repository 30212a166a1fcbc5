"""validation.builds on a real git repository of two commits (a file that differs, a pyproject.toml
without dependencies, so no environment installs anything): git's answers, a build's worktree,
environment and child process, two builds side by side, what a failure says, and the leftovers of
a killed process removed."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from validation.builds.build import checked_out, folder_prefix, remove_leftovers
from validation.builds.environment import dependencies
from validation.builds.git import git, is_work_tree, run_git
from validation.builds.worktree import worktrees
from validation.errors import BuildError

GIT_ENV = {"GIT_AUTHOR_NAME": "Test", "GIT_AUTHOR_EMAIL": "test@example.org", "GIT_COMMITTER_NAME": "Test",
           "GIT_COMMITTER_EMAIL": "test@example.org"}
PYPROJECT = '[project]\nname = "tiny"\nversion = "0"\nrequires-python = ">=3.11"\ndependencies = []\n'
#: what the child prints: where it runs, the file of its commit, the variables the test looks at
PROBE = ("import json, os, sys; print(json.dumps({'cwd': os.getcwd(), 'which': open('which.txt').read(), "
         "'prefix': sys.prefix, 'secret': os.environ.get('TINY_SECRET'), 'hidden': os.environ.get('TINY_HIDDEN'), "
         "'pythonpath': os.environ.get('PYTHONPATH')}))")


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                          env=dict(os.environ, **GIT_ENV)).stdout.strip()


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    if shutil.which("git") is None:
        pytest.skip("needs git")
    repo = tmp_path_factory.mktemp("builds") / "repo"
    repo.mkdir()
    _git(repo, "init", "-q", "-b", "main")
    (repo / "pyproject.toml").write_text(PYPROJECT)
    shas = []
    for which in ("first", "second"):
        (repo / "which.txt").write_text(which)
        _git(repo, "add", "-A")
        _git(repo, "commit", "-q", "-m", which)
        shas.append(_git(repo, "rev-parse", "HEAD"))
    return repo, shas


def test_git_answers_none_or_a_status_never_an_exception(repo, tmp_path):
    repo, (first, second) = repo
    assert git(["rev-parse", "HEAD"], repo) == second
    assert git(["show", "-s", "--format=%s", first], repo) == "first"
    assert git(["rev-parse", "--verify", "--quiet", "nosuchref^{commit}"], repo) is None
    assert git(["cat-file", "--batch-check=%(objecttype)"], repo, input=f"{first}\n") == "commit"
    assert is_work_tree(repo) and not is_work_tree(tmp_path)
    missing = run_git(["status"], tmp_path / "no-such-folder")
    assert missing.returncode == 127 and "cannot run git in" in missing.stderr


def test_a_build_runs_its_commit_in_its_worktree_and_environment(repo, tmp_path, monkeypatch):
    repo, (first, second) = repo
    monkeypatch.setenv("PYTHONPATH", "/nonexistent/caller")
    monkeypatch.setenv("TINY_HIDDEN", "the caller's")
    log_path = tmp_path / "build.log"
    with open(log_path, "w") as log, checked_out(repo, first, tmp_path / "envs", log=log) as a, \
            checked_out(repo, second, tmp_path / "envs", log=log) as b:
        assert a.tree != b.tree and a.tree.parent.name.startswith(folder_prefix(first))
        assert (a.how, b.how) == ("made", "reused")              # one dependency set: one environment
        assert a.python == b.python and a.python.is_file()
        assert len(worktrees(repo)) == 3                         # the main work tree and the two builds
        outs = [json.loads(x.run(["-c", PROBE], env={"TINY_SECRET": "s"}, hidden=("TINY_HIDDEN",)).stdout)
                for x in (a, b)]
        assert [o["which"] for o in outs] == ["first", "second"]
        assert outs[0]["cwd"] == str(a.tree) and outs[0]["prefix"] == str(a.python.parent.parent)
        assert (outs[0]["secret"], outs[0]["hidden"], outs[0]["pythonpath"]) == ("s", None, None)
        assert a.scratch.is_dir() and a.scratch.parent == a.tree.parent
        folders = (a.tree.parent, b.tree.parent)
    assert not any(f.exists() for f in folders)                  # worktrees and folders removed
    assert worktrees(repo) == [repo]
    logged = log_path.read_text()
    assert logged.count("$ ") == 2 and "(made)" in logged and "(reused)" in logged
    envs = [e for e in (tmp_path / "envs").iterdir() if e.is_dir()]
    assert len(envs) == 1 and json.loads((envs[0] / ".ready").read_text())["installed"] == []


def test_a_build_that_cannot_be_made_says_why(repo, tmp_path):
    repo, _ = repo
    with pytest.raises(BuildError, match=r"^git worktree add failed: fatal: invalid reference: nosuchref$"):
        with checked_out(repo, "nosuchref", tmp_path / "envs"):
            pass
    with pytest.raises(ValueError, match="mode: expected one of"):
        with checked_out(repo, "HEAD", tmp_path / "envs", mode="shared-ish"):
            pass
    assert worktrees(repo) == [repo]                             # removed although the environment failed
    (tmp_path / "bad.toml").write_text("[project]\ndependencies = 3\n")
    with pytest.raises(BuildError, match=r"^bad.toml: \[project\] dependencies is not a list of strings$"):
        dependencies(tmp_path / "bad.toml")


def test_what_a_killed_process_left_is_removed(repo, tmp_path):
    repo, (first, second) = repo
    left = tmp_path / f"{folder_prefix(first)}killed" / "tree"     # as checked_out names it
    left.parent.mkdir()
    _git(repo, "worktree", "add", "--detach", str(left), first)
    other = tmp_path / "someone-else" / "tree"
    _git(repo, "worktree", "add", "--detach", str(other), second)
    assert remove_leftovers(repo, [second]) == 0                 # not a build of that commit
    assert remove_leftovers(repo, [first]) == 1
    assert not left.parent.exists() and other.is_dir() and worktrees(repo) == [repo, other]
    _git(repo, "worktree", "remove", "--force", str(other))


def test_a_build_s_run_is_stopped_after_its_timeout(repo, tmp_path):
    repo, (first, _) = repo
    with checked_out(repo, first, tmp_path / "envs") as a, pytest.raises(subprocess.TimeoutExpired):
        a.run(["-c", "import time; time.sleep(30)"], timeout=0.5)
    assert not a.tree.parent.exists() and worktrees(repo) == [repo]
