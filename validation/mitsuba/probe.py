"""Geometry probes: what a camera ray crosses, traced by Mitsuba (no shading).

:func:`chord_lengths` gives, per pixel, the length of the first chord a pixel-centre camera ray
cuts through a set of the scene's objects: from where it enters one of them to where it next
leaves a surface (m; 0 where the ray meets none of them first). The ladder uses it to find the
thin parts of medium-filled objects (validation.measure.regions.medium_regions).
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from phong import camera, geometry
from phong.scene import Scene
from validation.mitsuba import variant as mitsuba_variant

__all__ = ["chord_lengths"]


def chord_lengths(scene: Scene, objects: list[int], backend: str | None = None) -> np.ndarray:
    """(H, W) float32 chord lengths through ``objects`` (indices into scene.objects) along the
    pixel-centre camera rays; 0 where the first surface a ray meets is none of them."""
    c = scene.camera
    H, W = c.height, c.width
    if not objects:
        return np.zeros((H, W), np.float32)
    mitsuba_variant.use_variant(backend)
    geo = geometry.scene_geometry(scene)
    shapes = {}
    for i, mesh in enumerate(geo.meshes):
        m = mi.Mesh(f"object_{i:03d}", int(mesh.positions.shape[0]), int(mesh.faces.shape[0]))
        params = mi.traverse(m)
        params["vertex_positions"] = mi.Float(np.ascontiguousarray(mesh.positions, np.float32).ravel())
        params["faces"] = mi.UInt32(np.ascontiguousarray(mesh.faces, np.uint32).ravel())
        params.update()
        shapes[f"object_{i:03d}"] = m
    mscene = mi.load_dict({"type": "scene", **shapes})
    view = camera.view(c, 1)
    j, i = np.mgrid[0:H, 0:W]
    d = camera.ray_direction(view, i + 0.5, j + 0.5).reshape(-1, 3)
    o = camera.ray_origin(view, i + 0.5, j + 0.5).reshape(-1, 3)
    ray = mi.Ray3f(mi.Point3f(*(mi.Float(o[:, k].astype(np.float32)) for k in range(3))),
                   mi.Vector3f(*(mi.Float(d[:, k].astype(np.float32)) for k in range(3))))
    first = mscene.ray_intersect(ray)
    wanted = {shapes[f"object_{k:03d}"] for k in objects}
    hit_wanted = np.zeros(H * W, bool)
    ids = np.asarray(dr.reinterpret_array(mi.UInt32, first.shape))
    for s in wanted:
        hit_wanted |= ids == np.asarray(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0]
    second = mscene.ray_intersect(first.spawn_ray(ray.d))
    t = np.where(np.asarray(second.is_valid()), np.asarray(second.t), 0.0)
    return np.where(hit_wanted & np.asarray(first.is_valid()), t, 0.0).reshape(H, W).astype(np.float32)
