"""``phong-validate run`` and ``phong render`` on Mitsuba 3 XML: the scene's source and every
approximation in metrics.json (and on its page), beside a TOML scene's (format toml, none); -D reaches
the XML; ``phong render`` reads XML through the registered loader (phong.inputs, entry points); the
tutorial teapot's native Phong agrees with its truth (the file itself) by the agreement test."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.builders import TEST_SCENES
from tests.validation.mitsuba.xml_scenes import ASSETS, NO_ASSETS, small_scene, write
from validation.commands import main as phong_validate
from validation.report import document as report

REPO = Path(__file__).resolve().parents[3]
SMALL = ["--spp", "16", "--supersample", "1", "--timing-runs", "1"]


@pytest.fixture(scope="module")
def xml_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("xml-run")
    f = write(root, "small.xml", small_scene())
    exported = root / "tiny-glossy-xml.xml"
    assert phong_validate(["export", str(TEST_SCENES / "tiny-glossy.toml"), "-o", str(exported), "--spp", "16"]) == 0
    out = root / "out"
    status = phong_validate(["run", str(f), str(TEST_SCENES / "tiny-glossy.toml"), str(exported), "-D", "r=0.4",
                             "-o", str(out), *SMALL])
    return status, out, f


def test_metrics_json_names_the_source_and_every_approximation(xml_run):
    jsonschema = pytest.importorskip("jsonschema")
    status, out, f = xml_run
    assert status in (0, 1)
    doc = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(doc, report.schema(), cls=jsonschema.Draft202012Validator)
    xml = next(s for s in doc["scenes"] if s["name"] == "small")
    toml = next(s for s in doc["scenes"] if s["name"] == "tiny-glossy")
    assert xml["source"] == {"format": "mitsuba-xml", "file": str(f), "defines": {"r": "0.4"}}
    assert toml["source"] == {"format": "toml", "file": str(TEST_SCENES / "tiny-glossy.toml"), "defines": {}}
    assert toml["approximations"] == []
    plugins = [a["plugin"] for a in xml["approximations"]]
    assert plugins == ["sphere", "plastic"]
    assert all(a["object"] and a["native"] and a["reason"] for a in xml["approximations"])
    assert xml["reference"]["integrator"] == "direct" and (xml["width"], xml["height"]) == (24, 16)
    balls = {o["object"].split(" ")[0]: o for o in xml["objects"]}
    assert set(balls) == {"shape[id=ball]", "shape[id=floor]"} and "objects" not in toml
    ball, floor = balls["shape[id=ball]"], balls["shape[id=floor]"]
    assert ball["material"] == "red" and ball["pixels"] > 0
    assert [a["plugin"] for a in ball["approximations"]] == ["sphere"]
    assert [a["plugin"] for a in floor["approximations"]] == ["plastic"]
    assert {ball["vs_truth"]["verdict"], floor["vs_truth"]["verdict"]} <= {"pass", "fail"}
    page = (out / xml["page"]).read_text()
    assert 'id="objects"' in page
    assert 'id="approximations"' in page and "roughplastic alpha 0.01" in page and "r=0.4" in page
    assert 'id="approximations"' not in (out / toml["page"]).read_text()


def test_run_of_the_exported_xml_gives_the_toml_runs_verdicts_and_values(xml_run):
    """Round trip: tiny-glossy.toml exported (phong-validate export) and run beside itself: the same
    verdict, every rung's vs_truth within noise (the truths are the same samples)."""
    _, out, _ = xml_run
    doc = json.loads((out / "metrics.json").read_text())
    st = next(s for s in doc["scenes"] if s["name"] == "tiny-glossy")
    sx = next(s for s in doc["scenes"] if s["name"] == "tiny-glossy-xml")
    assert sx["source"]["format"] == "mitsuba-xml" and st["verdict"] == sx["verdict"]
    # its clip planes are named only where they cut the scene (tests/validation/mitsuba/test_xml_film.py);
    # the exported ones, the harness's own near plane and one far beyond, cut nothing
    assert [a["plugin"] for a in sx["approximations"]] == []
    rungs = {r["id"]: r for r in sx["ladder"]}
    assert {r["id"] for r in st["ladder"]} == set(rungs)
    for r in st["ladder"]:
        if r["vs_truth"]:
            a, b = r["vs_truth"]["rel_mse"], rungs[r["id"]]["vs_truth"]["rel_mse"]
            assert b == pytest.approx(a, rel=0.05, abs=1e-5), r["id"]


def test_phong_render_reads_xml_through_a_registered_loader(tmp_path):
    """The entry point as an installed package declares it (pyproject.toml), here from a dist-info of
    the test's own, so that the test does not depend on the environment's install being current."""
    info = tmp_path / "site" / "phong_xml_probe-0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: phong-xml-probe\nVersion: 0\n")
    (info / "entry_points.txt").write_text("[phong.scene_loaders]\nxml = validation.mitsuba.xml_scene:load_xml\n")
    f = write(tmp_path, "small.xml", small_scene())
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(tmp_path / "site")]))
    out = tmp_path / "small.exr"
    r = subprocess.run([sys.executable, "-m", "phong.cli", "render", str(f), "-D", "r=0.3", "-o", str(out)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "small: 24x16 phong/physical" in r.stdout and out.stat().st_size > 0
    bad = subprocess.run([sys.executable, "-m", "phong.cli", "render", str(f), "-D", "r=nan", "-o",
                          str(tmp_path / "bad.exr")], capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "radius" in bad.stderr
    assert not (tmp_path / "bad.exr").exists()


def test_the_tutorial_teapot_agrees_with_its_truth(tmp_path):
    """simple.xml: diffuse, two point lights, the direct integrator: native Phong shading agrees with
    the file's own render by the harness's agreement test (32 x 32, 64 spp)."""
    if not ASSETS.is_dir():
        pytest.skip(NO_ASSETS)
    out = tmp_path / "out"
    status = phong_validate(["run", str(ASSETS / "simple-teapot" / "simple.xml"), "-D", "res=32", "-D", "spp=64",
                             "-o", str(out), "--timing-runs", "1", "--supersample", "1"])
    doc = json.loads((out / "metrics.json").read_text())
    (s,) = doc["scenes"]
    assert status == 0 and s["verdict"] == "pass"
    assert s["agreement"]["verdict"] == "pass" and s["agreement"]["agreement"]["passed"] is True
    assert s["approximations"] == [] and s["reference"]["integrator"] == "direct" and s["spp"] == 64
    # the translation is the file: Mitsuba renders both with the same samples, so step 3 (the diffuse
    # teapot as the phong plugin with ks = 0) is the truth but for float rounding
    step3 = next(r for r in s["ladder"] if r["id"] == "phong_brdf")
    assert step3["vs_truth"]["rel_mse"] < 1e-9


@pytest.mark.slow
def test_the_render_test_scene_gives_each_spheres_native_verdict(tmp_path):
    """bsdf_spheres/test_pointlight_path.xml, 48 x 48 at 64 spp: the report gives the native verdict
    of each of the twelve objects (about 16 pixels of its own each) with its approximations."""
    if not ASSETS.is_dir():
        pytest.skip(NO_ASSETS)
    f = ASSETS / "bsdf-spheres-pointlight" / "tests" / "scenes" / "bsdf_spheres" / "test_pointlight_path.xml"
    out = tmp_path / "out"
    phong_validate(["run", str(f), "-o", str(out), "--spp", "64", "--timing-runs", "1", "--supersample", "1"])
    (s,) = json.loads((out / "metrics.json").read_text())["scenes"]
    objects = s["objects"]
    assert len(objects) == 12 and all(o["pixels"] > 0 and o["vs_truth"]["pixels_tested"] > 0 for o in objects)
    assert [o["bsdf"] for o in objects] == ["diffuse", "diffuse", "dielectric", "roughplastic", "roughdielectric",
                                           "roughdielectric", "roughplastic", "roughplastic", "roughconductor",
                                           "roughconductor", "diffuse", "diffuse"]
    assert [[a["plugin"] for a in o["approximations"]] for o in objects] == [
        [], ["bitmap"], [], ["plastic"], [], [], [], [], ["conductor"], [], ["mask"], ["mask"]]
    # the rough conductor, approximated by nothing, is what native shading reproduces within noise
    assert objects[9]["vs_phong_brdf"]["verdict"] == "pass"
