"""``phong-validate run`` of a scene with ``[reference] spp = "auto"`` (the default: it states no spp)
and a tiny ``max_spp``: metrics.json records each reference's spp, precision and target (schema
valid), and the scene page, the run's summary and its console output say that the cap stopped it."""
import argparse
import contextlib
import io
import json

import pytest

from tests.builders import camera_at, lambertian, scene_text, sphere
from validation.commands import main as phong_validate
from validation.commands.args import spp_or_auto
from validation.report import document as report


@pytest.fixture(scope="module")
def auto_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("auto-run")
    f = root / "ambient-auto.toml"
    f.write_text(scene_text(camera=camera_at((0, 0, 4), size=16), materials=[lambertian([0.6, 0.4, 0.2])],
                            objects=[sphere("m", subdivisions=3)], ambient={"radiance": [0.5, 0.7, 0.9]},
                            reference={"max_spp": 100}))
    out = root / "out"
    stdout = io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(root / "cache"))
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(io.StringIO()):
            status = phong_validate(["run", str(f), "-o", str(out), "--supersample", "2", "--timing-runs", "1"])
    return status, out, stdout.getvalue()


def test_metrics_json_records_spp_precision_and_target(auto_run):
    jsonschema = pytest.importorskip("jsonschema")
    status, out, _ = auto_run
    assert status in (0, 1)
    doc = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(doc, report.schema(), cls=jsonschema.Draft202012Validator)
    (s,) = doc["scenes"]
    p = s["reference"]["precision"]
    assert s["spp"] == s["reference"]["spp"] == p["spp"] == 100        # 64, then a batch cut at the cap
    assert p["rule"] == "auto" and p["max_spp"] == 100 and p["capped"] and p["target"] == 0.99 > p["reached"]
    assert [st[0] for st in p["steps"]] == [64, 100] and p["kd_change"] == 0.02
    mitsuba = [r for r in s["renders"] if r["side"] == "mitsuba" and not r["same_as"]]
    assert mitsuba and all(r["precision"]["rule"] == "auto" and r["spp"] == 100 for r in mitsuba)
    capped = {c["render"] for c in s["references_capped"]}
    assert "truth" in capped and capped == {r["id"] for r in mitsuba if r["precision"]["capped"]}
    assert {(c["scene"], c["render"]) for c in doc["summary"]["references_capped"]} == \
        {(s["name"], r) for r in capped}


def test_page_and_console_say_the_cap_stopped_it(auto_run):
    _, out, stdout = auto_run
    page = (out / "ambient-auto" / "index.html").read_text()
    assert "Reference precision (auto: batches until precise enough)" in page
    assert "stopped at its cap max_spp = 100 before it was precise enough" in page
    assert "ambient-auto: 1 · Mitsuba, the scene's BSDFs (truth): reference stopped at its cap max_spp = 100" \
        in " ".join(stdout.split())


def test_reference_command_takes_spp_auto(tmp_path, capsys):
    f = tmp_path / "auto.toml"
    f.write_text(scene_text(camera=camera_at((0, 0, 4), size=16), materials=[lambertian(0.5)],
                            objects=[sphere("m", subdivisions=2)], ambient={"radiance": 0.5}, reference={"spp": 256}))
    assert phong_validate(["reference", str(f), "-o", str(tmp_path / "ref.exr"), "--spp", "auto", "--no-cache"]) == 0
    out, err = capsys.readouterr()
    assert " spp (auto: power " in out and (tmp_path / "ref_stderr.exr").exists()
    with pytest.raises(argparse.ArgumentTypeError, match='expected "auto" or an integer of at least 2, got .many.'):
        spp_or_auto("many")
