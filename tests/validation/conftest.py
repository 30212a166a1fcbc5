"""Fixtures of the harness tests: an isolated reference cache, and small scenes built in code."""
import dataclasses

import phong  # noqa: F401  - sets DRJIT_LIBLLVM_PATH before anything loads drjit
import pytest


@pytest.fixture(autouse=True)
def isolated_cache(tmp_path_factory, monkeypatch):
    """Every test gets $PHONG_CACHE in a temporary folder (one per test module)."""
    path = tmp_path_factory.mktemp("phong-cache")
    monkeypatch.setenv("PHONG_CACHE", str(path))
    return path


def make_scene(lights, material, obj=None, size=64, eye=(0, 0, 4), target=(0, 0, 0), fov=40, objects=None,
               materials=None, ambient=None, extra=None):
    """A scene from Python values: one material and one object (a sphere) unless given."""
    mats = materials or [material]
    objs = objects or [obj or {"shape": "sphere", "radius": 1, "subdivisions": 4, "material": mats[0]["name"]}]
    d = {"camera": {"eye": list(eye), "target": list(target), "fov": fov,
                    "width": size[0] if isinstance(size, tuple) else size,
                    "height": size[1] if isinstance(size, tuple) else size},
         "material": mats, "object": objs, "light": lights}
    if ambient is not None:
        d["ambient"] = {"radiance": ambient}
    d.update(extra or {})
    return phong.parse_scene(d)


POINT = {"type": "point", "position": [2, 2, 3], "intensity": 10}
DIFFUSE = {"name": "m", "bsdf": "diffuse", "diffuse": [0.6, 0.4, 0.2]}
GLOSSY = {"name": "m", "bsdf": "phong", "diffuse": [0.5, 0.1, 0.1], "specular": 0.3, "exponent": 50}


def with_light(scene, i=0, **changes):
    lights = list(scene.lights)
    lights[i] = dataclasses.replace(lights[i], **changes)
    return dataclasses.replace(scene, lights=tuple(lights))


def with_material(scene, i=0, **changes):
    mats = list(scene.materials)
    mats[i] = dataclasses.replace(mats[i], **changes)
    return dataclasses.replace(scene, materials=tuple(mats))


@pytest.fixture(scope="session")
def scenes():
    """The builders above, as a namespace (tests import nothing from conftest)."""
    import types
    return types.SimpleNamespace(make=make_scene, with_light=with_light, with_material=with_material,
                                 POINT=POINT, DIFFUSE=DIFFUSE, GLOSSY=GLOSSY)


# --------------------------------------------------------------------------- `phong-validate run` (test_run, test_report)

RUN_SCENES = __import__("pathlib").Path(__file__).parent / "scenes"


def fake_stability_hook(scene, ladder, entry):
    """A stand-in for validation/stability.py's hook: what the report must show, whatever it holds."""
    return {"stability": {"verdict": "pass", "passed": True,
                          "checks": [{"name": "native finite", "what": "no NaN / Inf in the images", "passed": True,
                                      "worst": 0.0, "limit": 0.0, "note": ""}]}}


@pytest.fixture(scope="session")
def run_report(tmp_path_factory):
    """One `phong-validate run` of tests/validation/scenes/tiny-glossy and tiny-shadow (64 spp, k = 4),
    with a sweep.json left beside one scene and a stand-in stability hook: (exit status, OUTDIR, stderr).
    Shared by test_run.py and test_report.py."""
    import contextlib
    import io
    import json

    from validation import cli, run
    out = tmp_path_factory.mktemp("report") / "latest"
    (out / "tiny-glossy").mkdir(parents=True)
    sweep = {"sentences": ["the cheapest setting below relMSE 1e-3: gouraud, k = 2"], "pareto": [1],
             "native": [{"label": "flat k=1", "seconds": 0.001, "rel_mse": 0.05},
                        {"label": "gouraud k=2", "seconds": 0.002, "rel_mse": 0.0009}],
             "mitsuba": [{"label": "mitsuba 4 spp", "spp": 4, "seconds": 0.1, "rel_mse": 0.2}]}
    (out / "tiny-glossy" / "sweep.json").write_text(json.dumps(sweep))
    err = io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(tmp_path_factory.mktemp("run-cache")))
        mp.setattr(run, "_hooks", lambda: [fake_stability_hook])
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            status = cli.main(["run", str(RUN_SCENES / "tiny-glossy.toml"), str(RUN_SCENES / "tiny-shadow.toml"),
                               "-o", str(out), "--spp", "64", "--supersample", "4", "--timing-runs", "1"])
    return status, out, err.getvalue()
