"""The busy-machine skips' count (tests/busy.py, hooked in by tests/conftest.py), in a pytest
session of its own: counted apart from other skips, with each one's test and reason; 0 said too."""
import os
import subprocess
import sys

from tests.builders import ROOT

TESTS = '''
import pytest
from tests.busy import skip_busy

@pytest.fixture
def timed():
    skip_busy("the machine was too busy to time, 3 times: a fixture's reason")

def test_timed_in_its_body():
    skip_busy("the machine was too busy to time a 30 % change, three times")

def test_timed_in_a_fixture(timed):
    pass

def test_without_a_tool():
    pytest.skip("no pdflatex here")

def test_that_passes():
    assert 1 + 1 == 2
'''


def _session(tmp_path, tests: str) -> subprocess.CompletedProcess:
    """pytest -q on test_x.py holding ``tests``, beside a conftest that takes tests/conftest.py's hooks."""
    (tmp_path / "conftest.py").write_text("from tests.conftest import pytest_runtest_makereport, "
                                          "pytest_terminal_summary  # noqa: F401\n")
    (tmp_path / "test_x.py").write_text(tests)
    (tmp_path / "pytest.ini").write_text("[pytest]\naddopts = -ra\n")     # as the project's, rootdir here
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_x.py"],
                          cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                          capture_output=True, text=True, timeout=120)


def test_busy_skips_are_counted_with_their_tests_and_reasons(tmp_path):
    r = _session(tmp_path, TESTS)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    # after the short test summary (-ra), before the closing count: the last lines of the session
    assert lines[-4:] == [
        "busy-machine skips: 2 (these timing checks did not run)",
        "  test_x.py::test_timed_in_its_body: the machine was too busy to time a 30 % change, three times",
        "  test_x.py::test_timed_in_a_fixture: the machine was too busy to time, 3 times: a fixture's reason",
        lines[-1]]
    assert lines[-1].startswith("1 passed, 3 skipped in ")
    # pytest's own short summary: every skip, a busy one at the line of the test that skipped
    assert sum(ln.startswith("SKIPPED [1] ") for ln in lines) == 3
    assert "SKIPPED [1] test_x.py:10: BusyMachine: the machine was too busy to time a 30 % change, three times" in lines


def test_a_session_without_one_says_0(tmp_path):
    r = _session(tmp_path, "import pytest\n\ndef test_without_a_tool():\n    pytest.skip('no pdflatex here')\n")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[-2] == "busy-machine skips: 0"
