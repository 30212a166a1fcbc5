"""The ladder's rules on their own (validation/ladder/divergence.py): which tests must pass (the
exposure scale and the signed map it measures with are measure.metrics', tested in test_metrics.py)."""
import dataclasses

import pytest

import phong
from tests.builders import ROOT
from tests.builders import TEST_SCENES as SCENES
from validation.ladder import divergence


def _tiny(**changes):
    s = phong.load_scene(SCENES / "tiny-glossy.toml")
    return dataclasses.replace(s, **changes)


def test_required_tests_follow_the_physics(scenes):
    glossy = _tiny()
    req = divergence.required_tests(glossy, phong.effects.infer(glossy))
    assert req["agreement"][0] and req["brdf"][0] and req["ambient"][0] is False
    shadow = phong.load_scene(SCENES / "tiny-shadow.toml")
    req = divergence.required_tests(shadow, phong.effects.infer(shadow))
    assert not req["agreement"][0] and "shadow maps" in req["agreement"][1] and req["brdf"][0]
    area = scenes.make([{"type": "area", "shape": "disk", "center": [0, 3, 0], "normal": [0, -1, 0],
                         "radius": 0.5, "radiance": 5}], scenes.DIFFUSE)
    assert not divergence.required_tests(area, phong.effects.infer(area))["agreement"][0]
    amb = scenes.make([scenes.POINT], scenes.DIFFUSE, ambient=0.2)        # convex, Lambertian, ka = kd: exact
    req = divergence.required_tests(amb, phong.effects.infer(amb))
    assert req["agreement"][0] and req["ambient"][0]
    glossy_amb = scenes.make([scenes.POINT], scenes.GLOSSY, ambient=0.2)  # the lobe reflects the environment
    req = divergence.required_tests(glossy_amb, phong.effects.infer(glossy_amb))
    assert not req["agreement"][0] and not req["ambient"][0]
    plastic = scenes.make([scenes.POINT], {"name": "m", "bsdf": "roughplastic", "diffuse": 0.5, "alpha": 0.2})
    assert not divergence.required_tests(plastic, phong.effects.infer(plastic))["brdf"][0]
    step = scenes.make([scenes.POINT], dict(scenes.GLOSSY, exponent=0))    # the lobe is a step at r . b = 0
    req = divergence.required_tests(step, phong.effects.infer(step))
    assert not req["agreement"][0] and "exponent of 0" in req["agreement"][1]
    for mode, want in (("all", True), ("none", False)):
        assert all(v[0] is want for v in divergence.required_tests(shadow, phong.effects.infer(shadow), mode).values())
    with pytest.raises(ValueError):
        divergence.required_tests(shadow, phong.effects.infer(shadow), "sometimes")


def test_a_surface_drawn_twice_needs_no_agreement():
    """scenes/hard/zero-length-normals: a flat sheet (no shadows) whose every triangle is there
    once per winding: which one a renderer shows is undefined, so agreement is not required; a
    mesh without such twins has none."""
    twice = phong.load_scene(ROOT / "scenes" / "hard" / "zero-length-normals.toml")
    req = divergence.required_tests(twice, phong.effects.infer(twice))
    faces = len(phong.geometry.scene_geometry(twice).faces)
    assert not req["agreement"][0]
    assert f"{faces} triangles lie on the vertices of another" in req["agreement"][1]
    once = phong.load_scene(ROOT / "scenes" / "hard" / "sliver-triangles.toml")
    assert divergence._coincident_faces(once) == 0
