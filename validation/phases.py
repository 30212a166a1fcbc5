"""The phases of a run: where its wall time goes, phase by phase.

``phong-validate run`` times its own phases, per scene (``phases`` in each scene's entry of
metrics.json) and for the whole run (``phases`` at the top: the scenes' phases summed, plus the
run's own), and ``phong-validate phases`` prints them beside the steps of ``make report`` that
the Makefile times (sweeps, atlas, run, dashboard).

    phases = Phases()
    with phases.timed("references"):
        ...                                  # a phase timed twice adds up
    phases.as_dict()                         # {phase: seconds}, in RUN_PHASES' order

A phase's time is wall time (``time.perf_counter``), in seconds. Summed over scenes that ran at
once (``--workers N``, ``--cluster``), it is worker time: more than the run's wall time.
"""
from __future__ import annotations

import time
from contextlib import contextmanager

__all__ = ["RUN_PHASES", "Phases", "summed"]

#: (phase, what it does) of a run, in the order they happen
RUN_PHASES = (
    ("load", "the scenes loaded and checked, other renderers' images read and their callables imported"),
    ("fits", "the best-fit Phong lobe of every material that has one (step 2a; cached)"),
    ("references", "Mitsuba's renders, steps 1-3 and the ambient row (cached by content)"),
    ("native renders", "the native rungs 4-8: a first frame and R warm frames each, a speed probe after each"),
    ("effect costs", "the step-4 frame with and without each simulated effect"),
    ("metrics", "regions, every rung against its base and the truth (FLIP included), the agreement tests"),
    ("other renderers", "the --image and --renderer images on the ladder"),
    ("stability", "the scene's stability table: hard cases, transforms, the float64 oracle"),
    ("scene files", "EXRs, PNG previews, error maps and the ladder chart of each scene"),
    ("pages", "the tables, the spectra section, every HTML page and metrics.json"),
)
_ORDER = {name: i for i, (name, _) in enumerate(RUN_PHASES)}


class Phases:
    """Seconds per phase (module docstring)."""

    def __init__(self) -> None:
        self._seconds: dict[str, float] = {}

    def add(self, name: str, seconds: float) -> None:
        """``seconds`` more for phase ``name``."""
        self._seconds[name] = self._seconds.get(name, 0.0) + float(seconds)

    @contextmanager
    def timed(self, name: str):
        """The wall time inside, added to phase ``name`` (also when it raises)."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t0)

    def as_dict(self) -> dict[str, float]:
        """{phase: seconds}, RUN_PHASES' phases first in their order, any other after them."""
        return dict(sorted(self._seconds.items(), key=lambda kv: _ORDER.get(kv[0], len(_ORDER))))


def summed(*parts: dict) -> dict[str, float]:
    """The phases of several {phase: seconds} (the scenes', the run's own) added up, in order."""
    total = Phases()
    for part in parts:
        for name, seconds in (part or {}).items():
            total.add(name, seconds)
    return total.as_dict()
