"""`phong-validate run` end to end (validation/commands/run.py with the ladder, the stability checks
and the report) on the tiny scenes of tests/validation/scenes/.

The shared run (conftest.run_report): tiny-glossy (one phong sphere, a point light: nothing native
approximates, so step 3 is the very same Mitsuba render and step 4 must agree within noise) and
tiny-shadow (diffuse sphere over a floor, directional light, ambient: shadow maps and ka La, reported
but not required).
"""
import json
import math

import numpy as np
import pytest

import phong
from tests.builders import TEST_SCENES as SCENES
from validation import names, store
from validation.commands import main as phong_validate
from validation.ladder import divergence
from validation.report import document as report


def _doc(out):
    return json.loads((out / "metrics.json").read_text())


def _scene(doc, name):
    return next(s for s in doc["scenes"] if s["name"] == name)


def _rung(scene, rid):
    return next(r for r in scene["ladder"] if r["id"] == rid)


# --------------------------------------------------------------------------- the shared run

def test_run_writes_the_report_and_every_image(run_report):
    status, out, err = run_report
    assert status == 0, err
    assert (out / "index.html").is_file() and (out / "metrics.json").is_file()
    doc = _doc(out)
    assert [s["name"] for s in doc["scenes"]] == ["tiny-glossy", "tiny-shadow"]
    for s in doc["scenes"]:
        folder = out / s["slug"]
        assert (out / s["page"]).is_file()
        for rid, f in s["files"]["renders"].items():
            for key in ("exr", "png", "stderr_exr", "scaled_exr", "scaled_png"):
                if key in f:
                    assert (folder / f[key]).stat().st_size > 0, (rid, key)
            img = phong.read_exr(folder / f["exr"])
            assert img.shape[:2] == (s["height"], s["width"]) and np.isfinite(img).all()
        for maps in s["files"]["maps"].values():
            for m in maps.values():
                assert (folder / m["png"]).is_file() and m["lo"] < m["hi"]
        assert (folder / s["files"]["chart"]).is_file()
    # the EXRs are the images: the truth of the file is the reference's mean
    g = _scene(doc, "tiny-glossy")
    assert {"truth", "phong_brdf", "native_phong", "native_gouraud", "native_flat", "native_classic"} <= set(
        g["files"]["renders"])
    assert not list(out.parent.glob(".latest.staging-*")), "the staging folder must be gone"


def test_metrics_json_validates_against_its_schema(run_report):
    jsonschema = pytest.importorskip("jsonschema")
    _, out, _ = run_report
    schema = report.schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    doc = _doc(out)
    jsonschema.validate(doc, schema, cls=jsonschema.Draft202012Validator)
    assert doc["schema"] == "phong-validation/metrics" and doc["schema_version"] == 1
    assert {"phong", "mitsuba", "drjit"} <= set(doc["versions"]) and doc["machine"]["cpu_count"] >= 1
    assert doc["summary"]["exit_status"] == 0 and doc["summary"]["scenes"] == 2
    broken = json.loads(json.dumps(doc))
    broken["scenes"][0]["ladder"][3]["vs_truth"]["rel_mse"] = "small"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema, cls=jsonschema.Draft202012Validator)


def test_every_ladder_step_is_measured_and_finite(run_report):
    _, out, _ = run_report
    for s in _doc(out)["scenes"]:
        steps = [r["step"] for r in s["ladder"]]
        # 1a / 1b only where a scene has transmissive or medium-filled materials (these have none)
        assert steps == ["1", "2", "2a", "3", "4", "5", "6", "7", "8"]
        assert not s["effects"]["transmission"]["on"] and not s["effects"]["subsurface"]["on"]
        for r in s["ladder"][1:]:
            for which in ("vs_base", "vs_truth"):
                m = r[which]
                for key in ("rel_mse", "rmse", "ciede2000_mean", "ciede2000_p95"):
                    assert isinstance(m[key], float) and math.isfinite(m[key]) and m[key] >= 0, (r["id"], which, key)
            assert isinstance(r["vs_truth"]["flip_mean"], float)
        # native renders are timed, Mitsuba's carry their spp and integrator
        for r in s["renders"]:
            if r["side"] == "native" and "shading" in r:
                assert r["seconds"] > 0 and r["timings"]["total"] > 0 and r["first_frame_s"] > 0
            if r["side"] == "mitsuba":
                assert r["spp"] == 64 and r["integrator"] == "direct"
        assert _rung(s, "native_classic")["scale"] > 0


def test_the_steps_that_must_be_zero_are(run_report):
    _, out, _ = run_report
    doc = _doc(out)
    g = _scene(doc, "tiny-glossy")
    # step 2: the truth is already direct light; step 3: phong materials make the same Mitsuba scene, and
    # 2a too (a phong material is its own fit): the BRDF gap is 0, both of its parts
    for rid in ("direct", "phong_brdf", "fitted_brdf"):
        r = _rung(g, rid)
        assert r["expected"] == "identical" and r["vs_base"]["rel_mse"] == 0.0 and r["vs_base"]["rmse"] == 0.0
    assert next(r for r in g["renders"] if r["id"] == "fitted_brdf")["same_as"] == "truth"
    assert g["brdf_gap"]["mapping"]["rel_mse"] == 0.0 and g["brdf_gap"]["irreducible"]["rel_mse"] == 0.0
    assert "the mapping loses relMSE 0 (step 3 against 2a), no Phong can reach 0" in g["brdf_gap"]["sentence"]
    # step 4: nothing native approximates light here: the agreement must pass, and did
    ag = g["agreement"]
    assert ag["must_pass"] and ag["verdict"] == "pass" and _rung(g, "native_phong")["expected"] == "noise"
    assert ag["agreement"]["pixels_tested"] > 300
    assert g["verdict"] == "pass"
    s = _scene(doc, "tiny-shadow")
    # diffuse materials as the phong plugin: a different Mitsuba scene, the same image within noise
    r3 = _rung(s, "phong_brdf")
    assert r3["expected"] == "noise" and r3["noise_test"]["verdict"] == "pass" and r3["vs_base"]["rel_mse"] < 1e-4
    # the diffuse materials' fits recover their mapping (ks = 0, the same kd): 2a is step 3's very render
    r2a = _rung(s, "fitted_brdf")
    assert r2a["expected"] == "identical" and r2a["vs_base"]["rel_mse"] == r3["vs_base"]["rel_mse"]
    assert "recovers" in r2a["note"]
    assert next(r for r in s["renders"] if r["id"] == "fitted_brdf")["same_as"] == "phong_brdf"
    assert s["brdf_gap"]["mapping"]["rel_mse"] == 0.0
    for fit in s["brdf_gap"]["fits"].values():
        assert fit["bsdf"] == "diffuse" and fit["fitted"]["ks"] == [0.0, 0.0, 0.0] and fit["converged"]
    # step 8: the Blinn-Phong lobe; no specular here, so the very image of step 4
    assert _rung(s, "native_blinn")["vs_base"]["rel_mse"] == 0.0 and _rung(g, "native_blinn")["vs_base"]["rel_mse"] > 0
    brdf = next(c for c in s["checks"] if c["id"] == "brdf")
    assert brdf["must_pass"] and brdf["verdict"] == "pass"
    # shadow maps and ka La: reported, not required; the shadow region is measured
    assert not s["agreement"]["must_pass"] and "shadow maps" in s["agreement"]["why"]
    assert s["verdict"] in ("pass", "diverges")
    assert s["regions"]["pixels"]["shadow"] > 0 and "shadow" in _rung(s, "native_phong")["vs_truth"]["regions"]
    assert s["ambient"]["vs_base"]["rel_mse"] > 0 and s["files"]["renders"]["mitsuba_ambient"]


def test_effects_are_listed_with_why_and_cost(run_report):
    _, out, _ = run_report
    s = _scene(_doc(out), "tiny-shadow")
    fx = s["effects"]
    assert fx["shadows"]["on"] and "2 objects" in fx["shadows"]["why"]
    assert not fx["specular"]["on"] and fx["specular"]["cost"] is None
    c = fx["shadows"]["cost"]
    assert c["with_s"] > 0 and c["without_s"] > 0 and c["build_s"] > 0 and c["runs"] >= 1
    assert c["first_frame_s"] > c["build_s"]        # a first frame builds the maps and renders with them
    assert c["rel_mse_without"] > c["rel_mse_with"]          # dropping the shadows costs accuracy
    assert fx["ambient"]["cost"]["rel_mse_without"] > fx["ambient"]["cost"]["rel_mse_with"]
    g = _scene(_doc(out), "tiny-glossy")
    assert g["effects"]["specular"]["on"] and g["effects"]["specular"]["cost"]["cost_s"] is not None
    assert not g["effects"]["shadows"]["on"] and "convex" in g["effects"]["shadows"]["why"]


def test_sweep_and_stability_are_carried(run_report):
    _, out, _ = run_report
    doc = _doc(out)
    g = _scene(doc, "tiny-glossy")
    assert g["sweep"]["sentences"] and (out / "tiny-glossy" / "sweep.json").is_file()   # kept, and shown
    assert g["sweep"]["front"] == [{"label": "gouraud k=2", "seconds": 0.002, "rel_mse": 0.0009}]
    assert g["sweep"]["points"] == 3
    assert "Sweep" in (out / g["page"]).read_text() and "gouraud, k = 2" in (out / g["page"]).read_text()
    assert "sweep" not in _scene(doc, "tiny-shadow")
    assert g["stability"]["verdict"] == "pass"
    assert "Stability" in (out / g["page"]).read_text() and ">stability<" in (out / "index.html").read_text()


# --------------------------------------------------------------------------- exit status

def _main(args, capsys):
    try:
        status = phong_validate(args)
    except SystemExit as e:          # argparse's errors
        status = e.code
    cap = capsys.readouterr()
    return status, cap.out, cap.err


def test_exit_status_1_when_an_agreement_that_must_pass_fails(tmp_path, capsys):
    """Native shadows forced off on a sphere over a floor: the native side misses the shadow that
    Mitsuba traces. Not required by default (the scene asks for the approximation); --must-pass all
    requires it, and the run fails, with the report written."""
    out = tmp_path / "out"
    scene = str(SCENES / "tiny-no-shadows.toml")
    status, stdout, err = _main(["run", scene, "-o", str(out), "--must-pass", "all", "--supersample", "2",
                                 "--timing-runs", "1"], capsys)
    assert status == 1, err
    doc = _doc(out)
    s = doc["scenes"][0]
    assert s["verdict"] == "fail" and doc["summary"]["failed"] == ["tiny-no-shadows"]
    assert doc["summary"]["exit_status"] == 1
    assert s["agreement"]["must_pass"] and s["agreement"]["verdict"] == "fail"
    assert "FAIL" in stdout and "tiny-no-shadows" in stdout      # the summary table
    # the scene's own [render] setting (gouraud, classic) is no rung: rendered, scaled and measured beside them
    assert s["default_render"] == "native_default"
    own = next(n for n in s["native"] if n["id"] == "native_default")
    assert (own["shading"], own["model"]) == ("gouraud", "classic") and own["scale"] > 0
    assert own["metrics"]["rel_mse"] > 0
    assert (out / s["slug"] / s["files"]["renders"]["native_default"]["scaled_png"]).is_file()
    auto = divergence.required_tests(phong.load_scene(scene), phong.effects.infer(phong.load_scene(scene)))
    assert auto["agreement"][0] is False and "native shadows are off" in auto["agreement"][1]


BAD = {
    "unknown key": ('[camera]\nwidth = 8\nheight = 8\nzoom = 2\n[[material]]\nname = "m"\n'
                    '[[object]]\nshape = "sphere"\nmaterial = "m"\n', "camera.zoom"),
    "missing mesh": ('[camera]\nwidth = 8\nheight = 8\n[[material]]\nname = "m"\n'
                     '[[object]]\nshape = "mesh"\nfile = "nowhere.obj"\nmaterial = "m"\n', "object[0].file"),
    "broken mesh": ('[camera]\nwidth = 8\nheight = 8\n[[material]]\nname = "m"\n'
                    '[[object]]\nshape = "mesh"\nfile = "broken.obj"\nmaterial = "m"\n', "object[0].file"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_exit_status_2_on_a_bad_scene_before_anything_renders(case, tmp_path, capsys, monkeypatch):
    text, key = BAD[case]
    (tmp_path / "broken.obj").write_text("this is not a mesh\n")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    rendered = []
    monkeypatch.setattr(divergence, "ladder", lambda *a, **k: rendered.append(a) or 1 / 0)
    out = tmp_path / "out"
    # the good scene comes first: nothing may render before every scene is checked
    status, stdout, err = _main(["run", str(SCENES / "tiny-glossy.toml"), str(bad), "-o", str(out)], capsys)
    assert status == 2 and not rendered and not out.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and key in lines[0], err


@pytest.mark.parametrize("args, text", [
    (["--spp", "1"], "--spp"),
    (["--supersample", "17"], "--supersample"),
    (["--must-pass", "some"], "--must-pass"),
])
def test_exit_status_2_on_bad_options(args, text, tmp_path, capsys):
    status, _, err = _main(["run", str(SCENES / "tiny-glossy.toml"), "-o", str(tmp_path / "o"), *args], capsys)
    assert status == 2 and text in err and len(err.strip().splitlines()) == 1


def test_exit_status_2_on_missing_paths_and_empty_folders(tmp_path, capsys):
    status, _, err = _main(["run", str(tmp_path / "nope.toml")], capsys)
    assert status == 2 and "nope.toml" in err
    (tmp_path / "empty").mkdir()
    status, _, err = _main(["run", str(tmp_path / "empty"), "-o", str(tmp_path / "o")], capsys)
    assert status == 2 and "no *.toml" in err
    (tmp_path / "file").write_text("x")
    status, _, err = _main(["run", str(SCENES / "tiny-glossy.toml"), "-o", str(tmp_path / "file")], capsys)
    assert status == 2 and "not a folder" in err


def test_duplicate_scene_names_are_refused(tmp_path, capsys):
    a = (SCENES / "tiny-glossy.toml").read_text()
    (tmp_path / "a.toml").write_text(a)
    (tmp_path / "b.toml").write_text(a)
    status, _, err = _main(["run", str(tmp_path), "-o", str(tmp_path / "o")], capsys)
    assert status == 2 and "b.toml" in err and "name" in err


def test_a_failed_run_leaves_the_report_as_it_was(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "index.html").write_text("the old report")
    calls = []
    real = divergence.ladder

    def second_fails(scene, *a, **k):
        calls.append(scene.name)
        if len(calls) == 2:
            raise RuntimeError("simulated crash in the middle of a run")
        return real(scene, *a, **k)

    monkeypatch.setattr(divergence, "ladder", second_fails)
    status, _, err = _main(["run", str(SCENES / "tiny-no-shadows.toml"), str(SCENES / "tiny-glossy.toml"),
                            "-o", str(out), "--spp", "8", "--supersample", "1", "--timing-runs", "1"], capsys)
    assert status == 2 and "simulated crash" in err
    assert sorted(p.name for p in out.iterdir()) == ["index.html"]
    assert (out / "index.html").read_text() == "the old report"
    assert not list(tmp_path.glob(".out.staging-*"))


def test_report_helpers():
    assert names.slug("sphere point/../x") == "sphere-point-..-x"
    assert names.slug("") == "scene"
    assert store.finite({"a": float("nan"), "b": [np.float32(1.5), np.int64(2), float("inf")], "c": True}) == {
        "a": None, "b": [1.5, 2, None], "c": True}
