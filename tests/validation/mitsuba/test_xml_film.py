"""A Mitsuba XML scene's film filter and principal point, drawn natively (phong/film.py, the
camera's shift): native Phong shading of a lit diffuse wall (one convex object, no shadows: the
agreement test must pass) agrees with the file's own render for a gaussian filter, a wide tent
and a shifted principal point, where the centred box-filtered native image does not. The clip
planes, which the native camera does not have, are named only where they cut the scene."""
import dataclasses

import pytest

from phong.render import Renderer
from phong.scene import PixelFilter
from tests.validation.mitsuba.xml_scenes import sensor, write
from validation.measure.agreement import agreement
from validation.mitsuba import xml_scene
from validation.mitsuba.reference import render_reference

SPP, K = 256, 8


def wall(rfilter: str, extra: str = "") -> str:
    sx = sensor(width=32, height=24, spp=SPP).replace('<rfilter type="box"/>', rfilter) \
        .replace('<float name="fov"', extra + '<float name="fov"')
    return f"""<scene version="3.0.0">
    <integrator type="direct"/>{sx}
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale value="1.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.4, 0.3"/></bsdf>
    </shape>
    <emitter type="point"><point name="position" x="0.5" y="1" z="2"/><rgb name="intensity" value="4"/></emitter>
</scene>"""


CASES = {
    "gaussian": (wall("<rfilter type=\"gaussian\"/>"), PixelFilter("gaussian", stddev=0.5), (0.0, 0.0)),
    "tent": (wall('<rfilter type="tent"><float name="radius" value="2"/></rfilter>'), PixelFilter("tent", radius=2.0),
             (0.0, 0.0)),
    "shift": (wall('<rfilter type="box"/>', '<float name="principal_point_offset_x" value="0.1"/>'
                                            '<float name="principal_point_offset_y" value="-0.05"/>'),
              PixelFilter("box"), (0.1, -0.05)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_native_film_and_camera_are_the_files(tmp_path, case):
    text, want_filter, want_shift = CASES[case]
    s = xml_scene.load_xml(write(tmp_path, f"{case}.xml", text))
    assert s.camera.filter == want_filter and s.camera.shift == pytest.approx(want_shift)
    assert s.approximations == ()                         # drawn natively: nothing to name
    truth = render_reference(s, spp=SPP, cache=False, truth=True)
    frame = Renderer(s).render("phong", "physical", K, buffers=True)
    a = agreement(frame.image, truth.mean, truth.stderr, buffers=frame.buffers)
    assert a.passed and a.pixels_tested > 500, a
    plain = dataclasses.replace(s, camera=dataclasses.replace(s.camera, filter=PixelFilter(), shift=(0.0, 0.0)))
    other = Renderer(plain).render("phong", "physical", K).image
    assert not agreement(other, truth.mean, truth.stderr, buffers=frame.buffers).passed


def test_the_other_filters_are_named_and_the_default_is_gaussian(tmp_path):
    s = xml_scene.load_xml(write(tmp_path, "m.xml", wall('<rfilter type="mitchell"/>')))
    assert s.camera.filter == PixelFilter("box")
    assert [(a.plugin, a.native) for a in s.approximations] == [("mitchell", "a box filter (k x k supersampling)")]
    s = xml_scene.load_xml(write(tmp_path, "d.xml", wall("")))
    assert s.camera.filter == PixelFilter("gaussian", stddev=0.5) and s.approximations == ()


@pytest.mark.parametrize("clip, named", [
    ('<float name="near_clip" value="0.5"/><float name="far_clip" value="100"/>', []),
    ('<float name="near_clip" value="5"/>', ["near_clip ignored"]),         # the wall lies 4.8 to 5.4 m ahead
    ('<float name="far_clip" value="5.2"/>', ["far_clip ignored"]),         # its corners lie beyond
])
def test_the_clip_planes_are_named_where_they_cut_the_scene(tmp_path, clip, named):
    s = xml_scene.load_xml(write(tmp_path, "c.xml", wall('<rfilter type="box"/>', clip)))
    assert [a.native for a in s.approximations] == named
