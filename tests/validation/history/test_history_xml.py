"""`phong-validate history` on a Mitsuba 3 XML scene: a malformed -D exits 2 before any commit is
checked out; a real backfill of one commit (this checkout's files) runs the XML scene with its -D
defines through the commit's own `run` and records it."""
import os
import subprocess
import sys

import sqlalchemy as sa

from tests.builders import ROOT
from tests.validation.history.conftest import phong_validate
from tests.validation.history.test_backfill import _git, copy_of_this_checkout
from tests.validation.mitsuba.xml_scenes import sensor, small_scene, write
from validation.history import schema as t
from validation.history.database import open_history


def _tiny(folder):
    return write(folder, "tiny.xml", small_scene(sensor_xml=sensor(width=16, height=12)))


def test_history_refuses_a_malformed_define_before_any_commit(tmp_path):
    db = tmp_path / "h.sqlite"
    status, _, err = phong_validate(["history", "HEAD", "--history", str(db), str(_tiny(tmp_path)), "-D", "r"])
    assert status == 2 and err.strip() == "phong-validate: error: history: -D: expected KEY=VALUE, got 'r'"
    assert not db.exists()


def test_history_backfills_an_xml_scene_with_its_defines(tmp_path):
    repo = copy_of_this_checkout(tmp_path / "repo")
    _git(repo, "commit", "-q", "-m", "this checkout")
    sha = _git(repo, "rev-parse", "HEAD")
    scene, db = _tiny(tmp_path), tmp_path / "history.sqlite"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PHONG_CACHE": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-m", "validation", "history", sha, "--repo", str(repo), "--history", str(db),
                        "--env-dir", str(tmp_path / "envs"), "--branch", "main", str(scene), "-D", "r=0.3",
                        "-D", "spp=8", "--supersample", "2", "--timing-runs", "1"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)   # this checkout's code
    assert p.returncode == 0, p.stdout + p.stderr
    h = open_history(str(db))
    try:
        with h.transaction() as conn:
            runs = conn.execute(sa.select(t.runs.c.commit_sha, t.runs.c.failure, t.runs.c.command)).all()
            scenes = conn.execute(sa.select(t.scenes.c.file, t.scenes.c.width, t.scenes.c.height,
                                            t.scenes.c.spp)).all()
    finally:
        h.close()
    assert [(r.commit_sha, r.failure) for r in runs] == [(sha, None)]
    assert "-D" in runs[0].command and "r=0.3" in runs[0].command
    assert [(s.width, s.height, s.spp) for s in scenes] == [(16, 12, 8)]       # spp from -D spp=8, not the 16
    assert scenes[0].file.endswith("tiny.xml")
