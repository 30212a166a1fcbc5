"""A/B remeasurements kept in the run history: one row per ``compare A B --remeasure --history DB``.

    pair_id = record_pair(history, comparison, "main", "HEAD")   # comparison: validation.remeasure's
    read_pairs(history, limit=20)                                  # the newest first, as the dashboard shows them

A pair is no run: it has no scenes of its own and no place in a series (its two builds were timed
beside each other, not one after the other), so it is kept whole in the ``pairs`` table: both refs
and commits, the machine key, the settings (frames, processes, threads, seed, factor) and every
finding with its statistic, as ``compare --json`` writes them (NaN as null).
"""
from __future__ import annotations

import sqlalchemy as sa

from validation.history import schema
from validation.store import finite

__all__ = ["record_pair", "read_pairs"]


def record_pair(history, comparison, base_ref: str, new_ref: str) -> int:
    """The id of the new row of ``comparison`` (a remeasurement's) in the history's pairs table."""
    c = comparison
    with history.transaction() as conn:
        return conn.execute(sa.insert(schema.pairs).values(
            created=c.base.created, base_ref=base_ref, base_commit=c.base.commit, new_ref=new_ref,
            new_commit=c.new.commit, machine_key=c.new.machine_key, exit_status=c.exit_status,
            settings=finite(c.settings), findings=finite([f.as_dict() for f in c.findings]))).inserted_primary_key[0]


def read_pairs(history, limit: int = 20) -> list[dict]:
    """The newest ``limit`` pairs, newest first: each row's columns, ``regressions`` (the names of
    the findings that are) and ``changes`` (every slower or faster finding)."""
    t = schema.pairs
    with history.transaction() as conn:
        rows = conn.execute(sa.select(t).order_by(t.c.id.desc()).limit(limit)).mappings().all()
    out = []
    for r in rows:
        d = dict(r)
        d["regressions"] = [f["name"] for f in d["findings"] if f.get("regression")]
        d["changes"] = [f for f in d["findings"] if f.get("verdict") in ("slower", "faster")]
        out.append(d)
    return out
