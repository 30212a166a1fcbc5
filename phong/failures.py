"""Unexpected errors (bugs, not bad input): which scene and which step failed, and the traceback's log.

A pipeline wraps its steps in :func:`step`; an exception that leaves one carries the innermost
step as ``failed_step`` (a :class:`Step`). A command line that meets an exception it does not
know as bad input prints :func:`report` of it, one line: the scene, the step, the exception's own
message (never its class name), and the file :func:`write_log` wrote its traceback to:
``FOLDER/error.log`` when the command names an output folder that exists and may take it
(``phong render``'s), else a new temporary file (``phong-validate``, whose ``-o`` folder a failed
run leaves as it was). Exit status 2, as for bad input; ``PHONG_DEBUG=1`` shows the traceback instead.
A caller that may hold secrets (the harness: database URLs) passes ``redact``, applied to the line
and to the log; the renderer itself holds none.
"""
from __future__ import annotations

import os
import tempfile
import traceback
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .image import atomic_write
from .scene import one_line

LOG_NAME = "error.log"


def _as_is(text: str) -> str:
    return text


@dataclass(frozen=True)
class Step:
    """What was running: ``name`` ("rendering", "writing out/a.png") of ``scene`` (a file or a name)."""
    name: str
    scene: str | None = None

    def __str__(self) -> str:
        return f"{self.scene}: {self.name}" if self.scene else self.name


@contextmanager
def step(name: str, scene=None):
    """Marks an exception leaving the block with this step, unless an inner step marked it first."""
    try:
        yield
    except Exception as e:
        if getattr(e, "failed_step", None) is None:
            try:
                e.failed_step = Step(name, str(scene) if scene is not None else None)
            except AttributeError:   # an extension type without a __dict__: no step to name
                pass
        raise


def output_folder(output) -> Path | None:
    """The folder an ``-o`` names (a folder, or the folder of an output file), when it exists."""
    if not output:
        return None
    path = Path(output)
    if path.is_dir():
        return path
    return path.parent if path.suffix and path.parent.is_dir() else None


def write_log(e: BaseException, folder: Path | None, program: str, redact=_as_is) -> Path:
    """The traceback of ``e`` (through ``redact``) written to ``folder/error.log`` (atomically: a
    temporary name, then renamed) or, without a folder, to a new temporary file; returns its path."""
    text = redact("".join(traceback.format_exception(e)))
    if folder is None:
        fd, name = tempfile.mkstemp(prefix=f"{program}-error-", suffix=".log")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        return Path(name)
    atomic_write(folder / LOG_NAME, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return folder / LOG_NAME


def report(e: BaseException, program: str, folder: Path | None, redact=_as_is) -> str:
    """The one line for an unexpected error: ``PROGRAM: error: SCENE: STEP failed: MESSAGE (an
    unexpected error; the traceback is in LOG)``."""
    where = getattr(e, "failed_step", None)
    message = str(e) or "no message"
    try:
        try:
            log = f"the traceback is in {write_log(e, folder, program, redact)}"
        except OSError:
            if folder is None:
                raise
            log = f"the traceback is in {write_log(e, None, program, redact)}"   # a read-only output folder
    except OSError as w:
        log = f"the traceback could not be written ({w.strerror or w}); PHONG_DEBUG=1 shows it"
    head = f"{where} failed: " if where else ""
    return one_line(redact(f"{program}: error: {head}{message} (an unexpected error; {log})"))
