"""Shading: flat, Gouraud and Phong, on top of the visibility buffer and the reflection model.

The lecture's definitions:

- flat: the model is evaluated once per triangle, at its centroid, with the face normal;
- Gouraud: the model is evaluated at the vertices (vertex normals) and the colours interpolated;
- Phong: position and normal are interpolated and the model is evaluated per sample.

Interpolation is perspective-correct: the barycentrics of a sample are those of the point where
its camera ray meets the triangle's plane (Moller-Trumbore), which is what Mitsuba computes too.
Surfaces are one-sided like Mitsuba's BSDFs: where n . b <= 0 they reflect nothing (but they still
occlude), and a light below a triangle's own plane (n_g . s <= 0) does not reach it.

Deferred: each sample of the visibility buffer is shaded once, in one kernel per pass; the
specular, ambient and area-light code is only traced into it when the scene calls for it.
"""
from __future__ import annotations

import drjit as dr

from . import lights as L
from . import reflection as R
from . import shadows
from .scene import AreaLight, PointLight, SpotLight


def _normalize(v, fallback):
    length = dr.norm(v)
    ok = length > 1e-12
    return dr.select(ok, v * dr.rcp(dr.select(ok, length, 1.0)), fallback)


def sample_rays(t, view, k: int):
    """The unit ray direction of every sample, in the visibility buffer's block layout."""
    W, H = view.width // k, view.height // k
    s = dr.arange(t.UInt32, W * H * k * k)
    pix, sub = (s // (k * k), s % (k * k)) if k > 1 else (s, t.UInt32(0))
    i, j = pix % W, pix // W
    X = t.Float(i * k + (sub % k)) + 0.5 if k > 1 else t.Float(i) + 0.5
    Y = t.Float(j * k + (sub // k)) + 0.5 if k > 1 else t.Float(j) + 0.5
    u = (2.0 / view.width * X - 1.0) * view.tan_x
    w = (1.0 - 2.0 / view.height * Y) * view.tan_y
    f, r, up = (t.Array3f(*map(float, a)) for a in (view.forward, view.right, view.up))
    return dr.normalize(f + r * u + up * w)


class Surface:
    """What a visible sample sees: triangle, barycentrics, position, normals, object."""

    def __init__(self, t, dev, keys, d):
        self.valid = keys != 0xFFFF_FFFF_FFFF_FFFF
        self.tri = dr.select(self.valid, t.UInt32(keys & 0xFFFFFFFF), 0)
        idx = [dr.gather(t.UInt32, dev.faces[c], self.tri, self.valid) for c in range(3)]
        p = [dr.gather(t.Array3f, dev.positions, i, self.valid) for i in idx]
        e1, e2 = p[1] - p[0], p[2] - p[0]
        pvec = dr.cross(d, e2)
        det = dr.dot(e1, pvec)
        ok = dr.abs(det) > 1e-30
        inv = dr.select(ok, dr.rcp(det), 0.0)
        tvec = -p[0]  # the eye is the origin of eye-relative coordinates
        u = dr.dot(tvec, pvec) * inv
        qvec = dr.cross(tvec, e1)
        v = dr.dot(d, qvec) * inv
        dist = dr.dot(e2, qvec) * inv
        # the hit on the triangle's plane is exact even where snapping to 1/16 sample put a
        # sample a hair outside the triangle; the barycentrics used to interpolate are clamped
        centroid = (p[0] + p[1] + p[2]) * (1.0 / 3.0)
        self.p = dr.select(ok & (dist > 0), d * dist, centroid)
        u = dr.select(ok, dr.clip(u, 0.0, 1.0), 1.0 / 3.0)
        v = dr.select(ok, dr.clip(v, 0.0, 1.0 - u), 1.0 / 3.0)
        self.lam = (1.0 - u - v, u, v)
        self.idx = idx
        self.ng = _normalize(dr.cross(e1, e2), t.Array3f(0, 0, 1))
        nv = [dr.gather(t.Array3f, dev.normals, i, self.valid) for i in idx]
        self.n = _normalize(nv[0] * self.lam[0] + nv[1] * self.lam[1] + nv[2] * self.lam[2], self.ng)
        self.b = -d
        self.obj = dr.gather(t.UInt32, dev.face_object, self.tri, self.valid)


def material(t, dev, obj, active):
    """(ka, kd, ks, alpha) of each point's object; constants when every object shares them."""
    if dev.uniform is not None:
        p = dev.uniform
        return t.Array3f(*p.ka), t.Array3f(*p.kd), t.Array3f(*p.ks), t.Float(p.alpha)
    g = lambda arr, T: dr.gather(T, arr, obj, active)  # noqa: E731
    return g(dev.ka, t.Array3f), g(dev.kd, t.Array3f), g(dev.ks, t.Array3f), g(dev.alpha, t.Float)


def evaluate(t, dev, p, n, ng, b, obj, model: str, active):
    """(ambient, diffuse, specular, max n.s, shadowed share) of the model at points p with
    shading normal n; the last is the share of the direct irradiance E max(0, n.s) (averaged
    over the channels) that shadow maps blocked."""
    ka, kd, ks, alpha = material(t, dev, obj, active)
    fx = dev.effects
    zero = t.Array3f(0.0)
    facing = active & (dr.dot(n, b) > 0.0)
    amb = R.ambient(ka, t.Array3f(*dev.ambient)) if fx.ambient else zero
    acc = (t.Array3f(0.0), t.Array3f(0.0), t.Float(0.0), t.Float(0.0), t.Float(0.0))

    def add(s, E, vis, acc):
        dif, spec, nds_max, w_all, w_lit = acc
        nds = dr.dot(n, s)
        lit = (nds > 0.0) & (dr.dot(ng, s) > 0.0)
        nds = dr.select(lit, nds, 0.0)
        w = dr.mean(E) * nds
        if vis is not None:
            E = E * vis
            w_all, w_lit = w_all + w, w_lit + w * vis
        dif = dif + R.diffuse(kd, E, nds, model)
        if fx.specular:
            spec = spec + R.specular(ks, alpha, E, n, s, b, nds, model)
        return dif, spec, dr.maximum(nds_max, nds), w_all, w_lit

    for light in dev.lights:
        h, sm = light.host, light.shadow
        if isinstance(h, AreaLight):
            acc = _area(t, light, p, ng, model, add, acc)
            continue
        if isinstance(h, PointLight):
            s, E, _ = L.point(t, h, light.x, p, model)
        elif isinstance(h, SpotLight):
            s, E, _ = L.spot(t, h, light.x, light.axis, p, model)
        else:
            s, E, _ = L.directional(t, h, p, model)
        vis = None
        if sm is not None:
            origin = t.Array3f(*map(float, light.x)) if light.x is not None else None
            vis = shadows.visibility(t, sm, p, origin, ng, s)
        acc = add(s, E, vis, acc)
    dif, spec, nds_max, w_all, w_lit = acc
    blocked = dr.select(w_all > 0.0, 1.0 - w_lit / dr.select(w_all > 0.0, w_all, 1.0), 0.0)
    amb, dif, spec = (dr.select(facing, x, zero) for x in (amb, dif, spec))
    return amb, dif, spec, dr.select(facing, nds_max, 0.0), dr.select(facing, blocked, 0.0)


def _area(t, light, p, ng, model, add, acc):
    """Sum over the N samples of an area light, as a symbolic loop (one kernel for any N)."""
    N, sm = light.n, light.shadow

    def body(j, *acc):
        q = dr.gather(t.Array3f, light.q, j)
        s, E, _ = L.area_sample(t, light.host, q, N, p, model)
        vis = shadows.visibility(t, sm, p, q, ng, s, sample=j) if sm is not None else None
        return (j + 1,) + add(s, E, vis, acc)

    j = dr.zeros(t.UInt32, dr.width(p))
    out = dr.while_loop((j,) + tuple(acc), lambda j, *_: j < N, body)
    return out[1:]


def phong(t, dev, surf: Surface, model):
    return evaluate(t, dev, surf.p, surf.n, surf.ng, surf.b, surf.obj, model, surf.valid)


def gouraud_vertices(t, dev, model):
    """The model at every vertex (vertex normal, b towards the eye)."""
    p, n = dev.positions, dev.normals
    b = _normalize(-p, n)
    return evaluate(t, dev, p, n, n, b, dev.vertex_object, model, t.Bool(True))


def gouraud(t, dev, surf: Surface, vertex_terms):
    out = []
    for term in vertex_terms[:3]:
        c = [dr.gather(t.Array3f, term, i, surf.valid) for i in surf.idx]
        out.append(c[0] * surf.lam[0] + c[1] * surf.lam[1] + c[2] * surf.lam[2])
    for term in vertex_terms[3:]:
        v = [dr.gather(t.Float, term, i, surf.valid) for i in surf.idx]
        out.append(v[0] * surf.lam[0] + v[1] * surf.lam[1] + v[2] * surf.lam[2])
    return tuple(out)


def flat_triangles(t, dev, model):
    """The model once per triangle: centroid, face normal."""
    p = [dr.gather(t.Array3f, dev.positions, dev.faces[c]) for c in range(3)]
    centroid = (p[0] + p[1] + p[2]) * (1.0 / 3.0)
    ng = _normalize(dr.cross(p[1] - p[0], p[2] - p[0]), t.Array3f(0, 0, 1))
    b = _normalize(-centroid, ng)
    return evaluate(t, dev, centroid, ng, ng, b, dev.face_object, model, t.Bool(True))


def flat(t, dev, surf: Surface, tri_terms):
    out = [dr.gather(t.Array3f, term, surf.tri, surf.valid) for term in tri_terms[:3]]
    out += [dr.gather(t.Float, term, surf.tri, surf.valid) for term in tri_terms[3:]]
    return tuple(out)
