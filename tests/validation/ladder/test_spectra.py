"""Spectra against RGB: Mitsuba's spectral truth against colour-science's integral, the rgb_transport
rung, the colour per object and the report's spectra section (the metamer pair, the chart)."""
from __future__ import annotations

import json
import tomllib
import warnings
from pathlib import Path

import colour
import numpy as np
import pytest

from phong import spectra
from phong.loader import parse_scene
from validation.commands import main as phong_validate
from validation.measure import agreement
from validation.mitsuba.reference import render_reference
from validation.report import document

ROOT = Path(__file__).resolve().parents[3]
SCENES = ROOT / "scenes"
PATCH, LIGHT = "ColorChecker N Ohta: dark skin", "FL11"


def tile_text(size=16) -> str:
    """A diffuse tile filling the view, lit head-on by a directional light: L = kd E / pi per wavelength."""
    return f"""
[camera]
eye = [0, 0, 3]
fov = 20
width = {size}
height = {size}
[[material]]
name = "m"
bsdf = "diffuse"
diffuse = {{ spectrum = "{PATCH}" }}
[[object]]
shape = "plane"
normal = [0, 0, 1]
size = [4, 4]
material = "m"
[[light]]
type = "directional"
direction = [0, 0, -1]
irradiance = {{ spectrum = "{LIGHT}", scale = 3 }}
"""


def tile(size=16):
    return parse_scene(tomllib.loads(tile_text(size)), "tile.toml")


def colour_science_tile() -> np.ndarray:
    """The tile's linear sRGB radiance by colour-science: the patch's XYZ under the light E (colour-science's
    Y = 100 for a white) times E's luminance, 3 (Mitsuba's film divides by sum ybar), over pi."""
    cmfs = colour.MSDS_CMFS[spectra.OBSERVER]
    e = colour.SpectralDistribution(colour.SDS_ILLUMINANTS[LIGHT].values, colour.SDS_ILLUMINANTS[LIGHT].wavelengths)
    kd = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"][PATCH.split(": ")[1]]
    xyz = colour.sd_to_XYZ(kd, cmfs, e, method="Integration") / 100.0 * 3.0 / np.pi
    return colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)


def _ref(scene, spp, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return render_reference(scene, spp=spp, cache=False, **kw)


def test_mitsubas_spectral_tile_is_colour_sciences_integral():
    """The truth of a spectral scene (llvm_ad_spectral, the film in linear sRGB, per-sample moments in
    sRGB) agrees with colour-science's integral within Monte Carlo noise; the RGB variant with the
    spectra's RGB agrees with the per-channel product instead, and the two differ (FL11)."""
    s = tile()
    expected = colour_science_tile()
    truth = _ref(s, 256, spectral=True)
    assert truth.variant.endswith("_spectral")
    flat = np.broadcast_to(expected.astype(np.float32), truth.mean.shape)
    a = agreement.agreement(flat, truth.mean, truth.stderr)
    assert a.verdict == "pass", a.as_dict()
    # the standard error is the pixels' own spread (the tile is uniform)
    spread = truth.mean.reshape(-1, 3).std(axis=0, ddof=1)
    np.testing.assert_allclose(truth.stderr.reshape(-1, 3).mean(axis=0), spread, rtol=0.3)

    rgb = _ref(s, 16)
    product = np.array(s.materials[0].diffuse) * np.array(s.lights[0].irradiance) / np.pi
    np.testing.assert_allclose(rgb.mean.reshape(-1, 3).mean(axis=0), product, rtol=1e-4)
    assert abs(product[0] - expected[0]) > 8 * truth.stderr[..., 0].mean() / 16, "FL11: RGB is not the truth"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The suite's metamer pair under D65 and FL11 and the chart under FL11, through phong-validate run."""
    tmp = tmp_path_factory.mktemp("spectra")
    out = tmp / "report"
    mp = pytest.MonkeyPatch()
    mp.setenv("PHONG_CACHE", str(tmp / "cache"))
    try:
        status = phong_validate(["run", str(SCENES / "metamers"), str(SCENES / "colorchecker-illuminants" /
                                                                       "fl11.toml"),
                                 "-o", str(out), "--spp", "256", "--timing-runs", "1"])
    finally:
        mp.undo()
    return status, out, json.loads((out / "metrics.json").read_text())


def test_the_ladder_has_the_rgb_transport_rung(run):
    status, out, doc = run
    assert status == 0
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(doc, document.schema(), cls=jsonschema.Draft202012Validator)
    for s in doc["scenes"]:
        steps = [(r["step"], r["id"], r["base"]) for r in s["ladder"]]
        assert steps[:3] == [("1", "truth", None), ("1r", "rgb_transport", "truth"), ("2", "direct", "rgb_transport")]
        variants = {r["id"]: r.get("variant") for r in s["renders"] if r["side"] == "mitsuba"}
        assert variants["truth"] == s["reference"]["variant"] == "llvm_ad_spectral"
        assert variants["rgb_transport"] == "llvm_ad_rgb"
    page = (out / "metamers-fl11" / "index.html").read_text()
    assert "rgb_transport" in page and "the per-channel product of RGB colours" in page


def test_the_metamer_pair_matches_under_d65_and_only_the_truth_tells_it_apart_under_fl11(run):
    _, _, doc = run
    pairs = {s["name"]: s["colours"]["pair"] for s in doc["scenes"] if "pair" in s.get("colours", {})}
    d65, fl11 = pairs["metamers-d65"], pairs["metamers-fl11"]
    assert max(d65.values()) < 0.5, d65                      # every rung: the same colour in daylight
    assert fl11["truth"] > 5.0, fl11                          # under FL11 the eye tells them apart
    for rid in ("rgb_transport", "direct", "phong_brdf", "native_phong", "native_gouraud", "native_flat"):
        assert fl11[rid] < 0.05, (rid, fl11)                  # RGB cannot: the two have one RGB


def test_the_chart_section(run):
    _, out, doc = run
    sp = doc["spectra"]
    (chart,) = sp["charts"]
    assert chart["light"] == "FL11" and chart["rgb_transport_mean"] > 1.0
    rows = (out / sp["chart_table"]["csv"]).read_text().splitlines()
    assert rows[0] == "scene,light,patch,de_rgb_transport,de_native_phong" and len(rows) == 1 + 24
    assert all((out / f).is_file() for f in [*sp["figure"].values(), *sp["pairs_figure"].values()])
    assert {p["scene"] for p in sp["pairs"]} == {"metamers-d65", "metamers-fl11"}
    entry = next(s for s in doc["scenes"] if s["name"] == "colorchecker-illuminants-fl11")
    objects = entry["colours"]["objects"]
    assert len(objects) == 24 and all(o["pixels"] > 20 for o in objects)
    assert objects[0]["spectrum"] == "ColorChecker N Ohta: dark skin" and objects[0]["ciede2000"]["truth"] == 0.0
    table = (out / entry["slug"] / entry["files"]["tables"]["colours"]["csv"]).read_text().splitlines()
    assert table[0].startswith("object,spectrum,pixels,rgb_transport,direct,") and len(table) == 1 + 24
    index = (out / "index.html").read_text()
    assert "Spectra against RGB" in index and sp["figure"]["png"] in index


@pytest.mark.parametrize("edit, message", [
    (('bsdf = "diffuse"', 'bsdf = "phong"'),
     "tile.toml: reference: material 'm': the phong plugin renders in RGB only, and a scene with spectra renders "
     "its truth spectrally"),
    (('"FL11"', '"FL1l"'), "tile.toml: light[0].irradiance.spectrum: unknown spectrum 'FL1l'; did you mean 'FL1', "
                           "'FL12', 'FL11'?"),
])
def test_a_bad_spectral_scene_exits_2_with_one_line(tmp_path, capsys, edit, message):
    f = tmp_path / "tile.toml"
    f.write_text(tile_text().replace(*edit))
    out = tmp_path / "out"
    assert phong_validate(["run", str(f), "-o", str(out), "--spp", "16"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_every_spectral_key_reaches_mitsuba_as_a_spectrum():
    """Lights of every kind, the ambient environment, a rough plastic and a conductor's eta / k: the
    spectral scene description carries each spectrum (1 nm pairs), the RGB one its RGB; both render."""
    text = """
[camera]
width = 8
height = 8
[[material]]
name = "metal"
bsdf = "roughconductor"
eta = { nm = [400, 700], values = [0.2, 0.3] }
k = { nm = [400, 700], values = [3.0, 4.0] }
[[material]]
name = "plastic"
bsdf = "roughplastic"
diffuse = { spectrum = "ColorChecker N Ohta: blue" }
[[object]]
shape = "sphere"
material = "metal"
[[object]]
shape = "plane"
center = [0, -1, 0]
size = [4, 4]
material = "plastic"
[[light]]
type = "point"
position = [2, 2, 3]
intensity = { spectrum = "A", scale = 10 }
[[light]]
type = "spot"
position = [0, 3, 0]
target = [0, 0, 0]
cutoff = 30
intensity = { spectrum = "LED-B1", scale = 10 }
[[light]]
type = "sphere"
center = [-2, 2, 0]
radius = 0.2
radiance = { spectrum = "FL2", scale = 5 }
[ambient]
radiance = { spectrum = "D65", scale = 0.1 }
"""
    from validation.mitsuba.scene import scene_spec
    s = parse_scene(tomllib.loads(text), "all.toml")
    assert s.spectral
    spectral, rgb = scene_spec(s, spectral=True), scene_spec(s)
    colours = [spectral["object_000"]["bsdf"]["eta"], spectral["object_000"]["bsdf"]["k"],
               spectral["object_001"]["bsdf"]["diffuse_reflectance"], spectral["light_000"]["intensity"],
               spectral["light_001"]["intensity"], spectral["light_002"]["emitter"]["radiance"],
               spectral["ambient"]["radiance"]]
    assert all(c["type"] == "spectrum" and len(c["value"]) == len(spectra.NM) for c in colours)
    assert rgb["light_000"]["intensity"] == {"type": "rgb", "value": list(s.lights[0].intensity)}
    assert spectral["object_000"]["bsdf"]["k"]["value"][100] == (460.0, pytest.approx(3.2))
    for kw in ({"spectral": True}, {}):
        ref = _ref(s, 4, **kw)
        assert np.isfinite(ref.mean).all() and ref.mean.max() > 0
