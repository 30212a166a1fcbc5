"""The thresholds of ``phong-validate compare`` (validation.history.compare) and the choices of
``phong-validate history`` (validation.history.backfill); this module loads nothing heavy, so the
command line can show the defaults."""
from __future__ import annotations

from validation.builds.environment import ENV_MODES

__all__ = ["FACTOR", "TIMING_SIGNIFICANCE", "TIMING_RESOLUTION_S", "NOISE_FREE_SIGNIFICANCE", "ENV_MODES",
           "RESERVED_OPTIONS"]

#: a timing regresses when its median grows beyond this factor (and Mann-Whitney U says so)
FACTOR = 1.1
#: Mann-Whitney U's two-sided level, per timing
TIMING_SIGNIFICANCE = 0.002
#: a timing regresses only when its median also grew by more than this (seconds): run to run, a
#: pass of a fraction of a millisecond moves by tens of microseconds with the interpreter's state
#: (measured here: a 0.17 ms pass 14 % slower between two runs of unchanged code, steadily)
TIMING_RESOLUTION_S = 1e-4
#: the family-wise level of the noise-free error's z-tests, over every rung of one comparison (Sidak):
#: one comparison of unchanged code in a thousand flags a rung (measured here: 858 rung comparisons
#: of unchanged code, 66 pairs of 12 runs with references of different seeds, |z| <= 2.9, sd 0.99)
NOISE_FREE_SIGNIFICANCE = 0.001
#: run options the backfill sets itself
RESERVED_OPTIONS = ("-o", "--output", "--history", "--commit", "--branch")
