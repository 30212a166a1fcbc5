"""Series thinned to what a chart can draw: min and max per bucket, every flagged point kept.

    shown = decimate(points, limit=CHART_POINTS, keep={run, ...}, newest=IMAGES)

A chart of a long history (5,000 runs: a point per run) holds more points than a browser draws in
a few seconds, and more than its pixels can tell apart. Where a series has more than ``limit``
points, the older part is cut into buckets of consecutive points and each bucket keeps the point
of its least and of its greatest value (in their order), so every excursion still reaches its
height and every step stays where it is; a bucket with a gap (a failed commit, a missing value)
keeps one gap, so the line still breaks there. Kept whatever the bucket: the newest ``newest``
points (those with previews: clicking one opens its images) and every point whose run is in
``keep`` (the change points and the runs on either side of them, the accepted runs) or that is
flagged busy (a hollow point says the machine ran at another speed). The result has at most
``limit`` points plus the kept ones and the gaps.
"""
from __future__ import annotations

__all__ = ["decimate", "min_max", "CHART_POINTS"]

#: the most points of one series a chart of the scene page draws
CHART_POINTS = 1000


def min_max(values: list, buckets: int) -> list[int]:
    """The indices of the least and greatest value of each of ``buckets`` runs of consecutive
    values (None: a gap, one kept per bucket), in order; every index where there are no more
    values than 2 x buckets."""
    n = len(values)
    if n <= 2 * buckets:
        return list(range(n))
    out: list[int] = []
    for b in range(buckets):
        lo, hi = b * n // buckets, (b + 1) * n // buckets
        valued = [i for i in range(lo, hi) if values[i] is not None]
        gap = next((i for i in range(lo, hi) if values[i] is None), None)
        picks = set() if gap is None else {gap}
        if valued:
            picks |= {min(valued, key=values.__getitem__), max(valued, key=values.__getitem__)}
        out += sorted(picks)
    return out


def decimate(points: list[dict], limit: int = CHART_POINTS, keep: set | frozenset = frozenset(),
             newest: int = 100) -> list[dict]:
    """``points`` (dicts with "run", "value", "busy") thinned as the module docstring says."""
    if len(points) <= limit:
        return points
    newest = min(newest, limit // 2)
    old, recent = points[:len(points) - newest], points[len(points) - newest:]
    chosen = set(min_max([p["value"] for p in old], max(1, (limit - newest) // 2)))
    chosen |= {i for i, p in enumerate(old) if p["run"] in keep or p.get("busy")}
    return [old[i] for i in sorted(chosen)] + recent
