"""The float64 oracle: a plain numpy evaluation of the Phong models (physical, classic, blinn-phong,
blinn-classic), against which the stability checks and the tests hold the float32 Dr.Jit renderer.

It shares nothing with the Dr.Jit renderer but the scene's geometry arrays and the area- and
sphere-light sample positions (host-side numpy): rays, ray-triangle intersection, interpolation, lights and
the reflection model are written again here, in the most direct form, from the formulas in the
docstrings of phong/camera.py, phong/lights.py, phong/reflection.py and phong/shading.py.
Given the triangle each pixel sees (the native renderer's ``triangle`` buffer, k = 1), it gives
the radiance each shading should produce there.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from phong import camera, geometry, lights, textures
from phong.materials import phong_params
from phong.scene import AreaLight, DirectionalLight, PointLight, SphereLight, SpotLight


def unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-300, v / np.where(n > 0, n, 1), 0.0)


def distance(v):
    """|v|, at least 1e-150: a light exactly at p has no direction (s = 0, so it adds nothing,
    as in the renderer) and I / d^2 stays finite."""
    return np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-150)


def pixel_rays(scene, offset=(0.0, 0.0)):
    """The pixels' unit ray directions (H, W, 3), through their centres moved by ``offset`` pixels."""
    v = camera.view(scene.camera, 1)
    j, i = np.mgrid[0:v.height, 0:v.width]
    return camera.ray_direction(v, i + 0.5 + offset[0], j + 0.5 + offset[1])  # (H, W, 3)


def pixel_origins(scene, offset=(0.0, 0.0)):
    """The pixels' ray origins (H, W, 3): the eye, or the image plane of an orthographic camera."""
    v = camera.view(scene.camera, 1)
    j, i = np.mgrid[0:v.height, 0:v.width]
    return camera.ray_origin(v, i + 0.5 + offset[0], j + 0.5 + offset[1])


def held_geometry(scene, geo=None):
    """The scene's geometry as the float32 renderer holds it: eye-relative positions and the
    normals rounded to float32 (phong.render uploads them so), back in world space in float64.
    What the renderer is given is then the oracle's input too: the comparison measures its
    arithmetic, not the rounding of its inputs."""
    geo = geo or geometry.scene_geometry(scene)
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    p = (geo.positions - eye).astype(np.float32).astype(np.float64) + eye
    return dataclasses.replace(geo, positions=p, normals=geo.normals.astype(np.float32).astype(np.float64))


def toward_eye(scene, p):
    """b at points p (N, 3): towards the eye, or against the view of an orthographic camera."""
    v = camera.view(scene.camera, 1)
    if v.ortho:
        return np.broadcast_to(-v.forward, p.shape)
    return unit(v.eye - p)


def intersect(eye, d, p0, p1, p2):
    """Barycentrics (l0, l1, l2) and distance of rays eye + t d with triangles' planes."""
    e1, e2 = p1 - p0, p2 - p0
    pvec = np.cross(d, e2)
    det = np.sum(e1 * pvec, -1)
    tvec = eye - p0
    u = np.sum(tvec * pvec, -1) / det
    qvec = np.cross(tvec, e1)
    v = np.sum(d * qvec, -1) / det
    t = np.sum(e2 * qvec, -1) / det
    return np.stack([1 - u - v, u, v], -1), t


def incident(scene, p):
    """[(s, E_physical, I_classic)] per light (area lights expanded to their samples)."""
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    out = []
    for L in scene.lights:
        if isinstance(L, PointLight):
            v = np.asarray(L.position) - p
            d = distance(v)
            I = np.asarray(L.intensity)
            out.append((v / d, I / d ** 2, I + 0 * d))
        elif isinstance(L, SpotLight):
            v = np.asarray(L.position) - p
            d = distance(v)
            axis = unit(np.subtract(L.target, L.position))
            u = -v / d
            theta = np.arctan2(np.linalg.norm(np.cross(axis, u), axis=-1, keepdims=True),
                               np.sum(u * axis, -1, keepdims=True))
            cut, beam = math.radians(L.cutoff), math.radians(L.beam)
            f = (theta <= cut).astype(float) if cut == beam else np.clip((cut - theta) / (cut - beam), 0, 1)
            I = np.asarray(L.intensity) * f
            out.append((v / d, I / d ** 2, I))
        elif isinstance(L, DirectionalLight):
            s = -np.asarray(L.direction) + 0 * p
            E = np.asarray(L.irradiance) + 0 * p
            out.append((s, E, E))
        elif isinstance(L, AreaLight):
            q = lights.area_samples(L, eye) + eye
            N = q.shape[0]
            for qj in q:
                v = qj - p
                d = distance(v)
                s = v / d
                cos_e = np.sum(np.asarray(L.normal) * -s, -1, keepdims=True)
                Lr = np.asarray(L.radiance)
                out.append((s, Lr * (L.area / N) * np.maximum(cos_e, 0) / d ** 2, Lr * (cos_e > 0) / N))
        elif isinstance(L, SphereLight):
            q, normals = lights.sphere_samples(L, eye)
            N = q.shape[0]
            Lr = np.asarray(L.radiance)
            for qj, nj in zip(q + eye, normals, strict=True):
                v = qj - p
                d = distance(v)
                s = v / d
                # one sample: the point light pi R^2 L at the centre (cos theta_e taken as 1/4)
                cos_e = np.sum(nj * -s, -1, keepdims=True) if nj.any() else 0.25 + 0 * d
                classic = Lr * (cos_e > 0) / (N if nj.any() else 1)
                out.append((s, Lr * (L.area / N) * np.maximum(cos_e, 0) / d ** 2, classic))
    return out


def reflect(scene, p, n, ng, b, params, model):
    """(ambient, diffuse, specular) at points p (..., 3) with per-point material params."""
    kd, ks, alpha, ka = params
    facing = (np.sum(n * b, -1, keepdims=True) > 0)
    La = np.asarray(scene.ambient.radiance) if scene.ambient else np.zeros(3)
    amb = ka * La * facing
    dif = np.zeros_like(p)
    spec = np.zeros_like(p)
    blinn = model in ("blinn-phong", "blinn-classic")
    for s, E, I in incident(scene, p):
        nds = np.sum(n * s, -1, keepdims=True)
        lit = (nds > 0) & (np.sum(ng * s, -1, keepdims=True) > 0)
        nds = np.where(lit, nds, 0)
        if blinn:   # max(0, n . h)^alpha, h = (s + b) / |s + b|
            cos = np.clip(np.sum(n * unit(s + b), -1, keepdims=True), 0, 1)
        else:       # max(0, r . b)^alpha, r = 2 (n . s) n - s
            cos = np.clip(np.sum((2 * nds * n - s) * b, -1, keepdims=True), 0, 1)
        lobe = np.where(cos > 0, cos ** alpha, 0)
        if model in ("physical", "blinn-phong"):
            norm = (alpha + 8) / (8 * np.pi) if blinn else (alpha + 2) / (2 * np.pi)
            dif += kd / np.pi * E * nds
            spec += ks * norm * lobe * E * nds * lit
        else:
            dif += kd * I * nds
            spec += ks * I * lobe * lit
    return amb, dif * facing, spec * facing


def material_arrays(scene, geo, obj, uv=None):
    """(kd, ks, alpha, ka) at points of objects ``obj``; ``uv``: the points' texture coordinates,
    where an object's exponent is a map (alpha = lo + (hi - lo) g, g the texel's grey)."""
    ps = [textures.per_texel(phong_params(scene.material(o.material)), scene.material(o.material))
          for o in scene.objects]
    kd = np.array([p.kd for p in ps])[obj]
    ks = np.array([p.ks for p in ps])[obj]
    alpha = np.array([p.alpha for p in ps], dtype=np.float64)[obj]
    ka = np.array([p.ka for p in ps])[obj]
    for i, o in enumerate(scene.objects):
        m = scene.material(o.material)
        on = obj == i
        if m.exponent_map is not None and uv is not None and on.any():
            alpha[on] = textures.exponent_of(m, texel(m.exponent_map, uv[on]).mean(-1))
    return kd, ks, alpha[..., None], ka


def shade(scene, triangle, shading="phong", model="physical", geo=None, offsets=None):
    """Expected (H, W, 3) radiance for the pixels whose triangle is known (-1: background).

    geo: the geometry to shade (default: the scene's, exact; :func:`held_geometry`: as the
    renderer holds it); offsets: [(dx, dy), ...] pixels: then (len(offsets), H, W, 3), each
    pixel seen through its centre moved by each offset, on the plane of the same triangle."""
    if offsets is None:
        return _shade(scene, triangle, shading, model, geo, [(0.0, 0.0)])[0]
    return _shade(scene, triangle, shading, model, geo, offsets)


def _shade(scene, triangle, shading, model, geo, offsets):
    geo = geo or geometry.scene_geometry(scene)
    mask = triangle >= 0
    tri1 = triangle[mask]
    d = np.concatenate([pixel_rays(scene, off)[mask] for off in offsets])
    o = np.concatenate([pixel_origins(scene, off)[mask] for off in offsets])
    tri = np.tile(tri1, len(offsets))
    f = geo.faces[tri]
    P, N = geo.positions, geo.normals
    lam, dist = intersect(o, d, P[f[:, 0]], P[f[:, 1]], P[f[:, 2]])
    # as the renderer: positions on the triangle's plane, barycentrics clamped to the triangle
    # (a sample may lie up to 1/32 sample outside it after snapping)
    u = np.clip(lam[:, 1], 0, 1)
    v = np.clip(lam[:, 2], 0, 1 - u)
    lam = np.stack([1 - u - v, u, v], -1)[..., None]
    ng = unit(np.cross(P[f[:, 1]] - P[f[:, 0]], P[f[:, 2]] - P[f[:, 0]]))
    obj = geo.face_object[tri]
    if shading == "phong":
        p = o + dist[:, None] * d
        n = np.sum(lam * N[f], 1)
        # an interpolated normal of zero length (vertex normals that cancel) falls back to the
        # face normal, as in the renderer
        n = np.where(np.linalg.norm(n, axis=-1, keepdims=True) > 1e-12, unit(n), ng)
        terms = reflect(scene, p, n, ng, -d, material_arrays(scene, geo, obj, _uv(geo, lam, f)), model)
    elif shading == "gouraud":
        vobj = np.repeat(np.arange(len(geo.meshes)), [m.positions.shape[0] for m in geo.meshes])
        vt = reflect(scene, P, N, N, toward_eye(scene, P), material_arrays(scene, geo, vobj, geo.uv), model)
        terms = [np.sum(lam * c[f], 1) for c in vt]
    else:   # once per triangle seen: centroid, face normal
        seen, at = np.unique(tri, return_inverse=True)
        F = geo.faces[seen]
        c = P[F].mean(1)
        fng = unit(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]))
        centre_uv = None if geo.uv is None else geo.uv[F].mean(1)
        tt = reflect(scene, c, fng, fng, toward_eye(scene, c),
                     material_arrays(scene, geo, geo.face_object[seen], centre_uv), model)
        terms = [x[at.reshape(-1)] for x in tt]
    if geo.uv is not None:
        uv = _uv(geo, lam, f)
        # each term times its coefficient's texel at the pixel: for Gouraud the interpolated
        # lighting, for flat the triangle's, modulated per pixel as the renderer does
        terms = [t * texel_factor(scene, obj, uv, slot)
                 for t, slot in zip(terms, ("ambient", "diffuse", "specular"), strict=True)]
    out = np.zeros((len(offsets),) + triangle.shape + (3,))
    out[:, mask] = (terms[0] + terms[1] + terms[2]).reshape(len(offsets), -1, 3)
    return out


def _uv(geo, lam, f):
    """The texture coordinates at barycentrics ``lam`` of faces ``f`` (None without any)."""
    return None if geo.uv is None else np.sum(lam * geo.uv[f], 1)


def _wrap(i, n: int, mode: str):
    if mode == "clamp":
        return np.clip(i, 0, n - 1)
    if mode == "mirror":
        i = np.mod(i, 2 * n)
        return np.where(i >= n, 2 * n - 1 - i, i)
    return np.mod(i, n)


def texel(t, uv) -> np.ndarray:
    """(N, 3) float64 texel colours of texture ``t`` at uv (N, 2): texel centres at half-integers,
    uv (0, 0) the image's top-left; nearest takes floor(uv res), bilinear weights the four texels
    around uv res - 1/2; indices wrapped by ``t.wrap``."""
    a = textures.texels(t).astype(np.float64)
    h, w = a.shape[:2]
    x, y = uv[:, 0] * w, uv[:, 1] * h
    if t.filter == "nearest":
        return a[_wrap(np.floor(y).astype(np.int64), h, t.wrap), _wrap(np.floor(x).astype(np.int64), w, t.wrap)]
    x, y = x - 0.5, y - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xs = [_wrap(x0, w, t.wrap), _wrap(x0 + 1, w, t.wrap)]
    ys = [_wrap(y0, h, t.wrap), _wrap(y0 + 1, h, t.wrap)]
    return ((1 - fy) * ((1 - fx) * a[ys[0], xs[0]] + fx * a[ys[0], xs[1]])
            + fy * ((1 - fx) * a[ys[1], xs[0]] + fx * a[ys[1], xs[1]]))


def texel_factor(scene, obj, uv, slot: str) -> np.ndarray:
    """(N, 3): the texel that multiplies ``slot``'s term at each point (1 where the slot has no texture)."""
    out = np.ones((len(obj), 3))
    for i, o in enumerate(scene.objects):
        t = textures.slots(scene.material(o.material))[slot]
        on = obj == i
        if t is not None and on.any():
            out[on] = texel(t, uv[on])
    return out
