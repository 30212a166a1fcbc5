"""The sweep: its grid, its Pareto front, its answers, and a real (quick) sweep end to end."""
from __future__ import annotations

import csv
import json
import math

import pytest

from tests.builders import POINT, glossy, one_sphere, scene_file, sphere
from validation.commands import main
from validation.perf import sweep, sweep_page


def pt(label, seconds, err, **kw):
    return {"label": label, "seconds": seconds, "rel_mse": err, "shading": kw.pop("shading", "phong"),
            "supersample": kw.pop("supersample", 1), **kw}


def test_pareto_front_keeps_only_points_nothing_beats_in_both():
    pts = [pt("a", 1.0, 0.5), pt("b", 2.0, 0.1), pt("c", 3.0, 0.2), pt("d", 4.0, 0.01), pt("e", 0.5, 0.9)]
    assert sorted(sweep.pareto(pts)) == [0, 1, 3, 4]   # c is beaten by b (faster and better)


def test_answers_pick_the_cheapest_setting_that_reaches_each_target():
    native = [pt("flat", 0.001, 0.2, shading="flat"), pt("gouraud", 0.002, 0.05, shading="gouraud"),
              pt("phong k=1", 0.003, 0.004), pt("phong k=4", 0.010, 0.0005, supersample=4)]
    mitsuba = [{"label": f"m{s}", "spp": s, "seconds": 0.002 * s, "rel_mse": 0.1 / s} for s in (1, 2, 4, 8, 16)]
    ans = sweep.answers(native, mitsuba)
    by_target = {t["rel_mse"]: t for t in ans["targets"]}
    assert by_target[1e-1]["native"]["label"] == "gouraud"
    assert by_target[1e-2]["native"]["label"] == "phong k=1"
    assert by_target[1e-3]["native"]["label"] == "phong k=4"
    assert by_target[1e-1]["mitsuba"]["spp"] == 1 and by_target[1e-2]["mitsuba"]["spp"] == 16
    assert by_target[1e-3]["mitsuba"] is None
    p = ans["phong"]
    assert p["label"] == "phong k=4"
    # at 10 ms Mitsuba is at 5 spp on its log-log line: 0.1 / 5
    assert p["mitsuba_rel_mse_at_equal_time"] == pytest.approx(0.02, rel=1e-6)
    assert p["mitsuba_to_match"] is None
    text = " ".join(sweep.sentences(ans))
    assert "no native setting" not in text and "phong k=4" in text


def tiny_glossy(fov=35):
    """A glossy sphere (320 triangles) under a point light, 32 x 32, references at 64 spp."""
    return one_sphere(glossy(0.5, 0.3, 30), POINT, size=32, fov=fov, obj=sphere(radius=1, subdivisions=2),
                      reference={"spp": 64})


def test_quick_sweep_end_to_end(tmp_path):
    f = scene_file(tmp_path / "tiny.toml", tiny_glossy())
    out = tmp_path / "out"
    assert main(["sweep", str(f), "-o", str(out), "--quick", "--runs", "2"]) == 0
    res = json.loads((out / "tiny" / "sweep.json").read_text())
    assert (out / "tiny" / "sweep.png").stat().st_size > 10_000
    assert "Pareto" in (out / "tiny" / "sweep.html").read_text()
    assert len(res["native"]) == len(sweep.grid(sweep.phong.load_scene(f), quick=True)) == 12
    for p in res["native"] + res["mitsuba"]:
        assert p["seconds"] > 0 and math.isfinite(p["rel_mse"]) and p["rel_mse"] >= 0
        assert p["fps"] == pytest.approx(1.0 / p["seconds"], rel=1e-12)
    scene = sweep.phong.load_scene(f)
    assert res["size"] == [scene.camera.width, scene.camera.height]
    assert res["pareto"] and all(res["native"][i]["pareto"] for i in res["pareto"])
    assert all("flip_mean" in res["native"][i] for i in res["pareto"])
    # the physics: on a glossy sphere flat shading is further from the truth than Phong shading
    err = {(p["shading"], p["supersample"], p["level"]): p["rel_mse"] for p in res["native"]}
    assert err[("flat", 2, 2)] > 3 * err[("phong", 2, 2)]
    # Mitsuba converges: 16 spp beats 1 spp
    m = {p["spp"]: p["rel_mse"] for p in res["mitsuba"]}
    assert m[16] < m[1]
    # a second run reuses the measured timings
    assert main(["sweep", str(f), "-o", str(out), "--quick", "--runs", "2"]) == 0
    again = json.loads((out / "tiny" / "sweep.json").read_text())
    assert again["cached"] and again["native"][0]["seconds"] == res["native"][0]["seconds"]


def test_sweep_refuses_a_bad_scene_with_exit_2(tmp_path, capsys):
    f = scene_file(tmp_path / "bad.toml", tiny_glossy(fov=-3))
    assert main(["sweep", str(f), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0] and "camera.fov" in err[0]
    assert not (tmp_path / "o").exists()


def test_page_writes_all_three_files(tmp_path):
    res = {"scene": "x", "native": [dict(pt("phong k=1", 0.01, 0.01), compile=0.1, ciede2000_mean=0.5, pareto=True)],
           "mitsuba": [{"spp": 1, "seconds": 0.02, "compile": 0.1, "rel_mse": 0.1, "ciede2000_mean": 1.0}],
           "pareto": [0], "sentences": ["s"], "measured": "now", "cached": False, "runs": 1,
           "machine": {"platform": "p", "cpus": 2}, "reference": {"spp": 64, "integrator": "direct"}}
    paths = sweep_page.write(res, tmp_path / "x")
    assert all(p.is_file() for p in paths.values())
    rows = list(csv.DictReader(paths["csv"].open()))
    fps = {r["setting"]: float(r["fps"]) for r in rows}
    assert fps == pytest.approx({"phong k=1": 100.0, "1 spp": 50.0})


def test_sweep_json_writes_nan_as_null(tmp_path):
    """A point whose error is NaN (a reference of zeros, say): null in sweep.json, which a strict parser reads."""
    import numpy as np
    res = {"scene": "x", "native": [dict(pt("phong k=1", np.float32(0.01), float("nan")), compile=0.1,
                                         ciede2000_mean=float("inf"), pareto=True)],
           "mitsuba": [{"spp": 1, "seconds": 0.02, "compile": 0.1, "rel_mse": 0.1, "ciede2000_mean": 1.0}],
           "pareto": [0], "sentences": ["s"], "measured": "now", "cached": False, "runs": 1,
           "machine": {"platform": "p", "cpus": 2}, "reference": {"spp": 64, "integrator": "direct"}}
    text = sweep_page.write(res, tmp_path / "x")["json"].read_text()
    point = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in sweep.json"))["native"][0]
    assert point["rel_mse"] is None and point["ciede2000_mean"] is None and point["seconds"] == float(np.float32(0.01))
    assert "NaN" not in text and "Infinity" not in text
