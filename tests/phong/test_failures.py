"""phong.failures (issue 27): an unexpected error names its scene and step, never its class as the
message, and leaves its traceback in OUT/error.log (or a temporary file); `phong render` exits 2."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from phong import failures
from tests.builders import SUITE
from validation.masking import masked

SCENE = SUITE / "sphere-point.toml"


def _phong() -> list[str]:
    script = Path(sys.executable).with_name("phong")
    return [str(script)] if script.exists() else [sys.executable, "-m", "phong.cli"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_phong_render_names_the_scene_and_step_when_stdout_fails(tmp_path):
    """A real failure: stdout is /dev/full, so the summary line cannot be written (ENOSPC)."""
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k != "PHONG_DEBUG"} | {"PYTHONUNBUFFERED": "1"}
    with open("/dev/full", "w") as full:
        p = subprocess.run([*_phong(), "render", str(SCENE), "-o", str(out / "a.png"), "--width", "16",
                            "--height", "16"], stdout=full, stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    log = out / "error.log"
    assert (p.returncode, p.stderr) == (2, f"phong: error: {SCENE}: reporting failed: [Errno 28] No space left on "
                                           f"device (an unexpected error; the traceback is in {log})\n")
    assert log.read_text().rstrip().endswith("OSError: [Errno 28] No space left on device")
    assert sorted(x.name for x in out.iterdir()) == ["a.png", "error.log"]


def test_the_innermost_step_names_the_failure():
    with pytest.raises(ZeroDivisionError) as e:
        with failures.step("the run", "a.toml"), failures.step("rendering", "a.toml"):
            float("1") / 0
    assert e.value.failed_step == failures.Step("rendering", "a.toml")
    assert str(e.value.failed_step) == "a.toml: rendering"
    message = failures.report(e.value, "prog", None)
    log = Path(message.rsplit("the traceback is in ", 1)[1][:-1])
    try:
        assert message == f"prog: error: a.toml: rendering failed: float division by zero (an unexpected error; " \
                          f"the traceback is in {log})"
        assert log.name.startswith("prog-error-") and "ZeroDivisionError: float division by zero" in log.read_text()
    finally:
        log.unlink()


def test_the_log_is_written_atomically_and_a_password_never_shows(tmp_path):
    """The harness's redaction (validation.masking) reaches the line and the log."""
    try:
        raise RuntimeError("cannot connect to postgresql://alice:s3cret@db.example/history\nsecond line")
    except RuntimeError as e:
        (tmp_path / "error.log").write_text("an older log")
        path = failures.write_log(e, tmp_path, "prog", redact=masked)
        message = failures.report(e, "prog", tmp_path, redact=masked)
    assert path == tmp_path / "error.log" and sorted(p.name for p in tmp_path.iterdir()) == ["error.log"]
    text = path.read_text()
    assert "s3cret" not in text and "postgresql://alice:***@db.example/history" in text
    assert message == ("prog: error: cannot connect to postgresql://alice:***@db.example/history\\nsecond line "
                       f"(an unexpected error; the traceback is in {path})")


def test_the_output_folder_of_an_option(tmp_path):
    (tmp_path / "d").mkdir()
    assert failures.output_folder(str(tmp_path / "d")) == tmp_path / "d"
    assert failures.output_folder(str(tmp_path / "d" / "ref.exr")) == tmp_path / "d"
    assert failures.output_folder(str(tmp_path / "missing")) is None
    assert failures.output_folder(str(tmp_path / "missing" / "ref.exr")) is None
    assert failures.output_folder(None) is None
