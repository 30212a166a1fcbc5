"""Mesh files in a space-filling curve's order (phong.geometry.spatial_order): the same triangles,
the same image, whatever order the file had."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

import phong
from phong import geometry
from tests.builders import SUITE, camera_at, glossy, mesh_file, scene_doc


def morton(p, f):
    c = p[f].mean(axis=1)
    lo, hi = c.min(0), c.max(0)
    q = np.clip(((c - lo) * (1023 / np.where(hi > lo, hi - lo, 1))).astype(np.int64), 0, 1023).astype(np.uint64)
    s = geometry._spread
    return s(q[:, 0]) | s(q[:, 1]) << np.uint64(1) | s(q[:, 2]) << np.uint64(2)


def shuffled_sphere(path, subdivisions=3, seed=1):
    p, f, _ = geometry.sphere(1.0, subdivisions)
    rng = np.random.default_rng(seed)
    vp = rng.permutation(len(p))
    new = np.argsort(vp)
    trimesh.Trimesh(p[vp], new[f[rng.permutation(len(f))]], process=False).export(path)
    return path


def test_the_order_keeps_every_triangle_and_follows_the_curve():
    """Each triangle (its three positions and normals, in its own vertex order) is kept, in
    Morton order of the centroids; vertices are numbered by first use."""
    p, f, n = geometry.sphere(1.0, 3)
    rng = np.random.default_rng(3)
    f = f[rng.permutation(len(f))]
    q, m, g = geometry.spatial_order(p, n, f)
    assert sorted(map(tuple, q[g].reshape(len(g), 9).tolist())) == sorted(map(tuple, p[f].reshape(len(f), 9).tolist()))
    assert np.array_equal(np.sort(m[g].reshape(len(g), 9), axis=0), np.sort(n[f].reshape(len(f), 9), axis=0))
    code = morton(q, g)
    assert (np.diff(code.astype(np.int64)) >= 0).all()
    _, first = np.unique(g.ravel(), return_index=True)
    assert (np.diff(first) > 0).all()            # vertex i is first used before vertex i + 1


def test_duplicate_triangles_keep_their_order():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 5]], dtype=float)
    f = np.array([[3, 4, 5], [0, 1, 2], [0, 2, 1], [3, 5, 4]])
    _, _, g = geometry.spatial_order(p, p, f)
    assert g.tolist() == [[0, 1, 2], [0, 2, 1], [3, 4, 5], [3, 5, 4]]


@pytest.fixture
def unordered(monkeypatch):
    """Renderers built while mesh files keep the file's order."""
    def build(scene):
        with monkeypatch.context() as m:
            m.setattr(geometry, "spatial_order", lambda p, n, f: (p, n, f))
            geometry.clear_cache()
            r = phong.Renderer(scene)
        geometry.clear_cache()
        return r
    return build


def test_a_shuffled_mesh_file_renders_the_same_bits_in_either_order(tmp_path, unordered):
    """A shuffled icosphere file and the suite's knot, every shading: the image of the ordered
    mesh equals the file order's to the bit."""
    path = shuffled_sphere(tmp_path / "sphere.ply")
    doc = scene_doc(camera=camera_at((0, 0.5, 3.5), target=(0, 0, 0), fov=40, size=40),
                    materials=[glossy(0.5, 0.3, 30)], objects=[mesh_file(str(path))],
                    lights=[{"type": "point", "position": [1, 2, 3], "intensity": 9}])
    for scene in (phong.parse_scene(doc), phong.load_scene(SUITE / "mesh-knot.toml")):
        ordered, plain = phong.Renderer(scene), unordered(scene)
        assert ordered.geometry.triangle_count == plain.geometry.triangle_count
        for shading in ("flat", "gouraud", "phong"):
            a = ordered.render(shading, width=40, height=40, supersample=1)
            b = plain.render(shading, width=40, height=40, supersample=1)
            assert a.image.max() > 0
            assert np.array_equal(a.image, b.image), (scene.name, shading)
