"""An unexpected error in `phong-validate` (issue 27): one line naming the scene and the step that
failed, never the exception's class name as the message, the traceback in a temporary file (the
-o folder left as it was), exit status 2. The failure is real: a --renderer plug-in whose image breaks the
harness's checks of it (every numpy ufunc on it raises)."""
import re
from pathlib import Path

import numpy as np
import pytest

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


@pytest.mark.parametrize("earlier_report", [True, False])
def test_an_unexpected_error_names_the_scene_and_step_and_logs_the_traceback(tmp_path, capsys, monkeypatch,
                                                                             earlier_report):
    out = tmp_path / "report"
    if earlier_report:
        out.mkdir()
        (out / "index.html").write_text("the old report")
    status, err = _run(out, capsys, monkeypatch)
    head = f"phong-validate: error: {GLOSSY}: {OPTION} failed: this array refuses every ufunc "
    tail = r"\(an unexpected error; the traceback is in (\S+/phong-validate-error-\S+\.log)\)"
    m = re.fullmatch(re.escape(head) + tail, err[0]) if status == 2 and len(err) == 1 else None
    assert m, (status, err)
    assert "RuntimeError" not in err[0]
    log = Path(m.group(1))
    try:
        text = log.read_text()
    finally:
        log.unlink()
    assert text.startswith("Traceback (most recent call last):") and "__array_ufunc__" in text
    assert text.rstrip().endswith("RuntimeError: this array refuses every ufunc")
    # the report folder as it was (or still absent), no staging folder left
    assert sorted(p.name for p in tmp_path.iterdir()) == (["report"] if earlier_report else [])
    if earlier_report:
        assert [p.name for p in out.iterdir()] == ["index.html"]
        assert (out / "index.html").read_text() == "the old report"
