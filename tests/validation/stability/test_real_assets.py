"""The stability checks on real meshes: the float64 check's tolerance for what a float32 renderer
cannot help (its inputs and its sample rays in float32), and fireflies on near-mirror surfaces.
The real meshes of ../shared/assets/meshes are used where they exist (skipped, with the reason,
where they do not)."""
import math
from pathlib import Path

import numpy as np
import pytest

import phong
from tests.builders import glossy, lambertian, make_scene, plane, point_light, sphere
from validation.stability import checks, oracle

ASSETS = Path(__file__).resolve().parents[3].parent / "shared" / "assets"
needs_meshes = pytest.mark.skipif(not (ASSETS / "meshes").is_dir(), reason=f"no real assets at {ASSETS}")


def test_the_ray_rounding_is_two_float32_ulps_of_angle_in_pixels():
    """2 eps32 (H / 2) / tan(fov / 2): 4.2e-5 pixel at fov 40 and 128 px."""
    scene = make_scene([point_light((2, 2, 3), 10)], lambertian(0.5), size=128, fov=40)
    eps = float(np.finfo(np.float32).eps)
    assert checks.ray_rounding(scene) == pytest.approx(2 * eps * 64 / math.tan(math.radians(20)), rel=1e-12)
    assert checks.ray_rounding(scene) == pytest.approx(4.19e-5, rel=1e-2)


def test_the_oracle_holds_the_renderers_float32_inputs():
    """held_geometry: positions rounded eye-relative (to the bit what the renderer uploads), normals rounded."""
    scene = make_scene([point_light((2, 2, 3), 10)], lambertian(0.5), eye=(0.1, 0.2, 4), size=8)
    geo = phong.geometry.scene_geometry(scene)
    held = oracle.held_geometry(scene, geo)
    eye = np.asarray(scene.camera.eye)
    assert np.array_equal((held.positions - eye).astype(np.float32), (geo.positions - eye).astype(np.float32))
    assert np.array_equal(held.normals, geo.normals.astype(np.float32))
    assert 0 < np.abs(held.positions - geo.positions).max() < 1e-6


@needs_meshes
@pytest.mark.parametrize("name, shadings, models", [
    ("stanford-bunny", ("gouraud",), ("classic", "blinn-classic")),   # sub-millimetre triangles seen edge-on
    ("teapot", ("flat",), ("physical",)),                               # a face normal under a highlight
    ("ogre", ("phong", "flat"), ("classic", "physical")),
])
def test_the_float64_checks_pass_on_real_meshes(name, shadings, models):
    """The mesh alone (128 x 128, the default framing): these pixels were 1.1 to 7 times beyond
    the tolerance of an oracle that shades the exact vertices through the exact pixel centres."""
    scene = phong.load_scene(ASSETS / "meshes" / f"{name}.obj")
    rows = checks.float64_checks(scene, shadings, models)
    assert len(rows) == len(shadings) * len(models)
    for row in rows:
        assert row.passed, (row.name, row.worst, row.note)
        assert row.worst <= 0.6, (row.name, row.worst)


def test_fireflies_on_a_near_mirror_are_counted_not_failed():
    """A sphere of Phong exponent 1000 on a diffuse floor: a firefly planted on the sphere is
    noted (the note says why), one on the floor fails the row."""
    scene = make_scene([point_light((2, 3, 3), 10)], None, size=32, eye=(0, 1, 4),
                       materials=[glossy(0.05, 0.9, 1000, name="mirror"), lambertian(0.5, name="floor")],
                       objects=[sphere("mirror", radius=1, subdivisions=3),
                                plane("floor", center=(0, -1, 0), normal=(0, 1, 0), size=(8, 8))])
    f = phong.Renderer(scene).render("phong", "physical", 1, buffers=True)
    near = checks.near_mirror_pixels(scene, f)
    assert near is not None and near.sum() > 50 and (~near & (f.buffers["object"] == 1)).sum() > 50
    mean = np.full((32, 32, 3), 0.2)
    stderr = np.full((32, 32, 3), 0.002)
    on_sphere = tuple(np.argwhere(near)[len(np.argwhere(near)) // 2])
    on_floor = tuple(np.argwhere(f.buffers["object"] == 1)[0])
    for where, passes in ((on_sphere, True), (on_floor, False)):
        m, s = mean.copy(), stderr.copy()
        m[where], s[where] = 20.0, 18.0
        (_, _, row) = checks.reference_checks((m, s), "truth", near_mirror=near)
        assert row.passed is passes, (where, row.note)
        assert row.note.startswith("1 firefly pixel(s)")
        assert ("1 on near-mirror surfaces" in row.note) is passes
    glossy_only = make_scene([point_light((2, 3, 3), 10)], glossy(0.5, 0.3, 499), size=8)
    assert checks.near_mirror_pixels(glossy_only, phong.render(glossy_only, buffers=True)) is None
