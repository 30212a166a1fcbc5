"""Wide triangles: rasterized per sample, with their setup read as kernel constants.

The span walk of raster.py pays for every covered sample with a scattered store, and a frame
that has spans to walk pays for a visibility buffer: cleared, filled, counted and read back by the
shading pass. That cost is the same for a floor, a wall or a full-screen quad, which are 2
triangles that cover most samples, as for a mesh of tiny ones. A *wide* triangle covers at least
``1 / WIDE_SHARE`` of the image's samples. Up to ``MAX_WIDE`` of them per frame are not walked.
Every sample evaluates their edge functions and depth planes itself instead, inside whichever
kernel reads the visibility buffer (the shading pass). Each wide triangle's setup is a
width-1 array that the kernel loads once and broadcasts (no gather per sample), and the
nearest key stays in a register.

The keys are those of the span walk to the bit, so the depth test cannot tell which path a
triangle took:

- coverage: E_k = C_k + B_k row + A_k col > 0 for the three edges, with row and col counted from
  the triangle's box origin. These are the same integer-valued float64 edge functions, with the
  tie-breaking half in C_k, that the span walk solves exactly per row;
- depth: the float32 plane (z00 + zy row) + zx col, evaluated in the span walk's order of
  operations, and its reciprocal (perspective: the plane is 1 / z);
- key: (float32 depth bits << 32) | triangle, and the smallest one wins.

A sample outside the triangle's box cannot pass the three edge tests, so there is no box test.
Cost: about a dozen vector operations per sample and wide triangle, in place of about 20 bytes of
memory traffic per sample for the buffer and a scatter per covered sample.
"""
from __future__ import annotations

from dataclasses import dataclass

import drjit as dr

MAX_WIDE = 8         # wide triangles per frame; the rest are walked as spans
WIDE_SHARE = 32      # wide: a screen area of at least 1 / WIDE_SHARE of the image's samples


@dataclass
class WideTriangle:
    """One wide triangle's setup, each field a width-1 array (raster.Setup's fields)."""
    x0: object
    y0: object
    C: list
    A: list
    B: list
    z00: object
    zx: object
    zy: object
    tri: object


def candidates(area, samples: int):
    """Bool per screen triangle: its screen ``area`` (in samples) makes it a wide one."""
    return area >= samples / WIDE_SHARE


def choose(jit, candidate, limit: int = MAX_WIDE):
    """(indices, Bool per screen triangle) of the frame's wide triangles: the first ``limit``
    candidates by index (``candidate`` evaluated), or (None, None) when there is none (then the
    choice has cost one compaction)."""
    index = dr.compress(candidate)
    if dr.width(index) == 0:
        return None, None
    if dr.width(index) > limit:
        index = dr.gather(jit.UInt32, index, dr.arange(jit.UInt32, limit))
    chosen = dr.zeros(jit.Bool, dr.width(candidate))
    dr.scatter(chosen, True, index)
    return index, chosen


def gather(jit, s, index) -> list[WideTriangle]:
    """The setup of the screen triangles ``index`` (UInt32), as WideTriangles of width-1 arrays."""
    out = []
    for b in range(dr.width(index)):
        t = dr.gather(jit.UInt32, index, jit.UInt32(b))

        def g(arr, kind, t=t):
            return dr.gather(kind, arr, t)
        out.append(WideTriangle(g(s.x0, jit.UInt32), g(s.y0, jit.UInt32),
                                [g(c, jit.Float64) for c in s.C], [g(a, jit.Float64) for a in s.A],
                                [g(b_, jit.Float64) for b_ in s.B],
                                g(s.z00, jit.Float), g(s.zx, jit.Float), g(s.zy, jit.Float), g(s.tri, jit.UInt32)))
    dr.eval(out)
    return out


def nearest(jit, view, wide: list[WideTriangle], X, Y, keys, counts=None):
    """The visibility keys with the wide triangles' fragments depth-tested in, per sample at
    integer sample coordinates (X, Y) (UInt32); with ``counts``, also the fragments per sample.
    Lazy: evaluated by the kernel that reads them."""
    Xi, Yi = jit.Int32(X), jit.Int32(Y)
    for w in wide:
        row, col = Yi - jit.Int32(w.y0), Xi - jit.Int32(w.x0)
        r64, c64 = jit.Float64(row), jit.Float64(col)
        inside = jit.Bool(True)
        for C, A, B in zip(w.C, w.A, w.B, strict=True):
            inside &= (C + B * r64) + A * c64 > 0
        plane = (w.z00 + w.zy * jit.Float(row)) + w.zx * jit.Float(col)
        depth = plane if view.ortho else dr.rcp(plane)
        inside &= depth > 0
        key = (jit.UInt64(dr.reinterpret_array(jit.UInt32, depth)) << 32) | jit.UInt64(w.tri)
        keys = dr.select(inside, dr.minimum(keys, key), keys)
        if counts is not None:
            counts = counts + jit.UInt32(inside)
    return keys, counts
