"""Skips for a machine too busy to time: one way to raise them, and the count of them that every
session ends with (tests/conftest.py hooks :func:`note` and :func:`summary` in), so a CI whose
timing tests never ran shows it in its log."""
from __future__ import annotations

import pytest

#: the user property a busy-machine skip's report carries: its reason
PROPERTY = "busy_machine"


class BusyMachine(pytest.skip.Exception):
    """A skip because the machine was too busy to time (a skip to pytest, counted apart)."""
    __module__ = "builtins"   # as pytest's own Skipped: "BusyMachine: reason" in the short summary


def skip_busy(reason: str):
    """Skip the running test: the machine was too busy to time what it checks, for ``reason``."""
    __tracebackhide__ = True  # the skip's place is the caller's line, as pytest.skip's
    raise BusyMachine(msg=reason)


def note(report, call) -> None:
    """Mark ``report`` (of any phase) as a busy-machine skip where ``call`` raised one."""
    if call.excinfo is not None and call.excinfo.errisinstance(BusyMachine):
        report.user_properties.append((PROPERTY, str(call.excinfo.value)))


def summary(terminalreporter) -> None:
    """The line 'busy-machine skips: N', always (0 too), then each one's test and reason."""
    busy = [(r.nodeid, reason) for r in terminalreporter.stats.get("skipped", [])
            for key, reason in r.user_properties if key == PROPERTY]
    terminalreporter.write_line(f"busy-machine skips: {len(busy)}"
                                + (" (these timing checks did not run)" if busy else ""))
    for nodeid, reason in busy:
        terminalreporter.write_line(f"  {nodeid}: {reason}")
