"""Texture coordinates of the primitives, and a mesh's vertices split at its uv seams.

uv is in [0, 1]^2 with (0, 0) at the texture image's top-left (phong.textures), so v = 1 - the
"up" coordinate of each parametrization below: an image lies upright on a surface whose up is
the parametrization's second axis.

- plane (size w x h, frame (t, b, n) = geometry.frame(normal)): u = p . t / w + 1/2 and
  up = p . b / h + 1/2, the image over the whole rectangle;
- box: each face as a plane with (t, b) its face's in-plane axes, u mirrored on the faces whose
  (t, b, n) is left-handed, so every face shows the image unmirrored from outside;
- sphere (longitude / latitude): u = 1/2 + atan2(x, z) / (2 pi), v = acos(y / r) / pi (the north
  pole at the image's top);
- cylinder: its side u = atan2(x, z) / (2 pi) mod 1 around the axis and up = y / height + 1/2;
  each cap the disk's planar map, u = x / (2 r) + 1/2, v = z / (2 r) + 1/2;
- torus (R, r, around +y): u = atan2(x, z) / (2 pi) mod 1 around the ring, v = phi / (2 pi) mod 1
  around the tube, phi = atan2(y, sqrt(x^2 + z^2) - R).

A triangle across a periodic seam (its corners' u spanning more than 1/2) takes u + 1 at the
corners below 1/2, so it does not run backwards across the whole image; its vertices then get a
copy with that uv (:func:`split_seams`), position and normal kept, so the shading is unchanged.
"""
from __future__ import annotations

import numpy as np

from .scene import Object


def _plane_uv(p, t, b, w, h, mirror=False):
    u = p @ t / w + 0.5
    up = p @ b / h + 0.5
    return np.stack([1.0 - u if mirror else u, 1.0 - up], axis=1)


def _around_y(p):
    """atan2(x, z) / (2 pi) mod 1: the angle around +y as a fraction of a turn."""
    return np.mod(np.arctan2(p[:, 0], p[:, 2]) / (2 * np.pi), 1.0)


def primitive_uv(obj: Object, p: np.ndarray, f: np.ndarray, n: np.ndarray, plane_axes=None) -> np.ndarray:
    """(F, 3, 2): the uv of every corner of the primitive's triangles (local frame, centred, with
    the analytic normals ``n``; a plane's in-plane axes (t, b) in ``plane_axes``)."""
    periodic = np.zeros((len(f), 2), dtype=bool)   # which of u, v wraps around, per triangle
    if obj.shape == "plane":
        t, b = plane_axes
        uv = _plane_uv(p, t, b, obj.size[0], obj.size[1])
    elif obj.shape == "box":
        uv = np.zeros((p.shape[0], 2))
        axis = np.argmax(np.abs(n), axis=1)
        for a in range(3):
            for sign in (-1.0, 1.0):
                on = (axis == a) & (np.sign(n[:, a]) == sign)
                e = np.eye(3)
                t, b = e[(a + 1) % 3], e[(a + 2) % 3]
                uv[on] = _plane_uv(p[on], t, b, obj.size[(a + 1) % 3], obj.size[(a + 2) % 3], mirror=sign < 0)
    elif obj.shape == "sphere":
        r = np.linalg.norm(p, axis=1)
        y = np.clip(p[:, 1] / np.where(r > 0, r, 1.0), -1.0, 1.0)
        uv = np.stack([np.mod(0.5 + np.arctan2(p[:, 0], p[:, 2]) / (2 * np.pi), 1.0), np.arccos(y) / np.pi], axis=1)
        periodic[:, 0] = True
    elif obj.shape == "cylinder":
        side = np.abs(n[:, 1]) < 0.5
        cap = np.stack([p[:, 0] / (2 * obj.radius) + 0.5, p[:, 2] / (2 * obj.radius) + 0.5], axis=1)
        uv = np.where(side[:, None], np.stack([_around_y(p), 0.5 - p[:, 1] / obj.height], axis=1), cap)
        periodic[:, 0] = side[f].all(axis=1)
    elif obj.shape == "torus":
        ring = np.hypot(p[:, 0], p[:, 2]) - obj.major_radius
        uv = np.stack([_around_y(p), np.mod(np.arctan2(p[:, 1], ring) / (2 * np.pi), 1.0)], axis=1)
        periodic[:] = True
    else:
        raise ValueError(obj.shape)
    return unwrap(uv[f], periodic)


def unwrap(corner_uv: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """Corner uv (F, 3, 2) with the triangles across a periodic seam moved to one side of it."""
    c = np.array(corner_uv, dtype=np.float64)
    for k in range(2):
        a = c[:, :, k]
        across = periodic[:, k] & (a.max(axis=1) - a.min(axis=1) > 0.5)
        a[across] = np.where(a[across] < 0.5, a[across] + 1.0, a[across])
    return c


def split_seams(p, n, f, corner_uv):
    """(positions, normals, faces, uv) with one vertex per distinct (vertex, uv) pair of the
    corners: a vertex on a seam becomes one copy per side."""
    key = np.concatenate([f.reshape(-1, 1).astype(np.float64), corner_uv.reshape(-1, 2)], axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    vertex = unique[:, 0].astype(np.int64)
    return p[vertex], n[vertex], inverse.reshape(-1, 3).astype(np.int32), unique[:, 1:]
