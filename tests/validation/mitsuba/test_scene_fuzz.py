"""The Mitsuba side of issue 27: an edited suite scene (tests/scene_mutations.py) that loads renders a
finite, non-negative reference (its standard error finite too), or is refused (a MitsubaSceneError,
one line) by the translation before Mitsuba renders; a reference that comes back with NaN or Inf
(validation.mitsuba.reference's ReferenceError) fails the property."""
import copy
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from phong import loader, scene
from phong.materials import peak_reflectance
from phong.scene import MAX_RADIANCE
from tests.builders import SUITE
from tests.scene_mutations import SUITE_FILES, suite_document, suite_mutations
from validation.errors import MitsubaSceneError
from validation.mitsuba.reference import render_reference
from validation.mitsuba.scene import scene_spec

#: the suite scenes a reference renders in well under a second at 8 x 8 and 4 spp
QUICK = tuple(f for f in SUITE_FILES if f.stem not in ("million-triangles", "huge-scene"))


def affordable(s: scene.Scene) -> bool:
    """Tessellation and path depth bounded: those limits cost time, not precision."""
    shallow = s.reference.max_depth is None or s.reference.max_depth <= 32
    return shallow and all(o.subdivisions <= 5 for o in s.objects if o.shape != "mesh")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=suite_mutations(files=QUICK, numbers_only=True))
def test_a_suite_scene_that_loads_renders_a_finite_reference(case):
    file, doc, _ = case
    try:
        s = loader.parse_scene(doc, file)
    except scene.SceneError:
        return
    if not affordable(s):
        return
    try:
        scene_spec(s, spp=4, width=8, height=8)
    except MitsubaSceneError as e:          # refused before Mitsuba renders: one line
        assert len(str(e).splitlines()) == 1
        return
    ref = render_reference(s, spp=4, cache=False, width=8, height=8)
    assert ref.mean.shape == (8, 8, 3)
    assert np.isfinite(ref.mean).all() and ref.mean.min() >= 0.0
    assert np.isfinite(ref.stderr).all()


def test_a_light_at_its_bound_renders_a_finite_reference():
    """Found by the property: sphere-point with intensity 1e30 came back with NaN / Inf in 26 pixels
    (the reference's second moment, L^2 in float32); now refused, and the largest intensity it
    allows renders finite."""
    file = SUITE / "sphere-point.toml"
    doc = copy.deepcopy(suite_document(file))
    s = loader.parse_scene(doc, file)
    limit = MAX_RADIANCE / peak_reflectance(s.material(s.objects[0].material))
    doc["light"][0]["intensity"] = limit
    ref = render_reference(loader.parse_scene(doc, file), spp=4, cache=False, width=8, height=8)
    assert np.isfinite(ref.mean).all() and np.isfinite(ref.stderr).all() and ref.mean.max() > 1e15
    doc["light"][0]["intensity"] = math.nextafter(limit, math.inf)
    with pytest.raises(scene.SceneError, match=r"light\[0\]\.intensity: expected at most 3.79e\+17"):
        loader.parse_scene(doc, file)


def test_a_target_far_beyond_the_scene_renders_a_black_reference():
    """Found by the property: a camera target 1e9 m away puts the near plane (1e-3 of the eye-target
    distance) past every object and past the far plane, which Mitsuba refused with a RuntimeError."""
    file = SUITE / "ambient-occlusion.toml"
    doc = copy.deepcopy(suite_document(file))
    doc["camera"]["target"] = [999999999.9999999] * 3
    ref = render_reference(loader.parse_scene(doc, file), spp=4, cache=False, width=8, height=8)
    assert ref.mean.shape == (8, 8, 3) and np.isfinite(ref.stderr).all()
    assert ref.mean.max() == 0.0
