"""Tests of validation.metrics: analytic values, published CIEDE2000 pairs, FLIP guards, regions."""

import json
import math
import re
import subprocess
import sys

import colour
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tests.validation.measure.conftest import make_buffers
from validation.measure import agreement
from validation.measure import metrics as M
from validation.measure.regions import REGIONS


def _const(h, w, v):
    return np.full((h, w, 3), v, np.float32)


def _rand(h=24, w=24, seed=0, lo=0.05, hi=2.0):
    return np.random.default_rng(seed).uniform(lo, hi, (h, w, 3)).astype(np.float32)


def _lab_to_rgb(lab):
    """Linear Rec. 709 RGB of a CIE Lab (D65) colour, the inverse of metrics' conversion path."""
    cs = colour.RGB_COLOURSPACES["sRGB"]
    return colour.XYZ_to_RGB(colour.Lab_to_XYZ(np.asarray(lab, float), cs.whitepoint), cs)


# --- relMSE / RMSE -----------------------------------------------------------------------------


def test_relmse_rmse_constant_offset():
    ref, img = _const(4, 5, 1.0), _const(4, 5, 1.1)
    assert M.rmse(img, ref) == pytest.approx(0.1, rel=1e-5)
    assert M.relative_mse(img, ref) == pytest.approx(0.01 / (1 + 1e-2), rel=1e-5)
    assert M.relative_mse(img, ref, eps=1.0) == pytest.approx(0.01 / 2, rel=1e-5)


def test_relmse_eps_guards_black_reference_pixels():
    # pixel 0: ref 0, img 0.5 -> 0.25 / (0 + 0.01) = 25; pixel 1: exact -> 0
    ref = np.array([[[0, 0, 0], [2, 2, 2]]], np.float32)
    img = np.array([[[0.5, 0.5, 0.5], [2, 2, 2]]], np.float32)
    assert M.relative_mse(img, ref) == pytest.approx(12.5, rel=1e-6)
    assert M.rmse(img, ref) == pytest.approx(math.sqrt(0.25 / 2), rel=1e-6)
    assert M.relative_mse(img, ref, mask=np.array([[True, False]])) == pytest.approx(25.0, rel=1e-6)
    with pytest.raises(ValueError, match="no pixels"):
        M.rmse(img, ref, mask=np.zeros((1, 2), bool))


@pytest.mark.parametrize(
    "img, ref, match",
    [
        (_const(4, 4, 1), _const(4, 5, 1), "does not match"),
        (_const(4, 4, 1), np.ones((4, 4), np.float32), r"\(H, W, 3\)"),
        (np.where(np.eye(4)[..., None] > 0, np.nan, 1) * np.ones(3, np.float32), _const(4, 4, 1), "non-finite"),
        (_const(4, 4, 1), _const(4, 4, np.inf), "non-finite"),
        (_const(4, 4, 1), _const(4, 4, -0.5), "negative"),
        (np.ones((0, 4, 3), np.float32), np.ones((0, 4, 3), np.float32), "empty"),
        (_const(2, 2, 1).astype(np.float64) * 1e300, _const(2, 2, 1), "float32 range"),
    ],
)
def test_invalid_inputs_raise_value_error(img, ref, match):
    for fn in (M.rmse, M.relative_mse, M.ciede2000, M.flip, M.compare):
        with pytest.raises(ValueError, match=match):
            fn(img, ref)


# --- CIEDE2000 ---------------------------------------------------------------------------------


def test_ciede2000_identical_is_zero():
    ref = _rand()
    mean, p95, dmap = M.ciede2000(ref.copy(), ref)
    assert mean == 0.0 and p95 == 0.0 and dmap.shape == ref.shape[:2] and not dmap.any()


# Sharma, Wu, Dalal 2005, Table 1, pairs 17, 18, 20, 21 (in the sRGB gamut): Lab1, Lab2, dE00
SHARMA = [
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
    ((50.0, 2.5, 0.0), (61.0, -5.0, 29.0), 22.8977),
    ((50.0, 2.5, 0.0), (58.0, 24.0, 15.0), 19.4535),
    ((50.0, 2.5, 0.0), (50.0, 3.1736, 0.5854), 1.0000),
]


def test_ciede2000_matches_sharma_pairs_through_rgb():
    ref = np.array([[_lab_to_rgb(a) for a, _, _ in SHARMA]], np.float32)
    img = np.array([[_lab_to_rgb(b) for _, b, _ in SHARMA]], np.float32)
    assert 0 <= ref.min() and ref.max() <= 1 and 0 <= img.min() and img.max() <= 1
    _, _, dmap = M.ciede2000(img, ref, exposure=1.0)
    np.testing.assert_allclose(dmap[0], [d for _, _, d in SHARMA], atol=2e-3)


def test_ciede2000_exposure_is_p99_of_lit_reference_pixels():
    ref = _const(10, 10, 0.0)
    ref[:, 5:] = 0.25
    assert M.ciede2000_exposure(ref) == pytest.approx(4.0, rel=1e-6)
    # 70 % background: the percentile is over the lit pixels only
    grey = np.linspace(0.01, 0.3, 30, dtype=np.float32)
    ref = np.zeros((100, 3), np.float32)
    ref[70:] = grey[:, None]
    k = M.ciede2000_exposure(ref.reshape(10, 10, 3))
    assert k == pytest.approx(1 / np.percentile(grey.astype(np.float64), 99), rel=1e-5)
    assert k != pytest.approx(1 / np.percentile(ref[:, 0].astype(np.float64), 99), rel=1e-3)
    # black reference: exposure from the image; both black: 1
    assert M.ciede2000_exposure(_const(3, 3, 0), _const(3, 3, 0.5)) == pytest.approx(2.0)
    assert M.ciede2000_exposure(_const(3, 3, 0), _const(3, 3, 0)) == 1.0
    # black reference, grey image: a visible difference, not 0
    assert M.ciede2000(_const(3, 3, 0.5), _const(3, 3, 0))[0] > 50


def test_ciede2000_sees_a_uniformly_too_bright_image():
    # ref 0.5 -> white (L* 100); img 1.0 -> Y' = 2, L* = 116 * 2^(1/3) - 16 (not clipped to 100)
    mean, p95, _ = M.ciede2000(_const(4, 4, 1.0), _const(4, 4, 0.5))
    lab_img = np.array([116 * 2 ** (1 / 3) - 16, 0, 0])
    expected = colour.delta_E(lab_img, np.array([100.0, 0, 0]), method="CIE 2000")
    assert expected > 10
    assert mean == pytest.approx(expected, abs=0.05) and p95 == pytest.approx(mean)


@pytest.mark.parametrize("c", [1e-3, 8.0, 3.7e4])
def test_ciede2000_invariant_to_common_scale(c):
    ref, img = _rand(seed=1), _rand(seed=2)
    m0, p0, d0 = M.ciede2000(img, ref)
    m1, p1, d1 = M.ciede2000(img * np.float32(c), ref * np.float32(c))
    assert m0 > 1  # not trivially zero
    assert m1 == pytest.approx(m0, rel=1e-4) and p1 == pytest.approx(p0, rel=1e-4)
    np.testing.assert_allclose(d1, d0, rtol=1e-3, atol=1e-3)
    # and an explicit exposure is not invariant
    assert M.ciede2000(img * np.float32(c), ref * np.float32(c), exposure=1.0)[0] != pytest.approx(m0, rel=1e-2)


# --- FLIP --------------------------------------------------------------------------------------


def test_flip_zero_for_identical_and_grows_with_error():
    ref = _rand(32, 32, seed=3)
    m0, fmap = M.flip(ref.copy(), ref)
    assert m0 == 0.0 and fmap.shape == (32, 32) and fmap.dtype == np.float32
    means = [M.flip(ref * np.float32(1 + e), ref)[0] for e in (0.02, 0.1, 0.5)]
    assert 0 < means[0] < means[1] < means[2] <= 1
    m, fmap = M.flip(ref * np.float32(1.1), ref)
    assert m == pytest.approx(float(fmap.astype(np.float64).mean()), rel=1e-12)


def test_flip_negative_image_is_value_error_not_exit():
    img = _rand(8, 8)
    img[2, 3, 1] = -1e-3
    with pytest.raises(ValueError, match="image: 1 negative value"):
        M.flip(img, _rand(8, 8))


@pytest.mark.parametrize("ref_value", [0.0, 1e-7, 1e-30])
def test_flip_black_reference_does_not_exit(ref_value):
    # flip_evaluator calls exit(-1) when the reference's max luminance is below float32 eps
    ref = _const(8, 8, ref_value)
    m, fmap = M.flip(_const(8, 8, 0.0), ref)
    assert m == 0.0 and not fmap.any()
    m, fmap = M.flip(_const(8, 8, 0.5), ref)
    assert 0.5 < m <= 1 and np.isfinite(fmap).all()
    summary, _ = M.compare(_const(8, 8, 0.5), ref)
    assert summary["flip_exposure"]["source"] == "image"


def test_flip_mostly_black_reference_uses_clamped_median():
    ref = _rand(16, 16, seed=4)
    ref[:10] = 0  # median luminance 0 -> FLIP clamps it to float32 eps
    summary, maps = M.compare(ref * np.float32(1.2), ref)
    fe = summary["flip_exposure"]
    assert fe["source"] == "reference"
    assert fe["stop"] == pytest.approx(math.log2(M._flip_xmax() / np.finfo(np.float32).eps), rel=1e-5)
    assert fe["count"] >= 20 and 0 < summary["flip_mean"] < 1


# --- z-score -----------------------------------------------------------------------------------


def test_compare_z_is_the_agreement_tests_z():
    """One z-score: compare()'s z map is agreement.z_map's (max over channels), so the worst z of
    a page's map is the agreement test's worst z."""
    rng = np.random.default_rng(3)
    mean = rng.uniform(0.2, 1.0, (6, 7, 3)).astype(np.float32)
    s = np.full(mean.shape, 0.05, np.float32)
    s[2, 3] = 0.0                                  # a zero stderr borrows its neighbours'
    img = mean + rng.normal(0.0, 0.05, mean.shape).astype(np.float32)
    img[2, 3] += 0.4
    summary, maps = M.compare(img, mean, stderr=s)
    z = agreement.z_map(img, mean, s).max(axis=2)
    np.testing.assert_allclose(maps["z"], z, rtol=1e-6)
    test = agreement.agreement(img, mean, s)
    assert float(maps["z"].max()) == pytest.approx(test.worst_z, rel=1e-6)
    assert maps["z"][2, 3] == pytest.approx(0.4 / 0.05, rel=0.3)   # borrowed, not the sentinel
    assert summary["z_sentinel_pixels"] == 0
    assert summary["z_mean"] == pytest.approx(float(z.mean()), rel=1e-6)


def test_compare_summary_regions_and_maps():
    b = make_buffers()
    ref = b["ambient"] + b["diffuse"] + b["specular"]
    img = ref.copy()
    img[1, 1] *= 1.5  # error only in "rest"
    del b["silhouette"]  # (0,1) is then a highlight; no silhouette region
    s, maps = M.compare(img, ref, stderr=np.full(ref.shape, 0.05, np.float32), buffers=b)
    json.dumps(s, allow_nan=False)
    assert "silhouette" not in s["regions"]
    r = s["regions"]
    assert [r[k]["pixels"] for k in ("background", "unlit", "highlight", "grazing", "rest")] == [1, 2, 3, 1, 1]
    assert r["rest"]["rmse"] == pytest.approx(0.425, rel=1e-5)  # 0.5 * (0.05 + 0.5 + 0.3)
    assert r["highlight"]["rel_mse"] == 0.0
    assert s["rmse"] == pytest.approx(0.425 / math.sqrt(8), rel=1e-5)
    assert s["foreground"]["pixels"] == 7
    assert s["foreground"]["rel_mse"] == pytest.approx(s["rel_mse"] * 8 / 7, rel=1e-6)
    assert r["rest"]["z_mean"] == pytest.approx(0.425 / 0.05, rel=1e-4)
    assert s["ciede2000_exposure"] > 0 and s["flip_mean"] > 0
    assert maps["region"][1, 1] == REGIONS.index("rest")
    assert maps["flip"].shape == maps["ciede2000"].shape == maps["z"].shape == (2, 4)
    # an empty region reports its pixel count and nulls
    b2 = make_buffers()
    b2["shadow"][:] = 0
    b2["diffuse"][1, 2] = 0.5
    s2, _ = M.compare(img, ref, buffers=b2)
    assert s2["regions"]["unlit"]["pixels"] == 0
    assert s2["regions"]["unlit"]["flip_mean"] is None and s2["regions"]["unlit"]["rmse"] is None


# --- property ----------------------------------------------------------------------------------


@st.composite
def _image_pairs(draw):
    h, w = draw(st.integers(1, 5)), draw(st.integers(1, 5))
    el = st.floats(0, 1e4, width=32, allow_subnormal=True)
    a = hnp.arrays(np.float32, (h, w, 3), elements=el)
    return draw(a), draw(a), draw(a)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_image_pairs())
def test_metrics_finite_and_non_negative(imgs):
    img, ref, s = imgs
    summary, maps = M.compare(img, ref, stderr=s)
    json.dumps(summary, allow_nan=False)
    for k in ("rel_mse", "rmse", "ciede2000_mean", "ciede2000_p95", "flip_mean", "z_mean", "z_p99"):
        assert summary[k] is not None and math.isfinite(summary[k]) and summary[k] >= 0, k
    for k, m in maps.items():
        assert np.isfinite(m).all() and (m >= 0).all(), k


def test_extreme_radiance_stays_finite():
    ref = _const(6, 6, 0.0)
    ref[2, 2] = 3e38  # FLIP: 151 exposures, relMSE squares overflow float32
    img = ref.copy()
    img[3, 3] = 3e38
    summary, maps = M.compare(img, ref, stderr=np.zeros_like(ref))
    json.dumps(summary, allow_nan=False)
    assert summary["rel_mse"] == pytest.approx((3e38**2 / 1e-2) / 36, rel=1e-6)
    assert summary["z_sentinel_pixels"] == 1 and summary["flip_mean"] > 0
    for k, m in maps.items():
        assert np.isfinite(m).all(), k


def test_measures_do_not_load_mitsuba():
    """validation.measure works without Mitsuba (a report can be re-measured where it is not installed)."""
    code = (
        "import sys\n"
        "from validation.measure import agreement, images, metrics, regions, trust\n"
        "metrics.compare(metrics.np.ones((4, 4, 3), 'f4'), metrics.np.ones((4, 4, 3), 'f4'))\n"
        "assert 'mitsuba' not in sys.modules, sorted(k for k in sys.modules if 'mitsuba' in k)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_compare_without_flip_skips_it_and_keeps_the_rest():
    rng = np.random.default_rng(3)
    ref = rng.uniform(0.1, 1.0, (12, 10, 3)).astype(np.float32)
    img = (ref * 1.05).astype(np.float32)
    full, fmaps = M.compare(img, ref)
    fast, maps = M.compare(img, ref, flip=False)
    assert fast["flip_mean"] is None and fast["flip_exposure"] is None and "flip" not in maps and "flip" in fmaps
    for key in ("rel_mse", "rmse", "ciede2000_mean", "ciede2000_p95"):
        assert fast[key] == full[key]


def test_a_partly_covered_pixel_is_silhouette_not_background():
    """A pixel whose centre sample misses the object but whose footprint holds part of it is a
    silhouette: background is only what no object touches."""
    obj = np.full((4, 4), -1, np.int32)
    obj[1:3, 1:3] = 0
    sil = np.zeros((4, 4), bool)
    sil[0, 1] = True                      # centre misses (object -1), footprint partly covered
    sil[1, 1] = True
    r = M.regions({"object": obj, "silhouette": sil})
    assert r["silhouette"][0, 1] and not r["background"][0, 1]
    assert r["background"].sum() == 16 - 4 - 1


# --- the noise-free error -----------------------------------------------------------------------


def _noisy_reference(mu, sigma, seed, n=64):
    """A Monte Carlo estimate of ``mu``: the mean of n samples mu + N(0, (sigma sqrt(n))^2), and its
    standard error from the samples' variance (as validation.mitsuba.reference makes it)."""
    rng = np.random.default_rng(seed)
    samples = mu[None] + rng.normal(0.0, 1.0, (n, *mu.shape)) * (sigma * math.sqrt(n))[None]
    mean = samples.mean(axis=0)
    stderr = samples.std(axis=0, ddof=1) / math.sqrt(n)
    return np.maximum(mean, 0).astype(np.float32), stderr.astype(np.float32)


def _relative_expectation(mu, b, sigma, eps=M.REL_MSE_EPS):
    """E[(e^2 - s^2) / (m^2 + eps)] to second order in sigma (validation.measure.metrics' docstring)."""
    D = mu * mu + eps
    return np.mean(b * b / D * (1 + sigma ** 2 * (4 * mu * mu - D) / D ** 2) + 4 * b * mu * sigma ** 2 / D ** 2
                   + 2 * sigma ** 4 * (4 * mu * mu - D) / D ** 3)


def test_noise_free_error_removes_the_references_noise():
    """img = mu + b against a 64-sample estimate of mu: the MSE is b^2 + sigma^2, the noise-free
    MSE b^2 within its stated standard error, at either noise level; the relative version is
    b^2 / (mu^2 + eps) plus the bias its noisy divisor brings, as the docstring's expansion says."""
    mu = _rand(96, 96, seed=1, lo=0.5, hi=1.5).astype(np.float64)
    b = 0.01
    for sigma_level, seed in ((0.02, 2), (0.05, 3)):
        sigma = np.full(mu.shape, sigma_level)
        ref, s = _noisy_reference(mu, sigma, seed)
        img = (mu + b).astype(np.float32)
        nf = M.noise_free(img, ref, s)
        assert nf["pixels"] == 96 * 96
        assert M.rmse(img, ref) ** 2 == pytest.approx(b * b + sigma_level ** 2, rel=0.05)
        assert abs(nf["mse"] - b * b) < 4 * nf["mse_stderr"], (sigma_level, nf)
        assert nf["mse_stderr"] < 0.3 * b * b
        plain = np.mean(b * b / (mu ** 2 + M.REL_MSE_EPS))
        expected = _relative_expectation(mu, b, sigma)
        assert abs(nf["rel_mse"] - expected) < 4 * nf["rel_mse_stderr"] + 0.2 * (expected - plain), (
            sigma_level, nf["rel_mse"], expected, plain)


def test_relative_noise_floor_is_what_the_noise_free_error_takes_out():
    """ref = 1 and s = 0.1 in every channel: the floor is 0.01 / (1 + 0.01) over any mask, and the
    plain relMSE of an image less the floor is the noise-free relative error."""
    ref, s = np.ones((4, 5, 3), np.float32), np.full((4, 5, 3), 0.1, np.float32)
    mask = np.zeros((4, 5), bool)
    mask[1:3, 2:] = True
    assert M.relative_noise_floor(ref, s) == pytest.approx(0.01 / 1.01, rel=1e-6)
    assert M.relative_noise_floor(ref, s, mask=mask) == pytest.approx(0.01 / 1.01, rel=1e-6)
    assert M.relative_noise_floor(ref, s, mask=np.zeros((4, 5), bool)) is None
    img = _rand(4, 5, seed=4)
    nf = M.noise_free(img, ref, s, mask=mask)
    floor = M.relative_noise_floor(ref, s, mask=mask)
    assert nf["rel_mse"] == pytest.approx(M.relative_mse(img, ref, mask=mask) - floor, rel=1e-12)


def test_noise_free_error_of_an_unbiased_image_is_zero_within_its_standard_error():
    mu = _rand(64, 64, seed=4, lo=0.2, hi=1.0).astype(np.float64)
    zs = []
    for seed in range(20):
        ref, s = _noisy_reference(mu, np.full(mu.shape, 0.03), 100 + seed)
        nf = M.noise_free(mu.astype(np.float32), ref, s)
        zs.append(nf["mse"] / nf["mse_stderr"])
        assert nf["mse_stderr"] > 0
    assert abs(np.mean(zs)) < 4 / math.sqrt(20) and 0.5 < np.std(zs) < 1.6   # standard normal, roughly
    assert max(abs(z) for z in zs) < 4


def test_noise_free_error_is_in_compare_only_with_a_standard_error():
    ref, img = _rand(8, 8, seed=5), _rand(8, 8, seed=6)
    s = np.full(ref.shape, 0.01, np.float32)
    assert "noise_free" not in M.compare(img, ref, flip=False)[0]
    summary = M.compare(img, ref, stderr=s, flip=False)[0]
    assert summary["noise_free"] == M.noise_free(img, ref, s)
    d = img.astype(np.float64) - ref
    assert summary["noise_free"]["mse"] == pytest.approx(np.mean(d * d) - 1e-4, rel=1e-6)
    json.dumps(summary, allow_nan=False)
    # a one-channel standard error serves the three channels; a single pixel has no standard error
    assert M.noise_free(img, ref, s[:, :, 0])["mse"] == pytest.approx(summary["noise_free"]["mse"])
    one = M.noise_free(img[:1, :1], ref[:1, :1], s[:1, :1])
    assert one["pixels"] == 1 and one["mse_stderr"] is None and one["mse"] is not None
    mask = np.zeros((8, 8), bool)
    assert M.noise_free(img, ref, s, mask=mask)["mse"] is None


@pytest.mark.parametrize("stderr, text", [
    (-np.ones((8, 8, 3), np.float32), "stderr: 192 negative value"),
    (np.full((8, 8, 3), np.nan, np.float32), "stderr: holds NaN or Inf"),
    (np.ones((8, 7, 3), np.float32), "stderr shape (8, 7, 3) does not match"),
])
def test_noise_free_error_refuses_a_bad_standard_error(stderr, text):
    with pytest.raises(ValueError, match=re.escape(text)):
        M.noise_free(_rand(8, 8), _rand(8, 8, seed=1), stderr)


def test_noise_free_error_has_the_standard_error_of_the_references_noise():
    """Given the image, what moves between references of other seeds is their noise alone. With a
    pixel's channels as correlated as a render's (one path gives all three), the scatter of the
    estimate over 200 references is within a factor 1.5 of *_noise_stderr; with independent channels
    that is an overestimate below 2x. The pixels' spread (*_stderr, which holds the bias's own variation
    from pixel to pixel) is several times the scatter."""
    rng = np.random.default_rng(7)
    mu = rng.uniform(0.1, 1.0, (40, 40, 3))
    bias = np.where(rng.uniform(size=(40, 40, 1)) < 0.1, 0.3, 0.005)   # a few pixels far off, most close
    x = (mu * (1 + bias)).astype(np.float32)
    sigma = (0.05 * mu).astype(np.float32)
    for channels, low, high in (((40, 40, 1), 1 / 1.5, 1.5), ((40, 40, 3), 1.0, 2.0)):
        runs = [M.noise_free(x, (mu + sigma * rng.standard_normal(channels)).astype(np.float32), sigma)
                for _ in range(200)]
        for key in ("mse", "rel_mse"):
            scatter = float(np.std([r[key] for r in runs]))
            noise = float(np.mean([r[f"{key}_noise_stderr"] for r in runs]))
            spread = float(np.mean([r[f"{key}_stderr"] for r in runs]))
            assert low < noise / scatter < high, (channels, key, scatter, noise)
            assert spread > 2 * scatter, (channels, key, scatter, spread)


def test_fit_scale_is_least_squares():
    rng = np.random.default_rng(1)
    x = rng.uniform(0.1, 1, (6, 5, 3))
    mask = np.ones((6, 5), bool)
    mask[0] = False
    assert M.fit_scale(x, 2.5 * x, mask) == pytest.approx(2.5)
    y = 2.0 * x + rng.normal(0, 0.01, x.shape)
    s = M.fit_scale(x, y, mask)
    assert s == pytest.approx(np.sum(x[mask] * y[mask]) / np.sum(x[mask] ** 2))
    assert M.fit_scale(np.zeros_like(x), y, mask) == 1.0


def test_signed_map_is_relative_luminance_difference():
    b = np.full((2, 2, 3), 0.5, np.float32)
    a = b * 1.1
    d = M.signed_map(a, b, level=1.0)
    assert d == pytest.approx(np.full((2, 2), 0.05 / 0.51), rel=1e-5)
    assert (M.signed_map(b, a, 1.0) < 0).all()


def test_combined_stderr_adds_variances_and_a_native_image_has_none():
    three, four = np.full((1, 1, 3), 3.0), np.full((1, 1, 3), 4.0)
    assert M.combined_stderr(three, None, four) == pytest.approx(np.full((1, 1, 3), 5.0))
    assert M.combined_stderr(np.full((1, 1, 3), 3.0)).dtype == np.float32
    assert M.combined_stderr(None, None) is None
