"""File modes under threads: the process's umask read without setting it (Linux's
``/proc/self/status``), a distinctive umask set for one test, a thread that watches the umask while
others write, and the modes of everything under a folder.

The harness must never set the umask (it is one for the whole process: a Dask worker's threads
share it), so a test that sets one is the only writer of it and expects to see that value alone.
"""
from __future__ import annotations

import os
import re
import stat
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import pytest

STATUS = Path("/proc/self/status")
#: the umask the tests set: its modes (0640 files, 0750 folders) are neither mkstemp's 0600 nor 0666
TEST_UMASK = 0o027


def current_umask() -> int:
    """The process's umask, read from /proc/self/status (Linux 4.7+): reading it so sets nothing."""
    m = re.search(r"^Umask:\s*([0-7]+)$", STATUS.read_text(), re.MULTILINE)
    if m is None:
        pytest.skip("this kernel's /proc/self/status has no Umask line")
    return int(m.group(1), 8)


@contextmanager
def umask_set_to(mask: int):
    """The test's own umask inside (and the old one back after); thread switches as often as the
    interpreter allows, so that writers interleave at every bytecode."""
    if not STATUS.is_file():
        pytest.skip("no /proc/self/status: the umask cannot be read without setting it")
    old, interval = os.umask(mask), sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        yield
    finally:
        sys.setswitchinterval(interval)
        os.umask(old)


class UmaskWatch:
    """A thread that reads the umask again and again while the block runs: ``seen`` holds every
    value it read, ``reads`` how many reads it made."""

    def __init__(self):
        self.seen: set[int] = set()
        self.reads = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def _watch(self):
        while not self._stop.is_set():
            self.seen.add(current_umask())
            self.reads += 1

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=10)
        return False


def modes(folder: Path) -> dict[str, set[int]]:
    """{"files": the permission bits of every file under ``folder``, "folders": of every folder
    under it (``folder`` itself not counted)}."""
    out: dict[str, set[int]] = {"files": set(), "folders": set()}
    for p in Path(folder).rglob("*"):
        out["folders" if p.is_dir() else "files"].add(stat.S_IMODE(p.stat().st_mode))
    return out
