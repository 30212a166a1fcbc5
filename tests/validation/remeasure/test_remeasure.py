"""``compare A B --remeasure`` on a real git repository: a copy of this checkout's phong/ committed
twice, the second commit's shade pass running a heavier Dr.Jit kernel (more lanes of transcendental
work, evaluated inside the timed pass; no sleep). Its two builds (worktrees, one shared environment)
each run a worker; the frames of a 40x40 sphere alternate A, B in a drawn order. The heavier pass
and the whole frame are found slower (exit status 1, in every output), the other passes are not;
the same commit against itself is no regression; a ref that is no commit is one line and status 2."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from validation.commands import main
from validation.history.database import open_history
from validation.history.pairs import read_pairs
from validation.remeasure.judge import paired, pairs_needed

ROOT = Path(__file__).resolve().parents[3]
SCENE = ROOT / "tests" / "validation" / "scenes" / "tiny-glossy.toml"
GIT_ENV = {"GIT_AUTHOR_NAME": "Test", "GIT_AUTHOR_EMAIL": "test@example.org", "GIT_COMMITTER_NAME": "Test",
           "GIT_COMMITTER_EMAIL": "test@example.org"}
#: where B's shade pass gets its extra kernel: 4 M lanes of sin / cos, a few ms on 2 cores
ANCHOR = '        with timer("shade"):\n'
HEAVIER = ANCHOR + ("            _heavier = dr.arange(jit.Float, 1 << 22) * 1e-6\n"
                    "            for _ in range(4):\n"
                    "                _heavier = dr.fma(dr.sin(_heavier), 0.9, dr.cos(_heavier) * 0.1)\n"
                    "            dr.eval(_heavier)\n")


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                          env=dict(os.environ, **GIT_ENV)).stdout.strip()


def heavier(lanes: int) -> str:
    """HEAVIER with ``lanes`` lanes instead of 4 M (the rates' calibrated slowdown)."""
    return HEAVIER.replace("1 << 22", str(int(lanes)))


def make_repo(folder: Path, extra: str = HEAVIER) -> tuple[Path, list[str]]:
    """(repo, [sha of A, sha of B]) in ``folder``: this checkout's phong/ and pyproject.toml as A,
    B's shade pass running ``extra`` (HEAVIER)."""
    repo = folder / "repo"
    shutil.copytree(ROOT / "phong", repo / "phong", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", repo)          # this checkout's dependencies: nothing to install
    _git(repo, "init", "-q", "-b", "main")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-q", "-m", "A")
    render = repo / "phong" / "render.py"
    text = render.read_text()
    assert text.count(ANCHOR) == 1, "phong/render.py: the shade pass's timer line moved; update ANCHOR"
    render.write_text(text.replace(ANCHOR, extra))
    _git(repo, "commit", "-q", "-am", "B: a heavier shade kernel")
    return repo, [_git(repo, "rev-parse", "HEAD~1"), _git(repo, "rev-parse", "HEAD")]


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    """(repo, [sha of A, sha of B]): B's shade pass runs HEAVIER."""
    if shutil.which("git") is None:
        pytest.skip("needs git")
    return make_repo(tmp_path_factory.mktemp("remeasure"))


def _remeasure(repo: Path, tmp: Path, a: str, b: str, frames: int, processes: int, capsys,
               monkeypatch, *more: str) -> tuple[int, dict, str, str]:
    """``compare A B --remeasure`` of ``repo``'s commits: (status, json, markdown, junit)."""
    out = {k: tmp / f"c.{k}" for k in ("json", "md", "xml")}
    monkeypatch.setenv("PHONG_CACHE", str(tmp.parent / "cache"))   # the builds' environment: made once, here
    status = main(["compare", a, b, "--remeasure", str(SCENE), "--repo", str(repo), "--frames", str(frames),
                   "--processes", str(processes), "--seed", "7", "--json", str(out["json"]),
                   "--markdown", str(out["md"]), "--junit", str(out["xml"]), *more])
    capsys.readouterr()
    return status, json.loads(out["json"].read_text()), out["md"].read_text(), out["xml"].read_text()


def _verdicts(doc: dict) -> dict[str, str]:
    return {f["subject"]: f["verdict"] for f in doc["findings"]}


def test_a_heavier_kernel_is_found_slower_in_its_pass_and_the_whole_frame(repo, tmp_path, capsys, monkeypatch):
    repo, (a, b) = repo
    db = tmp_path / "history.sqlite"
    status, doc, md, xml = _remeasure(repo, tmp_path, a, b, 20, 3, capsys, monkeypatch, "--history", str(db))
    verdicts = _verdicts(doc)
    assert status == 1 and doc["exit_status"] == 1 and doc["regression"] is True
    assert verdicts["shade"] == "slower" and verdicts["total"] == "slower"
    assert set(doc["regressions"]) == {"tiny-glossy: timing shade", "tiny-glossy: timing total"}
    shade = next(f for f in doc["findings"] if f["subject"] == "shade")
    assert shade["statistic"]["n"] == 20 and shade["statistic"]["p"] < 0.002 and shade["statistic"]["ratio"] > 1.5
    assert shade["new"] > shade["base"] + 1e-3                      # medians in seconds: over 1 ms more
    assert doc["base"]["commit"] == a and doc["new"]["commit"] == b
    assert (doc["settings"]["method"], doc["settings"]["frames"], doc["settings"]["processes"]) == ("remeasure", 20, 3)
    assert "### Regressions (2)" in md and "Wilcoxon signed-rank" in md
    failures = [c.get("name") for c in ET.fromstring(xml).iter("testcase") if c.find("failure") is not None]
    assert sorted(failures) == ["timing shade", "timing total"]
    # kept in the history as an A/B pair, and the dashboard's front page shows it
    history = open_history(str(db))
    try:
        (pair,) = read_pairs(history)
    finally:
        history.close()
    assert (pair["base_commit"], pair["new_commit"], pair["exit_status"]) == (a, b, 1)
    assert sorted(pair["regressions"]) == ["tiny-glossy: timing shade", "tiny-glossy: timing total"]
    assert main(["dashboard", "--history", str(db), "-o", str(tmp_path / "site")]) == 0
    page = (tmp_path / "site" / "index.html").read_text()
    assert "A/B remeasurements" in page and "2 regression(s)" in page and f"<code>{b[:10]}</code>" in page


def test_the_same_commit_against_itself_is_no_regression(repo, tmp_path, capsys, monkeypatch):
    repo, (a, _) = repo
    status, doc, md, _ = _remeasure(repo, tmp_path, a, a, 12, 2, capsys, monkeypatch)
    assert status == 0 and doc["regressions"] == [] and "no regression" in md
    assert {"shade", "total", "vertex"} <= set(_verdicts(doc))
    assert not {"slower", "faster"} & set(_verdicts(doc).values())


def test_a_ref_that_is_no_commit_is_one_line_and_status_2(repo, tmp_path, capsys, monkeypatch):
    repo, (a, _) = repo
    monkeypatch.setenv("PHONG_CACHE", str(tmp_path / "cache"))
    status = main(["compare", a, "no-such-ref", "--remeasure", str(SCENE), "--repo", str(repo)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "\n" not in err and "B no-such-ref: neither a folder nor a commit of" in err


def test_a_scene_a_build_cannot_load_is_one_line_naming_it_and_status_2(repo, tmp_path, capsys, monkeypatch):
    repo, (a, _) = repo
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENE.read_text().replace("radius = 1", "radius = -1"))
    monkeypatch.setenv("PHONG_CACHE", str(tmp_path.parent / "cache"))
    status = main(["compare", a, a, "--remeasure", str(bad), "--repo", str(repo), "--processes", "1"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "\n" not in err and "Traceback" not in err
    assert err.startswith("phong-validate: error: A (") and "bad.toml" in err and "radius" in err


def test_the_paired_rule():
    """The judgement of paired samples: a shift beyond the factor found, none not, too few untested."""
    rng = np.random.default_rng(1)
    a = 2e-3 * np.exp(rng.normal(0, 0.05, 30))
    noise = np.exp(rng.normal(0, 0.05, 30))
    assert paired(a, 1.5 * a * noise)["verdict"] == "slower"
    assert paired(a, a / 1.5 * noise)["verdict"] == "faster"
    assert paired(a, a * noise)["verdict"] == "unchanged"
    few = paired(a[:9], 1.5 * a[:9])
    assert few["verdict"] == "untested" and few["reason"] == "too few frames (fewer than 10 pairs)"
    assert pairs_needed(0.002) == 10 and 2.0 ** (1 - 10) < 0.002 <= 2.0 ** (1 - 9)
    hit = a.copy()
    hit[::3] *= 10                     # a third of A's frames hit by another process: still no false "faster"
    assert paired(hit, a * noise)["verdict"] in ("unchanged", "untested")
