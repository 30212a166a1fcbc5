"""Wide triangles (phong/wide.py) tested per sample give the span walk's visibility buffer to the bit."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import phong
from phong import camera, raster, wide
from tests.builders import HARD, SUITE, camera_at, lambertian, plane, scene_doc, sphere


def examples(n):
    return settings(max_examples=n, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])


def both_paths(scene, k: int = 1, cull: bool = True):
    """(keys, counts) of the wide path and of the span walk alone, and the number of wide triangles."""
    r = phong.Renderer(scene)
    v = camera.view(scene.camera, k)
    mask = r._cull_mask(v) if cull else None
    out = []
    for limit in (wide.MAX_WIDE, 0):
        vis = raster.rasterize(r.jit, v, k, r.dev.positions, r.dev.faces, mask, count=True, max_wide=limit)
        out.append((np.asarray(vis.keys), np.asarray(vis.counts)))
    st_, _ = raster.clip(r.jit, v, camera.to_view(r.jit, v, r.dev.positions), r.dev.faces)
    used = len(raster.setup(r.jit, v, st_, mask, max_wide=wide.MAX_WIDE).wide)
    return out[0], out[1], used


def test_every_suite_and_hard_scene_sees_the_same_keys_either_way():
    """At 1 and 2 samples per pixel axis, culled: keys and fragment counts equal, and the wide
    path was taken in most of them (floors, walls, quads)."""
    used = 0
    paths = sorted(SUITE.glob("*.toml")) + sorted(HARD.glob("*.toml"))
    for path in paths:
        scene = phong.load_scene(path)
        for k in (1, 2):
            (ka, ca), (kb, cb), n = both_paths(scene, k)
            assert np.array_equal(ka, kb), (path.name, k, int((ka != kb).sum()))
            assert np.array_equal(ca, cb), (path.name, k)
            used += n > 0
    assert used >= len(paths)


def overlapping_quads(count: int, size=48, tilt=0.0):
    """``count`` screen-filling squares stacked in depth (each one also tilted about x by ``tilt``
    degrees), seen head-on: every sample is covered ``count`` times."""
    objects = [plane(center=(0, 0, -0.3 * i), normal=(0, math.sin(math.radians(tilt * i)),
                                                       math.cos(math.radians(tilt * i))), size=(6, 6))
               for i in range(count)]
    doc = scene_doc(camera=camera_at((0, 0, 3), target=(0, 0, 0), fov=40, size=size),
                    materials=[lambertian(0.5)], objects=objects)
    return phong.parse_scene(doc)


@pytest.mark.parametrize("count,tilt", [(1, 0.0), (3, 0.0), (6, 7.0)])
def test_stacked_quads_more_than_the_wide_limit(count, tilt):
    """2 to 12 wide triangles, the first MAX_WIDE tested per sample and the rest walked: the
    nearest square wins every sample, which is covered exactly ``count`` times."""
    (ka, ca), (kb, cb), n = both_paths(overlapping_quads(count, tilt=tilt), cull=False)
    assert n == min(2 * count, wide.MAX_WIDE)
    assert np.array_equal(ka, kb) and np.array_equal(ca, cb)
    assert (ca == count).all()
    tri = (ka & 0xFFFFFFFF).astype(np.int64)
    assert set(np.unique(tri)) <= {0, 1}          # the front square's two triangles


def test_a_frame_of_wide_triangles_only_walks_no_span():
    """The full-screen quad: no span, no buffer; the image is that of the span walk exactly."""
    scene = overlapping_quads(1, size=64)
    r = phong.Renderer(scene)
    v = camera.view(scene.camera, 1)
    st_, _ = raster.clip(r.jit, v, camera.to_view(r.jit, v, r.dev.positions), r.dev.faces)
    s = raster.setup(r.jit, v, st_, None, max_wide=wide.MAX_WIDE)
    assert s.spans == 0 and len(s.wide) == 2
    assert s.fragments == 2 * 64 * 64                 # both boxes cover the image


coords = st.floats(-40.0, 90.0, allow_nan=False)


@examples(40)
@given(pts=st.lists(st.tuples(coords, coords, st.floats(0.5, 6.0)), min_size=6, max_size=12),
       k=st.sampled_from([1, 2, 3]), near=st.booleans())
def test_random_large_triangles_either_way(pts, k, near):
    """Random large triangles (and, with ``near``, vertices behind the eye, cut by the near
    plane) in a 48 x 40 view, back faces kept: the same keys and counts either way."""
    W, H = 48, 40
    cam = phong.scene.Camera(eye=(0, 0, 0), target=(0, 0, -1), fov=60, width=W, height=H)
    v = camera.view(cam, k)
    p = np.array(pts[: len(pts) // 3 * 3], np.float64)
    d = camera.ray_direction(camera.view(cam), p[:, 0], p[:, 1])
    world = d * p[:, 2:3]
    if near:
        world[::3] *= -0.2                            # one vertex of each triangle behind the eye
    jit = phong.backend.types_for("llvm")
    pos = jit.Array3f(*(jit.Float(np.ascontiguousarray(world[:, c], np.float32)) for c in range(3)))
    n = world.shape[0] // 3
    faces = [jit.UInt32(np.arange(n, dtype=np.uint32) * 3 + c) for c in range(3)]
    got = [raster.rasterize(jit, v, k, pos, faces, None, count=True, max_wide=m) for m in (wide.MAX_WIDE, 0)]
    assert np.array_equal(np.asarray(got[0].keys), np.asarray(got[1].keys))
    assert np.array_equal(np.asarray(got[0].counts), np.asarray(got[1].counts))


def test_a_sphere_mesh_has_no_wide_triangle_and_a_floor_has_two():
    doc = scene_doc(camera=camera_at((0, 1, 4), target=(0, 0, 0), fov=40, size=64),
                    materials=[lambertian(0.5)],
                    objects=[sphere(subdivisions=3), plane(center=(0, -1, 0), normal=(0, 1, 0), size=(8, 8))])
    assert both_paths(phong.parse_scene(doc))[2] == 2
    doc["object"] = doc["object"][:1]
    assert both_paths(phong.parse_scene(doc))[2] == 0


def test_frames_with_wide_triangles_equal_the_walked_ones_bit_for_bit():
    """Every shading's image and buffers, with wide triangles fetched by selects (no gather where
    nothing was walked) and with every triangle walked and gathered: the same bits. Scenes: the
    full-screen quad alone (nothing walked), a sphere over a floor (both paths), and a hard case
    of 6 wide triangles, some cut by the near plane. Each frame's stats say how many triangles
    took the wide path: all the wide ones, or none where max_wide is 0."""
    sphere_floor = phong.parse_scene(scene_doc(
        camera=camera_at((0, 1, 4), target=(0, 0, 0), fov=40, size=48), materials=[lambertian(0.5)],
        objects=[sphere(subdivisions=3), plane(center=(0, -1, 0), normal=(0, 1, 0), size=(8, 8))],
        lights=[{"type": "point", "position": [1, 3, 2], "intensity": 5}]))
    scenes = [(overlapping_quads(1, size=40), 2), (sphere_floor, 2),
              (phong.load_scene(HARD / "opposite-normals.toml"), 6)]
    for scene, wide_triangles in scenes:
        fast, walked = phong.Renderer(scene), phong.Renderer(scene)
        walked.max_wide = 0
        for shading in ("flat", "gouraud", "phong"):
            a, b = fast.render(shading, buffers=True), walked.render(shading, buffers=True)
            assert (a.stats["wide"], b.stats["wide"]) == (wide_triangles, 0), (scene.name, shading)
            assert np.array_equal(a.image, b.image), (scene.name, shading)
            assert (a.image[a.buffers["object"] == -1] == 0).all()
            for name in ("object", "triangle", "depth", "normal", "diffuse"):
                assert np.array_equal(a.buffers[name], b.buffers[name]), (scene.name, shading, name)


def two_spheres(size=48):
    """Two spheres, the far one half hidden by the near one: samples covered twice."""
    return phong.parse_scene(scene_doc(
        camera=camera_at((0, 0, 5), target=(0, 0, 0), fov=40, size=size), materials=[lambertian(0.5)],
        objects=[sphere(center=(-0.4, 0, 0), radius=0.8, subdivisions=3),
                 sphere(center=(0.5, 0.1, -1.0), radius=0.8, subdivisions=3)],
        lights=[{"type": "point", "position": [1, 3, 4], "intensity": 20}]))


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_a_frame_walked_with_ids_equals_one_walked_with_keys(shading):
    """A single sphere (no sample covered twice): the 4-byte id walk is the frame's visibility.
    Two overlapping spheres: the id walk finds the overlap and the frame walks again with keys,
    and the next frame of that size walks keys directly. Every image equals the keys-only
    Renderer's to the bit; buffers always walk keys."""
    for scene, states in ((overlapping_quads(1, 32), ("wide only", "wide only")),
                          (two_spheres(), ("ids, then keys", "keys")),
                          (phong.parse_scene(scene_doc(camera=camera_at((0, 0, 4), fov=40, size=40),
                                                       materials=[lambertian(0.5)], objects=[sphere(subdivisions=3)],
                                                       lights=[{"type": "point", "position": [1, 2, 3],
                                                                "intensity": 9}])), ("ids", "ids"))):
        ids, keys = phong.Renderer(scene), phong.Renderer(scene)
        keys.ids_first = False
        reference = keys.render(shading)
        assert reference.stats["depth_test"] in ("keys", "wide only")
        for state in states:
            frame = ids.render(shading)
            assert frame.stats["depth_test"] == state, scene.name
            assert np.array_equal(frame.image, reference.image), (scene.name, state)
        assert ids.render(shading, buffers=True).stats["depth_test"] in ("keys", "wide only")
