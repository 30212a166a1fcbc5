"""The dashboard's rates on real histories: ``python -m tests.validation.history.dashboard_rates N``
builds N histories as tests/validation/history/test_dashboard.py does (14 runs of tiny-glossy, a
2 % kd step at commit 8, a 30 % slower Phong shading pass at commit 11) and prints, per history and
in all: change points in the eight runs of unchanged code, the kd step found at commit 8 (Phong's
agreement) and no accuracy change point elsewhere, the timing step found at commit 11 (Phong's
shade pass) and timing change points at other commits. Each history takes about 30 s."""
from __future__ import annotations

import sys
from pathlib import Path

from tests.validation.history.rates import rounds
from tests.validation.history.test_dashboard import KD_AT, SLOW_AT, _by_commit, build_history


def one(folder: Path) -> dict:
    b = build_history(folder)
    unchanged = b.doc(b.unchanged)["change_points"]
    found = _by_commit(b, b.doc())
    accuracy = {i: [c["measure"] for c in cs if not c["measure"].startswith("timing/")] for i, cs in found.items()}
    timing = {i: [c["measure"] for c in cs if c["measure"].startswith("timing/")] for i, cs in found.items()}
    return {"unchanged": [c["measure"] for c in unchanged],
            "kd": "agreement/native_phong" in accuracy.get(KD_AT, []),
            "kd_noise_free": sorted(m for m in accuracy.get(KD_AT, []) if m.startswith("noise_free/")),
            "accuracy_elsewhere": {i: m for i, m in accuracy.items() if i != KD_AT and m},
            "slower": "timing/native_phong/shade" in timing.get(SLOW_AT, []),
            "timing_elsewhere": {i: m for i, m in timing.items() if i != SLOW_AT and m}}


def main(n: int) -> None:
    rows = rounds(n, one, "dashboard-rates-")
    print(f"unchanged code, no change point: {sum(not r['unchanged'] for r in rows)} of {n}; "
          f"kd step at commit {KD_AT}: {sum(r['kd'] for r in rows)} of {n}, an accuracy change point elsewhere: "
          f"{sum(bool(r['accuracy_elsewhere']) for r in rows)} of {n}; the kd step in a noise-free series: "
          f"{sum(bool(r['kd_noise_free']) for r in rows)} of {n}; slower pass at commit {SLOW_AT}: "
          f"{sum(r['slower'] for r in rows)} of {n}, a timing change point elsewhere: "
          f"{sum(bool(r['timing_elsewhere']) for r in rows)} of {n}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)
