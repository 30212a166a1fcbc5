"""validation/stability/checks.py: the check result's shape, the stability of a ladder's renders,
a planted failure that fails its scene and the run, refused scenes, and the HTML partial."""
import json
import shutil
import types

import numpy as np

import phong
from tests.builders import HARD, TEST_SCENES
from tests.validation.measure.conftest import smooth_reference as smooth
from validation.commands import main as phong_validate
from validation.errors import ReferenceError
from validation.report import pages
from validation.stability import catalogue, oracle
from validation.stability import checks as stability
from validation.stability.result import Finding

SCENES = TEST_SCENES


def test_check_result_is_json_and_fails_on_a_reference_error(scenes):
    scene = scenes.make(lights=[scenes.POINT], material=scenes.GLOSSY, size=16)
    frames = {"phong": phong.render(scene, buffers=True), "image": phong.render(scene, shading="flat")}
    m, s = smooth(16, 16)
    result = stability.check(scene, frames, {"truth": (m, s)}, float64=False, case=False)
    assert result["passed"] and result["verdict"] == "pass"
    json.dumps(result)
    for c in result["checks"]:
        assert set(c) >= {"name", "what", "passed", "worst", "limit"}
        assert c["passed"] in (True, False, None)
    bad = stability.check(scene, frames, reference_error=ReferenceError("x: Mitsuba returned 1 pixel(s) with NaN"),
                          float64=False, case=False)
    assert not bad["passed"] and bad["verdict"] == "fail"
    assert any(c["name"] == "reference renders" and c["passed"] is False for c in bad["checks"])


def test_native_nan_in_a_buffer_is_seen_although_the_image_is_clean(scenes):
    """The renderer maps a non-finite pixel to 0; the check looks at the term buffers too."""
    scene = scenes.make(lights=[scenes.POINT], material=scenes.GLOSSY, size=16)
    f = phong.render(scene, buffers=True)
    f.buffers["specular"][3, 4, 1] = np.nan
    rows = {c.name: c for c in stability.native_checks({"phong": f})}
    assert not rows["native finite"].passed and rows["native finite"].worst == 1
    assert "phong:specular" in rows["native finite"].note


def test_a_crashing_check_is_a_failed_row(scenes, monkeypatch):
    scene = scenes.make(lights=[scenes.POINT], material=scenes.GLOSSY, size=16)
    monkeypatch.setitem(catalogue.CASES, scene.name, lambda s: 1 / 0)
    result = stability.check(scene, float64=False)
    assert not result["passed"]
    assert any("ZeroDivisionError" in c.get("note", "") for c in result["checks"])


def test_stability_of_a_ladder(scenes):
    scene = scenes.make(lights=[scenes.POINT], material=scenes.GLOSSY, size=16)
    img = phong.render(scene)
    m, s = smooth(16, 16)
    R = types.SimpleNamespace
    ladder = R(renders={
        "truth": R(side="mitsuba", image=m, stderr=s, same_as=None),
        "direct": R(side="mitsuba", image=m, stderr=s, same_as="truth"),
        "native_phong": R(side="native", image=img, stderr=None, same_as=None)})
    st = stability.scene_stability(scene, ladder)
    assert st["verdict"] == "pass" and st["scene"] == scene.name
    names = [c["name"] for c in st["checks"]]
    assert "truth fireflies" in names and not any(n.startswith("direct ") for n in names)
    assert "frames given finite" in names


def test_partial_renders_the_table(scenes):
    result = {"checks": [
        Finding("native finite", "no NaN <here>", True, 0, 0).as_dict(),
        Finding("reference fireflies", "no firefly", False, 513.9, 10.0, "1 firefly pixel(s)").as_dict(),
        Finding("overlaps", "informational", None, 10, None).as_dict(),
        Finding("nan worst", "a NaN worst", False, float("nan"), 1.0).as_dict(),
    ], "passed": False, "verdict": "fail", "seconds": 1.5}
    html = pages.environment().get_template("stability.html").render(stability=result)
    assert html.count("<tr class=") == 4
    assert 'class="badge pass small"' in html and 'class="badge fail small"' in html and ">info<" in html
    assert "514" in html and "NaN" in html and "&lt;here&gt;" in html and "1 firefly pixel(s)" in html
    assert "1 passed" in html and "2 failed" in html and "1 informational" in html
    # the scene page's context: s.stability
    html2 = pages.environment().get_template("stability.html").render(s={"stability": result})
    assert html2.count("<tr class=") == 4


def test_refused_folder():
    rows = stability.refused_cases(HARD)
    assert len(rows) >= 4 and all(r["passed"] for r in rows)
    assert all(r["checks"][0]["note"] for r in rows)


def test_run_of_a_folder_checks_its_refused_scenes(tmp_path):
    """`phong-validate run FOLDER` also checks FOLDER/refused/*.toml: each must be refused with one
    line naming the file and the key; the index lists them in its stability section."""
    folder = tmp_path / "cases"
    (folder / "refused").mkdir(parents=True)
    shutil.copy(SCENES / "tiny-glossy.toml", folder / "tiny-glossy.toml")
    text = (folder / "tiny-glossy.toml").read_text()
    (folder / "refused" / "bad-fov.toml").write_text(text.replace("[camera]", "[camera]\nfov = 0", 1)
                                                     if "fov" not in text else text.replace("fov = ", "fov = -", 1))
    out = tmp_path / "out"
    assert phong_validate(["run", str(folder), "-o", str(out), "--spp", "16", "--supersample", "2",
                     "--timing-runs", "1"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert [r["scene"] for r in doc["refused"]] == ["bad-fov"]
    assert doc["refused"][0]["passed"] is True and "camera.fov" in doc["refused"][0]["checks"][0]["note"]
    page = (out / "index.html").read_text()
    assert 'id="stability"' in page and "bad-fov" in page
    # a scene in refused/ that the loader accepts fails the run
    (folder / "refused" / "accepted.toml").write_text(text)
    assert phong_validate(["run", str(folder), "-o", str(out), "--spp", "16", "--supersample", "2",
                     "--timing-runs", "1"]) == 1


def test_a_scene_off_its_float64_oracle_fails_and_the_run_exits_1(tmp_path, monkeypatch):
    """A planted failure: the float64 oracle says every pixel is 1 % brighter. The scene's stability
    table fails, the scene fails with it (whatever its ladder says) and `run` exits 1."""
    shade = oracle.shade
    monkeypatch.setattr(oracle, "shade", lambda *a, **kw: shade(*a, **kw) * 1.01)
    out = tmp_path / "out"
    status = phong_validate(["run", str(SCENES / "tiny-glossy.toml"), "-o", str(out), "--spp", "16",
                             "--supersample", "2", "--timing-runs", "1"])
    assert status == 1
    doc = json.loads((out / "metrics.json").read_text())
    (entry,) = doc["scenes"]
    assert entry["stability"]["verdict"] == "fail" and entry["verdict"] == "fail"
    failed = [c["name"] for c in entry["stability"]["checks"] if c["passed"] is False]
    assert failed and all(name.startswith("float64 ") for name in failed)
    assert doc["summary"]["failed"] == ["tiny-glossy"] and doc["summary"]["exit_status"] == 1
    monkeypatch.setattr(oracle, "shade", shade)
    assert phong_validate(["run", str(SCENES / "tiny-glossy.toml"), "-o", str(out), "--spp", "16",
                           "--supersample", "2", "--timing-runs", "1"]) == 0


def test_a_non_finite_term_fails_its_scene(scenes):
    """A NaN in a native term buffer fails the stability table (the renderer's image hides it)."""
    scene = scenes.make(lights=[scenes.POINT], material=scenes.GLOSSY, size=16)
    f = phong.render(scene, buffers=True)
    f.buffers["diffuse"][2, 2, 0] = np.inf
    result = stability.check(scene, {"phong": f}, float64=False, case=False)
    assert result["verdict"] == "fail"


def test_a_row_writes_nan_and_inf_as_null_and_numbers_as_floats():
    """JSON has no NaN: a worst value or limit that is not finite is null, never the string "NaN"."""
    row = Finding("nan worst", "a NaN worst", False, float("nan"), float("-inf")).as_dict()
    assert row["worst"] is None and row["limit"] is None
    row = Finding("ints", "integer worst and limit", True, np.int64(3), 0).as_dict()
    assert row["worst"] == 3.0 and isinstance(row["worst"], float) and isinstance(row["limit"], float)
    assert json.loads(json.dumps(row, allow_nan=False)) == row
