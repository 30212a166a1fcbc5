"""The loop of the rate commands (compare_rates, dashboard_rates): ``n`` rounds of ``one(folder)``,
each in a fresh temporary folder, each round's row printed as it comes."""
from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path


def rounds(n: int, one: Callable[[Path], dict], prefix: str) -> list[dict]:
    """The rows of ``n`` rounds of ``one``."""
    rows = []
    for k in range(n):
        with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
            rows.append(one(Path(tmp)))
        print(k, rows[-1], flush=True)
    return rows
