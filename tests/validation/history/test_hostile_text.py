"""Text that data brings cannot become markup: a history whose commit subjects, branches, accept notes
(and who accepted) and scene descriptions are each of four strings made to break out of HTML, a
<script> or Plotly's text, recorded by the real harness for the commits of a real git repository; then
every page of the reports and of the dashboard in headless Chromium, every chart point hovered and
clicked: no script of theirs runs (``window.__x`` stays undefined), no element, attribute or comment
of theirs is in the DOM, no console error, and each string is shown as the text it is."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.browser import open_page
from tests.builders import TEST_SCENES
from tests.validation.history.conftest import phong_validate

pytestmark = pytest.mark.browser

HOSTILE = ('<!--<script>window.__x=1</script>',
           '<img src=x onerror="window.__x=2">',
           '<a href="javascript:window.__x=3">c</a>',
           '</script><script>window.__x=4</script>')
RUN = ["--spp", "8", "--supersample", "1", "--timing-runs", "2", "--seed", "0"]

# what would be in the DOM had any of HOSTILE become markup (the data script, #data, holds them as JSON)
INJECTED = """() => {
    const found = [], seen = function (what) { found.push(what); };
    if (window.__x !== undefined) seen('window.__x = ' + window.__x);
    document.querySelectorAll('*').forEach(function (e) {
        const tag = e.tagName.toLowerCase();
        Array.from(e.attributes).forEach(function (a) {
            const link = /^(href|src|action|formaction)$/i.test(a.localName);
            if (a.name.startsWith('on') || (link && /javascript:/i.test(a.value))) seen(tag + ' ' + a.name);
        });
        if (tag === 'script' && e.id !== 'data' && e.textContent.indexOf('window.__x') >= 0) seen('a script of theirs');
        if (tag === 'img' && e.getAttribute('src') === 'x') seen('img src=x');
        if (tag === 'a' && e.textContent === 'c') seen('a link "c"');
    });
    const comments = document.createTreeWalker(document, NodeFilter.SHOW_COMMENT);
    while (comments.nextNode()) {
        if (comments.currentNode.data.indexOf('window.__x') >= 0) seen('comment ' + comments.currentNode.data);
    }
    return found;
}"""

# the points of a chart, each: [its trace's index, its index in the trace]
POINTS = """(chart) => Array.from(document.getElementById(chart).querySelectorAll('.scatterlayer .trace'))
    .flatMap((t, i) => Array.from(t.querySelectorAll('.point')).map((p, k) => [i, k]))"""
# the centre of one point on the screen, the chart scrolled into view first
POINT_AT = """([chart, i, k]) => {
    const div = document.getElementById(chart);
    div.scrollIntoView({block: 'center'});
    const r = div.querySelectorAll('.scatterlayer .trace')[i].querySelectorAll('.point')[k].getBoundingClientRect();
    return [r.x + r.width / 2, r.y + r.height / 2];
}"""


def _git(repo: Path, *args: str, author: str = "Test") -> str:
    env = dict(os.environ, GIT_AUTHOR_NAME=author, GIT_AUTHOR_EMAIL="test@example.org", GIT_COMMITTER_NAME="Test",
               GIT_COMMITTER_EMAIL="test@example.org", GIT_AUTHOR_DATE="1700000000 +0000",
               GIT_COMMITTER_DATE="1700000000 +0000")
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                          env=env).stdout.strip()


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """Run i: commit i (subject and author HOSTILE[i]) on branch HOSTILE[i], its scene's description
    HOSTILE[i], accepted with the note HOSTILE[i] by HOSTILE[i]; the reports and the dashboard site."""
    folder = tmp_path_factory.mktemp("hostile")
    repo, db, site = folder / "repo", str(folder / "history.sqlite"), folder / "site"
    repo.mkdir()
    _git(repo, "init", "-q", "-b", "main")
    text = (TEST_SCENES / "tiny-glossy.toml").read_text().replace("width = 40", "width = 16").replace(
        "height = 40", "height = 16")
    description = next(line for line in text.splitlines() if line.startswith("description = "))
    reports = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(folder / "cache"))
        for i, h in enumerate(HOSTILE):
            _git(repo, "commit", "-q", "--allow-empty", "-m", h, author=h)
            scene = folder / f"scene{i}" / "tiny-glossy.toml"
            scene.parent.mkdir()
            scene.write_text(text.replace(description, f"description = {json.dumps(h)}"))
            reports.append(folder / f"report{i}")
            status, out, err = phong_validate(["run", str(scene), "-o", str(reports[i]), *RUN, "--history", db,
                                               "--commit", _git(repo, "rev-parse", "HEAD"), "--branch", h])
            assert status in (0, 1) and "history: recorded run" in out, err
            run = out.split("history: recorded run ")[1].split()[0]
            # who accepts: git's user.name, here given through git's environment
            mp.setenv("GIT_CONFIG_COUNT", "1")
            mp.setenv("GIT_CONFIG_KEY_0", "user.name")
            mp.setenv("GIT_CONFIG_VALUE_0", h)
            status, out, err = phong_validate(["accept", "tiny-glossy", "--run", run, "--note", h, "--history", db])
            assert status == 0, err
            mp.delenv("GIT_CONFIG_COUNT")
        status, out, err = phong_validate(["dashboard", "--history", db, "-o", str(site), "--repo", str(repo)])
        assert status == 0, err
    return {"reports": reports, "site": site}


def _pages(hostile) -> list[Path]:
    pages = sorted(p for r in hostile["reports"] for p in r.rglob("*.html"))
    return pages + sorted(hostile["site"].rglob("*.html"))


def test_no_page_holds_a_hostile_string_as_it_is(hostile):
    """In every page's bytes each string is escaped: as HTML (&lt;) in the markup, as \\u003c in the
    JSON of the dashboard's data script, which holds no <, > or & at all."""
    pages = _pages(hostile)
    assert len(pages) == 4 * 2 + 2, pages
    for page in pages:
        text = page.read_text()
        assert [h for h in HOSTILE if h in text] == [], page
    scene = (hostile["site"] / "scenes" / "tiny-glossy.html").read_text()
    data = scene.split('<script type="application/json" id="data">', 1)[1].split("</script>", 1)[0]
    assert [c for c in "<>&" if c in data] == [] and "\\u003cimg src=x onerror" in data
    assert sorted(r["subject"] for r in json.loads(data)["runs"].values()) == sorted(HOSTILE)


def test_the_reports_show_the_descriptions_as_text(browser, hostile):
    for i, report in enumerate(hostile["reports"]):
        for path in sorted(report.rglob("*.html")):
            page, problems = open_page(browser, path)
            assert page.evaluate(INJECTED) == [] and problems == [], (path, problems)
            shown = page.inner_text(".desc" if path.parent == report else "header .sub")
            assert shown == HOSTILE[i], path
            page.close()


def test_the_dashboard_shows_every_string_as_text(browser, hostile):
    site = hostile["site"]
    page, problems = open_page(browser, site / "index.html")
    assert page.eval_on_selector_all("#branch option", "os => os.map(o => o.textContent)") == ["all", *sorted(HOSTILE)]
    notes = page.eval_on_selector_all("li", "ls => ls.map(l => l.textContent)")
    for h in HOSTILE:
        assert any(f"“{h}” — {h}" in n for n in notes), notes
    assert page.evaluate(INJECTED) == [] and problems == [], problems
    page.close()

    page, problems = open_page(browser, site / "scenes" / "tiny-glossy.html")
    data = page.evaluate("JSON.parse(document.getElementById('data').textContent)")
    assert sorted(r["subject"] for r in data["runs"].values()) == sorted(HOSTILE)
    groups = page.eval_on_selector_all("#group option", "os => os.map(o => o.value)")
    assert sorted(g.split("|", 1)[1] for g in groups) == sorted(HOSTILE)
    hovered = 0
    for g in groups:
        h = g.split("|", 1)[1]                   # run i's branch, subject and note are all HOSTILE[i]
        page.select_option("#group", g)
        charts = page.eval_on_selector_all("#charts .chart", "cs => cs.map(c => c.id)")
        assert "chart-agreement" in charts and any(c.startswith("chart-timing-") for c in charts), charts
        for chart in charts:
            if chart in ("chart-noise_free", "chart-agreement"):   # a timing taken while busy has no cut
                page.wait_for_selector(f"#{chart} .annotation-text")      # Plotly draws annotations last
                notes = page.eval_on_selector_all(f"#{chart} .annotation-text", "ts => ts.map(t => t.textContent)")
                assert f"accepted: {h} ({h})" in notes, notes
            for i, k in page.evaluate(POINTS, chart):
                page.mouse.move(*page.evaluate(POINT_AT, [chart, i, k]))
                label = page.wait_for_selector(f"#{chart} .hoverlayer .hovertext")
                assert h in label.text_content()
                page.mouse.click(*page.evaluate(POINT_AT, [chart, i, k]))
                page.wait_for_selector("#inspect.open")
                assert page.inner_text("#inspect-meta").startswith(h + " · "), g
                hovered += 1
                page.mouse.move(0, 0)
        assert page.evaluate(INJECTED) == [], g
    assert hovered >= 4 * 10 and problems == [], problems
