"""An ``orthographic`` sensor drawn natively: Mitsuba's to_world scale is the view's half extents
(its sensor sees [-1, 1] x [-H/W, H/W] of camera space), a point lands where the formula says,
and the native render of a diffuse sphere over a diffuse floor agrees with Mitsuba's own
orthographic render of the file by the agreement test (32 x 24, 64 spp)."""
import json

import numpy as np
import pytest

from phong import camera
from tests.validation.mitsuba.xml_scenes import small_scene, write
from validation.commands import main as phong_validate
from validation.mitsuba import xml_scene

ORTHO = """
    <sensor type="orthographic">
        <transform name="to_world"><scale x="2" y="2"/><lookat origin="0, 1, 5" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="32"/><integer name="height" value="24"/>
            <rfilter type="box"/>
        </film>
    </sensor>"""


def _scene(folder):
    text = small_scene(sensor_xml=ORTHO).replace('<bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.5"/>',
                                                 '<bsdf type="diffuse"><rgb name="reflectance" value="0.5"/>')
    return write(folder, "ortho.xml", text)


def test_the_to_world_scale_is_the_half_extents(tmp_path):
    scene = xml_scene.load_xml(_scene(tmp_path))
    c = scene.camera
    assert c.projection == "orthographic"
    assert c.half_height == pytest.approx(2 / (32 / 24))          # |y axis| / aspect: 1.5 m
    v = camera.view(c)
    assert v.ortho and v.tan_x == pytest.approx(2.0) and v.tan_y == pytest.approx(1.5)
    # a point 1 m right of and 0.75 m above the eye, anywhere along the view, lands at
    # X = W/2 (1 + 1 / 2) = 24, Y = H/2 (1 - 0.75 / 1.5) = 6, whatever its depth
    for z in (1.0, 7.0):
        p = v.eye + 1.0 * v.right + 0.75 * v.up + z * v.forward
        xy, depth = camera.project_points(v, p[None])
        assert xy[0] == pytest.approx([24.0, 6.0]) and depth[0] == pytest.approx(z)
    assert np.allclose(camera.ray_direction(v, np.array([3.5, 20.0]), np.array([1.0, 9.0])), v.forward)


def test_export_writes_the_orthographic_sensor_back(tmp_path):
    """The truth as Mitsuba XML (export) keeps the sensor orthographic: read again, the same extents."""
    out = tmp_path / "exported" / "ortho.xml"
    out.parent.mkdir()
    assert phong_validate(["export", str(_scene(tmp_path)), "-D", "spp=16", "-o", str(out)]) == 0
    c = xml_scene.load_xml(out).camera
    assert c.projection == "orthographic" and c.half_height == pytest.approx(1.5)


def test_a_native_orthographic_render_agrees_with_mitsubas(tmp_path):
    out = tmp_path / "out"
    status = phong_validate(["run", str(_scene(tmp_path)), "-D", "spp=64", "-o", str(out), "--timing-runs", "1",
                             "--supersample", "2", "--no-cache"])
    (s,) = json.loads((out / "metrics.json").read_text())["scenes"]
    assert status == 0 and s["verdict"] == "pass"
    a = s["agreement"]["agreement"]
    assert a["passed"] is True and a["fraction_passed"] >= 0.9975 and a["pixels_tested"] > 100
    # the ladder's Mitsuba rungs are the translation, orthographic too: step 3 (the diffuse scene as
    # the phong plugin with ks = 0) is the file's own render but for float rounding
    step3 = next(r for r in s["ladder"] if r["id"] == "phong_brdf")
    assert step3["vs_truth"]["rel_mse"] < 1e-5
    assert s["stability"]["passed"] is True               # the float64 oracle draws orthographic rays too
    assert not any(x["plugin"] == "orthographic" for x in s["approximations"])
