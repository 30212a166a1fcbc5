"""An unexpected error in `phong-validate` (issue 27): one line naming the scene and the step that
failed, never the exception's class name as the message, the traceback in OUT/error.log (or a
temporary file), exit status 2. The failure is real: a --renderer plug-in whose image breaks the
harness's checks of it (every numpy ufunc on it raises)."""
import re
from pathlib import Path

import numpy as np

from tests.builders import TEST_SCENES
from validation.commands import main as phong_validate

GLOSSY = TEST_SCENES / "tiny-glossy.toml"
FAST = ["--spp", "16", "--supersample", "2", "--timing-runs", "1"]
OPTION = f"--renderer mine={__name__}:poisoned_renderer"


class PoisonedImage(np.ndarray):
    """A float32 array of the right shape whose every ufunc raises (what no --renderer check expects)."""

    def __array_ufunc__(self, *args, **kwargs):
        raise RuntimeError("this array refuses every ufunc")


def poisoned_renderer(scene, width, height):
    return np.zeros((height, width, 3), np.float32).view(PoisonedImage)


def _run(out, capsys, monkeypatch):
    monkeypatch.delenv("PHONG_DEBUG", raising=False)
    status = phong_validate(["run", str(GLOSSY), "-o", str(out), *FAST, *OPTION.split(" ", 1)])
    return status, capsys.readouterr().err.splitlines()


def test_an_unexpected_error_names_the_scene_and_step_and_logs_the_traceback(tmp_path, capsys, monkeypatch):
    out = tmp_path / "report"
    out.mkdir()                                   # an earlier report's folder: the log goes there
    status, err = _run(out, capsys, monkeypatch)
    log = out / "error.log"
    assert (status, err) == (2, [f"phong-validate: error: {GLOSSY}: {OPTION} failed: this array refuses every "
                                 f"ufunc (an unexpected error; the traceback is in {log})"])
    assert "RuntimeError" not in err[0]
    text = log.read_text()
    assert text.startswith("Traceback (most recent call last):")
    assert text.rstrip().endswith("RuntimeError: this array refuses every ufunc")
    assert "__array_ufunc__" in text
    assert sorted(p.name for p in out.iterdir()) == ["error.log"]      # no half-written report, no temp file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_without_an_output_folder_the_traceback_goes_to_a_temporary_file(tmp_path, capsys, monkeypatch):
    out = tmp_path / "not-yet"
    status, err = _run(out, capsys, monkeypatch)
    assert status == 2 and len(err) == 1
    head = f"phong-validate: error: {GLOSSY}: {OPTION} failed: this array refuses every ufunc "
    tail = r"\(an unexpected error; the traceback is in (\S+phong-validate-error-\S+\.log)\)"
    m = re.fullmatch(re.escape(head) + tail, err[0])
    assert m, err[0]
    log = Path(m.group(1))
    try:
        assert log.read_text().rstrip().endswith("RuntimeError: this array refuses every ufunc")
    finally:
        log.unlink()
    assert not out.exists()
