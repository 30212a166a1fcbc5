"""`phong-validate study` on a Mitsuba 3 XML scene: a study varies the file's <default> parameters
(the -D keys), each variant loaded by Mitsuba's parser with its value, kept and resumed as a TOML
study's; a key that is no <default>, a key given twice, a bad value and -D on a TOML scene exit 2
with one line, nothing written."""
import json

import numpy as np
import pytest

from tests.builders import TEST_SCENES
from tests.validation.history.conftest import phong_validate
from tests.validation.mitsuba.xml_scenes import sensor, small_scene, write
from validation.research import variation

FAST = ["--spp", "scene", "--supersample", "2", "--timing-runs", "1"]


def _tiny(folder):
    return write(folder, "tiny.xml", small_scene(sensor_xml=sensor(width=16, height=12)))


@pytest.fixture(scope="module")
def xml_study(tmp_path_factory):
    root = tmp_path_factory.mktemp("xml-study")
    f, out = _tiny(root), root / "study"
    status, stdout, err = phong_validate(["study", str(f), "--vary", "r=0.3,0.6", "-D", "spp=8", "-o", str(out),
                                          *FAST])
    return f, out, status, stdout, err


def test_a_study_of_an_xml_scene_varies_its_defaults(xml_study):
    f, out, status, stdout, err = xml_study
    assert status == 0, err
    doc = json.loads((out / "study.json").read_text())
    assert doc["vary"] == [{"key": "r", "values": [0.3, 0.6], "spacing": "list"}]
    assert [v["values"] for v in doc["variants"]] == [{"r": 0.3}, {"r": 0.6}]
    assert doc["command"][3:7] == ["--vary", "r=0.3,0.6", "-D", "spp=8"]
    assert len(list((out / "variants").glob("*.json"))) == 2
    # the same command again: both variants kept, none rendered
    status, stdout, _ = phong_validate(["study", str(f), "--vary", "r=0.3,0.6", "-D", "spp=8", "-o", str(out), *FAST])
    assert status == 0 and "2 finished before (kept), 0 to render" in stdout


def test_each_xml_variant_is_the_file_loaded_with_its_value(tmp_path):
    f = _tiny(tmp_path)
    vs = variation.variants(f, [variation.parse_vary("r=0.25,0.5")], {"spp": "8"})
    for v, r in zip(vs, (0.25, 0.5), strict=True):
        assert dict(v.scene.source.defines) == {"r": str(r), "spp": "8"}
        assert v.scene.reference.spp == 8                   # -D spp=8 over the file's 16
        ball = v.scene.objects[0].arrays.positions - np.array([0.0, 0.5, 0.0])
        assert np.linalg.norm(ball, axis=1).max() == pytest.approx(r, rel=1e-3)   # the sphere of radius r
    assert vs[0].document != vs[1].document                 # kept under different keys


@pytest.mark.parametrize("args, message", [
    (["--vary", "zz=1,2"], "--vary zz: {f} is a Mitsuba XML scene; a study varies its <default> parameters "
                           "(the -D keys), and 'zz' is not one of them (it has: spp, r)"),
    (["--vary", "r=0.3", "-D", "r=0.2"], "--vary r: also given as -D r=...; give it once"),
    (["--vary", "r=0.5,abc"], "{f}: Mitsuba cannot parse it: "),
    (["--vary", "r=0.5", "-D", "nope=1"], "{f}: Mitsuba cannot parse it: "),
])
def test_a_bad_xml_study_exits_2_with_one_line_and_writes_nothing(args, message, tmp_path):
    f, out = _tiny(tmp_path), tmp_path / "out"
    status, _, err = phong_validate(["study", str(f), *args, "-o", str(out)])
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message.format(f=f) in lines[0], err
    assert not out.exists()


def test_a_toml_study_refuses_defines(tmp_path):
    out = tmp_path / "out"
    status, _, err = phong_validate(["study", str(TEST_SCENES / "tiny-glossy.toml"), "--vary",
                                     "material[0].exponent=10,20", "-D", "r=1", "-o", str(out)])
    assert status == 2 and "a TOML scene takes no defines (got r)" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
