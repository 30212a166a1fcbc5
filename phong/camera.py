"""The camera: look-at and projection, pixel for pixel as Mitsuba's ``perspective`` sensor (a
pinhole) and ``orthographic`` sensor (parallel rays along d, from the image plane through the eye).

Frame (Mitsuba's ``look_at``): forward d = normalize(target - eye), left = normalize(up x d),
up' = d x left; the image's +x runs along -left ("right"), row 0 is at the top. The shadow maps'
faces use the same frame (:func:`look_at`).

A point at view coordinates (x, y, z) = ((p - o).right, (p - o).up', (p - o).d), o the view's
origin, lands at continuous pixel coordinates

    X = W/2 (1 + x (1 / z) / tan_x),   Y = H/2 (1 - y (1 / z) / tan_y)     (perspective)
    X = W/2 (1 + x / h_x),             Y = H/2 (1 - y / h_y)               (orthographic)

less the principal point's shift (sx, sy) = (ox W, oy H) of a camera's ``shift`` (ox, oy) (Mitsuba's
``principal_point_offset``: pixel (X, Y) sees what the centred camera sees at (X + sx, Y + sy)),
with tan_y = tan(fov / 2) for ``fov`` the vertical field of view (Mitsuba's ``fov_axis = "y"``),
tan_x = tan_y W / H, and h_x, h_y the half extents (metres) of an orthographic view (a camera's:
h_y = camera.half_height, h_x = h_y W / H). The depth
attribute that is affine in screen space, and so interpolates linearly across a triangle, is
1 / z in perspective and z in an orthographic view. Pixel (i, j) covers [i, i+1) x [j, j+1)
and its centre is (i + 0.5, j + 0.5). The near plane sits at ``NEAR_FRACTION`` of the
eye-target distance; Mitsuba gets the same ``near_clip``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import drjit as dr
import numpy as np

from . import geometry
from .scene import Camera

NEAR_FRACTION = 1e-3
PARALLEL = 1e-9       # |up x forward| at or below this: no frame (the camera) or a fallback up (shadows)


@dataclass(frozen=True)
class View:
    """What the rasterizer projects through: a camera, or a light's shadow-map face.

    ``origin`` is relative to the camera's eye (the renderer's coordinates); for an orthographic
    view (``ortho``) tan_x / tan_y are the half extents in metres instead of tangents."""
    eye: np.ndarray
    right: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    tan_y: float      # tan(fov / 2)
    tan_x: float      # tan_y * W / H
    width: int        # in samples (pixels x supersample)
    height: int
    near: float
    origin: tuple = (0.0, 0.0, 0.0)
    ortho: bool = False
    shift: tuple = (0.0, 0.0)     # the principal point's offset, in samples (camera.shift x width, height)


def look_at(forward, up, *, fallback: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up', forward) of the look-at frame of a view direction and an up hint, float64.

    An up hint parallel to ``forward`` (|up x forward| <= PARALLEL) defines no frame: a ValueError,
    or with ``fallback`` the frame of a hint perpendicular to ``forward``, :func:`geometry.frame`'s
    second axis (the shadow maps of any light direction need a frame; the camera refuses)."""
    d = np.asarray(forward, dtype=np.float64)
    d = d / np.linalg.norm(d)
    left = np.cross(up, d)
    length = np.linalg.norm(left)
    if not length > PARALLEL:
        if not fallback:
            raise ValueError("the up vector is parallel to the view direction")
        left = np.cross(geometry.frame(d)[1], d)
        length = np.linalg.norm(left)
    left = left / length
    return -left, np.cross(d, left), d


def frame(cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up', forward) of the camera; a ValueError when camera.up is parallel to the view."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (cam.eye, cam.target, cam.up))
    try:
        return look_at(target - eye, up)
    except ValueError:
        raise ValueError("camera.up is parallel to the view direction") from None


def view(cam: Camera, supersample: int = 1, width: int | None = None, height: int | None = None) -> View:
    """The camera for rasterizing ``supersample`` x ``supersample`` samples per pixel: the image is
    rendered at (k W) x (k H) with the same field of view, so sample (a, b) of pixel (i, j) sits
    at (i + (a + 0.5) / k, j + (b + 0.5) / k): the box filter's stratified samples."""
    w = (width or cam.width) * supersample
    h = (height or cam.height) * supersample
    right, up, fwd = frame(cam)
    tan_y = float(cam.half_height) if cam.ortho else math.tan(math.radians(cam.fov) / 2)
    dist = float(np.linalg.norm(np.subtract(cam.target, cam.eye)))
    shift = (0.0, 0.0) if cam.ortho else (float(cam.shift[0]) * w, float(cam.shift[1]) * h)
    return View(np.asarray(cam.eye, dtype=np.float64), right, up, fwd, tan_y, tan_y * w / h, w, h,
                NEAR_FRACTION * dist, ortho=cam.ortho, shift=shift)


def near_clip(cam: Camera) -> float:
    return NEAR_FRACTION * float(np.linalg.norm(np.subtract(cam.target, cam.eye)))


def to_view(jit, view: View, positions):
    """View coordinates (x, y, z) (an Array3f) of eye-relative ``positions`` (an Array3f)."""
    if any(view.origin):
        positions = positions - jit.Array3f(*map(float, view.origin))
    x = dr.dot(positions, jit.Array3f(*map(float, view.right)))
    y = dr.dot(positions, jit.Array3f(*map(float, view.up)))
    z = dr.dot(positions, jit.Array3f(*map(float, view.forward)))
    return jit.Array3f(x, y, z)


def _pixels(view: View, x, y, inv_z=None):
    """Continuous pixel coordinates (X, Y) of view coordinates x, y: the module docstring's
    formula, for Dr.Jit and numpy arrays alike (``inv_z`` = 1 / z in perspective, None in an
    orthographic view). Every projection of the package goes through here, in this order of operations."""
    if inv_z is not None:
        x, y = x * inv_z, y * inv_z
    X, Y = (0.5 * view.width) * (1.0 + x * (1.0 / view.tan_x)), (0.5 * view.height) * (1.0 - y * (1.0 / view.tan_y))
    if any(view.shift):
        X, Y = X - view.shift[0], Y - view.shift[1]
    return X, Y


def project(view: View, v):
    """(X, Y, depth attribute) of view coordinates ``v`` (a Dr.Jit Array3f): the continuous pixel
    coordinates and the attribute that is affine in screen space, 1 / z in perspective and z in an
    orthographic view. Meaningful for z > 0; for z <= 0 (points behind a shadow map's origin, which
    its reader masks out) 1 / z is taken at z = 1e-30, so nothing is infinite or NaN."""
    if view.ortho:
        X, Y = _pixels(view, v.x, v.y)
        return X, Y, v.z
    inv_z = dr.rcp(dr.maximum(v.z, 1e-30))
    X, Y = _pixels(view, v.x, v.y, inv_z)
    return X, Y, inv_z


def project_points(view: View, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> continuous pixel coordinates (N, 2) and view depth z (N,), float64:
    :func:`project`'s formula on the host (for tests and tools), for a camera's view."""
    q = np.asarray(points, dtype=np.float64) - view.eye
    x, y, z = q @ view.right, q @ view.up, q @ view.forward
    X, Y = _pixels(view, x, y, None if view.ortho else 1.0 / np.maximum(z, 1e-30))
    return np.stack([X, Y], -1), z


def _offsets(v: View, X, Y):
    """(u right, w up) at continuous pixel coordinates (X, Y): tangents, or metres (orthographic)."""
    u = (2 * (np.asarray(X) + v.shift[0]) / v.width - 1) * v.tan_x
    w = (1 - 2 * (np.asarray(Y) + v.shift[1]) / v.height) * v.tan_y
    return np.multiply.outer(u, v.right), np.multiply.outer(w, v.up)


def ray_direction(v: View, X, Y):
    """Unit world direction through continuous pixel coordinates (X, Y) (numpy): forward for
    every pixel of an orthographic view."""
    ur, wu = _offsets(v, X, Y)
    if v.ortho:
        return np.broadcast_to(v.forward, ur.shape).copy()
    d = v.forward + ur + wu
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def ray_origin(v: View, X, Y):
    """World origin of the ray through continuous pixel coordinates (X, Y) (numpy): the eye, or
    in an orthographic view the point of the image plane through the eye."""
    ur, wu = _offsets(v, X, Y)
    return v.eye + (ur + wu if v.ortho else 0.0 * ur)
