"""``phong-validate export SCENE.toml -o scene.xml`` (validation/mitsuba/xml_export.py): the Mitsuba 3
XML of exactly what the harness renders as the truth, meshes beside it as PLY. Round trip, on suite
scenes at 16 x 16: the file's own render (mi.load_file) is the TOML scene's truth but for the float32
rounding of the PLY vertices; its translation back draws the native image of the TOML scene. (``run``
of an exported XML beside its TOML: tests/validation/commands/test_run_xml.py.)"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import phong
from phong.render import Renderer
from validation.commands import main as phong_validate
from validation.mitsuba import xml_export, xml_scene
from validation.mitsuba.reference import render_reference

SUITE = Path(__file__).resolve().parents[3] / "scenes"
FAST = ["point-phong", "spot-roughplastic", "area-roughconductor", "sphere-light-glossy", "directional-diffuse",
        "sphere-ambient"]
#: every suite scene: the six above always, the others (seconds each) with the slow marker
SCENES = [pytest.param(f.stem, marks=() if f.stem in FAST else pytest.mark.slow) for f in sorted(SUITE.glob("*.toml"))]


def _tiny(name: str):
    s = phong.load_scene(SUITE / f"{name}.toml")
    return dataclasses.replace(s, camera=dataclasses.replace(s.camera, width=16, height=16))


@pytest.mark.parametrize("name", SCENES)
def test_the_exported_file_renders_the_truth_and_translates_back_to_the_native_scene(tmp_path, name):
    s = _tiny(name)
    xml, meshes = xml_export.export_mitsuba(s, tmp_path / f"{name}.xml", spp=4)
    assert sorted(p.name for p in meshes.iterdir()) == [f"object_{i:03d}.ply" for i in range(len(s.objects))]
    back = xml_scene.load_xml(xml)
    a = render_reference(s, spp=4, cache=False, truth=True)
    b = render_reference(back, spp=4, cache=False, truth=True)           # the XML file itself
    tol = 1e-4 * max(float(a.mean.max()), 1e-6)
    if a.integrator == "direct":          # the same samples: equal but for the PLY's float32 vertices
        assert np.abs(a.mean - b.mean).max() <= tol
    else:                                 # a path diverges on the last bit of a hit point: within noise
        z = np.abs(a.mean - b.mean) / np.sqrt(a.stderr ** 2 + b.stderr ** 2 + tol ** 2)
        assert np.mean(z > 4) < 0.01 and np.mean(z) < 1.0
    # the native settings the XML cannot carry ([render], [shadows], a light's samples) from the TOML scene
    lights = tuple(dataclasses.replace(b, samples=a.samples) if hasattr(a, "samples") else b
                   for a, b in zip(s.lights, back.lights, strict=True))
    back = dataclasses.replace(back, render=s.render, shadows=s.shadows, lights=lights)
    shading, model = s.render.shading, s.render.model
    na = Renderer(s).render(shading, model, 1).image
    nb = Renderer(back).render(shading, model, 1).image
    assert float(np.mean((na - nb) ** 2) / max(float(np.mean(na ** 2)), 1e-12)) < 1e-3
    assert [a.plugin for a in back.approximations if a.plugin not in ("perspective", "sphere", "disk")] == []


def test_export_refuses_bad_input_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\nfov = 'wide'\n")
    out = tmp_path / "o" / "bad.xml"
    (tmp_path / "o").mkdir()
    assert phong_validate(["export", str(bad), "-o", str(out)]) == 2
    assert phong_validate(["export", str(SUITE / "point-phong.toml"), "-o", str(tmp_path / "o" / "x.obj")]) == 2
    assert phong_validate(["export", str(SUITE / "point-phong.toml"), "-o", str(tmp_path / "nowhere" / "x.xml")]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 3 and all(line.startswith("phong-validate: error: ") for line in lines)
    assert "bad.toml" in lines[0] and "x.obj" in lines[1] and "nowhere" in lines[2]
    assert list((tmp_path / "o").iterdir()) == [] and not (tmp_path / "nowhere").exists()
