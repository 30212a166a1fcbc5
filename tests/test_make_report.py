"""`make report`'s glue: each step timed into REPORT/phases.txt, the run's exit status kept while
the dashboard still runs, and the table of the phases at the end.

The steps' commands are stand-ins (a shell script as BIN/phong-validate that sleeps or fails as a
step would; its `phases` is the real one): what is tested is the Makefile, whose real steps take
minutes (their phases are measured by tests/validation/report/test_phase_table.py on a real run).
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

STAND_IN = """#!/bin/sh
case "$1" in
  sweep) sleep 0.3 ;;
  run) sleep 0.1; exit {run_status} ;;
  dashboard) exit {dashboard_status} ;;
  phases) exec {python} -m validation "$@" ;;
esac
"""


def _make_report(tmp_path, run_status=0, dashboard_status=0):
    if shutil.which("make") is None:
        pytest.skip("no make")
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    script = bin_ / "phong-validate"
    script.write_text(STAND_IN.format(python=sys.executable, run_status=run_status,
                                      dashboard_status=dashboard_status))
    script.chmod(0o755)
    report = tmp_path / "reports" / "latest"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    # -o setup: the set-up (system packages, the environment) is taken as done
    return subprocess.run(["make", "-s", "-o", "setup", "report", f"BIN={bin_}", f"REPORT={report}",
                           f"HISTORY={tmp_path / 'h.sqlite'}", f"DASHBOARD={tmp_path / 'dash'}"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=120), report


def test_make_report_times_every_step_and_ends_with_their_table(tmp_path):
    proc, report = _make_report(tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = (report / "phases.txt").read_text().splitlines()
    steps = [ln.split() for ln in lines]
    assert [s[0] for s in steps] == ["sweeps", "atlas", "run", "dashboard"]
    assert [s[3] for s in steps] == ["0", "0", "0", "0"]
    seconds = {s[0]: float(s[2]) - float(s[1]) for s in steps}
    assert 0.3 <= seconds["sweeps"] < 30 and 0.1 <= seconds["run"] < 30
    assert float(steps[1][1]) >= float(steps[0][2])          # one after the other
    assert "make report: its phases" in proc.stdout
    table = {ln.split("│")[1].strip(): ln.split("│")[2].strip() for ln in proc.stdout.splitlines()
             if ln.count("│") >= 5}
    assert list(table) == ["sweeps", "atlas", "run", "dashboard", "total"]
    assert table["sweeps"] == f"{seconds['sweeps']:.1f}"
    assert table["total"] == f"{sum(seconds.values()):.1f}"


def test_a_failed_run_keeps_its_status_and_the_dashboard_still_runs(tmp_path):
    proc, report = _make_report(tmp_path, run_status=1)
    assert proc.returncode == 2                              # make's own status for a failed recipe
    steps = [ln.split() for ln in (report / "phases.txt").read_text().splitlines()]
    assert [(s[0], s[3]) for s in steps] == [("sweeps", "0"), ("atlas", "0"), ("run", "1"), ("dashboard", "0")]
    assert "exit status 1" in proc.stdout


def test_a_second_report_starts_a_new_steps_file_and_a_failed_dashboard_fails_it(tmp_path):
    _make_report(tmp_path)
    shutil.rmtree(tmp_path / "bin")
    proc, report = _make_report(tmp_path, dashboard_status=2)
    assert proc.returncode == 2
    steps = [ln.split() for ln in (report / "phases.txt").read_text().splitlines()]
    assert [(s[0], s[3]) for s in steps] == [("sweeps", "0"), ("atlas", "0"), ("run", "0"), ("dashboard", "2")]
    assert "make report: its phases" not in proc.stdout     # a failed dashboard stops the report there
