"""Shading: flat, Gouraud and Phong, on top of the visibility buffer and the reflection model.

The lecture's definitions:

- flat: the model is evaluated once per triangle, at its centroid, with the face normal;
- Gouraud: the model is evaluated at the vertices (vertex normals) and the colours interpolated;
- Phong: position and normal are interpolated and the model is evaluated per sample.

Interpolation is perspective-correct: the barycentrics of a sample are those of the point where
its camera ray meets the triangle's plane (Moller-Trumbore), which is what Mitsuba computes too.
For a ray from the eye (the origin) along d, Moller-Trumbore's quantities are linear in d:

    det = d . N,   u = d . U / det,   v = d . V / det,   t = c / det,
    N = e2 x e1,   U = p0 x e2,   V = e1 x p0,   c = e2 . (e1 x p0)        (e1 = p1 - p0, e2 = p2 - p0)

so :func:`triangle_planes` computes N, U, V and c once per triangle and a sample evaluates
three dot products (d need not be unit: u, v and the hit d t do not depend on its length).
An orthographic camera's rays are parallel (d the view direction) from points o of the image plane
through the eye, so a sample runs Moller-Trumbore on its triangle's vertices with T = o - p0, and
b = -d everywhere (Surface, :func:`gouraud_vertices`, :func:`flat_triangles`).
Surfaces are one-sided like Mitsuba's BSDFs: where n . b <= 0 they reflect nothing (but they still
occlude), and a light below a triangle's own plane (n_g . s <= 0) does not reach it.

Deferred: each sample of the visibility buffer is shaded once, in one kernel per pass; the
specular, ambient and area- or sphere-light code is only traced into it when the scene calls for it.
Every pass gives its :class:`Terms`: ambient, diffuse and specular (the image is their sum),
the largest n . s over the lights, and the share of the direct light that shadow maps blocked.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import drjit as dr

from . import lights, raster, reflection, shadows, textures
from .scene import AreaLight, PointLight, SphereLight, SpotLight


@dataclass(frozen=True)
class Terms:
    """The model's terms at a set of points (samples, vertices or triangles), Dr.Jit arrays.

    Radiance in W/(m^2 sr) in the physical model, unitless in the classic one; the image is
    ambient + diffuse + specular. A dataclass, not a NamedTuple: Dr.Jit's PyTrees (dr.eval ...)
    are exact tuples, lists and dicts, dataclasses and DRJIT_STRUCT classes, so a NamedTuple
    would be a leaf that dr.eval silently skips."""
    ambient: object        # Array3f
    diffuse: object        # Array3f
    specular: object       # Array3f
    n_dot_s: object        # Float: the largest max(0, n . s) over the lights
    shadow: object         # Float: the share of the direct irradiance E max(0, n . s) that shadow maps blocked


def _kinds(jit) -> dict:
    """The array type of each term, by name."""
    return dict(ambient=jit.Array3f, diffuse=jit.Array3f, specular=jit.Array3f, n_dot_s=jit.Float, shadow=jit.Float)


def _normalize(v, fallback):
    length = dr.norm(v)
    ok = length > 1e-12
    return dr.select(ok, v * dr.rcp(dr.select(ok, length, 1.0)), fallback)


def _image_plane(jit, view, k: int):
    """(forward, u right, w up) of every sample, in the visibility buffer's block layout: u, w its
    tangents (perspective) or metres (orthographic) from the image's centre."""
    Xi, Yi = raster.sample_grid(jit, view, k)
    X, Y = jit.Float(Xi) + (0.5 + view.shift[0]), jit.Float(Yi) + (0.5 + view.shift[1])   # camera.py's shift
    u = (2.0 / view.width * X - 1.0) * view.tan_x
    w = (1.0 - 2.0 / view.height * Y) * view.tan_y
    f, r, up = (jit.Array3f(*map(float, a)) for a in (view.forward, view.right, view.up))
    return f, r * u, up * w


def sample_rays(jit, view, k: int, unit: bool = True):
    """The ray direction of every sample (unit, or forward + u right + w up), in the visibility
    buffer's block layout; an orthographic view's is forward for every sample."""
    f, ru, wu = _image_plane(jit, view, k)
    if view.ortho:
        return f + ru * 0.0
    d = f + ru + wu
    return dr.normalize(d) if unit else d


def sample_origins(jit, view, k: int):
    """The eye-relative ray origin of every sample: the eye in perspective (None), a point of the
    image plane through the eye in an orthographic view (u right + w up, metres)."""
    if not view.ortho:
        return None
    _, ru, wu = _image_plane(jit, view, k)
    return ru + wu


RECORD = 16    # floats per triangle in Planes.record: N (3), U (3), V (3), c, ng (3), n0 (3)
NORMALS = 8    # floats per triangle in Planes.normals: n1 (3), n2 (3), 0, 0
UV_RECORD = 8  # floats per triangle in a textured scene's uv record: uv0, uv1, uv2, 0, 0


@dataclass(frozen=True)
class Planes:
    """Per triangle, eye-relative: Moller-Trumbore's vectors (module docstring), the unit face
    normal and the three vertex normals, packed as RECORD + NORMALS floats a triangle, so that a
    sample fetches them with two packet loads instead of 22 gathers; the centroid apart (a rare
    fallback)."""
    record: object      # Float, RECORD per triangle
    normals: object     # Float, NORMALS per triangle
    centroid: object    # Array3f


def packed(jit, fields: list, size: int):
    """Per-element ``fields`` (Floats of one width, at most ``size``) as one Float of ``size``
    floats an element, zero-padded, written by one packet store."""
    n = dr.width(fields[0])
    record = dr.empty(jit.Float, size * n)
    dr.scatter(record, jit.module.ArrayXf(*fields, *[jit.Float(0.0)] * (size - len(fields))), dr.arange(jit.UInt32, n))
    return record


def triangle_planes(jit, positions, faces, normals) -> Planes:
    """The Planes of every triangle of eye-relative ``positions`` (Array3f), ``faces`` and vertex
    ``normals`` (Array3f):

        N = e2 x e1,  U = p0 x e2,  V = e1 x p0,  c = e2 . (e1 x p0),  ng = normalize(e1 x e2)."""
    p = [dr.gather(jit.Array3f, positions, i) for i in faces]
    n = [dr.gather(jit.Array3f, normals, i) for i in faces]
    e1, e2 = p[1] - p[0], p[2] - p[0]
    N, U, V = dr.cross(e2, e1), dr.cross(p[0], e2), dr.cross(e1, p[0])
    ng = _normalize(dr.cross(e1, e2), jit.Array3f(0, 0, 1))
    planes = Planes(packed(jit, [*N, *U, *V, dr.dot(e2, V), *ng, *n[0]], RECORD),
                    packed(jit, [*n[1], *n[2]], NORMALS), (p[0] + p[1] + p[2]) * (1.0 / 3.0))
    dr.eval(planes)
    return planes


def barycentrics(d, N, U, V):
    """(lambda, ok, 1 / det) of rays d (any length) on the planes of (N, U, V): Moller-Trumbore's
    u = d . U / det, v = d . V / det, det = d . N, clamped into the triangle (snapping to 1/16
    sample can put a sample a hair outside it); the centroid's where the ray is parallel to the
    plane (|det| <= 1e-30, ok False)."""
    det = dr.dot(d, N)
    ok = dr.abs(det) > 1e-30
    inv = dr.select(ok, dr.rcp(det), 0.0)
    u = dr.select(ok, dr.clip(dr.dot(d, U) * inv, 0.0, 1.0), 1.0 / 3.0)
    v = dr.select(ok, dr.clip(dr.dot(d, V) * inv, 0.0, 1.0 - u), 1.0 / 3.0)
    return (1.0 - u - v, u, v), ok, inv


def _vec(jit, g, j):
    return jit.Array3f(g[j], g[j + 1], g[j + 2])


class Surface:
    """What a visible sample sees: triangle, barycentrics, position, normals, object. ``d`` is
    each sample's ray direction (any length). Lazy: a shading pays only for what it reads.

    Per-triangle data reach a sample through :meth:`at_triangle`: a gather by its triangle, except
    that a sample won by a wide triangle (``wide``: raster's wide.WideTriangle list) takes that
    triangle's value, fetched once per frame into a width-1 array, by a select. When no triangle
    was walked (``walked`` False: every visible sample is a wide triangle's), no sample gathers."""

    def __init__(self, jit, dev, keys, d, wide=(), walked=True, origin=None):
        self.jit, self.dev, self.d, self.walked, self.origin = jit, dev, d, walked, origin
        self.valid = keys != 0xFFFF_FFFF_FFFF_FFFF
        self.tri = dr.select(self.valid, jit.UInt32(keys & 0xFFFFFFFF), 0)
        self._wide = [w.tri for w in wide]
        self._hit = [self.valid & (self.tri == t) for t in self._wide]

    @functools.cached_property
    def _record(self):
        return self.at_triangle(self.jit.module.ArrayXf, self.dev.planes.record, shape=RECORD)

    @functools.cached_property
    def _plane(self):
        if self.origin is not None:
            return self._parallel[:3]
        g = self._record
        return barycentrics(self.d, _vec(self.jit, g, 0), _vec(self.jit, g, 3), _vec(self.jit, g, 6))

    @functools.cached_property
    def _parallel(self):
        """(lambda, ok, 1 / det, t) of rays from ``origin`` along d (an orthographic view): Moller-
        Trumbore on the triangle's vertices, T = o - p0, P = d x e2, Q = T x e1, det = e1 . P,
        u = T . P / det, v = d . Q / det, t = e2 . Q / det, clamped as :func:`barycentrics`."""
        p0, p1, p2 = (dr.gather(self.jit.Array3f, self.dev.positions, i, self.valid) for i in self.idx)
        e1, e2, T = p1 - p0, p2 - p0, self.origin - p0
        P, Q = dr.cross(self.d, e2), dr.cross(T, e1)
        det = dr.dot(e1, P)
        ok = dr.abs(det) > 1e-30
        inv = dr.select(ok, dr.rcp(det), 0.0)
        u = dr.select(ok, dr.clip(dr.dot(T, P) * inv, 0.0, 1.0), 1.0 / 3.0)
        v = dr.select(ok, dr.clip(dr.dot(self.d, Q) * inv, 0.0, 1.0 - u), 1.0 / 3.0)
        return (1.0 - u - v, u, v), ok, inv, dr.dot(e2, Q) * inv

    @property
    def lam(self):
        return self._plane[0]

    @functools.cached_property
    def p(self):
        """The hit on the triangle's plane: exact even where snapping put the sample a hair outside."""
        _, ok, inv = self._plane
        if self.origin is not None:
            dist = self._parallel[3]
            hit = ok & (dist > 0)
            centroid = dr.gather(self.jit.Array3f, self.dev.planes.centroid, self.tri, self.valid & ~hit)
            return dr.select(hit, self.origin + self.d * dist, centroid)
        dist = self._record[9] * inv
        hit = ok & (dist > 0)
        centroid = dr.gather(self.jit.Array3f, self.dev.planes.centroid, self.tri, self.valid & ~hit)
        return dr.select(hit, self.d * dist, centroid)

    @functools.cached_property
    def ng(self):
        return _vec(self.jit, self._record, 10)

    @functools.cached_property
    def n(self):
        h = self.at_triangle(self.jit.module.ArrayXf, self.dev.planes.normals, shape=NORMALS)
        nv = (_vec(self.jit, self._record, 13), _vec(self.jit, h, 0), _vec(self.jit, h, 3))
        lam = self.lam
        return _normalize(nv[0] * lam[0] + nv[1] * lam[1] + nv[2] * lam[2], self.ng)

    @functools.cached_property
    def b(self):
        return -dr.normalize(self.d)

    @functools.cached_property
    def uv(self):
        """The texture coordinates at the sample: the vertices' uv by its (perspective-correct)
        barycentrics, the three corners' uv one packet a triangle (a select for a wide one's)."""
        g = self.at_triangle(self.jit.module.ArrayXf, self.dev.uv, shape=UV_RECORD)
        c = [self.jit.Array2f(g[2 * j], g[2 * j + 1]) for j in range(3)]
        lam = self.lam
        return c[0] * lam[0] + c[1] * lam[1] + c[2] * lam[2]

    @functools.cached_property
    def obj(self):
        return self.at_triangle(self.jit.UInt32, self.dev.face_object)

    @functools.cached_property
    def idx(self):
        return [dr.gather(self.jit.UInt32, f, self.tri, self.valid) for f in self.dev.faces]

    def at_triangle(self, kind, source, shape=None):
        """A per-triangle array's entry at each sample's triangle (``shape``: fields of a packet)."""
        def gather(i, active):
            if shape is None:
                return dr.gather(kind, source, i, active)
            return dr.gather(kind, source, i, active, shape=(shape, dr.width(i)))
        fetched = [gather(t, True) for t in self._wide]
        dr.eval(fetched)
        # not walked: every visible sample is a wide triangle's, nothing to gather
        out = gather(self.tri, self.valid) if self.walked or not fetched else 0
        for hit, value in zip(self._hit, fetched, strict=True):
            out = dr.select(hit, value, out)
        return out


GOURAUD = (16, 8)    # floats per triangle in a Gouraud record's two packets


def gouraud_record(jit, dev, c) -> tuple:
    """Per triangle, what a sample's Gouraud colour needs, for vertex colours ``c`` (Array3f):
    N, U, V (Planes.record) and the three vertex colours, as two packets (GOURAUD floats)."""
    F = dr.width(dev.faces[0])
    t = dr.arange(jit.UInt32, F) * RECORD
    nuv = [dr.gather(jit.Float, dev.planes.record, t + j) for j in range(9)]
    cv = [x for i in dev.faces for x in dr.gather(jit.Array3f, c, i)]
    fields = nuv + cv
    return packed(jit, fields[:16], GOURAUD[0]), packed(jit, fields[16:], GOURAUD[1])


def gouraud_radiance(jit, surf: Surface, record):
    """Each sample's Gouraud colour from its triangle's :func:`gouraud_record`: sum_i c_i lambda_i
    with :func:`barycentrics`, as Surface interpolates (the same numbers, two packet loads); an
    orthographic view's rays start on the image plane: Surface's barycentrics."""
    g, h = (surf.at_triangle(jit.module.ArrayXf, r, shape=size) for r, size in zip(record, GOURAUD, strict=True))
    f = [g[j] for j in range(16)] + [h[j] for j in range(2)]
    lam = surf.lam if surf.origin is not None else barycentrics(surf.d, *(_vec(jit, f, j) for j in (0, 3, 6)))[0]
    c = [_vec(jit, f, j) for j in (9, 12, 15)]
    return c[0] * lam[0] + c[1] * lam[1] + c[2] * lam[2]


def material(jit, dev, obj, active):
    """(ka, kd, ks, alpha) of each point's object; constants when every object shares them.

    alpha is a plain number when every object with ks > 0 has the same one (where ks = 0 it
    multiplies nothing): an integral exponent then raises by multiplications, far cheaper per
    sample than exp2(alpha log2 x) and no less accurate."""
    if dev.uniform is not None:
        p = dev.uniform
        return jit.Array3f(*p.ka), jit.Array3f(*p.kd), jit.Array3f(*p.ks), float(p.alpha)

    def g(arr, kind):
        return dr.gather(kind, arr, obj, active)
    alpha = dev.alpha_shared if dev.alpha_shared is not None else g(dev.alpha, jit.Float)
    return g(dev.ka, jit.Array3f), g(dev.kd, jit.Array3f), g(dev.ks, jit.Array3f), alpha


def evaluate(jit, dev, p, n, ng, b, obj, model: str, active, uv=None) -> Terms:
    """The model's terms at points p with shading normal n, geometric normal ng and direction b
    to the eye; ``shadow`` averages E over the channels. ``uv``: the points' texture coordinates,
    where an object's exponent is a map (phong.textures.exponent_lookup)."""
    ka, kd, ks, alpha = material(jit, dev, obj, active)
    if dev.exponent_maps and uv is not None:
        alpha = textures.exponent_lookup(jit, dev, obj, uv, active, alpha)
    effects = dev.effects
    zero = jit.Array3f(0.0)
    facing = active & (dr.dot(n, b) > 0.0)
    amb = reflection.ambient(ka, jit.Array3f(*dev.ambient)) if effects.ambient else zero
    acc = (jit.Array3f(0.0), jit.Array3f(0.0), jit.Float(0.0), jit.Float(0.0), jit.Float(0.0))

    def add(s, E, vis, acc):
        dif, spec, nds_max, w_all, w_lit = acc
        nds = dr.dot(n, s)
        lit = (nds > 0.0) & (dr.dot(ng, s) > 0.0)
        nds = dr.select(lit, nds, 0.0)
        w = dr.mean(E) * nds
        if vis is not None:
            E = E * vis
            w_all, w_lit = w_all + w, w_lit + w * vis
        dif = dif + reflection.diffuse(kd, E, nds, model)
        if effects.specular:
            spec = spec + reflection.specular(ks, alpha, E, n, s, b, nds, model)
        return dif, spec, dr.maximum(nds_max, nds), w_all, w_lit

    for light in dev.lights:
        h, sm = light.host, light.shadow
        if isinstance(h, (AreaLight, SphereLight)):
            acc = _area(jit, light, p, ng, model, add, acc)
            continue
        if isinstance(h, PointLight):
            s, E = lights.point(jit, h, light.x, p, model)
        elif isinstance(h, SpotLight):
            s, E = lights.spot(jit, h, light.x, light.axis, p, model)
        else:
            s, E = lights.directional(jit, h, p)
        vis = None
        if sm is not None:
            origin = jit.Array3f(*map(float, light.x)) if light.x is not None else None
            vis = shadows.visibility(jit, sm, p, origin, ng, s)
        acc = add(s, E, vis, acc)
    dif, spec, nds_max, w_all, w_lit = acc
    blocked = dr.select(w_all > 0.0, 1.0 - w_lit / dr.select(w_all > 0.0, w_all, 1.0), 0.0)
    amb, dif, spec = (dr.select(facing, x, zero) for x in (amb, dif, spec))
    return Terms(amb, dif, spec, dr.select(facing, nds_max, 0.0), dr.select(facing, blocked, 0.0))


def _area(jit, light, p, ng, model, add, acc):
    """Sum over the N samples of an area or sphere light, as a symbolic loop (one kernel for any N)."""
    N, sm = light.n, light.shadow

    def body(j, *acc):
        q = dr.gather(jit.Array3f, light.q, j)
        if light.nq is not None:
            s, E = lights.sphere_sample(jit, light.host, q, dr.gather(jit.Array3f, light.nq, j), N, p, model)
        else:
            s, E = lights.area_sample(jit, light.host, q, N, p, model)
        vis = shadows.visibility(jit, sm, p, q, ng, s, sample=j) if sm is not None else None
        return (j + 1,) + add(s, E, vis, acc)

    j = dr.zeros(jit.UInt32, dr.width(p))
    out = dr.while_loop((j,) + tuple(acc), lambda j, *_: j < N, body)
    return out[1:]


def phong(jit, dev, surf: Surface, model) -> Terms:
    """The model per sample, at the interpolated position and normal."""
    return evaluate(jit, dev, surf.p, surf.n, surf.ng, surf.b, surf.obj, model, surf.valid,
                    surf.uv if dev.exponent_maps else None)


def _toward_eye(jit, view, p, fallback):
    """b: from eye-relative points p towards the eye, or against the view of an orthographic one."""
    if view is not None and view.ortho:
        return -jit.Array3f(*map(float, view.forward)) + p * 0.0
    return _normalize(-p, fallback)


def gouraud_vertices(jit, dev, model, view=None) -> Terms:
    """The model at every vertex (vertex normal, b towards the eye; an exponent map at the vertex's uv)."""
    p, n = dev.positions, dev.normals
    b = _toward_eye(jit, view, p, n)
    return evaluate(jit, dev, p, n, n, b, dev.vertex_object, model, jit.Bool(True),
                    dev.vertex_uv if dev.exponent_maps else None)


def gouraud(jit, surf: Surface, vertex_terms: Terms) -> Terms:
    """The vertices' terms interpolated at each sample with its barycentrics."""
    def interpolate(term, kind):
        c = [dr.gather(kind, term, i, surf.valid) for i in surf.idx]
        return c[0] * surf.lam[0] + c[1] * surf.lam[1] + c[2] * surf.lam[2]
    return Terms(**{name: interpolate(getattr(vertex_terms, name), kind) for name, kind in _kinds(jit).items()})


def flat_triangles(jit, dev, model, view=None) -> Terms:
    """The model once per triangle: centroid, face normal (an exponent map at the centroid's uv)."""
    p = [dr.gather(jit.Array3f, dev.positions, dev.faces[c]) for c in range(3)]
    centroid = (p[0] + p[1] + p[2]) * (1.0 / 3.0)
    ng = _normalize(dr.cross(p[1] - p[0], p[2] - p[0]), jit.Array3f(0, 0, 1))
    b = _toward_eye(jit, view, centroid, ng)
    uv = None
    if dev.exponent_maps:
        c = [dr.gather(jit.Array2f, dev.vertex_uv, f) for f in dev.faces]
        uv = (c[0] + c[1] + c[2]) * (1.0 / 3.0)
    return evaluate(jit, dev, centroid, ng, ng, b, dev.face_object, model, jit.Bool(True), uv)


def textured(jit, dev, surf: Surface, terms: Terms) -> Terms:
    """The terms with each textured coefficient's texel at the sample: ambient x T_a, diffuse x T_d,
    specular x T_s (T = 1 where a slot has no texture). The terms are linear in ka, kd and ks, so
    for Phong shading this is the model with the texel as the coefficient; for Gouraud it
    modulates the interpolated per-vertex lighting by the per-sample texel (the fixed-function
    convention), and flat shading takes the texel at the sample too, not at the centroid."""
    if not dev.textures:
        return terms
    uv, obj = surf.uv, surf.obj

    def texel(term, slot):   # a slot that no object textures is T = 1: the term as it is, to the bit
        if slot not in dev.texture_index:
            return term
        index = dr.gather(jit.UInt32, dev.texture_index[slot], obj, surf.valid)
        return term * textures.lookup(jit, dev.textures, index, uv, surf.valid)
    return Terms(texel(terms.ambient, "ambient"), texel(terms.diffuse, "diffuse"),
                 texel(terms.specular, "specular"), terms.n_dot_s, terms.shadow)


TERMS_RECORD = {"flat": 16, "gouraud": 32}   # floats per triangle in a textured pre-pass's record


def terms_record(jit, dev, terms: Terms, method: str):
    """A textured scene's flat (per-triangle) or Gouraud (per-vertex) ``terms`` as one packet a
    triangle (TERMS_RECORD floats): ambient, diffuse, specular of the triangle, or of each of
    its three vertices in turn. The texel multiplies the terms apart, so the pass cannot keep
    their sum (:func:`gouraud_record`'s colours) as an untextured one does."""
    parts = (terms.ambient, terms.diffuse, terms.specular)
    if method == "flat":
        fields = [x for t in parts for x in t]
    else:
        fields = [x for i in dev.faces for t in parts for x in dr.gather(jit.Array3f, t, i)]
    return packed(jit, fields, TERMS_RECORD[method])


def recorded_terms(jit, surf: Surface, record, method: str) -> Terms:
    """The terms at each sample from its triangle's :func:`terms_record` (one packet load, a select
    for a wide triangle's): :func:`flat`'s and :func:`gouraud`'s numbers to the bit, without
    n_dot_s and shadow (None: the image does not need them)."""
    g = surf.at_triangle(jit.module.ArrayXf, record, shape=TERMS_RECORD[method])
    if method == "flat":
        return Terms(_vec(jit, g, 0), _vec(jit, g, 3), _vec(jit, g, 6), None, None)
    lam = surf.lam

    def interpolate(j):
        c = [_vec(jit, g, 9 * i + j) for i in range(3)]
        return c[0] * lam[0] + c[1] * lam[1] + c[2] * lam[2]
    return Terms(interpolate(0), interpolate(3), interpolate(6), None, None)


def flat(jit, surf: Surface, triangle_terms: Terms) -> Terms:
    """Each sample takes its triangle's terms."""
    return Terms(**{name: dr.gather(kind, getattr(triangle_terms, name), surf.tri, surf.valid)
                    for name, kind in _kinds(jit).items()})
