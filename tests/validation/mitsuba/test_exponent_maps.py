"""Exponent maps: a phong material's ``exponent = { texture, range = [lo, hi] }``, a grey map
scaled to the range (alpha = lo + (hi - lo) g), in the native renderer (every shading, against
the float64 oracle) and in the reference (the harness's phong plugin reading Mitsuba's
``bitmap``), by the agreement test; a constant exponent (the map's mean) fails it, so the map is
what both renderers draw. A glossy quad under a point light near it, its highlight across the
ramp of exponents 2 ... 400."""
import numpy as np
import pytest
from PIL import Image

import phong
from phong import textures
from tests.builders import camera_at, plane, point_light, scene_doc
from validation.measure.agreement import agreement_of
from validation.mitsuba.reference import render_reference
from validation.stability import checks

RANGE = [2, 400]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("exponent-maps")
    ramp = np.tile(np.linspace(0, 255, 16).round().astype(np.uint8), (16, 1))   # grey 0 at the left, 1 at the right
    Image.fromarray(ramp, "L").save(d / "ramp.png")
    return d


def _scene(folder, exponent, name):
    m = {"name": "m", "bsdf": "phong", "diffuse": 0.2, "specular": 0.6, "exponent": exponent}
    doc = scene_doc(camera=camera_at((0, 0.3, 3), fov=45, size=32), materials=[m],
                    objects=[plane(normal=[0, 0, 1], size=[2, 2])], lights=[point_light([0, 0.4, 1.2], 2.0)],
                    name=name)
    return phong.parse_scene(doc, folder / f"{name}.toml")


@pytest.fixture(scope="module")
def mapped(folder):
    return _scene(folder, {"texture": "ramp.png", "range": RANGE}, "map")


def test_the_map_is_read_raw_and_its_mean_is_the_exponent(mapped):
    m = mapped.materials[0]
    assert m.exponent_map.raw and m.exponent_range == (2.0, 400.0)
    assert m.exponent == pytest.approx(2 + 398 * textures.mean_grey(m.exponent_map)) == pytest.approx(201.0)


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_native_matches_the_float64_oracle(mapped, shading):
    """Phong looks the exponent up per sample, Gouraud at the vertices, flat at the centroid."""
    (row,) = checks.float64_checks(mapped, (shading,), ("physical",))
    assert row.passed, (row.worst, row.note)


def test_native_and_mitsuba_agree_and_a_constant_exponent_does_not(folder, mapped):
    ref = render_reference(mapped, spp=64, cache=False)
    frame = phong.render(mapped, supersample=4, buffers=True)
    a = agreement_of(frame, ref)
    assert a.passed, a.note
    constant = phong.render(_scene(folder, mapped.materials[0].exponent, "constant"), supersample=4, buffers=True)
    b = agreement_of(constant, ref)
    assert not b.passed and b.fraction_passed < 0.97
    gap = np.abs(frame.buffers["specular"] - constant.buffers["specular"]).max()
    assert gap > 0.01 * frame.buffers["specular"].max()


@pytest.mark.parametrize("exponent, key, expected", [
    ({"texture": "ramp.png"}, "material[0].exponent.range", "missing"),
    ({"texture": "ramp.png", "range": [400, 2]}, "material[0].exponent.range", "expected 0 <= lo <= hi"),
    ({"texture": "ramp.png", "range": [1]}, "material[0].exponent.range", "expected [lo, hi]"),
    ({"texture": "none.png", "range": RANGE}, "material[0].exponent.texture", "texture file not found"),
])
def test_a_bad_exponent_map_names_the_file_and_key(folder, exponent, key, expected):
    file = folder / "bad.toml"
    with pytest.raises(phong.SceneError) as info:
        _scene(folder, exponent, "bad")
    assert (info.value.file, info.value.key) == (str(file), key)
    assert expected in info.value.detail and "\n" not in str(info.value)


def test_the_exported_xml_holds_the_map_as_a_texture(folder, mapped, tmp_path):
    """``phong-validate export``: the map as ``<texture type="bitmap" name="exponent">`` (no digest,
    a cache key and no Mitsuba property), which Mitsuba's parser loads into the phong plugin."""
    import mitsuba as mi

    from validation.mitsuba.variant import use_variant
    from validation.mitsuba.xml_export import export_mitsuba
    use_variant()
    xml, _ = export_mitsuba(mapped, tmp_path / "map.xml")
    text = xml.read_text()
    assert '<texture type="bitmap" name="exponent">' in text and "digest" not in text
    bsdf = mi.load_file(str(xml)).shapes()[0].bsdf()
    assert bsdf.alpha_map is not None
    assert (float(bsdf.alpha[0]), float(bsdf.alpha_span[0])) == (RANGE[0], RANGE[1] - RANGE[0])
    # read back as an XML scene: the map's mean exponent, named as an approximation
    from validation.mitsuba.xml_scene import load_xml
    back = load_xml(xml, {})
    assert back.materials[0].exponent == pytest.approx(mapped.materials[0].exponent, rel=1e-6)
    assert any(a.plugin == "bitmap" and "exponent" in a.reason for a in back.approximations)
