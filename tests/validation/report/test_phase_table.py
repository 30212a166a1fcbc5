"""The phases of a report: the run's own in metrics.json (a real run: tests/validation/conftest.py's
run_report), the Makefile's steps file, `phong-validate phases`'s table and its bad input."""
import contextlib
import io
import json

import pytest

from validation.commands import main
from validation.phases import RUN_PHASES
from validation.report import phase_table

#: the phases a run of scenes with other renderers' images has (fits: none of its materials has one,
#: still timed)
RUN_OF_SCENES = ["load", "fits", "references", "native renders", "effect costs", "metrics", "other renderers",
                 "stability", "scene files", "pages"]


def _phases(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["phases", *map(str, args)])
    return status, out.getvalue(), err.getvalue()


def test_the_run_records_its_phases_and_they_add_up_to_its_time(run_report):
    status, out, _ = run_report
    assert status == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["phases"]) == RUN_OF_SCENES
    assert [n for n in RUN_OF_SCENES] == [n for n, _ in RUN_PHASES if n in RUN_OF_SCENES]
    for name in RUN_OF_SCENES[1:-1]:        # the scenes' phases, summed; load and pages are the run's own
        assert doc["phases"][name] == pytest.approx(sum(s["phases"][name] for s in doc["scenes"]), rel=1e-9)
    for s in doc["scenes"]:
        assert "load" not in s["phases"] and "pages" not in s["phases"]
        assert all(v >= 0 for v in s["phases"].values())
    # summary.seconds runs from the end of loading to the document, before the pages: the scenes'
    # phases are disjoint parts of it, and leave only the run's glue (staging, progress) outside
    inner = sum(v for k, v in doc["phases"].items() if k not in ("load", "pages"))
    assert 0.8 * doc["summary"]["seconds"] <= inner <= doc["summary"]["seconds"]
    assert doc["phases"]["references"] > 0 and doc["phases"]["native renders"] > 0


def test_phases_prints_the_runs_phases_under_the_makefiles_steps(run_report, tmp_path):
    _, out, _ = run_report
    doc = json.loads((out / "metrics.json").read_text())
    inner = sum(doc["phases"].values())
    steps = tmp_path / "phases.txt"
    steps.write_text(f"sweeps 1000.0 1012.5 0\nrun 1012.5 {1012.5 + inner + 20:.6f} 1\ndashboard 2000 2002 0\n")
    status, text, err = _phases([out, "--steps", steps])
    assert status == 0, err
    lines = text.splitlines()
    row = {ln.split("│")[1].strip(): [c.strip() for c in ln.split("│")[2:]] for ln in lines if ln.count("│") >= 5}
    assert row["sweeps"][:2] == ["12.5", f"{100 * 12.5 / (12.5 + inner + 20 + 2):.0f} %"]
    assert row["run"][0] == f"{inner + 20:.1f}" and row["run"][2].startswith("exit status 1")
    assert row["rest"][0] == "20.0"              # the step's wall time beyond the run's phases
    assert row["total"][0] == f"{12.5 + inner + 20 + 2:.1f}" and row["total"][2] == "3 steps"
    n_refs = sum(1 for s in doc["scenes"] for r in s["renders"] if r["side"] == "mitsuba" and not r["same_as"])
    assert f"0 of {n_refs} from the cache" in row["references"][2]   # the run's cache was empty: a cold run
    assert list(row)[:3] == ["sweeps", "run", "load"] and list(row)[-2:] == ["dashboard", "total"]


def test_phases_of_a_run_alone_adds_load_and_pages_to_its_summary(run_report):
    _, out, _ = run_report
    doc = json.loads((out / "metrics.json").read_text())
    rows = phase_table.table_rows([], doc)
    wall = doc["summary"]["seconds"] + doc["phases"]["load"] + doc["phases"]["pages"]
    assert rows[0] == phase_table.Row(0, "run", pytest.approx(wall), "the run from loading its scenes to its pages")
    assert rows[-1].seconds == pytest.approx(wall)
    assert "rest" not in [r.phase for r in rows]


def test_a_run_on_workers_shows_no_rest():
    doc = {"summary": {"seconds": 10.0}, "phases": {"references": 30.0},
           "settings": {"cluster": {"mode": "local", "workers": 4}}, "scenes": []}
    rows = phase_table.table_rows([{"step": "run", "seconds": 12.0, "status": 0, "started": 0.0}], doc)
    assert [(r.phase, r.seconds) for r in rows] == [("run", 12.0), ("references", 30.0), ("rest", None),
                                                    ("total", 12.0)]


@pytest.mark.parametrize("line, message", [
    ("sweeps 1 2", "line 2: expected 'STEP START END STATUS', got 'sweeps 1 2'"),
    ("sweeps 1 nan 0", "line 2 END: expected a finite number, got 'nan'"),
    ("sweeps 5 2 0", "line 2: END 2 is before START 5"),
    ("sweeps 1 2 x", "line 2 STATUS: expected a number, got 'x'"),
])
def test_a_malformed_steps_file_exits_2_naming_the_file_and_line(tmp_path, line, message):
    steps = tmp_path / "phases.txt"
    steps.write_text(f"atlas 0 1 0\n{line}\n")
    status, text, err = _phases([tmp_path])
    assert status == 2 and text == ""
    assert err.strip() == f"phong-validate: error: {steps} {message}"


def test_no_report_here_exits_2(tmp_path):
    status, _, err = _phases([tmp_path])
    assert status == 2
    assert err.strip() == f"phong-validate: error: {tmp_path}: neither phases.txt nor metrics.json " \
                          f"(no report's phases here)"
    (tmp_path / "metrics.json").write_text("{not json")
    status, _, err = _phases([tmp_path])
    assert status == 2 and err.startswith(f"phong-validate: error: {tmp_path / 'metrics.json'}: not readable as JSON")
    status, _, err = _phases([tmp_path, "--steps", tmp_path / "nope.txt"])
    assert status == 2 and err.strip() == f"phong-validate: error: {tmp_path / 'nope.txt'}: no such file"
