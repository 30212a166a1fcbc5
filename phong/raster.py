"""Rasterization on Dr.Jit: clipping, triangle setup, scan conversion and the depth test.

Data-parallel passes, no Python loop over triangles or pixels:

1. vertex pass: eye-relative world positions to view coordinates and continuous pixel coordinates
   (camera.py's projection, in samples: supersampling renders k W x k H samples);
2. clipping against the near plane z = near: a triangle with one or two vertices behind it is cut
   (Sutherland-Hodgman against one plane) into one or two triangles, the cut points computed from
   the edge's lower-indexed vertex so that neighbours agree to the bit; none is dropped whole and
   nothing is projected through w <= 0;
3. triangle setup: vertices snapped to 1/16 sample, signed area (zero-area triangles are skipped,
   back faces culled only where the caller says it cannot change the image), bounding box clamped
   to the image, edge functions;
4. fragment generation: each bounding box is cut into spans (row segments of at most SPAN
   samples); one lane walks a span, finding its triangle from its index by an inclusive prefix sum
   of per-triangle start marks, over the samples of the span that its three edge functions put
   inside the triangle (solved exactly for the row, see ``_inside_interval``);
5. depth test: packed keys (float32 view depth bits << 32 | triangle id), one UInt64 per sample
   in the visibility buffer, ~0 for the background: a plain scatter, then an atomic min only for
   the fragments that beat what was stored (see ``fragment_pass``).

Wide triangles (wide.py: up to 8 a frame, each covering at least 1/32 of the image) skip
steps 4 and 5: the kernel that reads the buffer tests them per sample and keeps the nearest key,
to the bit what the walk would have stored.

Fill rule: with vertices snapped to 1/16 sample and sample centres at odd multiples of 1/32, every
edge function value is an integer, computed exactly in float64 (for coordinates within ~5 million
samples of the image), so two triangles that share an edge compute exactly opposite values; a
sample exactly on an edge goes to the triangle it would fall in if nudged by (eps^2, eps). Shared
edges are covered exactly once: watertight. Edges move by at most 1/32 sample.

Sample layout: the visibility buffer holds the k^2 samples of a pixel contiguously,
index = (j W + i) k^2 + b k + a for sample (a, b) of pixel (i, j), so a box filter is a block sum.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import drjit as dr
import numpy as np

from . import camera, wide

SNAP = 16.0      # sub-sample precision of vertex positions: 1/16 sample
SPAN = 32        # samples per span: a fragment-pass lane walks at most this many
EMPTY = 0xFFFF_FFFF_FFFF_FFFF
EMPTY_ID = 0xFFFF_FFFF


@dataclass
class Visibility:
    keys: object            # UInt64 per sample
    width: int              # pixels
    height: int
    k: int                  # samples per pixel along each axis
    fragments: int = 0
    triangles: int = 0      # screen triangles after clipping and culling
    clipped: int = 0        # input triangles cut by the near plane
    counts: object = None   # UInt32 fragments per sample, when asked for (tests)
    wide: list = dataclasses.field(default_factory=list)   # wide.WideTriangle tested per sample
    walked: bool = True     # whether any triangle was walked as spans (else every key is a wide one's)
    depth: bool = True      # whether the keys carry depth (see rasterize's ids_first)
    overlapped: bool = False   # an ids-first walk found a sample covered twice and walked again
    ids: object = None      # UInt32 triangle ids (EMPTY_ID: none) where the ids-first walk answered

    @property
    def samples(self) -> int:
        return self.width * self.height * self.k * self.k


@dataclass
class ScreenTriangles:
    X: list            # 3 x Float
    Y: list
    inv_z: list        # 3 x Float: 1 / view depth, linear in screen space
    tri: object        # UInt32: the input triangle (0xFFFFFFFF: none)


def _clip_point(jit, va, vb, ia, ib, near):
    """The point on edge (a, b) at z = near, computed from the lower-indexed endpoint."""
    swap = ib < ia
    p = dr.select(swap, vb, va)
    q = dr.select(swap, va, vb)
    fraction = (near - p.z) / (q.z - p.z)
    out = dr.fma(q - p, fraction, p)
    out.z = jit.Float(near) + 0.0 * out.z
    return out


def clip(jit, view, vc, faces):
    """Screen triangles of every input triangle in front of or across the near plane."""
    near = float(view.near)
    F = dr.width(faces[0])
    idx = [faces[0], faces[1], faces[2]]
    v = [dr.gather(jit.Array3f, vc, i) for i in idx]
    inside = [vv.z > near for vv in v]
    n_in = jit.UInt32(inside[0]) + jit.UInt32(inside[1]) + jit.UInt32(inside[2])
    whole = n_in == 3
    tri = dr.arange(jit.UInt32, F)
    X, Y, W = [], [], []
    for vv in v:
        x, y, w = camera.project(view, vv)
        X.append(x), Y.append(y), W.append(w)
    main = ScreenTriangles(X, Y, W, dr.select(whole, tri, 0xFFFFFFFF))
    cut = dr.compress((n_in > 0) & (n_in < 3))
    M = dr.width(cut)
    if M == 0:
        return main, 0
    # rotate each cut triangle so that (one inside: the inside vertex) / (two inside: the outside
    # vertex) comes first / last; rotation keeps the winding.
    cidx = [dr.gather(jit.UInt32, i, cut) for i in idx]
    cv = [dr.gather(jit.Array3f, vc, i) for i in cidx]
    cin = [vv.z > near for vv in cv]
    cn = jit.UInt32(cin[0]) + jit.UInt32(cin[1]) + jit.UInt32(cin[2])
    # shift r such that vertex r is "A": for one inside, the inside one; for two inside, the one
    # after the outside one.
    one = cn == 1
    r = dr.select(one, dr.select(cin[0], 0, dr.select(cin[1], 1, 2)),
                  dr.select(~cin[0], 1, dr.select(~cin[1], 2, 0)))
    r = jit.UInt32(r)

    def pick(lst, k):
        j = (r + k) % 3
        return dr.select(j == 0, lst[0], dr.select(j == 1, lst[1], lst[2]))

    A, B, C = (pick(cv, k) for k in range(3))
    iA, iB, iC = (pick(cidx, k) for k in range(3))
    AB = _clip_point(jit, A, B, iA, iB, near)
    AC = _clip_point(jit, A, C, iA, iC, near)
    BC = _clip_point(jit, B, C, iB, iC, near)
    # one inside: (A, AB, AC); two inside: (A, B, BC) and (A, BC, AC)
    s0 = [A, dr.select(one, AB, B), dr.select(one, AC, BC)]
    s1 = [A, BC, AC]
    ctri = dr.gather(jit.UInt32, tri, cut)
    parts = [main]
    for verts, valid in ((s0, jit.Bool(True)), (s1, ~one)):
        X, Y, W = [], [], []
        for vv in verts:
            x, y, w = camera.project(view, vv)
            X.append(x), Y.append(y), W.append(w)
        parts.append(ScreenTriangles(X, Y, W, dr.select(valid, ctri, 0xFFFFFFFF)))
    return ScreenTriangles(
        [dr.concat([p.X[k] for p in parts]) for k in range(3)],
        [dr.concat([p.Y[k] for p in parts]) for k in range(3)],
        [dr.concat([p.inv_z[k] for p in parts]) for k in range(3)],
        dr.concat([p.tri for p in parts])), M


@dataclass
class Setup:
    """Per screen triangle: its bounding box, its edge functions and its depth plane, and the
    spans (row segments of at most SPAN samples) that fragment generation walks."""
    x0: object              # UInt32: the box's first sample column
    y0: object              # UInt32: its first row
    bw: object              # UInt32: its width in samples
    nseg: object            # UInt32: spans per row of the box
    nspans: object          # UInt32: the triangle's spans, rows x nseg
    C: list                 # edge function at the box's first sample, + 1/2 where ties go inside
    A: list                 # its step along +x per sample
    B: list                 # its step along +y per sample
    z00: object             # Float: the depth attribute (1/z, or z orthographic) at the first sample
    zx: object              # Float: its step along +x per sample
    zy: object              # Float: its step along +y per sample
    tri: object
    spans: int
    fragments: int
    start: object = None    # exclusive prefix sum of nspans
    wide: list = dataclasses.field(default_factory=list)   # wide.WideTriangle: not walked as spans


def setup(jit, view, st: ScreenTriangles, cull=None, tile_triangles: int | None = None, max_wide: int = 0):
    """Bounding boxes, span counts and edge functions of the screen triangles.

    Vertices are snapped to 1/SNAP sample; with sample centres at (16 x + 8, 16 y + 8) every
    edge function value is an integer, computed exactly in float64, so two triangles that share an
    edge compute exactly opposite values. A sample on an edge (E = 0) goes to the triangle it would
    fall into if nudged by (eps^2, eps): the one where the edge's +y step B > 0 (or B = 0, A > 0).
    ``cull`` (Bool per input triangle) marks triangles whose back faces may be skipped.
    ``tile_triangles``: rasterizing an atlas of views (:func:`rasterize_views`), triangle g
    belongs to tile g // tile_triangles, stacked vertically: its rows are offset and clamped
    to that tile's. Up to ``max_wide`` wide triangles (wide.py) get no spans: the caller tests
    them per sample."""
    W, H = view.width, view.height
    if tile_triangles is None:
        y_lo, y_hi, offset = 0.0, float(H - 1), 0.0
    else:
        tile = jit.Float(dr.select(st.tri != 0xFFFFFFFF, st.tri, 0) // tile_triangles)
        y_lo, offset = tile * H, tile * H
        y_hi = y_lo + float(H - 1)
    X = [jit.Float64(dr.round(x * SNAP)) for x in st.X]
    Y = [jit.Float64(dr.round(y * SNAP)) + jit.Float64(offset) * SNAP for y in st.Y]
    area2 = (X[1] - X[0]) * (Y[2] - Y[0]) - (X[2] - X[0]) * (Y[1] - Y[0])
    # the camera looks along +z with Y pointing down: counter-clockwise in the world is area2 < 0
    front = area2 < 0
    valid = (st.tri != 0xFFFFFFFF) & (area2 != 0) & dr.isfinite(area2)
    if cull is not None:
        valid &= front | ~dr.gather(jit.Bool, cull, dr.select(valid, st.tri, 0))
    sigma = dr.select(area2 > 0, 1.0, -1.0)
    inv = 1.0 / SNAP
    lo_x = dr.minimum(dr.minimum(X[0], X[1]), X[2]) * inv
    hi_x = dr.maximum(dr.maximum(X[0], X[1]), X[2]) * inv
    lo_y = dr.minimum(dr.minimum(Y[0], Y[1]), Y[2]) * inv
    hi_y = dr.maximum(dr.maximum(Y[0], Y[1]), Y[2]) * inv
    # the samples whose centres c + 0.5 lie in [lo, hi]
    x0 = dr.clip(dr.ceil(lo_x - 0.5), 0.0, float(W))
    x1 = dr.clip(dr.floor(hi_x - 0.5), -1.0, float(W - 1))
    y0 = dr.clip(dr.ceil(lo_y - 0.5), y_lo, y_hi + 1.0)
    y1 = dr.clip(dr.floor(hi_y - 0.5), y_lo - 1.0, y_hi)
    bw = dr.select(valid, dr.maximum(x1 - x0 + 1.0, 0.0), 0.0)
    bh = dr.select(valid, dr.maximum(y1 - y0 + 1.0, 0.0), 0.0)
    nseg = dr.ceil(bw * (1.0 / SPAN))
    spans = jit.UInt32(bh * nseg)
    sx, sy = x0 * SNAP + SNAP / 2, y0 * SNAP + SNAP / 2
    C, A, B = [], [], []
    for a, b in ((1, 2), (2, 0), (0, 1)):  # edge k is opposite vertex k
        ex, ey = sigma * (X[b] - X[a]), sigma * (Y[b] - Y[a])
        tie = (ex > 0) | ((ex == 0) & (ey < 0))
        C.append(ex * (sy - Y[a]) - ey * (sx - X[a]) + dr.select(tie, 0.5, 0.0))
        A.append(-ey * SNAP)
        B.append(ex * SNAP)
    # 1/z is affine in screen space: its plane through the three vertices, evaluated at the
    # box's first sample in float64, then stepped in float32
    inv_area = dr.select(area2 != 0, dr.rcp(area2), 0.0)
    w = [jit.Float64(v) for v in st.inv_z]
    zx = ((w[1] - w[0]) * (Y[2] - Y[0]) - (w[2] - w[0]) * (Y[1] - Y[0])) * inv_area * SNAP
    zy = ((w[2] - w[0]) * (X[1] - X[0]) - (w[1] - w[0]) * (X[2] - X[0])) * inv_area * SNAP
    z00 = w[0] + zx * ((sx - X[0]) * inv) + zy * ((sy - Y[0]) * inv)
    # everything the fragment pass gathers, in its final type, in one kernel; the sums after it
    # (a reduction of an unevaluated expression would trace the whole setup again)
    box = jit.UInt32(bw) * jit.UInt32(bh)
    out = Setup(jit.UInt32(x0), jit.UInt32(y0), jit.UInt32(bw), jit.UInt32(nseg), spans, C, A, B,
                jit.Float(z00), jit.Float(zx), jit.Float(zy), dr.select(valid, st.tri, 0), 0, 0)
    candidate = wide.candidates(dr.abs(area2) * (0.5 / SNAP ** 2), W * H) & valid if max_wide > 0 else None
    dr.eval(out.x0, out.y0, out.bw, out.nseg, out.C, out.A, out.B, out.z00, out.zx, out.zy,
            out.tri, spans, box, candidate)
    if candidate is not None:
        index, chosen = wide.choose(jit, candidate, max_wide)
        if index is not None:
            out.wide = wide.gather(jit, out, index)
            spans = out.nspans = dr.select(chosen, 0, spans)
    out.start = dr.prefix_sum(spans)
    counts = dr.sum(jit.UInt64(spans)), dr.sum(jit.UInt64(box))
    dr.eval(out.start, counts)
    out.spans, out.fragments = (int(c[0]) if dr.width(c) else 0 for c in counts)
    return out


def _owner(jit, start, spans, n: int):
    """For spans 0 .. n-1: the screen triangle each belongs to.

    Every triangle with spans writes its index at its first span (a plain scatter: those starts
    are distinct); an inclusive prefix max then carries each index over its triangle's spans."""
    marks = dr.zeros(jit.UInt32, n)
    active = spans > 0
    dr.scatter(marks, dr.arange(jit.UInt32, dr.width(start)), start, active)
    return dr.prefix_reduce(dr.ReduceOp.Max, marks, exclusive=False)


def _div(jit, n, d):
    """(n // d, n % d) for UInt32, exact, through a float32 reciprocal and one correction."""
    q = jit.UInt32(dr.floor((jit.Float(n) + 0.5) * dr.rcp(jit.Float(dr.maximum(d, 1)))))
    r = jit.Int32(n) - jit.Int32(q * d)
    q = dr.select(r < 0, q - 1, dr.select(r >= jit.Int32(d), q + 1, q))
    return q, n - q * d


def _inside_interval(jit, E, A, i0, i1):
    """The samples [start, end) of a span [i0, i1) that lie inside the triangle, exactly.

    Edge k is positive where E_k + A_k i > 0, a half-line of i: from just above -E_k / A_k where
    A_k > 0, up to just below it where A_k < 0, everything or nothing where A_k = 0. The bound's
    float64 quotient is rounded to an integer and corrected by one step where E_k + A_k i says so;
    E_k and A_k are integers and so is every such value (exact in float64), the very test the
    fragments would make one by one. The span's samples inside all three edges are the
    intersection, so the walk tests no edge and skips the part of a large triangle's box outside it."""
    lo, hi = jit.Float64(i0), jit.Float64(i1)
    for e, a in zip(E, A, strict=True):
        t = -e / dr.select(a != 0, a, 1.0)
        first = dr.floor(t) + 1.0                      # a > 0: the first i with e + a i > 0
        first = dr.select(e + a * (first - 1.0) > 0, first - 1.0, first)
        first = dr.select(e + a * first > 0, first, first + 1.0)
        end = dr.ceil(t)                               # a < 0: the first i with e + a i <= 0
        end = dr.select(e + a * (end - 1.0) > 0, end, end - 1.0)
        end = dr.select(e + a * end > 0, end + 1.0, end)
        lo = dr.select(a > 0, dr.maximum(lo, first), lo)
        hi = dr.select(a < 0, dr.minimum(hi, end), dr.select((a == 0) & (e <= 0), lo, hi))
    start = dr.minimum(lo, jit.Float64(i1))
    return jit.UInt32(start), jit.UInt32(dr.maximum(hi, start))


def fragment_pass(jit, view, s: Setup, keys, k: int, counts=None):
    """Walk every span: coverage by the three edge functions, depth, and the depth test.

    ``keys`` UInt32 (filled with EMPTY_ID): store triangle ids only, half the bytes, and return
    None if any sample was covered twice (its depth test needs the keys)."""
    W = view.width // k
    n = s.spans
    owner = _owner(jit, s.start, s.nspans, n)

    def g(arr, kind=jit.Float64):   # the owning triangle's value, per span
        return dr.gather(kind, arr, owner)

    row, seg = _div(jit, dr.arange(jit.UInt32, n) - g(s.start, jit.UInt32), g(s.nseg, jit.UInt32))
    i0 = seg * SPAN
    i1 = dr.minimum(i0 + SPAN, g(s.bw, jit.UInt32))
    y = g(s.y0, jit.UInt32) + row
    x0 = g(s.x0, jit.UInt32)
    jr = jit.Float64(row)
    E = [g(C) + g(B) * jr for C, B in zip(s.C, s.B, strict=True)]
    A = [g(a) for a in s.A]
    i0, i1 = _inside_interval(jit, E, A, i0, i1)
    zx = g(s.zx, jit.Float)
    z_row = g(s.z00, jit.Float) + g(s.zy, jit.Float) * jit.Float(row)
    tri32 = g(s.tri, jit.UInt32)
    tri = jit.UInt64(tri32)
    if k == 1:
        base = y * W
    else:
        base = (y // k) * W * (k * k) + (y % k) * k

    def fragment(i):   # [i0, i1) is inside the three edges: only the depth can still reject
        plane = z_row + zx * jit.Float(i)
        depth = plane if view.ortho else dr.rcp(plane)
        inside = depth > 0
        x = x0 + i
        target = base + x if k == 1 else base + (x // k) * (k * k) + x % k
        key = (jit.UInt64(dr.reinterpret_array(jit.UInt32, depth)) << 32) | tri
        return inside, target, key

    # The depth test in two walks. The first stores every covering fragment's key with a plain
    # scatter: each sample ends up holding *some* covering key (which one is a race), and counts
    # the covering fragments. If there were no more of them than covered samples, no sample was
    # covered twice and that is the answer. Otherwise a second walk lets only the fragments that
    # beat the stored key do an atomic min, so the atomics, which cost far more than plain stores,
    # are paid only where triangles overlap. The result is the exact minimum either way: the
    # winning fragment either finds itself stored or lowers the sample to it.
    ids = isinstance(keys, jit.UInt32)

    def store(i, covered):
        inside, target, key = fragment(i)
        dr.scatter(keys, tri32 if ids else key, target, inside)
        if counts is not None:  # a test aid: how many fragments landed on each sample
            dr.scatter_reduce(dr.ReduceOp.Add, counts, jit.UInt32(1), target, inside)
        return i + 1, covered + jit.UInt32(inside)

    def resolve(i):
        inside, target, key = fragment(i)
        beats = inside & (key < dr.gather(jit.UInt64, keys, target, inside))
        dr.scatter_reduce(dr.ReduceOp.Min, fix, key, target, beats, mode=dr.ReduceMode.Direct)
        return (i + 1,)

    _, covered = dr.while_loop((jit.UInt32(i0), dr.zeros(jit.UInt32, n)), lambda i, c: i < i1, store)
    fragments, samples = dr.sum(jit.UInt64(covered)), dr.count(keys != (EMPTY_ID if ids else EMPTY))
    dr.eval(keys, fragments, samples)
    # as many covering fragments as covered samples: no sample was covered twice, nothing to resolve
    if int(fragments[0]) == int(samples[0]):
        return keys
    if ids:     # the caller walks again, with keys
        return None
    # the atomics go to a second buffer: reading and updating one array in one kernel would make
    # Dr.Jit copy it first
    fix = jit.UInt64(dr.arange(jit.UInt32, dr.width(keys))) | EMPTY
    dr.eval(fix)
    dr.while_loop((jit.UInt32(i0),), lambda i: i < i1, resolve)
    dr.eval(fix)
    return dr.minimum(keys, fix)  # left unevaluated: it fuses into whatever reads the buffer


def sample_grid(jit, view, k: int):
    """(X, Y), UInt32: the integer sample coordinates of every entry of the visibility buffer,
    in its block layout (module docstring)."""
    W, H = view.width // k, view.height // k
    s = dr.arange(jit.UInt32, W * H * k * k)
    if k == 1:
        return s % W, s // W
    pix, sub = s // (k * k), s % (k * k)
    return (pix % W) * k + sub % k, (pix // W) * k + sub // k


def ids_to_keys(jit, ids):
    """Keys without depth from 4-byte triangle ids: the id, EMPTY where there is none. Lazy."""
    return dr.select(ids == EMPTY_ID, EMPTY, jit.UInt64(ids))


def rasterize(jit, view, k: int, positions, faces, cull=None, timer=None, count=False,
              max_wide: int = wide.MAX_WIDE, ids_first: bool = False, merge_wide: bool = True) -> Visibility:
    """The visibility buffer of eye-relative ``positions`` (Array3f) and ``faces`` (3 x UInt32).

    Its keys are left unevaluated where wide triangles (wide.py) were tested per sample: they
    fuse into the kernel that reads them. ``max_wide = 0`` walks every triangle as spans.

    ``ids_first``: where no triangle is wide, walk first with 4-byte triangle ids (half the
    clearing, storing and counting of 8-byte keys); if no sample was covered twice, that is the
    depth test's answer and the keys carry no depth (``Visibility.depth`` False: the shading
    needs none); otherwise walk again with keys (``Visibility.overlapped``); ``Visibility.ids``
    then holds the ids themselves.

    ``merge_wide`` False leaves the wide triangles out of the keys (``Visibility.wide`` still
    lists them), and the keys None where nothing was walked: the caller's kernel tests them
    (wide.nearest) and turns ids into keys, so that no 8-byte buffer is written in between."""
    timer = timer or _NullTimer()
    with timer("vertex"):
        vc = camera.to_view(jit, view, positions)
        dr.eval(vc)
    with timer("setup"):
        st, clipped = clip(jit, view, vc, faces)
        s = setup(jit, view, st, cull, max_wide=max_wide)
    n = view.width * view.height
    counts = dr.zeros(jit.UInt32, n) if count else None
    with timer("fragments"):
        keys, overlapped, ids = None, False, None
        if s.spans and ids_first and not s.wide and counts is None:
            ids = fragment_pass(jit, view, s, dr.arange(jit.UInt32, n) | EMPTY_ID, k)
            overlapped = ids is None
            keys = None if ids is None else ids_to_keys(jit, ids)
        depth = keys is None
        if keys is None and s.spans:
            # a kernel fills the buffer on all cores (a memset of a fresh allocation runs on one)
            keys = fragment_pass(jit, view, s, jit.UInt64(dr.arange(jit.UInt32, n)) | EMPTY, k, counts)
        elif keys is None and merge_wide:   # nothing to walk: no buffer, the constant "empty" everywhere
            keys = dr.full(jit.UInt64, EMPTY, n)
        if s.wide and merge_wide:
            X, Y = sample_grid(jit, view, k)
            keys, counts = wide.nearest(jit, view, s.wide, X, Y, keys, counts)
        if counts is not None:
            dr.eval(counts)
    vis = Visibility(keys, view.width // k, view.height // k, k, s.fragments, int(dr.width(s.start)), clipped)
    vis.counts, vis.wide, vis.walked = counts, s.wide, s.spans > 0
    vis.depth, vis.overlapped, vis.ids = depth, overlapped, ids
    return vis


def rasterize_views(jit, views, positions, faces) -> Visibility:
    """One visibility buffer for several views that share size and projection (the faces of
    shadow maps): an atlas of the views' buffers stacked vertically, view i at rows
    [i H, (i + 1) H), i.e. the views' buffers one after the other. One set of passes for all."""
    T, V, F = len(views), dr.width(positions), dr.width(faces[0])
    v0 = views[0]

    def per_view(attr):
        a = np.array([getattr(v, attr) for v in views], dtype=np.float32).reshape(T, 3)
        return jit.Array3f(jit.Float(a[:, 0]), jit.Float(a[:, 1]), jit.Float(a[:, 2]))

    o, r, u, f = (per_view(a) for a in ("origin", "right", "up", "forward"))
    i = dr.arange(jit.UInt32, V * T)
    vi, wi = i % V, i // V
    p = dr.gather(jit.Array3f, positions, vi) - dr.gather(jit.Array3f, o, wi)
    vc = jit.Array3f(dr.dot(p, dr.gather(jit.Array3f, r, wi)), dr.dot(p, dr.gather(jit.Array3f, u, wi)),
                   dr.dot(p, dr.gather(jit.Array3f, f, wi)))
    dr.eval(vc)
    j = dr.arange(jit.UInt32, F * T)
    fj, wj = j % F, j // F
    all_faces = [dr.gather(jit.UInt32, faces[c], fj) + wj * V for c in range(3)]
    st, clipped = clip(jit, v0, vc, all_faces)
    s = setup(jit, v0, st, None, tile_triangles=F)
    atlas = dataclasses.replace(v0, height=v0.height * T)
    keys = jit.UInt64(dr.arange(jit.UInt32, atlas.width * atlas.height)) | EMPTY
    if s.spans:
        keys = fragment_pass(jit, atlas, s, keys, 1)
    return Visibility(keys, atlas.width, atlas.height, 1, s.fragments, int(dr.width(s.start)), clipped)


class _NullTimer:
    def __call__(self, name):
        return self

    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False
