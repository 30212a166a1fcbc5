"""validation/stability.py: firefly, NaN and Inf detection on constructed references, the check
result's shape, the run hook, and the HTML partial."""
import json
import types
from pathlib import Path

import jinja2
import numpy as np
import pytest

import phong
from validation import consistency, stability

TEMPLATES = Path(stability.__file__).parent / "templates"


def smooth(H=32, W=40, rel=0.01, seed=0):
    """A smooth reference with Gaussian noise of standard error rel x mean."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:H, 0:W]
    m = 1 + 0.5 * np.sin(x / 5.0) * np.cos(y / 7.0)
    m = np.repeat(m[..., None], 3, -1) * [1.0, 0.8, 0.6]
    s = rel * m
    return (m + rng.normal(size=m.shape) * s).astype(np.float32), s.astype(np.float32)


def test_a_firefly_is_found_and_a_sharp_highlight_is_not():
    m, s = smooth()
    m[10, 12] += 5.0            # one sample of 64 carried it: its error bar is as large as it
    s[10, 12] = 0.8 * m[10, 12]
    m[20, 30] += 5.0            # a highlight every sample saw: far above its neighbours, but certain
    s[20, 30] = 0.02 * m[20, 30]
    ff = stability.fireflies(m, s)
    assert ff.sum() == 1 and ff[10, 12]
    rep = stability.firefly_report(m, s)
    assert rep["fireflies"] == 1 and rep["pixels"] == [[12, 10]] and rep["worst_excess"] > 100
    checks = {c.name: c for c in stability.reference_checks((m, s))}
    assert checks["reference finite"].passed and checks["reference non-negative"].passed
    assert not checks["reference fireflies"].passed and "(x, y) = (12, 10)" in checks["reference fireflies"].note


def test_adjacent_fireflies_are_both_found():
    m, s = smooth()
    for y, x in ((5, 5), (5, 6)):
        m[y, x] += 3.0
        s[y, x] = 0.9 * m[y, x]
    assert set(map(tuple, np.argwhere(stability.fireflies(m, s)))) == {(5, 5), (5, 6)}


@pytest.mark.parametrize("rel", [0.01, 0.1, 0.3])
@pytest.mark.parametrize("seed", range(3))
def test_no_firefly_in_plain_noise(rel, seed):
    """Gaussian noise, however low the signal-to-noise ratio, never lies 10 neighbourhood
    standard errors above the median."""
    m, s = smooth(rel=rel, seed=seed)
    assert stability.fireflies(m, s).sum() == 0


def test_on_a_black_background():
    """Neighbours with no spread (stderr 0): a bright lone pixel carried by one sample is a
    firefly; one too faint to move any metric (< 10% of the image's bright level) is not."""
    m = np.zeros((16, 16, 3), np.float32)
    s = np.zeros_like(m)
    m[2:6, 2:6] = 2.0               # a lit object, certain
    m[10, 10], s[10, 10] = 3.0, 3.0
    m[13, 3], s[13, 3] = 0.05, 0.05
    ff = stability.fireflies(m, s)
    assert ff[10, 10] and not ff[13, 3] and ff.sum() == 1


def test_nan_and_inf_are_counted_apart_and_never_trusted():
    m, s = smooth()
    m[3, 3] = np.nan
    m[4, 7] = np.inf
    s[8, 8] = np.nan
    m[9, 9] = -0.5
    rep = stability.firefly_report(m, s)
    assert rep["nonfinite"] == 3 and rep["fireflies"] == 0 and rep["negative"] == 1
    trusted = stability.trusted_pixels(m, s)
    assert not trusted[3, 3] and not trusted[4, 7] and not trusted[8, 8] and not trusted[9, 9]
    assert trusted.sum() == trusted.size - 4
    checks = {c.name: c for c in stability.reference_checks((m, s))}
    assert not checks["reference finite"].passed and checks["reference finite"].worst == 3
    assert not checks["reference non-negative"].passed and checks["reference non-negative"].worst == -0.5


def test_trusted_pixels_keep_a_firefly_out_of_the_agreement_test():
    """A native image that equals the smooth truth passes once the firefly is masked out; the
    mask's count is what a report states."""
    m, s = smooth()
    native = np.array(m, dtype=np.float32)
    m2 = m.copy()
    m2[10, 12] += 5.0
    s2 = s.copy()
    s2[10, 12] = 0.8 * m2[10, 12]
    trusted = stability.trusted_pixels(m2, s2)
    a = consistency.agreement(native, m2, s2, mask=trusted)
    assert a.passed and a.excluded["mask"] == 1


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
    from validation.reference import ReferenceError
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
    monkeypatch.setitem(stability.CASES, scene.name, lambda s: 1 / 0)
    result = stability.check(scene, float64=False)
    assert not result["passed"]
    assert any("ZeroDivisionError" in c.get("note", "") for c in result["checks"])


def test_run_hook_takes_a_ladder(scenes):
    scene = scenes.make(lights=[scenes.POINT], material=scenes.GLOSSY, size=16)
    img = phong.render(scene)
    m, s = smooth(16, 16)
    R = types.SimpleNamespace
    ladder = R(renders={
        "truth": R(side="mitsuba", image=m, stderr=s, same_as=None),
        "direct": R(side="mitsuba", image=m, stderr=s, same_as="truth"),
        "native_phong": R(side="native", image=img, stderr=None, same_as=None)})
    out = stability.scene_result_hook(scene, ladder, {})
    st = out["stability"]
    assert st["verdict"] == "pass" and st["scene"] == scene.name
    names = [c["name"] for c in st["checks"]]
    assert "truth fireflies" in names and not any(n.startswith("direct ") for n in names)
    assert "frames given finite" in names


def _env():
    """The report's own environment (its filters, StrictUndefined), else a plain one."""
    try:
        from validation import report
        return report._environment()
    except (ImportError, AttributeError):
        env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=True,
                                 undefined=jinja2.StrictUndefined)
        env.filters.update(fmt=str, tojson_compact=json.dumps)
        env.globals.update(gradient=str)
        return env


def test_partial_renders_the_table(scenes):
    result = {"checks": [
        stability.Check("native finite", "no NaN <here>", True, 0, 0).as_dict(),
        stability.Check("reference fireflies", "no firefly", False, 513.9, 10.0, "1 firefly pixel(s)").as_dict(),
        stability.Check("overlaps", "informational", None, 10, None).as_dict(),
        stability.Check("nan worst", "a NaN worst", False, float("nan"), 1.0).as_dict(),
    ], "passed": False, "verdict": "fail", "seconds": 1.5}
    html = _env().get_template("stability.html").render(stability=result)
    assert html.count("<tr class=") == 4
    assert 'class="badge pass small"' in html and 'class="badge fail small"' in html and ">info<" in html
    assert "514" in html and "NaN" in html and "&lt;here&gt;" in html and "1 firefly pixel(s)" in html
    assert "1 passed" in html and "2 failed" in html and "1 informational" in html
    # the scene page's context: s.stability
    html2 = _env().get_template("stability.html").render(s={"stability": result})
    assert html2.count("<tr class=") == 4


def test_refused_folder():
    rows = stability.refused_cases(Path(__file__).resolve().parents[2] / "scenes" / "hard")
    assert len(rows) >= 4 and all(r["passed"] for r in rows)
    assert all(r["checks"][0]["note"] for r in rows)


def test_run_of_a_folder_checks_its_refused_scenes(tmp_path):
    """`phong-validate run FOLDER` also checks FOLDER/refused/*.toml: each must be refused with one
    line naming the file and the key; the index lists them in its stability section."""
    import json
    import shutil
    from pathlib import Path

    from validation import cli
    folder = tmp_path / "cases"
    (folder / "refused").mkdir(parents=True)
    shutil.copy(Path(__file__).parent / "scenes" / "tiny-glossy.toml", folder / "tiny-glossy.toml")
    text = (folder / "tiny-glossy.toml").read_text()
    (folder / "refused" / "bad-fov.toml").write_text(text.replace("[camera]", "[camera]\nfov = 0", 1)
                                                     if "fov" not in text else text.replace("fov = ", "fov = -", 1))
    out = tmp_path / "out"
    assert cli.main(["run", str(folder), "-o", str(out), "--spp", "16", "--supersample", "2",
                     "--timing-runs", "1"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert [r["scene"] for r in doc["refused"]] == ["bad-fov"]
    assert doc["refused"][0]["passed"] is True and "camera.fov" in doc["refused"][0]["checks"][0]["note"]
    page = (out / "index.html").read_text()
    assert 'id="stability"' in page and "bad-fov" in page
    # a scene in refused/ that the loader accepts fails the run
    (folder / "refused" / "accepted.toml").write_text(text)
    assert cli.main(["run", str(folder), "-o", str(out), "--spp", "16", "--supersample", "2",
                     "--timing-runs", "1"]) == 1
