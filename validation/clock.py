"""The time a document or a row records: now, in UTC, ISO 8601 to the second.

Every ``created`` (metrics.json, fit.json, atlas.json, study.json, dashboard.json, compare's JSON)
and the times of the history's rows (a run's created and recorded, an acceptance's) are
:func:`utc_now`, so that they sort as text and compare between machines in other time zones.
"""
from __future__ import annotations

import datetime as _dt

__all__ = ["utc_now"]


def utc_now() -> str:
    """Now in UTC, e.g. ``2026-05-09T07:29:33+00:00``."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
