"""Plain compare's rates on real runs: ``python -m tests.validation.history.compare_rates N``.

N rounds, each of three runs of scenes/sphere-point.toml (96 x 96, 16 spp, k = 8 as in the
report, ``--timing-runs 10``, one seed: the references of runs B and C come from the cache),
recorded into one SQLite history, one after another: A and B of the same code, then C with every
native frame twice as long (tests.validation.history.faults.slower_frame: a host-side busy loop
outside the timed passes, as long as A's median step-4 frame). Then ``compare`` of two stored
runs, A against B and A against C (validation.history.compare, as the command does). Prints per
round and in all: same code, no regression at all; x 2 found, step 4's frame total (``native_phong
total``) a regression; how many of the five native renders' totals were found slower, how many
timings were left untested, and what compare said of step 4's total. Dr.Jit on its default
threads, as ``phong-validate run`` is. A round takes about 80 s on a loaded 2-core machine.
"""
from __future__ import annotations

import statistics
import sys
from pathlib import Path

import pytest

from tests.validation.history.conftest import phong_validate
from tests.validation.history.faults import slower_frame
from tests.validation.history.rates import rounds
from validation.history import compare as C
from validation.history.database import open_history
from validation.history.record import load_run

SCENE = Path(__file__).resolve().parents[3] / "scenes" / "sphere-point.toml"
RUN = ["--spp", "16", "--timing-runs", "10", "--seed", "0"]
NATIVE = ("native_phong", "native_gouraud", "native_flat", "native_classic", "native_blinn")


def _run(folder: Path, db: str, name: str) -> int:
    status, out, err = phong_validate(["run", str(SCENE), "-o", str(folder / name), *RUN, "--history", db])
    assert status in (0, 1) and "history: recorded run" in out, err
    return int(out.split("history: recorded run ")[1].split()[0])


def _load(db: str, run_id: int):
    h = open_history(db)
    try:
        return load_run(h, run_id)
    finally:
        h.close()


def one(folder: Path) -> dict:
    db = str(folder / "history.sqlite")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(folder / "cache"))
        a = _load(db, _run(folder, db, "a"))
        b = _load(db, _run(folder, db, "b"))
        total = a.scenes["sphere-point"].renders["native_phong"].samples["total"]
        with slower_frame(statistics.median(total)):
            c = _load(db, _run(folder, db, "c"))
    same, slow = C.compare(a, b), C.compare(a, c)
    totals = {f.subject.split()[0]: f.verdict for f in slow.findings
              if f.measure == "timing" and f.subject.endswith(" total")}
    untested = lambda cmp: sum(1 for f in cmp.findings if f.measure == "timing" and f.verdict == "untested")  # noqa: E731
    step4 = next(f for f in slow.findings if f.measure == "timing" and f.subject == "native_phong total")
    return {"same_code_regressions": [f.name for f in same.regressions],
            "same_code_untested": untested(same),
            "found": totals.get("native_phong") == "slower" and any(f.subject == "native_phong total"
                                                                   for f in slow.regressions),
            "totals_slower": sum(1 for r in NATIVE if totals.get(r) == "slower"),
            "slow_untested": untested(slow), "timings": sum(1 for f in slow.findings if f.measure == "timing"),
            "step4_total": f"{step4.verdict}: {step4.reason} ({step4.note}) {step4.remedy}",
            "ratio": statistics.median(c.scenes["sphere-point"].renders["native_phong"].samples["total"])
            / statistics.median(total)}


def main(n: int) -> None:
    rows = rounds(n, one, "compare-rates-")
    print(f"same code, no regression: {sum(not r['same_code_regressions'] for r in rows)} of {n} "
          f"(untested timings a comparison: median {statistics.median(r['same_code_untested'] for r in rows)} of "
          f"{rows[0]['timings']}); x 2 frame total found (native_phong total slower): "
          f"{sum(r['found'] for r in rows)} of {n} (measured ratio median "
          f"{statistics.median(r['ratio'] for r in rows):.2f}; all five renders' totals slower in "
          f"{sum(r['totals_slower'] == len(NATIVE) for r in rows)} of {n}; untested timings: median "
          f"{statistics.median(r['slow_untested'] for r in rows)})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
