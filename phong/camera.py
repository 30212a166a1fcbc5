"""The pinhole camera: look-at and perspective, pixel for pixel as Mitsuba's ``perspective`` sensor.

Frame (Mitsuba's ``look_at``): forward d = normalize(target - eye), left = normalize(up x d),
up' = d x left; the image's +x runs along -left ("right"), row 0 is at the top.

A point at view coordinates (x, y, z) = ((p - eye).right, (p - eye).up', (p - eye).d) lands at
continuous pixel coordinates

    X = W/2 (1 + x / (z tan(fov/2) W/H)),   Y = H/2 (1 - y / (z tan(fov/2)))

with ``fov`` the vertical field of view (Mitsuba's ``fov_axis = "y"``). Pixel (i, j) covers
[i, i+1) x [j, j+1) and its centre is (i + 0.5, j + 0.5). The near plane sits at
``NEAR_FRACTION`` of the eye-target distance; Mitsuba gets the same ``near_clip``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import Camera

NEAR_FRACTION = 1e-3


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


def frame(cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up', forward) of the look-at frame."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (cam.eye, cam.target, cam.up))
    d = target - eye
    d /= np.linalg.norm(d)
    left = np.cross(up, d)
    n = np.linalg.norm(left)
    if not n > 1e-9:
        raise ValueError("camera.up is parallel to the view direction")
    left /= n
    true_up = np.cross(d, left)
    return -left, true_up, d


def view(cam: Camera, supersample: int = 1, width: int | None = None, height: int | None = None) -> View:
    """The camera for rasterizing ``supersample`` x ``supersample`` samples per pixel: the image is
    rendered at (k W) x (k H) with the same field of view, so sample (a, b) of pixel (i, j) sits
    at (i + (a + 0.5) / k, j + (b + 0.5) / k): the box filter's stratified samples."""
    w = (width or cam.width) * supersample
    h = (height or cam.height) * supersample
    right, up, fwd = frame(cam)
    tan_y = math.tan(math.radians(cam.fov) / 2)
    dist = float(np.linalg.norm(np.subtract(cam.target, cam.eye)))
    return View(np.asarray(cam.eye, dtype=np.float64), right, up, fwd, tan_y, tan_y * w / h, w, h,
                NEAR_FRACTION * dist)


def near_clip(cam: Camera) -> float:
    return NEAR_FRACTION * float(np.linalg.norm(np.subtract(cam.target, cam.eye)))


def project(v: View, points: np.ndarray) -> np.ndarray:
    """World points (N, 3) -> continuous pixel coordinates (N, 2) and view depth z (N,), float64
    (a host-side helper for tests and tools; the rasterizer does the same on Dr.Jit)."""
    q = np.asarray(points, dtype=np.float64) - v.eye
    x, y, z = q @ v.right, q @ v.up, q @ v.forward
    X = v.width / 2 * (1 + x / (z * v.tan_x))
    Y = v.height / 2 * (1 - y / (z * v.tan_y))
    return np.stack([X, Y], -1), z


def ray_direction(v: View, X, Y):
    """Unit world direction through continuous pixel coordinates (X, Y) (numpy)."""
    u = (2 * np.asarray(X) / v.width - 1) * v.tan_x
    w = (1 - 2 * np.asarray(Y) / v.height) * v.tan_y
    d = v.forward + np.multiply.outer(u, v.right) + np.multiply.outer(w, v.up)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)
