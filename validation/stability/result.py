"""One row of a stability table, and a scene's table with its verdict.

A row (:class:`Finding`) states what was checked, the worst value seen, the limit it is held
to and whether it passed (None: an informational row); a worst value that is NaN or Inf is
written as null. A table passes when no row failed.
"""
from __future__ import annotations

from dataclasses import dataclass

from validation.store import finite

__all__ = ["Finding", "result"]


@dataclass
class Finding:
    """One row of the stability table."""
    name: str
    what: str
    passed: bool | None          # None: informational / skipped
    worst: float | None = None
    limit: float | None = None
    note: str = ""

    def as_dict(self) -> dict:
        d = {"name": self.name, "what": self.what, "passed": None if self.passed is None else bool(self.passed),
             "worst": _number(self.worst), "limit": _number(self.limit)}
        if self.note:
            d["note"] = self.note
        return d


def _number(x):
    """A worst value or a limit for JSON: a float, or None when there is none or it is NaN / Inf
    (validation.store.finite: null, never the string "NaN")."""
    return None if x is None else finite(float(x))


def result(name: str, checks: list[Finding], seconds: float) -> dict:
    """{"scene", "checks": [row dicts], "passed", "verdict": "pass" | "fail", "seconds"}."""
    passed = all(c.passed is not False for c in checks)
    return {"scene": name, "checks": [c.as_dict() for c in checks], "passed": passed,
            "verdict": "pass" if passed else "fail", "seconds": round(seconds, 3)}
