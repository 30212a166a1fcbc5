"""`phong-validate compare` must not cry wolf, and must not miss what matters: runs of the real
harness on the tiny scenes (tiny-glossy at 64 x 64, tiny-shadow at 40 x 32; 32 spp, k = 4, 20
timing samples per native render), recorded into one history and compared.

* five runs of unchanged code, each with references of another seed: no regression between any two;
* the native side reading one material's kd 2 % too high: its noise-free error grows, flagged and named;
* Phong shading's pass made 30 % slower (a busy loop inside the pass, 30 % of the pass's median in the
  run before): flagged and named, and nothing but the timings of Phong-shaded renders is;
* a native fault that makes tiny-glossy's agreement test fail: the scene turns from pass to fail.

The runs render on one Dr.Jit thread (conftest.one_drjit_thread says why). Mann-Whitney U needs 7
samples a side for p < 0.002 (2 / C(14, 7) = 0.00058; with 6 it is 2 / C(12, 6) = 0.0022). The
runs take 20: on a busy machine a few frames of a run are hit by another process's time slice,
and with 10 a side one such frame in the base run keeps a 30 % slower pass above p = 0.002
(p = 0.0028), with 20 three do not (p = 0.00016).
"""
from __future__ import annotations

import itertools
import json
import statistics
import xml.etree.ElementTree as ET

import pytest

from tests.builders import TEST_SCENES
from tests.busy import skip_busy
from tests.validation.history.conftest import one_drjit_thread, phong_validate
from tests.validation.history.faults import scaled_material, slower_phong_shading
from validation.history import compare as C
from validation.history.database import open_history
from validation.history.record import load_run

RUN = ["--spp", "32", "--supersample", "4", "--timing-runs", "20"]
UNCHANGED = 5


def _scenes(folder):
    glossy = (TEST_SCENES / "tiny-glossy.toml").read_text().replace("width = 40", "width = 64").replace(
        "height = 40", "height = 64")
    (folder / "tiny-glossy.toml").write_text(glossy)
    (folder / "tiny-shadow.toml").write_text((TEST_SCENES / "tiny-shadow.toml").read_text())
    return [str(folder / "tiny-glossy.toml"), str(folder / "tiny-shadow.toml")]


class Runs:
    """The module's runs, recorded into one SQLite history: ``ids[name]``, ``load(name)``."""

    def __init__(self, folder):
        self.folder = folder
        self.db = str(folder / "history.sqlite")
        self.scenes = _scenes(folder)
        self.ids: dict[str, int] = {}

    def run(self, name: str, seed: int) -> int:
        status, out, err = phong_validate(["run", *self.scenes, "-o", str(self.folder / name), *RUN, "--seed",
                                           str(seed), "--history", self.db])
        assert status in (0, 1) and "history: recorded run" in out, err
        self.ids[name] = int(out.split("history: recorded run ")[1].split()[0])
        return self.ids[name]

    def slower_pair(self, base: str, name: str) -> None:
        """Run ``name`` right after run ``base`` with Phong shading's pass 30 % slower than it was
        there, with ``base``'s seed (its references come from the cache)."""
        shade = self.load(base).scenes["tiny-glossy"].renders["native_phong"].samples["shade"]
        with slower_phong_shading(0.3 * statistics.median(shade)):
            self.run(name, UNCHANGED - 1)

    def load(self, name: str):
        h = open_history(self.db)
        try:
            return load_run(h, self.ids[name])
        finally:
            h.close()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    r = Runs(tmp_path_factory.mktemp("history-runs"))
    r.cache = str(tmp_path_factory.mktemp("history-cache"))
    with pytest.MonkeyPatch.context() as mp, one_drjit_thread():
        mp.setenv("PHONG_CACHE", r.cache)
        for seed in range(UNCHANGED):
            r.run(f"unchanged{seed}", seed)
        r.slower_pair(f"unchanged{UNCHANGED - 1}", "slower")
        with scaled_material("red-plastic", kd=1.02):
            r.run("kd", UNCHANGED)
        with scaled_material("red-plastic", kd=1.3):
            r.run("fails", UNCHANGED + 1)
    return r


def _by(comparison, measure, scene=None):
    return [f for f in comparison.findings if f.measure == measure and (scene is None or f.scene == scene)]


def _regressions(comparison) -> str:
    return "; ".join(f"{f.name}: {f.verdict} ({f.note})" for f in comparison.regressions)


def test_unchanged_code_is_never_a_regression(runs):
    loaded = [runs.load(f"unchanged{i}") for i in range(UNCHANGED)]
    timings = {}
    for a, b in itertools.combinations(loaded, 2):
        c = C.compare(a, b)
        assert not c.regressions, f"runs {a.id} and {b.id}: {_regressions(c)}"
        # it did look: the native images are the very same, the references of other seeds agree
        # within noise, and every rung's noise-free error was tested pixel by pixel
        assert {f.verdict for f in _by(c, "image")} == {"identical"}
        refs = [f for f in _by(c, "reference") if f.subject == "truth"]
        assert len(refs) == 2 and {f.verdict for f in refs} == {"consistent"}
        nf = _by(c, "noise_free")
        rungs = sum(1 for s in b.scenes.values() for g in s.rungs.values() if g.noise_free)
        assert len(nf) == rungs >= 13
        assert all(f.statistic["method"] == "paired" and f.verdict == "unchanged" for f in nf)
        for f in _by(c, "timing"):
            timings[f.verdict] = timings.get(f.verdict, 0) + 1
    assert set(timings) <= {"unchanged", "untested", "faster"}, timings


def test_two_percent_more_kd_on_one_material_is_flagged(runs):
    c = C.compare(runs.load(f"unchanged{UNCHANGED - 1}"), runs.load("kd"))
    worse = {f.subject for f in c.regressions if f.measure == "noise_free"}
    assert {"native_phong", "native_gouraud", "native_flat"} <= worse, _regressions(c)
    assert {f.scene for f in c.regressions} == {"tiny-glossy"}, _regressions(c)
    changed = {f.subject for f in _by(c, "image", "tiny-glossy") if f.verdict == "changed"}
    assert {"native_phong", "native_gouraud", "native_flat", "native_classic"} <= changed
    assert {f.verdict for f in _by(c, "image", "tiny-shadow")} == {"identical"}
    assert c.exit_status == 1


def test_a_thirty_percent_slower_pass_is_flagged(runs):
    base, slower = f"unchanged{UNCHANGED - 1}", "slower"
    for attempt in range(3):      # a busy machine leaves timings untested (never judged): try anew
        c = C.compare(runs.load(base), runs.load(slower))
        shade = next(f for f in _by(c, "timing", "tiny-glossy") if f.subject == "native_phong shade")
        if not (shade.verdict == "untested" and "busy machine" in shade.reason):
            break
        base, slower = f"again{attempt}", f"slower{attempt}"
        with pytest.MonkeyPatch.context() as mp, one_drjit_thread():
            mp.setenv("PHONG_CACHE", runs.cache)
            runs.run(base, UNCHANGED - 1)
            runs.slower_pair(base, slower)
    else:
        skip_busy(f"the machine was too busy to time a 30 % change, three times: {shade.note}")
    assert shade.verdict == "slower" and shade.regression, shade
    assert 1.2 < shade.statistic["ratio"] < 1.45 and shade.statistic["p"] < 0.002
    # nothing but the timings of Phong-shaded renders (the busy loop may slow their other passes a
    # little too: Dr.Jit's idle worker threads go to sleep during it, and the next pass wakes them)
    for f in c.regressions:
        render = c.new.scenes[f.scene].renders[f.subject.split()[0]]
        assert f.measure == "timing" and render.shading == "phong", f
    # the same images against the same (cached) references: identical, not merely unchanged
    assert {f.verdict for f in _by(c, "noise_free")} == {"identical"}
    assert {f.verdict for f in _by(c, "reference")} == {"identical"}


def test_a_scene_that_turns_to_fail_is_flagged(runs):
    c = C.compare(runs.load(f"unchanged{UNCHANGED - 1}"), runs.load("fails"))
    verdict = next(f for f in _by(c, "verdict", "tiny-glossy"))
    assert (verdict.base, verdict.new, verdict.verdict, verdict.regression) == ("pass", "fail", "fails", True)
    assert "agreement" in verdict.note
    check = next(f for f in _by(c, "check", "tiny-glossy") if f.subject == "agreement")
    assert check.regression and check.verdict == "fails" and check.note == "it must pass"


def test_the_command_writes_junit_markdown_and_json(runs, tmp_path):
    base, new = str(runs.ids[f"unchanged{UNCHANGED - 1}"]), str(runs.ids["fails"])
    files = {k: tmp_path / f"compare.{k}" for k in ("xml", "md", "json")}
    status, out, err = phong_validate(["compare", base, new, "--history", runs.db, "--junit", str(files["xml"]),
                                       "--markdown", str(files["md"]), "--json", str(files["json"])])
    assert status == 1, err
    doc = json.loads(files["json"].read_text())
    assert doc["schema"] == "phong-validation/compare" and doc["exit_status"] == 1 and doc["regression"]
    assert "tiny-glossy: verdict" in doc["regressions"] and doc["new"]["run"] == int(new)
    names = {f["name"] for f in doc["findings"] if f["regression"]}
    assert names == set(doc["regressions"])
    root = ET.parse(files["xml"]).getroot()
    failures = [c for c in root.iter("testcase") if c.find("failure") is not None]
    assert len(failures) == len(names) and sum(int(s.get("failures")) for s in root.iter("testsuite")) == len(names)
    assert {c.get("classname") for c in failures} == {"phong-validate.compare.tiny-glossy"}
    md = files["md"].read_text()
    assert md.startswith("## phong-validate compare: regression") and f"### Regressions ({len(names)})" in md
    assert "| tiny-glossy | verdict |  | **fails** | pass | fail |" in md
    assert "tiny-glossy" in out and "regression(s)" in out
    # the same two runs as report folders, no database needed: the same verdicts
    status, _, err = phong_validate(["compare", str(runs.folder / f"unchanged{UNCHANGED - 1}"),
                                     str(runs.folder / "fails"), "--json", str(files["json"])])
    assert status == 1, err
    assert set(json.loads(files["json"].read_text())["regressions"]) == names


def test_no_regression_exits_0(runs, tmp_path):
    status, out, err = phong_validate(["compare", str(runs.ids["unchanged0"]), str(runs.ids["unchanged1"]),
                                       "--history", runs.db])
    assert status == 0, err + out
    assert "no regression" in out


def test_mann_whitney_needs_seven_samples_a_side_for_p_below_0002():
    assert C.min_p(6, 6) == pytest.approx(2 / 924) and C.min_p(6, 6) > 0.002
    assert C.min_p(7, 7) == pytest.approx(2 / 3432) and C.min_p(7, 7) < 0.002
    assert C.samples_needed(0.002) == 7 and C.samples_needed(0.05) == 4
