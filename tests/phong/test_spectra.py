"""phong.spectra: the RGB of a spectrum against colour-science's own sd_to_XYZ -> sRGB, the metamer,
and spectra in the scene format."""
from __future__ import annotations

import colour
import numpy as np
import pytest

import phong
from phong import spectra
from phong.loader import parse_scene

CMFS = colour.MSDS_CMFS[spectra.OBSERVER]
SRGB = colour.RGB_COLOURSPACES["sRGB"]


def colour_rgb(sd, illuminant) -> np.ndarray:
    """colour-science's path: sd_to_XYZ (k = 100 / sum S ybar) / 100, then XYZ -> linear sRGB."""
    xyz = colour.sd_to_XYZ(sd, CMFS, illuminant, method="Integration") / 100.0
    return colour.XYZ_to_RGB(xyz, SRGB, apply_cctf_encoding=False)


def sd_of(s: spectra.Spectrum):
    return colour.SpectralDistribution(s.values, spectra.NM)


@pytest.mark.parametrize("name", ["ColorChecker N Ohta: dark skin", "ColorChecker N Ohta: blue",
                                  "BabelColor Average: foliage", "ColorChecker N Ohta: white 9.5 (.05 D)"])
def test_reflectance_rgb_is_colour_sciences_under_d65(name):
    s = spectra.named(name)
    assert s.kind == "reflectance"
    np.testing.assert_allclose(s.rgb, colour_rgb(sd_of(s), colour.SDS_ILLUMINANTS["D65"]), atol=1e-6)
    # and against colour-science's own table, aligned by colour-science inside sd_to_XYZ
    chart, patch = name.split(": ")
    own = colour_rgb(colour.SDS_COLOURCHECKERS[chart][patch], colour.SDS_ILLUMINANTS["D65"])
    np.testing.assert_allclose(s.rgb, own, atol=1e-6)


@pytest.mark.parametrize("name", ["D65", "A", "FL2", "FL11", "LED-B1"])
def test_emission_rgb_is_colour_sciences_under_e(name):
    """Emission: sum S xyz_bar / sum ybar, which is sd_to_XYZ with the equal-energy E (k = 100 / sum ybar)."""
    s = spectra.named(name, scale=3.0)
    e = colour.sd_ones(colour.SpectralShape(360, 830, 1))
    np.testing.assert_allclose(s.rgb, colour_rgb(sd_of(s), e), atol=1e-6)
    assert spectra.xyz(s.values, "emission")[1] == pytest.approx(3.0, rel=1e-12), "named emitters: Y = scale"


def test_d65_is_white_and_a_perfect_reflector_is_white():
    np.testing.assert_allclose(spectra.named("D65").rgb, (1, 1, 1), atol=2e-4)   # D65 spectrum vs sRGB's xy
    ones = spectra.tabulated([360, 830], [1, 1], "reflectance")
    np.testing.assert_allclose(ones.rgb, (1, 1, 1), atol=2e-4)


def test_a_table_is_linear_between_its_points_and_constant_beyond():
    s = spectra.tabulated([400, 500], [0.2, 0.6], "reflectance", scale=0.5)
    assert s.values[spectra.NM == 450][0] == pytest.approx(0.2)
    assert s.values[0] == pytest.approx(0.1) and s.values[-1] == pytest.approx(0.3)


def test_the_metamer_matches_under_d65_and_not_under_fl11():
    patch = spectra.named("ColorChecker N Ohta: neutral 5 (.70 D)")
    nm, values = spectra.metamer(patch)
    assert values.min() >= 0.0 and values.max() <= 1.0
    p = spectra.tabulated(nm, np.interp(nm, spectra.NM, patch.values), "reflectance")
    m = spectra.tabulated(nm, values, "reflectance")

    def lab(s, light):
        sd, ill = sd_of(s), colour.SDS_ILLUMINANTS[light]
        xyz = colour.sd_to_XYZ(sd, CMFS, ill, method="Integration") / 100.0
        white = colour.sd_to_XYZ(colour.sd_ones(colour.SpectralShape(360, 830, 1)), CMFS, ill,
                                 method="Integration") / 100.0
        return colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(white))
    assert colour.delta_E(lab(p, "D65"), lab(m, "D65"), method="CIE 2000") < 1e-4
    assert colour.delta_E(lab(p, "FL11"), lab(m, "FL11"), method="CIE 2000") > 1.0


def scene(diffuse="[0.5, 0.5, 0.5]", irradiance="1"):
    import tomllib
    text = f"""
[camera]
width = 8
height = 8
[[material]]
name = "m"
bsdf = "diffuse"
diffuse = {diffuse}
[[object]]
shape = "sphere"
material = "m"
[[light]]
type = "directional"
direction = [0, 0, -1]
irradiance = {irradiance}
"""
    return parse_scene(tomllib.loads(text), "s.toml")


def test_a_scene_keeps_each_spectrum_and_its_rgb():
    s = scene('{ spectrum = "ColorChecker N Ohta: dark skin" }', '{ spectrum = "FL11", scale = 3 }')
    assert s.spectral and not scene().spectral
    kd, e = s.materials[0].diffuse, s.lights[0].irradiance
    assert kd.spectrum.name == "ColorChecker N Ohta: dark skin" and e.spectrum.kind == "emission"
    assert tuple(kd) == spectra.named("ColorChecker N Ohta: dark skin").rgb
    assert tuple(e) == spectra.named("FL11", 3).rgb
    assert phong.render(s).shape == (8, 8, 3)


@pytest.mark.parametrize("diffuse, irradiance, message", [
    ('{ spectrum = "ColorChecker N Ohta: dark skn" }', "1",
     "material[0].diffuse.spectrum: unknown spectrum 'ColorChecker N Ohta: dark skn'; did you mean "
     "'ColorChecker N Ohta: dark skin'"),
    ('{ spectrum = "FL11" }', "1", "material[0].diffuse.spectrum: 'FL11' is an emission spectrum; "
     "expected a reflectance"),
    ("[0.5, 0.5, 0.5]", "{ nm = [400, 300], values = [1, 1] }", "light[0].irradiance.nm: expected nm strictly"),
    ("[0.5, 0.5, 0.5]", "{ nm = [400, 900], values = [1, 1] }", "light[0].irradiance.nm: expected nm within"),
    ("[0.5, 0.5, 0.5]", "{ nm = [400, 500], values = [1, -1] }", "light[0].irradiance.values: expected values >= 0"),
    ("[0.5, 0.5, 0.5]", "{ nm = [400, 500], values = [1] }", "light[0].irradiance.nm: expected nm and values"),
    ("[0.5, 0.5, 0.5]", "{ nm = [400, 500] }", "light[0].irradiance.values: missing"),
    ("[0.5, 0.5, 0.5]", '{ spectrum = "D65", colour = 1 }', "light[0].irradiance.colour: unknown key"),
])
def test_a_bad_spectrum_names_the_key(diffuse, irradiance, message):
    with pytest.raises(phong.SceneError) as e:
        scene(diffuse, irradiance)
    assert message in str(e.value) and str(e.value).startswith("s.toml: ")
