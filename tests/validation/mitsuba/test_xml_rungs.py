"""The ladder's Mitsuba rungs of a Mitsuba XML scene are the file with only what each rung changes
changed (validation/mitsuba/xml_rungs.py).

One tiny scene of the test's own (a rough-plastic PLY tetrahedron, a glass one, a two-sided diffuse
rectangle floor, a point light and a constant environment; path-traced, emitters hidden, so that
the harness's own translation renders the same picture), laddered three times: from the file,
from its translation rendered as a TOML scene is (the equivalent TOML-derived rungs), and from the
file with only its sensor shifted by one pixel (``principal_point_offset_x``). Each derived rung
agrees with its TOML-derived twin within Monte Carlo noise, and the shift is in every rung.
"""
import dataclasses

import mitsuba as mi
import numpy as np
import pytest

from phong.scene import Source
from tests.validation.mitsuba.xml_scenes import TETRA_PLY, write
from validation.errors import MitsubaSceneError
from validation.ladder import divergence
from validation.ladder.settings import LadderSettings
from validation.measure import metrics
from validation.measure.agreement import agreement
from validation.mitsuba import xml_rungs, xml_scene, xml_truth

W, H = 14, 12
SETTINGS = LadderSettings(spp=16, supersample=1, timing_runs=1)


def scene_xml(sensor: str = "", rfilter: str = '<rfilter type="box"/>') -> str:
    return f"""<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="3"/><boolean name="hide_emitters" value="true"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>{sensor}
        <transform name="to_world"><lookat origin="0.6, 1.6, 3.2" target="0.3, 0.3, 0.3" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="{W}"/><integer name="height" value="{H}"/>{rfilter}
        </film>
    </sensor>
    <shape type="ply" id="tetra">
        <string name="filename" value="tetra.ply"/><boolean name="face_normals" value="true"/>
        <bsdf type="roughplastic" id="coat">
            <float name="alpha" value="0.2"/><rgb name="diffuse_reflectance" value="0.5, 0.3, 0.2"/>
        </bsdf>
    </shape>
    <shape type="ply" id="gem">
        <string name="filename" value="tetra.ply"/><boolean name="face_normals" value="true"/>
        <transform name="to_world"><scale value="0.4"/><translate x="-0.7" y="0" z="0.5"/></transform>
        <bsdf type="dielectric"/>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="3"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf></bsdf>
    </shape>
    <emitter type="point" id="lamp">
        <point name="position" x="1" y="3" z="2"/><rgb name="intensity" value="6"/>
    </emitter>
    <emitter type="constant" id="sky"><rgb name="radiance" value="0.2"/></emitter>
</scene>"""


@pytest.fixture(scope="module")
def ladders(tmp_path_factory):
    root = tmp_path_factory.mktemp("xml-rungs")
    write(root, "tetra.ply", TETRA_PLY)
    plain = xml_scene.load_xml(write(root, "rungs.xml", scene_xml()))
    shifted = xml_scene.load_xml(write(root, "shifted.xml", scene_xml(
        f'<float name="principal_point_offset_x" value="{1 / W!r}"/>')))
    toml = dataclasses.replace(plain, source=Source())       # rendered as the harness renders a TOML scene
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(root / "cache"))
        return {name: divergence.ladder(s, SETTINGS) for name, s in
                (("xml", plain), ("toml", toml), ("shifted", shifted))}


def _mitsuba(lad) -> dict:
    return {rid: r for rid, r in lad.renders.items() if r.side == "mitsuba"}


def _agree(a, b, buffers=None) -> bool:
    return agreement(a.image, b.image, metrics.combined_stderr(a.stderr, b.stderr), buffers=buffers).passed


def test_each_derived_rung_agrees_with_the_toml_derived_rung(ladders):
    xml, toml = _mitsuba(ladders["xml"]), _mitsuba(ladders["toml"])
    assert set(xml) == set(toml) == {"truth", "no_transmission", "direct", "fitted_brdf", "phong_brdf",
                                     "mitsuba_ambient"}
    assert all(r.same_as is None for r in xml.values())          # each a render of its own
    for rid, r in xml.items():
        assert _agree(r, toml[rid], ladders["xml"].buffers), rid
    # the test tells rungs apart: the lamp's light against none
    assert not _agree(xml["mitsuba_ambient"], toml["direct"], ladders["xml"].buffers)
    assert not np.array_equal(xml["phong_brdf"].image, xml["direct"].image)
    assert ladders["xml"].rung("phong_brdf").expected == "gap" and ladders["xml"].verdict == ladders["toml"].verdict


def test_a_change_only_in_the_sensor_carries_into_every_rung(ladders):
    """principal_point_offset_x = 1 / W: film pixel x sees what pixel x + 1 of the unshifted file
    sees, in the truth and in every rung derived from it."""
    plain, shifted = _mitsuba(ladders["xml"]), _mitsuba(ladders["shifted"])
    assert set(shifted) == set(plain)
    for rid, r in shifted.items():
        a, b = plain[rid], r
        moved = dataclasses.replace(b, image=b.image[:, :-1], stderr=b.stderr[:, :-1])
        assert _agree(moved, dataclasses.replace(a, image=a.image[:, 1:], stderr=a.stderr[:, 1:])), rid
        assert not _agree(b, a), rid
    # and natively (the camera's shift): native Phong shading moves with it
    assert ladders["shifted"].scene.camera.shift == (1 / W, 0.0) and ladders["shifted"].scene.approximations == ()
    a, b = ladders["xml"].renders["native_phong"].image, ladders["shifted"].renders["native_phong"].image
    assert np.abs(b[:, :-1] - a[:, 1:]).max() < 1e-3 * a.max() < np.abs(b - a).max()


def _rung_scene(truth, scene, **kw):
    mscene, integrator = truth.load(xml_rungs.derive(truth, scene, **kw))
    return mscene, str(integrator)


def test_every_rung_keeps_the_files_filter_sensor_wrappers_and_environment(tmp_path):
    """The rungs the ladder asks for, as Mitsuba instantiates them: the file's gaussian filter and
    sensor in each; the BSDFs swapped only where the rung changes them (the two-sided wrapper kept);
    the environment the one emitter of the ambient row; the glass's stand-in where transmission is off."""
    write(tmp_path, "tetra.ply", TETRA_PLY)
    f = write(tmp_path, "g.xml", scene_xml(rfilter='<rfilter type="gaussian"><float name="stddev" value="0.3"/>'
                                                  '</rfilter>'))
    s = xml_scene.load_xml(f)
    truth = xml_truth.Truth(s)
    reference, _ = truth.load()
    drawable = divergence.opaque(s, "transmission")
    rungs = {"no_transmission": _rung_scene(truth, drawable),
             "direct": _rung_scene(truth, drawable, integrator_name="direct"),
             "phong_brdf": _rung_scene(truth, drawable, integrator_name="direct", materials="phong"),
             "mitsuba_ambient": _rung_scene(truth, dataclasses.replace(drawable, lights=()), integrator_name="direct")}
    want = mi.traverse(reference.sensors()[0])
    for rid, (mscene, integrator) in rungs.items():
        sensor = mscene.sensors()[0]
        rf = sensor.film().rfilter()
        assert "Gaussian" in str(rf) and rf.radius() == pytest.approx(4 * 0.3), rid
        got = mi.traverse(sensor)
        assert got["x_fov"] == want["x_fov"] and np.array_equal(np.asarray(got["to_world"].matrix),
                                                                np.asarray(want["to_world"].matrix)), rid
        assert ("Path" in integrator) == (rid == "no_transmission"), rid
    bsdfs = {rid: {sh.id(): type(sh.bsdf()).__name__ + str(sh.bsdf()).split("[")[0] for sh in m.shapes()}
             for rid, (m, _) in rungs.items()}
    assert "RoughPlastic" in bsdfs["direct"]["tetra"] and "Phong" in bsdfs["direct"]["gem"]   # the stand-in
    assert "Phong" in bsdfs["phong_brdf"]["tetra"] and "TwoSided" in bsdfs["phong_brdf"]["floor"]
    floor = next(sh for sh in rungs["phong_brdf"][0].shapes() if sh.id() == "floor")
    assert "Phong" in str(floor.bsdf())                            # the diffuse inside the wrapper, swapped
    assert [type(e).__name__ for e in rungs["mitsuba_ambient"][0].emitters()] != [] and \
        [str(e).split("[")[0] for e in rungs["mitsuba_ambient"][0].emitters()] == \
        [str(e).split("[")[0] for e in reference.emitters() if "Constant" in str(e)]
    assert len(rungs["direct"][0].emitters()) == len(reference.emitters()) == 2
    with pytest.raises(MitsubaSceneError, match="keeps the file's sensor"):
        xml_rungs.derive(truth, dataclasses.replace(s, camera=dataclasses.replace(s.camera, fov=10.0)))


def test_grouped_blended_principled_and_emitting_shapes(tmp_path):
    """A shapegroup's shape has its BSDF swapped inside the group (both instances draw it), a
    blendbsdf and a principled BSDF are swapped whole, an emitting shape keeps the file's BSDF, and
    removing the lights takes the area emitter off its shape, which stays."""
    from tests.validation.mitsuba.xml_scenes import small_scene
    from validation.mitsuba.reference import render_reference
    f = write(tmp_path, "grp.xml", small_scene("""
    <shape type="shapegroup" id="grp">
        <shape type="sphere" id="pip"><float name="radius" value="0.2"/>
            <bsdf type="blendbsdf"><float name="weight" value="0.3"/><bsdf type="diffuse"/>
                <bsdf type="roughconductor"/></bsdf>
        </shape>
    </shape>
    <shape type="instance"><ref id="grp"/><transform name="to_world"><translate x="-1" y="0.3"/></transform></shape>
    <shape type="instance"><ref id="grp"/><transform name="to_world"><translate x="1" y="0.3"/></transform></shape>
    <shape type="sphere" id="plum"><point name="center" x="0" y="1.4" z="0"/><float name="radius" value="0.2"/>
        <bsdf type="principled"><rgb name="base_color" value="0.8, 0.2, 0.1"/></bsdf></shape>
    <shape type="rectangle" id="panel">
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="2.5"/></transform>
        <emitter type="area"><rgb name="radiance" value="2"/></emitter></shape>"""))
    s = xml_scene.load_xml(f)
    p = render_reference(s, spp=4, cache=False, integrator="direct", materials="phong")   # the rung, rendered
    assert np.isfinite(p.mean).all() and p.mean.max() > 0
    truth = xml_truth.Truth(s)
    phong = xml_rungs.derive(truth, s, "direct", materials="phong")
    assert {e.split(" ")[0] for e in phong.changes["bsdf"]} == {"shape[id=ball]", "shape[id=floor]",
                                                               "shape[id=pip]", "shape[id=plum]"}
    mscene, _ = truth.load(phong)
    kinds = {sh.id(): type(sh.bsdf()).__name__ for sh in mscene.shapes()}
    assert kinds["plum"] == kinds["ball"] == "PhongBSDF" and kinds["panel"] != "PhongBSDF"
    dark = xml_rungs.derive(truth, dataclasses.replace(s, lights=()), "direct")
    assert sorted(e.split(" ")[0] for e in dark.changes["emitters removed"]) == ["emitter[1]", "emitter[id=lamp]"]
    mscene, _ = truth.load(dark)
    assert mscene.emitters() == [] and "panel" in {sh.id() for sh in mscene.shapes()}
