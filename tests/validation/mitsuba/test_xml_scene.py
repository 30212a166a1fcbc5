"""Mitsuba 3 XML scenes (validation/mitsuba/xml_scene.py, xml_truth.py): the native translation, read
through Mitsuba's own parser, with every approximation named; the truth is the file as it stands.

Small scenes of the tests' own (tests/validation/mitsuba/xml_scenes.py) always run; the tutorial
teapot and the render-test scene of ../shared/assets/mitsuba are skipped, with the reason, where the
folder is not there.
"""
import math

import numpy as np
import pytest

from phong import geometry
from phong.scene import SceneError
from tests.validation.mitsuba.xml_scenes import ASSETS, NO_ASSETS, TETRA_PLY, sensor, small_scene, write
from validation.mitsuba import xml_scene
from validation.mitsuba.reference import render_reference


@pytest.fixture
def small(tmp_path):
    return write(tmp_path, "small.xml", small_scene())


def _notes(scene, plugin):
    return [a for a in scene.approximations if a.plugin == plugin]


def test_the_camera_is_the_sensor_and_fov_axis_x_becomes_the_vertical_fov(small):
    s = xml_scene.load_xml(small)
    c = s.camera
    assert (c.width, c.height) == (24, 16)
    # fov = 40 on x: tan(fov_y / 2) = tan(20 deg) * H / W
    assert c.fov == pytest.approx(math.degrees(2 * math.atan(math.tan(math.radians(20)) * 16 / 24)), rel=1e-6)
    assert c.eye == pytest.approx((0, 1, 5))
    forward = np.subtract(c.target, c.eye)
    assert forward / np.linalg.norm(forward) == pytest.approx(-np.array([0, 1, 5]) / math.sqrt(26), abs=1e-6)
    assert s.reference.spp == 16 and s.reference.integrator == "direct"
    assert s.source.format == "mitsuba-xml" and s.source.file == small


@pytest.mark.parametrize("axis, expect", [
    ("y", 40.0),
    ("smaller", 40.0),                    # height 16 < width 24: the vertical one
    ("larger", math.degrees(2 * math.atan(math.tan(math.radians(20)) * 16 / 24))),
    ("diagonal", math.degrees(2 * math.atan(math.tan(math.radians(20)) * 16 / math.hypot(24, 16)))),
])
def test_every_fov_axis(tmp_path, axis, expect):
    f = write(tmp_path, "a.xml", small_scene(sensor_xml=sensor(axis=axis)))
    assert xml_scene.load_xml(f).camera.fov == pytest.approx(expect, rel=1e-5)


def test_defines_set_the_defaults_and_the_sphere_is_tessellated_with_its_radius(small):
    for r in ("0.5", "0.25"):
        s = xml_scene.load_xml(small, {"r": r} if r != "0.5" else None)
        ball = next(o for o in s.objects if o.name.startswith("shape[id=ball]"))
        mesh = geometry.object_mesh(ball)
        d = np.linalg.norm(mesh.positions - [0, 0.5, 0], axis=1)
        assert d == pytest.approx(float(r), rel=1e-9)
        assert s.source.defines == ((("r", r),) if r != "0.5" else ())
    assert _notes(s, "sphere")[0].native == "a triangle mesh"


def test_materials_and_the_smooth_plastic_is_a_named_approximation(small):
    s = xml_scene.load_xml(small)
    red = s.material("red")
    assert red.bsdf == "diffuse" and red.diffuse == pytest.approx((0.6, 0.2, 0.1))
    floor = next(o for o in s.objects if o.name.startswith("shape[id=floor]"))
    plastic = s.material(floor.material)
    assert plastic.bsdf == "roughplastic" and plastic.alpha == xml_scene.DELTA_ALPHA
    assert plastic.ior == pytest.approx(1.49 / 1.000277, rel=1e-6)       # Mitsuba's defaults: int 1.49, ext air
    (note,) = _notes(s, "plastic")
    assert "delta" in note.reason and note.object.startswith("bsdf[") and "small.xml:" in note.object
    # the floor: Mitsuba's [-1, 1]^2 square, rotated to face +y and scaled by 3
    mesh = geometry.object_mesh(floor)
    assert mesh.positions[:, 1] == pytest.approx(0.0, abs=1e-12)
    assert np.abs(mesh.positions[:, [0, 2]]).max() == pytest.approx(3.0)
    assert mesh.normals == pytest.approx(np.tile([0, 1, 0], (len(mesh.normals), 1)), abs=1e-12)
    assert s.lights[0].position == pytest.approx((1, 3, 2)) and s.lights[0].intensity == pytest.approx((8, 8, 8))


def test_a_ply_mesh_is_what_mitsuba_loaded_moved_by_to_world(tmp_path):
    write(tmp_path, "tetra.ply", TETRA_PLY)
    f = write(tmp_path, "m.xml", small_scene("""
    <shape type="ply" id="tetra">
        <string name="filename" value="tetra.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world"><translate x="2" y="0" z="-1"/></transform>
    </shape>"""))
    s = xml_scene.load_xml(f)
    tetra = next(o for o in s.objects if o.name.startswith("shape[id=tetra]"))
    assert tetra.file == tmp_path / "tetra.ply" and tetra.normals == "face"
    got = {tuple(np.round(p, 9)) for p in tetra.arrays.positions}
    assert got == {(2, 0, -1), (3, 0, -1), (2, 1, -1), (2, 0, 0)}
    assert len(tetra.arrays.faces) == 4


def test_an_unsupported_plugin_names_the_file_the_element_and_the_plugin(tmp_path):
    f = write(tmp_path, "u.xml", small_scene("""
    <shape type="sphere"><bsdf type="hair"/></shape>"""))
    with pytest.raises(SceneError) as e:
        xml_scene.load_xml(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: bsdf[2] (u.xml:") and "plugin 'hair'" in msg and "\n" not in msg
    s = xml_scene.load_xml(f, skip_unsupported=True)
    assert len(s.objects) == 2                            # the hair sphere left out, and named
    assert [a.native for a in _notes(s, "hair")] == ["left out"]


def test_textures_are_their_mean_and_envmap_constant_are_ambient(tmp_path):
    f = write(tmp_path, "t.xml", small_scene("""
    <shape type="disk">
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.8"/><rgb name="color1" value="0.2, 0.4, 0.6"/>
            </texture>
        </bsdf>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.25"/></emitter>"""))
    s = xml_scene.load_xml(f)
    disk = s.objects[-1]
    assert s.material(disk.material).diffuse == pytest.approx((0.5, 0.6, 0.7))
    (note,) = _notes(s, "checkerboard")
    assert note.reason.startswith("reflectance: no native textures yet (texture texture[0] (t.xml:")
    assert note.object.startswith("bsdf[") and note.native == "the texture's mean colour (0.5, 0.6, 0.7)"
    assert s.ambient.radiance == pytest.approx((0.25, 0.25, 0.25))


# --------------------------------------------------------------------------- the truth is the file

def test_the_truth_is_the_file_itself_its_visible_environment_and_its_unwrapped_integrator(tmp_path):
    """The file's direct integrator shows its constant environment, radiance 0.25 exactly where a
    camera ray escapes, and so does the ladder's direct rung, derived from the file (the native
    translation draws no emitter: a black background). ``moment`` is unwrapped to the integrator
    inside."""
    f = write(tmp_path, "env.xml", small_scene('<emitter type="constant"><rgb name="radiance" value="0.25"/>'
                                               '</emitter>',
                                               integrator='<integrator type="moment"><integrator type="direct"/>'
                                                          '</integrator>'))
    s = xml_scene.load_xml(f)
    truth = render_reference(s, spp=8, cache=False, truth=True)
    derived = render_reference(s, spp=8, cache=False, integrator="direct")
    assert truth.integrator == "direct" and truth.mean.shape == (16, 24, 3)
    corner = truth.mean[0, 0]                             # the sky above the floor's far edge
    assert corner == pytest.approx((0.25, 0.25, 0.25), abs=1e-6) and truth.stderr[0, 0].max() == 0.0
    assert np.array_equal(derived.mean, truth.mean)       # the file is already direct: the same render
    from phong.render import Renderer
    assert Renderer(s).render("phong", "physical", 1).image[0, 0].max() == 0.0    # the native side: no emitter


# --------------------------------------------------------------------------- the assets

def test_the_assets_translate_with_their_approximations():
    if not ASSETS.is_dir():
        pytest.skip(NO_ASSETS)
    teapot = xml_scene.load_xml(ASSETS / "simple-teapot" / "simple.xml", {"res": "32"})
    assert len(teapot.objects) == 1 and len(teapot.lights) == 2 and teapot.approximations == ()
    assert teapot.objects[0].arrays.faces.shape == (2256, 3)
    spheres = xml_scene.load_xml(ASSETS / "bsdf-spheres-pointlight" / "tests" / "scenes" / "bsdf_spheres" /
                                 "test_pointlight_path.xml")
    assert len(spheres.objects) == 12 and spheres.reference.integrator == "path"
    assert spheres.reference.max_depth == 2 and spheres.effects.indirect is False
    assert {a.plugin for a in spheres.approximations} >= {"bitmap", "plastic", "conductor", "mask"}
    cbox = xml_scene.load_xml(ASSETS / "cbox" / "cbox.xml")
    (light,) = cbox.lights
    assert light.shape == "rectangle" and light.normal == pytest.approx((0, -1, 0))
    assert light.radiance == pytest.approx((18.387, 13.9873, 6.75357))
    assert [a.plugin for a in cbox.approximations if "square area light" in a.native] == ["area"]


def test_the_render_test_scene_passes_mitsubas_own_check_against_its_reference():
    """bsdf_spheres/test_pointlight_path.xml rendered as the harness's truth, 256 spp: the z-test of
    Mitsuba's test_renders.py against the shipped RGB reference and variance (validation/measure/
    render_test.py) accepts at least 99.75 % of the pixel channels; a render of the translated scene
    (emitters hidden, analytic nothing, the translation's own materials) is no substitute."""
    from phong.image import read_exr
    from validation.measure.render_test import render_test
    if not ASSETS.is_dir():
        pytest.skip(NO_ASSETS)
    folder = ASSETS / "bsdf-spheres-pointlight" / "tests" / "scenes" / "bsdf_spheres"
    s = xml_scene.load_xml(folder / "test_pointlight_path.xml")
    ref, var = read_exr(folder / "refs" / "test_pointlight_ref_rgb.exr"), \
        read_exr(folder / "refs" / "test_pointlight_ref_rgb_var.exr")
    truth = render_reference(s, spp=256, cache=False, truth=True)
    result = render_test(truth.mean, 256, ref, var)
    assert result.passed and result.fraction_passed >= 0.9975, result
    # the check can fail: the reference against a 10 % brighter copy of itself, and the translation
    # (emitters hidden, textures as their means, masks ignored) against the reference
    assert not render_test(ref * 1.1, 256, ref, var).passed
    import dataclasses

    from phong.scene import Source
    translated = dataclasses.replace(s, source=Source())     # rendered as the harness renders a TOML scene
    assert not render_test(render_reference(translated, spp=256, cache=False, integrator="path", max_depth=2).mean,
                           256, ref, var).passed
    # a rung derived from the file (validation.mitsuba.xml_rungs) changes only what it changes: the
    # integrator named again, with the file's own max_depth, is the file, and passes
    derived = render_reference(s, spp=256, cache=False, seed=1, integrator="path", max_depth=2)
    assert render_test(derived.mean, 256, ref, var).passed


def test_a_define_the_file_does_not_use_is_refused_alone_and_ignored_among_several(small):
    with pytest.raises(SceneError, match="unused parameters"):
        xml_scene.load_xml(small, {"nope": "1"})
    assert xml_scene.load_xml(small, {"nope": "1", "r": "0.3"}, strict=False).source.defines == (
        ("nope", "1"), ("r", "0.3"))
