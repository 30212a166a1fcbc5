"""`phong-validate study` end to end: a 2 x 2 grid on a tiny scene, interrupted for real (SIGINT to
the process after its first variant) and resumed; its plots are real PDF / SVG, its tables CSV
and LaTeX; bad keys and values exit 2 before anything renders."""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from PIL import Image

from tests.builders import POINT, ROOT, glossy, one_sphere, scene_file, sphere
from validation.commands import main as phong_validate

SCENE = one_sphere(glossy([0.5, 0.1, 0.1], 0.3, 30), POINT, size=24, obj=sphere(radius=1, subdivisions=2),
                   name="tiny-study", reference={"spp": 256})

GRID = ["--vary", "object[0].subdivisions=1:3:2", "--vary", "material[0].exponent=10,40"]
FAST = ["--spp", "16", "--supersample", "2"]


def _args(scene, out, *extra):
    return ["study", str(scene), *GRID, "-o", str(out), *FAST, *extra]


def _variant_files(out):
    folder = out / "variants"
    return sorted(p for p in folder.glob("*.json") if not p.name.startswith(".")) if folder.is_dir() else []


# `phong-validate study ARGS...` whose second variant, once the first is kept, first touches the
# file argv[1] and then waits for the test's Ctrl-C: the interruption comes after exactly one variant
PAUSED_AFTER_THE_FIRST_VARIANT = """
import sys, time
from pathlib import Path
from validation.commands import main
from validation.research import study
first_kept, real, calls = Path(sys.argv[1]), study.run_variant, []
def run_variant(*args, **kwargs):
    calls.append(1)
    if len(calls) == 2:
        first_kept.touch()
        time.sleep(600)                   # the SIGINT arrives here
    return real(*args, **kwargs)
study.run_variant = run_variant
sys.exit(main(sys.argv[2:]))
"""


def test_a_study_interrupted_after_its_first_variant_resumes_with_the_others(tmp_path, capsys):
    scene = scene_file(tmp_path / "tiny-study.toml", SCENE)
    out, first_kept = tmp_path / "study", tmp_path / "first-kept"
    # a real interruption: Ctrl-C (SIGINT) to the command's process once its first variant is kept
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", PAUSED_AFTER_THE_FIRST_VARIANT, first_kept, *_args(scene, out)],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not first_kept.exists():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "the study kept no variant in 300 s"
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted; the finished variants are kept in" in err and "run the same command again" in err
    kept = _variant_files(out)
    assert len(kept) == 1, "the study was interrupted after its first variant"
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in kept}
    assert not (out / "study.json").exists()           # the outputs come only with a finished study

    # the same command again: the kept variant is not rendered again, the others are
    capsys.readouterr()
    assert phong_validate(_args(scene, out, "--figure-style", "paper")) == 0
    stdout = capsys.readouterr().out
    assert "4 variants: 1 finished before (kept), 3 to render" in stdout
    files = _variant_files(out)
    assert len(files) == 4
    assert all((p.stat().st_mtime_ns, p.read_bytes()) == before[p.name] for p in files if p.name in before)

    doc = json.loads((out / "study.json").read_text())
    assert [v["values"] for v in doc["variants"]] == [
        {"object[0].subdivisions": s, "material[0].exponent": e} for s in (1, 3) for e in (10, 40)]
    assert doc["vary"][0] == {"key": "object[0].subdivisions", "values": [1, 3], "spacing": "linear"}
    assert doc["settings"]["spp"] == 16 and doc["command"][:3] == ["phong-validate", "study", str(scene)]

    # the long table: one row per variant and rung; the physics shows in it
    rows = list(csv.DictReader((out / "study.csv").open()))
    assert len(rows) == 4 * 8                          # steps 2-8 with 2a (no ambient light, no other renderer)

    def value(rung, sub, exp, measure="rel_mse"):
        r = next(r for r in rows if r["rung"] == rung and r["object[0].subdivisions"] == str(sub)
                 and r["material[0].exponent"] == str(exp))
        return float(r[measure])
    for exp in (10, 40):
        # flat shading converges to the smooth sphere as the tessellation gets finer
        assert value("6 native_flat", 3, exp) < 0.5 * value("6 native_flat", 1, exp)
        # the phong materials are Mitsuba's phong plugin itself: step 3's own gap is exactly 0
        assert value("3 phong_brdf", 1, exp, "gap") == 0.0
    # the wide tables agree with the long one
    wide = list(csv.DictReader((out / "rel_mse.csv").open()))
    assert len(wide) == 4 and float(wide[3]["6 native_flat"]) == value("6 native_flat", 3, 40)

    # every figure three times; paper style: one column, 3.5 in at 300 dpi
    for m in ("rel_mse", "ciede2000", "flip", "agreement", "gap", "time", "fps"):
        assert all((out / f"{m}.{ext}").stat().st_size > 5000 for ext in ("png", "pdf", "svg")), m
        assert all((out / f"{m}.{ext}").stat().st_size > 100 for ext in ("csv", "tex")), m
        assert doc["files"]["figures"][m] == {"png": f"{m}.png", "pdf": f"{m}.pdf", "svg": f"{m}.svg"}
    with Image.open(out / "rel_mse.png") as im:
        assert im.size[0] == 1050
    assert (out / "rel_mse.pdf").read_bytes().startswith(b"%PDF-")
    page = (out / "index.html").read_text()
    assert "rel_mse.png" in page and "study.csv" in page


@pytest.mark.parametrize("vary, text", [
    ("material[0].exponent=-1,5", "material[0].exponent: expected"),
    ("material[2].exponent=1,2", "material[2]: the scene has 1 [[material]] table"),
    ("camera.bogus=1,2", "camera.bogus: unknown key"),
    ("light[0].size=0.5,1", "light[0].size: unknown key"),
    ("object[0].subdivisions=1:3", "expected KEY=START:STOP:N"),
])
def test_a_bad_key_or_value_exits_2_before_anything_renders(vary, text, tmp_path, capsys):
    scene = scene_file(tmp_path / "tiny-study.toml", SCENE)
    out = tmp_path / "study"
    assert phong_validate(["study", str(scene), "--vary", vary, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0], err
    assert "--vary" in err[0] or str(scene) in err[0]
    assert not out.exists()


def test_measures_give_frames_per_second_beside_the_time():
    """A native rung's warm frame of 4 ms is 250 frames per second; an external renderer's call
    of 20 ms, 50; a rung with no time of its own (a Mitsuba render) has neither."""
    from validation.research import study as study_module
    result = {"index": 0, "values": {"k": "1"},
              "renders": [{"id": "a", "side": "native", "seconds": 0.004},
                          {"id": "m", "side": "mitsuba", "seconds": 9}],
              "ladder": [{"step": "4", "id": "native_phong", "render": "a"},
                         {"step": "2", "id": "mitsuba", "render": "m"}],
              "external": [{"step": "external", "label": "llvmpipe", "render": None, "seconds": 0.02}]}
    rows = {r["rung"]: r for r in study_module.measures([result])}
    assert rows["4 native_phong"]["time"] == pytest.approx(4.0)
    assert rows["4 native_phong"]["fps"] == pytest.approx(250.0)
    assert rows["ext llvmpipe"]["fps"] == pytest.approx(50.0)
    assert rows["2 mitsuba"]["time"] is None and rows["2 mitsuba"]["fps"] is None
    assert "fps" in [m[0] for m in study_module.MEASURES]
