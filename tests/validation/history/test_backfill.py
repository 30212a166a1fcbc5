"""`phong-validate history A..B` on a real git repository: this checkout's files committed into a
new repository, and commits on top of them that change the code:

    base   this checkout                       base2  a README line
    kd     phong/render.py reads every kd 2 % higher (the native side only)
    broken phong/render.py raises on import (the run cannot start)
    baddep pyproject.toml needs a dependency that cannot be installed

Each commit runs tiny-glossy with its own code, in its own worktree, in an environment shared by
the commits whose dependencies are this checkout's (made once, then reused). The backfill is
first interrupted by a real SIGINT while the second commit runs (what was recorded stays, nothing
of that commit, no worktree left); then run over the whole range (the recorded commit skipped,
the broken ones recorded as failed: gaps), then again (everything skipped).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sqlalchemy as sa

from tests.builders import ROOT
from tests.validation.history.conftest import phong_validate
from tests.validation.history.test_dashboard import GIT_ENV
from validation.history import schema as t
from validation.history.database import open_history

RUN = ["tests/validation/scenes/tiny-glossy.toml", "--spp", "32", "--supersample", "4", "--timing-runs", "3"]
KD_PATCH = '''

_material_params = material_params


def material_params(*args, **kw):  # noqa: F811 - planted by the backfill test: kd 2 % higher, native side only
    import dataclasses
    return {k: dataclasses.replace(p, kd=tuple(1.02 * x for x in p.kd))
            for k, p in _material_params(*args, **kw).items()}
'''


def _git(repo, *args) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                          env=dict(os.environ, **GIT_ENV)).stdout.strip()


def copy_of_this_checkout(repo: Path) -> Path:
    """``repo``: a new git repository (branch main) holding this checkout's files as they are (the
    tracked ones and the untracked ones git does not ignore), added but not committed; skips the
    test without git or this checkout's repository."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs git and this checkout's repository")
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"], check=True,
                           capture_output=True, text=True).stdout.split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (repo / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, repo / f)
    _git(repo, "init", "-q", "-b", "main")
    _git(repo, "add", "-A")
    return repo


def _commit(repo, message) -> str:
    _git(repo, "commit", "-q", "-a", "-m", message)
    return _git(repo, "rev-parse", "HEAD")


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    repo = copy_of_this_checkout(tmp_path_factory.mktemp("backfill") / "repo")
    shas = {"base": _commit(repo, "base: this checkout")}
    with open(repo / "README.md", "a") as f:
        f.write("\nA line of the backfill test.\n")
    shas["base2"] = _commit(repo, "base2: a README line")
    with open(repo / "phong" / "render.py", "a") as f:
        f.write(KD_PATCH)
    shas["kd"] = _commit(repo, "kd: every material's kd 2 % higher on the native side")
    with open(repo / "phong" / "render.py", "a") as f:
        f.write('\nraise RuntimeError("broken on purpose")\n')
    shas["broken"] = _commit(repo, "broken: the renderer raises on import")
    text = (repo / "pyproject.toml").read_text()
    (repo / "pyproject.toml").write_text(text.replace('dependencies = [\n', 'dependencies = [\n'
                                                      '    "phong-no-such-dependency @ file:///nonexistent/dep",\n', 1))
    shas["baddep"] = _commit(repo, "baddep: a dependency that cannot be installed")
    return repo, shas


def _history(repo, folder: Path, spec: str) -> list[str]:
    return [sys.executable, "-m", "validation", "history", spec, "--repo", str(repo), "--history",
            str(folder / "history.sqlite"), "--env-dir", str(folder / "envs"), "--branch", "main", *RUN]


def _env(folder: Path) -> dict:
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PHONG_CACHE": str(folder / "cache")}


def _runs(folder: Path) -> list[dict]:
    h = open_history(str(folder / "history.sqlite"))
    try:
        with h.transaction() as conn:
            return [dict(r) for r in conn.execute(sa.select(t.runs.c.id, t.runs.c.commit_sha, t.runs.c.failure,
                                                            t.runs.c.branch).order_by(t.runs.c.id)).mappings()]
    finally:
        h.close()


def test_backfill_interrupted_then_completed_then_skipped(repo, tmp_path):
    repo, shas = repo
    # 1. interrupted by SIGINT while the second commit (kd) runs
    # (SIGINT's default restored in the child: a shell's background job, as a test run may be, ignores it)
    p = subprocess.Popen(_history(repo, tmp_path, f"{shas['base']}..{shas['kd']}"), cwd=ROOT, env=_env(tmp_path),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines = []
    for line in p.stdout:
        lines.append(line)
        if line.startswith("[1/2]"):
            break
    time.sleep(1.5)                      # the second commit's worktree is made and its run has started
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    lines.append(out)
    text = "".join(lines)
    assert p.returncode == 130, text + err
    assert f"[1/2] {shas['base2'][:12]} recorded run 1" in text and "interrupted after 1" in text, text
    runs = _runs(tmp_path)
    assert [(r["commit_sha"], r["failure"]) for r in runs] == [(shas["base2"], None)]
    assert _git(repo, "worktree", "list", "--porcelain").count("worktree ") == 1      # no worktree left behind

    # 2. the whole range: base2 skipped, kd recorded with its own code, broken and baddep recorded as failed
    done = subprocess.run(_history(repo, tmp_path, f"{shas['base']}..{shas['baddep']}"), cwd=ROOT,
                          env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert done.returncode == 1, done.stdout + done.stderr
    assert f"{shas['base2'][:12]} skipped (already recorded: run 1)" in done.stdout
    assert f"{shas['kd'][:12]} recorded run 2" in done.stdout
    assert "1 recorded, 2 failed (recorded as gaps), 1 skipped, of 4" in done.stdout
    runs = {r["commit_sha"]: r for r in _runs(tmp_path)}
    assert runs[shas["kd"]]["failure"] is None and runs[shas["kd"]]["branch"] == "main"
    assert "RuntimeError: broken on purpose" in runs[shas["broken"]]["failure"]
    assert runs[shas["baddep"]]["failure"].startswith("install failed: cannot make the environment: pip install")
    envs = [e for e in (tmp_path / "envs").iterdir() if e.is_dir()]
    assert len(envs) == 1 and json.loads((envs[0] / ".ready").read_text())["installed"] == []   # one, reused
    assert _git(repo, "worktree", "list", "--porcelain").count("worktree ") == 1

    # 3. again: every commit is recorded for this machine (the failed ones too)
    again = subprocess.run(_history(repo, tmp_path, f"{shas['base']}..{shas['baddep']}"), cwd=ROOT,
                           env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "0 recorded, 0 failed (recorded as gaps), 4 skipped, of 4" in again.stdout

    # 4. the dashboard: the commits' messages, the kd commit's own code seen in its numbers, the failures as gaps
    site = tmp_path / "site"
    dash = subprocess.run([sys.executable, "-m", "validation", "dashboard", "--history",
                           str(tmp_path / "history.sqlite"), "-o", str(site), "--repo", str(repo), "--images", "0"],
                          cwd=ROOT, env=_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert dash.returncode == 0, dash.stderr
    doc = json.loads((site / "dashboard.json").read_text())
    assert [r["subject"].split(":")[0] for r in doc["runs"].values()] == ["base2", "kd", "broken", "baddep"]
    phong = next(s for s in doc["series"] if s["measure"] == "agreement/native_phong")
    values = [p["value"] for p in phong["points"]]
    assert values[2:] == [None, None] and values[0] > 0.99 and values[1] < values[0] - 0.05, values
    assert {r["commit"] for r in doc["failed"]} == {shas["broken"], shas["baddep"]}
    status, _, err = phong_validate(["compare", str(runs[shas["kd"]]["id"]), str(runs[shas["broken"]]["id"]),
                                     "--history", str(tmp_path / "history.sqlite")])
    assert status == 2 and "records a commit that failed (the run exited 1: RuntimeError: broken on purpose)" in err


def test_bad_ranges_and_reserved_options(repo, tmp_path, monkeypatch):
    repo, shas = repo
    # in this process (each is refused before a commit runs); the script's own exit status and
    # stderr are the last case's, through a subprocess
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("PHONG_CACHE", str(tmp_path / "cache"))
    for argv, message in ((["nosuchref..HEAD", *RUN], "nosuchref..HEAD: nosuchref is not a commit of"),
                          ([f"{shas['base']}..{shas['kd']}", *RUN, "-o", "x"], "-o is set by the backfill itself"),
                          ([f"{shas['base']}..{shas['kd']}"], "history: give the scenes to run")):
        status, _, err = phong_validate(["history", *argv, "--repo", str(repo), "--history",
                                         str(tmp_path / "h.sqlite")])
        assert status == 2 and message in err and err.count("\n") == 1, err
    p = subprocess.run([sys.executable, "-m", "validation", "history", f"{shas['base']}..{shas['kd']}", "--repo",
                        str(repo), *RUN], cwd=ROOT, env=_env(tmp_path), capture_output=True, text=True, timeout=120)
    assert (p.returncode, p.stderr) == (2, "phong-validate: error: history: --history DB is required "
                                           "(or set PHONG_VALIDATE_HISTORY)\n")


def test_a_commit_older_than_the_run_id_hand_back_is_recorded_from_its_report(repo, tmp_path):
    """A commit whose run neither reads PHONG_VALIDATE_HISTORY nor hands its run id back (code from
    before they were) records nothing itself: the backfill records its report."""
    repo, shas = repo
    run_py = repo / "validation" / "commands" / "run.py"
    text = run_py.read_text()
    old = "\n".join(ln for ln in text.splitlines() if "history_target(args.history)" not in ln
                    and "hand_back_run_id(run_id)" not in ln) + "\n"
    assert old.count("\n") == text.count("\n") - 2           # both lines were there, and are gone
    _git(repo, "checkout", "-q", "-b", "old-code", shas["base"])
    try:
        run_py.write_text(old)
        sha = _commit(repo, "old-code: a run that does not hand its run id back")
    finally:
        _git(repo, "checkout", "-q", "-f", "main")
    done = subprocess.run(_history(repo, tmp_path, f"{shas['base']}..{sha}"), cwd=ROOT, env=_env(tmp_path),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and f"[1/1] {sha[:12]} recorded run 1" in done.stdout, done.stdout + done.stderr
    h = open_history(str(tmp_path / "history.sqlite"))
    try:
        with h.transaction() as conn:
            run = conn.execute(sa.select(t.runs.c.commit_sha, t.runs.c.failure, t.runs.c.command)).one()
            scenes = conn.execute(sa.select(t.scenes.c.name).where(t.scenes.c.run_id == 1)).scalars().all()
    finally:
        h.close()
    assert (run.commit_sha, run.failure, scenes) == (sha, None, ["tiny-glossy"])
    assert "--history" not in run.command and "--commit" in run.command      # recorded here, from its metrics.json
