"""The dashboard on a history built here: 14 runs of the real harness on tiny-glossy (48 x 48, 32
spp, k = 4, 10 timing samples, one Dr.Jit thread), each with references of its own seed, recorded
for the commits of a real git repository (empty commits on main, one of them a merge: the series
follow the first-parent line, not the time of recording):

* commits 0-7: unchanged code (commits 1 and 2 recorded in swapped order);
* commits 8-10: the native side reads the material's kd 2 % too high (tests/.../faults.py);
* commits 11-13: that, and Phong shading's pass 30 % slower (a busy loop of 30 % of the pass's
  median in the run of commit 10).

The first eight runs alone must give no change point in any of the 40 series; all fourteen must
give the accuracy step at commit 8 and the timing step at commit 11, and no change point at any
other commit. Then the site in headless Chromium, and triage (accept) on a copy of the history.
"""
from __future__ import annotations

import json
import os
import shutil
import sqlite3
import statistics
import subprocess
from pathlib import Path

import pytest

from tests.browser import open_page
from tests.builders import ARTIFACTS, TEST_SCENES
from tests.busy import skip_busy
from tests.validation.history.conftest import one_drjit_thread, phong_validate
from tests.validation.history.faults import scaled_material, slower_phong_shading
from validation.history.dashboard import build
from validation.history.database import open_history
from validation.history.record import load_run

RUN = ["--spp", "32", "--supersample", "4", "--timing-runs", "10"]
TIMING_ATTEMPTS = 3
BUSY_LIMIT = 0.25
COMMITS, KD_AT, SLOW_AT, UNCHANGED = 14, 8, 11, 8
MERGE_AT = 5
GIT_ENV = {"GIT_AUTHOR_NAME": "Test", "GIT_AUTHOR_EMAIL": "test@example.org", "GIT_COMMITTER_NAME": "Test",
           "GIT_COMMITTER_EMAIL": "test@example.org"}


def _git(repo: Path, *args: str, date: int = 0) -> str:
    env = dict(os.environ, **GIT_ENV, GIT_AUTHOR_DATE=f"{1_700_000_000 + 60 * date} +0000",
               GIT_COMMITTER_DATE=f"{1_700_000_000 + 60 * date} +0000")
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                          env=env).stdout.strip()


def git_line(repo: Path, n: int) -> list[str]:
    """A repository whose main has n first-parent commits, commit MERGE_AT merging a side branch
    (whose own commit is on no first-parent line of main); their SHAs, oldest first."""
    repo.mkdir()
    _git(repo, "init", "-q", "-b", "main")
    shas = []
    for i in range(n):
        if i == MERGE_AT:
            _git(repo, "checkout", "-q", "-b", "side", "HEAD~1", date=i)
            _git(repo, "commit", "-q", "--allow-empty", "-m", "side: a commit of another branch", date=i)
            _git(repo, "checkout", "-q", "main", date=i)
            _git(repo, "merge", "-q", "--no-ff", "-m", f"commit {i}: merge side", "side", date=i)
        else:
            _git(repo, "commit", "-q", "--allow-empty", "-m", f"commit {i}" + (
                ": kd 2 % higher" if i == KD_AT else ": slower Phong shading" if i == SLOW_AT else ""), date=i)
        shas.append(_git(repo, "rev-parse", "HEAD"))
    return shas


def copy_history(src: str, dst: Path) -> str:
    """An SQLite history and its image folder, copied (sqlite3's backup: the WAL included)."""
    with sqlite3.connect(src) as a, sqlite3.connect(dst) as b:
        a.backup(b)
    shutil.copytree(Path(src).with_name(Path(src).stem + ".images"), dst.with_name(dst.stem + ".images"))
    return str(dst)


class Built:
    def __init__(self, folder: Path):
        self.folder = folder
        self.repo = folder / "repo"
        self.shas = git_line(self.repo, COMMITS)
        scene = folder / "tiny-glossy.toml"
        scene.write_text((TEST_SCENES / "tiny-glossy.toml").read_text().replace("width = 40", "width = 48")
                         .replace("height = 40", "height = 48"))
        self.scene = str(scene)
        self.db = str(folder / "history.sqlite")
        self.runs: dict[int, int] = {}           # commit index -> run id

    def run(self, i: int) -> None:
        status, out, err = phong_validate(["run", self.scene, "-o", str(self.folder / f"r{i}"), *RUN, "--seed",
                                           str(i), "--history", self.db, "--commit", self.shas[i], "--branch",
                                           "main"])
        assert status in (0, 1) and "history: recorded run" in out, err
        self.runs[i] = int(out.split("history: recorded run ")[1].split()[0])

    def doc(self, db: str | None = None) -> dict:
        h = open_history(db or self.db)
        try:
            return build(h, self.repo)
        finally:
            h.close()


def build_history(folder: Path) -> Built:
    """The module docstring's 14 runs, recorded into a new history in ``folder``."""
    b = Built(folder)
    with pytest.MonkeyPatch.context() as mp, one_drjit_thread():
        mp.setenv("PHONG_CACHE", str(folder / "cache"))
        for i in [0, 2, 1, *range(3, UNCHANGED)]:
            b.run(i)
        b.unchanged = copy_history(b.db, b.folder / "unchanged.sqlite")
        with scaled_material("red-plastic", kd=1.02):
            for i in range(KD_AT, SLOW_AT):
                b.run(i)
            h = open_history(b.db)
            shade = load_run(h, b.runs[SLOW_AT - 1]).scenes["tiny-glossy"].renders["native_phong"].samples["shade"]
            h.close()
            with slower_phong_shading(0.3 * statistics.median(shade)):
                for i in range(SLOW_AT, COMMITS):
                    b.run(i)
    return b


@pytest.fixture(scope="module")
def histories(tmp_path_factory):
    """built(k): the k-th history of this module (0: the first), built when first asked for."""
    made: list[Built] = []

    def built(k: int = 0) -> Built:
        while len(made) <= k:
            made.append(build_history(tmp_path_factory.mktemp(f"dashboard{len(made)}")))
        return made[k]

    return built


@pytest.fixture(scope="module")
def built(histories):
    return histories(0)


def busy_fraction(b) -> float:
    """The fraction of the history's timing points the dashboard marks busy (taken while the
    machine ran at another speed: validation.history.series.mark_busy, mark_moved_together)."""
    points = [p for s in b.doc()["series"] if s["family"] == "timing" for p in s["points"] if p["value"] is not None]
    return sum(1 for p in points if p["busy"]) / max(len(points), 1)


def on_a_quiet_machine(histories, check) -> None:
    """``check(built)`` of the timing measures, on up to TIMING_ATTEMPTS histories: on a machine
    shared with other work a stretch of runs can be slowed throughout, every pass of them, with the
    speed probe beside the frames steady (measured here: 2 of 10 histories had a timing change
    point at a commit other than the planted one), so a failed check is tried on a new history, and
    fails only when every history fails it. Where every history that failed it was taken on a busy
    machine, the dashboard itself saying so of more than BUSY_LIMIT of its timing points (measured
    here: 12-16 % on a quiet machine, 32-42 % while other work loaded it and the whole test suite
    took 36 % longer), the check is skipped with that reason, as compare's timing test is. The
    accuracy measures are judged on the first alone: with the same seeds they are the same numbers
    every time."""
    problems = []
    for k in range(TIMING_ATTEMPTS):
        b = histories(k)
        problem = check(b)
        if problem is None:
            return
        problems.append((problem, busy_fraction(b)))
    text = "; ".join(f"{p} ({100 * f:.0f} % of the timing points busy)" for p, f in problems)
    if all(f > BUSY_LIMIT for _, f in problems):
        skip_busy(f"the machine was too busy to time, {TIMING_ATTEMPTS} times: {text}")
    pytest.fail(text)


@pytest.fixture(scope="module")
def pages(browser):
    """open(path) -> (page, problems) in the session's headless Chromium (tests/browser.py)."""
    return lambda path: open_page(browser, path)


# the centre of a trace's newest point on the screen (a chart without bands: one .trace per data trace)
NEWEST_POINT = """([chart, name]) => {
    const div = document.getElementById(chart);
    const i = div.data.findIndex(d => d.name === name);
    const t = div.querySelectorAll('.scatterlayer .trace')[i];
    const r = Array.from(t.querySelectorAll('.point')).pop().getBoundingClientRect();
    return [r.x + r.width / 2, r.y + r.height / 2];
}"""


def _by_commit(b: Built, doc: dict) -> dict[int, list[dict]]:
    """{commit index: change points}: a change point stands at the planted commit where it lies
    between its since_commit and its commit (a busy timing between two fitted ones widens that)."""
    index = {sha: i for i, sha in enumerate(b.shas)}
    out: dict[int, list[dict]] = {}
    for c in doc["change_points"]:
        a, z = index[c["since_commit"]], index[c["commit"]]
        at = next((k for k in (KD_AT, SLOW_AT) if a <= k <= z), z)
        out.setdefault(at, []).append(c)
    return out


def _timing(cps) -> list[dict]:
    return [c for c in cps if c["measure"].startswith("timing/")]


def test_eight_runs_of_unchanged_code_have_no_change_point(built, histories):
    doc = built.doc(built.unchanged)
    assert len(doc["series"]) == 40          # 5 native rungs x (noise-free, agreement) + 5 renders x 6 passes
    accuracy = [c for c in doc["change_points"] if not c["measure"].startswith("timing/")]
    assert accuracy == [], json.dumps(accuracy, indent=1)
    # the first-parent line orders the points (commit 1 was recorded after commit 2)
    for s in doc["series"]:
        assert [p["run"] for p in s["points"]] == [built.runs[i] for i in range(UNCHANGED)]
    assert doc["runs"][str(built.runs[MERGE_AT])]["subject"] == f"commit {MERGE_AT}: merge side"
    assert all(r["on_line"] for r in doc["runs"].values())

    def no_timing_step(b):
        found = _timing(b.doc(b.unchanged)["change_points"])
        return None if not found else f"unchanged code: {[(c['measure'], c['commit'][:7]) for c in found]}"

    on_a_quiet_machine(histories, no_timing_step)


def test_the_planted_steps_are_found_at_their_commits_and_no_other(built, histories):
    doc = built.doc()
    found = _by_commit(built, doc)
    accuracy = {i: [c for c in cs if not c["measure"].startswith("timing/")] for i, cs in found.items()}
    assert {i for i, cs in accuracy.items() if cs} == {KD_AT}, accuracy
    kd = {c["measure"]: c for c in accuracy[KD_AT]}
    # the kd step: Phong shading's agreement with the truth falls from ~100 % (worse, down)
    phong = kd["agreement/native_phong"]
    assert phong["direction"] == "worse" and phong["before"] > 0.99 > 0.95 > phong["after"]
    assert phong["sigmas"] < -4 and phong["run"] == built.runs[KD_AT] and phong["previous_run"] == built.runs[KD_AT - 1]
    keys = {"scene", "measure", "machine", "commit", "run", "before", "after", "direction"}
    assert all(keys <= set(c) for c in doc["change_points"])

    def slower_at_its_commit(b):
        found = _by_commit(b, b.doc())
        elsewhere = [(i, c["measure"]) for i, cs in found.items() if i != SLOW_AT for c in _timing(cs)]
        timing = {c["measure"]: c for c in _timing(found.get(SLOW_AT, []))}
        shade = timing.get("timing/native_phong/shade")
        if elsewhere or shade is None:
            return f"timing steps at {SLOW_AT}: {sorted(timing)}, elsewhere: {elsewhere}"
        if not (shade["direction"] == "worse" and 1.15 < shade["ratio"] < 1.6 and shade["sigmas"] > 4):
            return (f"Phong's shade pass at {SLOW_AT}: {shade['direction']} x {shade['ratio']:.3g}, "
                    f"{shade['sigmas']:.3g} sigma")
        # only Phong-shaded renders slowed (the busy loop is inside Phong shading's pass)
        slowed = {m.split("/")[1] for m in timing}
        if not slowed <= {"native_phong", "native_classic", "native_blinn"}:
            return f"renders without Phong shading slowed at {SLOW_AT}: {sorted(slowed)}"
        return None

    on_a_quiet_machine(histories, slower_at_its_commit)


@pytest.mark.browser
def test_the_site_in_chromium(built, tmp_path, pages):
    site = tmp_path / "site"
    status, out, err = phong_validate(["dashboard", "--history", built.db, "-o", str(site), "--repo",
                                       str(built.repo)])
    assert status == 0, err
    doc = json.loads((site / "dashboard.json").read_text())
    assert f"{len(doc['change_points'])} change point(s)" in out
    assert (site / "plotly.min.js").stat().st_size > 1_000_000 and (site / "scenes" / "tiny-glossy.html").is_file()

    page, problems = pages(site / "index.html")
    rows = lambda: page.eval_on_selector_all(  # noqa: E731
        "#overview tbody tr", "rs => rs.filter(r => r.offsetParent !== null).map(r => r.dataset.measure)")
    assert len(rows()) == 40
    # the page opens on what changed: each series' last change point, the worse first; then the grid
    latest = page.eval_on_selector_all("#latest tbody tr",
                                       "rs => rs.map(r => [r.dataset.direction, r.dataset.measure])")
    assert len(latest) == sum(1 for s in doc["series"] if s["last_change"]) > 0
    assert [d for d, _ in latest] == sorted((d for d, _ in latest), key=lambda d: d != "worse")
    assert ["worse", "agreement/native_phong"] in latest
    assert page.evaluate("document.querySelector('#latest').compareDocumentPosition("
                         "document.querySelector('#overview')) & Node.DOCUMENT_POSITION_FOLLOWING") > 0
    # an accuracy row shows the rung's image before and after the step and the map of what changed
    pics = page.eval_on_selector(
        '#latest tbody tr[data-measure="agreement/native_phong"] td.pics',
        "td => Array.from(td.querySelectorAll('img')).map(i => [i.getAttribute('src'), i.naturalWidth, i.title])")
    kd = next(c for c in doc["latest_changes"] if c["measure"] == "agreement/native_phong")
    assert kd["run"] == built.runs[KD_AT] and kd["images"]["render"] == "native_phong"
    assert [p[0] for p in pics] == [kd["images"]["before"], kd["images"]["after"], kd["images"]["change"]["file"]]
    assert all(w == 48 for _, w, _ in pics) and "change-" in pics[2][0] and pics[0][0] != pics[1][0]
    assert pics[0][2] == f"run {built.runs[KD_AT - 1]}: before" and pics[1][2] == f"run {built.runs[KD_AT]}: after"
    timing_rows = page.eval_on_selector_all('#latest tbody tr[data-measure^="timing/"] td.pics',
                                            "ts => ts.map(t => [t.querySelectorAll('img').length, t.innerText])")
    assert all(t == [0, "a timing: its medians before and after"] for t in timing_rows)   # (none when busy)
    state = page.eval_on_selector_all("#grid tbody td.state", "ts => ts.map(t => [t.dataset.family, t.innerText])")
    assert ["agreement", "worse"] in state and len(state) == len(doc["families"])    # one scene, every family
    assert page.inner_text("#pageno") == "page 1 of 1" and page.is_disabled("#next")   # 40 rows: one page
    page.check("#worse")
    worse = {c["measure"] for c in doc["change_points"] if c["direction"] == "worse"}
    assert set(rows()) == worse and "agreement/native_phong" in worse
    page.uncheck("#worse")
    page.fill("#find", "native_flat/shade")
    assert rows() == ["timing/native_flat/shade"]
    ARTIFACTS.mkdir(exist_ok=True)
    page.fill("#find", "")
    page.screenshot(path=str(ARTIFACTS / "dashboard-index.png"), full_page=True)
    page.click("text=tiny-glossy >> nth=0")
    page.wait_for_load_state("load")
    assert page.url.endswith("scenes/tiny-glossy.html") and problems == []

    page, problems = pages(site / "scenes" / "tiny-glossy.html")
    # each native rung's agreement: a trace of 14 points
    points = page.eval_on_selector_all("#chart-agreement .scatterlayer .trace",
                                       "ts => ts.map(t => t.querySelectorAll('.point').length)")
    assert points == [COMMITS] * 5
    dashes = page.evaluate("document.getElementById('chart-agreement').layout.shapes.length")
    assert dashes == sum(1 for c in doc["change_points"] if c["measure"].startswith("agreement/"))
    # click the newest point of Phong's agreement: its image, the previous run's, the truth, the change map
    xy = page.evaluate(NEWEST_POINT, ["chart-agreement", "native_phong"])
    page.mouse.move(*xy)
    page.mouse.click(*xy)
    page.wait_for_selector("#inspect.open img")
    title = page.inner_text("#inspect-title")
    assert title.startswith(f"Run {built.runs[COMMITS - 1]} · native_phong")
    images = page.eval_on_selector_all("#inspect img", "is => is.map(i => [i.getAttribute('src'), i.naturalWidth])")
    # the last two runs' native images are identical (kd and the busy loop alike): no map, "identical"
    assert len(images) == 3 and all(w == 48 for _, w in images), images
    assert page.inner_text("#identical").startswith("identical pixels")
    # the run where kd changed: the map of what changed
    page.evaluate(f"window.dashboardInspect(document.getElementById('group').value, {built.runs[KD_AT]}, "
                  f"'native_phong', 'agreement/native_phong')")
    images = page.eval_on_selector_all("#inspect img", "is => is.map(i => [i.getAttribute('src'), i.naturalWidth])")
    assert len(images) == 4 and all(w == 48 for _, w in images) and "change-" in images[3][0], images
    page.screenshot(path=str(ARTIFACTS / "dashboard-scene.png"), full_page=True)
    assert problems == []


def test_accept_restarts_the_series_and_rebases_compare(built, tmp_path):
    db = copy_history(built.db, tmp_path / "accept.sqlite")
    kd, before, after = (str(built.runs[i]) for i in (KD_AT, KD_AT - 1, KD_AT + 1))
    status, _, _ = phong_validate(["compare", before, after, "--history", db])
    assert status == 1
    for argv, message in (
            (["tiny-glossy", "--run", "999"], "--run 999: not a report folder, a run id"),
            (["no-such-scene", "--run", kd], "no-such-scene: not a scene of run"),
            (["tiny-glossy", "--run", kd, "--measure", "timing/native_nothing"],
             "--measure timing/native_nothing: no such measure of tiny-glossy")):
        status, out, err = phong_validate(["accept", *argv, "--note", "x", "--history", db])
        assert status == 2 and message in err and err.count("\n") == 1, err
    status, out, err = phong_validate(["accept", "tiny-glossy", "--run", kd, "--note", "kd raised on purpose",
                                       "--history", db])
    assert status == 0 and "accepted: tiny-glossy (every measure) at run" in out, err
    doc = built.doc(db)
    found = _by_commit(built, doc)
    assert [c for cs in found.values() for c in cs if not c["measure"].startswith("timing/")] == []
    phong = next(s for s in doc["series"] if s["measure"] == "agreement/native_phong")
    assert [(c["run"], c["note"]) for c in phong["cuts"]] == [(int(kd), "kd raised on purpose")]
    assert doc["accepted"][0]["who"]
    # compare judges the scene against the accepted run: no regression
    status, out, err = phong_validate(["compare", before, after, "--history", db])
    assert status == 0, out + err
    assert f"judged against run {kd}" in out


def test_a_change_points_images_are_the_runs_before_and_after_the_step():
    from validation.history.dashboard import change_images
    pics = {"ev": 0.0, "runs": {
        "7": {"truth": "images/t7.png", "renders": {"native_phong": {"file": "images/a.png", "digest": "aaa"}}},
        "8": {"truth": "images/t8.png", "renders": {"native_phong": {
            "file": "images/b.png", "digest": "bbb", "previous_digest": "aaa",
            "change": {"file": "images/change-bbb-aaa.png", "limit": 0.01, "pixels_changed": 3}}}},
        "9": {"truth": None, "renders": {"native_phong": {"file": None, "digest": "ccc"}}}}}
    step = {"measure": "noise_free/native_phong", "run": 8, "previous_run": 7}
    assert change_images(pics, step) == {"render": "native_phong", "before": "images/a.png", "after": "images/b.png",
                                         "truth": "images/t8.png", "change": pics["runs"]["8"]["renders"][
                                             "native_phong"]["change"]}
    # the step's runs are not neighbours in the pictures (a run between them has none): no map
    assert change_images(pics, dict(step, previous_run=7, run=8) | {"measure": "agreement/native_phong"})["change"]
    pics["runs"]["8"]["renders"]["native_phong"]["previous_digest"] = "zzz"
    assert change_images(pics, step)["change"] is None
    assert change_images(pics, {"measure": "timing/native_phong/shade", "run": 8, "previous_run": 7}) is None
    assert change_images(pics, dict(step, run=9, previous_run=8)) is None          # a preview not written
    assert change_images(pics, dict(step, run=8, previous_run=3)) is None          # no preview kept of run 3
    assert change_images(pics, dict(step, measure="noise_free/native_flat")) is None
