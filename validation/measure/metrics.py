"""Image-difference metrics between a native HDR image and a reference.

Every image is a numpy array (H, W, 3) of linear Rec. 709 radiance (HDR: values may exceed 1).
``img`` is the native (test) image, ``ref`` the reference (Mitsuba mean), ``stderr`` the reference's
per-pixel standard error. Metrics are computed over the whole image and over named, disjoint
regions derived from the native renderer's auxiliary buffers (validation.measure.regions).

This module is numpy + colour-science + flip-evaluator; it never imports Mitsuba.

Conventions
-----------
* Luminance is Rec. 709 ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` (validation.measure.images).
* Bad input (shape mismatch, NaN/Inf, negative radiance where it is not allowed, empty images)
  raises :class:`ValueError` with a message that names the argument and the problem; the command
  line turns it into exit status 2. No function returns NaN or Inf.
* Per-region numbers are the full-image per-pixel maps averaged inside the region; a region with no
  pixels gets ``None`` (JSON ``null``) for every metric.

The noise-free error
--------------------
A reference is a Monte Carlo mean m = mu + epsilon of the true pixel value mu, with
E[epsilon] = 0 and Var[epsilon] = sigma^2, and its standard error s is an unbiased estimate of
sigma (s^2 = the samples' variance / N, validation.mitsuba.reference). The error of an image x
against it, e = x - m, then has

    E[e^2] = (x - mu)^2 + sigma^2 = b^2 + sigma^2          (b: the image's bias, what we want)

so e^2 is the squared bias plus the reference's noise, and the relMSE of an image against a noisy
reference falls as the reference's spp grows although the image is the same. Subtracting s^2,

    d_p = mean over channels c of (e[p,c]^2 - s[p,c]^2)                 E[d_p] = mean_c b[p,c]^2
    noise-free MSE = mean over pixels p of d_p,   its standard error = std(d_p) / sqrt(P)

(relative: every term divided by m[p,c]^2 + eps, eps = REL_MSE_EPS, as relMSE is; m's own noise
in the divisor changes the expectation only at order sigma^2 / m^2). ``s`` is the combined
standard error of both images, sqrt(sigma_a^2 + sigma_b^2), when both are Monte Carlo estimates.
The estimate can come out negative (a small bias buried in noise): it is an unbiased estimate of a
non-negative number, not a clamped one. Its standard error assumes the pixels are independent:
every camera sample lands in exactly one pixel (box filter) and Mitsuba's ``independent`` sampler
draws every sample afresh, so the noise of different pixels is independent; the three channels of
a pixel share their paths and are not, which is why they are averaged before the pixel is counted
once. The spread of d_p over pixels also holds the spread of the fixed b_p^2 from pixel to pixel,
which is no noise at all, so that standard error overstates the mean's uncertainty: the test it
feeds (validation.history.compare) errs towards "unchanged". A second standard error,
``*_noise_stderr``, is the one of the reference's noise alone, given the image (what moves
between two runs of one native image against references of other seeds): with epsilon normal,

    Var[e^2 - s^2] = 4 b^2 sigma^2 + 2 sigma^4    per channel, b^2 estimated by max(e^2 - s^2, 0)

the channels of a pixel taken as fully correlated (the standard deviations add), the pixels as
independent: noise standard error = sqrt(sum_p v_p) / P. Simulated (48 x 48 pixels, 5 % noise, a
bias of 30 % on a tenth of the pixels and 0.5 % elsewhere, 300 references): the scatter of the
relative estimate is 1.4e-4 (channels independent) / 2.6e-4 (channels fully correlated), the noise
standard error 2.1e-4 / 2.1e-4, the pixels' spread 5.6e-4 / 6.0e-4. Monte Carlo noise has heavier
tails than a normal, so the change-point detection it weights (validation.history.changepoints)
adds the scatter it does not carry, estimated from the series. With P of a thousand pixels or more
the mean is normal enough (central limit theorem) for a z-test. Two Mitsuba renders of one run share
their seed, so their noise is correlated and the estimate is biased low (it may be negative) for
the Mitsuba rungs; between runs it is still comparable, measure for measure.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from validation.measure.agreement import Z_SENTINEL, z_map
from validation.measure.images import (
    F32_EPS,
    F32_MAX,
    as_image,
    as_mask,
    as_pair,
    check_non_negative,
    luminance,
    masked_mean,
    masked_percentile,
)
from validation.measure.regions import REGIONS, regions

__all__ = ["REL_MSE_EPS", "ciede2000", "ciede2000_exposure", "combined_stderr", "compare", "fit_scale", "flip",
           "noise_free", "noise_free_maps", "relative_noise_floor", "relative_mse", "rmse", "signed_map"]

#: eps of :func:`relative_mse`: (img - ref)^2 / (ref^2 + eps), as in Rousselle et al. 2011 / Mitsuba.
REL_MSE_EPS = 1e-2

#: CIEDE2000 exposure: the reference's luminance at this percentile (over pixels with Y > 0) maps to 1.
CIEDE_PERCENTILE = 99.0

#: FLIP clamps the reference's median luminance to float32 eps; a reference whose maximum
#: luminance is below this (2 eps, a margin for rounding) is treated as black (see flip()).
_FLIP_BLACK_Y = 2.0 * F32_EPS


# ---------------------------------------------------------------------------------------------
# relMSE, RMSE


def _rel_se_map(img: np.ndarray, ref: np.ndarray, eps: float) -> np.ndarray:
    d = img.astype(np.float64) - ref.astype(np.float64)
    return np.mean(d * d / (ref.astype(np.float64) ** 2 + eps), axis=2)


def _se_map(img: np.ndarray, ref: np.ndarray) -> np.ndarray:
    d = img.astype(np.float64) - ref.astype(np.float64)
    return np.mean(d * d, axis=2)


def relative_mse(img, ref, eps: float = REL_MSE_EPS, mask=None) -> float:
    """Relative mean squared error (Rousselle et al. 2011, the convention of Mitsuba's tests).

        relMSE = mean over pixels p and channels c of (img[p,c] - ref[p,c])^2 / (ref[p,c]^2 + eps)

    with ``eps = 1e-2`` by default (it keeps near-black reference pixels from dominating).
    ``mask`` (H, W) bool restricts the mean to those pixels; an empty mask is a ValueError.
    Computed in float64; ``img`` may hold any finite values, ``ref`` must be >= 0.
    """
    img, ref = as_pair(img, ref)
    if not (eps > 0 and math.isfinite(eps)):
        raise ValueError(f"relative_mse: eps must be a positive finite number, got {eps}")
    m = as_mask(mask, img.shape[:2])
    v = masked_mean(_rel_se_map(img, ref, eps), m)
    if v is None:
        raise ValueError("relative_mse: the mask selects no pixels")
    return v


def rmse(img, ref, mask=None) -> float:
    """Root mean squared error over pixels p and channels c:

        RMSE = sqrt( mean_{p,c} (img[p,c] - ref[p,c])^2 )

    in radiance units. ``mask`` (H, W) bool restricts the mean; an empty mask is a ValueError.
    """
    img, ref = as_pair(img, ref)
    m = as_mask(mask, img.shape[:2])
    v = masked_mean(_se_map(img, ref), m)
    if v is None:
        raise ValueError("rmse: the mask selects no pixels")
    return math.sqrt(v)


def _mean_and_stderr(d: np.ndarray) -> tuple[float | None, float | None]:
    """(mean, standard error of the mean std / sqrt(n)) of the values ``d``, float64; None where
    there are none (the standard error: where there are fewer than two)."""
    n = d.size
    if n == 0:
        return None, None
    return float(np.mean(d)), (float(np.std(d, ddof=1) / math.sqrt(n)) if n > 1 else None)


def noise_free_maps(img, ref, stderr, eps: float = REL_MSE_EPS, noise: bool = False):
    """(H, W) float64 per-pixel terms d_p of the noise-free error (module docstring): mean_c
    (e^2 - s^2), e = img - ref, absolute and relative (each term divided by ref^2 + eps). With
    ``noise``, also the variances v_p of those terms from the reference's noise alone:
    (absolute, relative, v_absolute, v_relative)."""
    img, ref = as_pair(img, ref)
    s = np.asarray(stderr, dtype=np.float64)
    s = s[:, :, None] if s.ndim == 2 else s           # one standard error for the three channels
    if s.ndim != 3 or s.shape[:2] != img.shape[:2] or s.shape[2] not in (1, 3):
        raise ValueError(f"stderr shape {s.shape} does not match the image's {img.shape}")
    if not np.isfinite(s).all():
        raise ValueError("stderr: holds NaN or Inf")
    check_non_negative(s, "stderr", "a standard error cannot be negative")
    e = img.astype(np.float64) - ref.astype(np.float64)
    d = e * e - s * s
    scale = 1.0 / (ref.astype(np.float64) ** 2 + eps)
    maps = (np.mean(d, axis=2), np.mean(d * scale, axis=2))
    if not noise:
        return maps
    s2 = np.broadcast_to(s * s, d.shape)
    sd = np.sqrt(4.0 * np.maximum(d, 0.0) * s2 + 2.0 * s2 * s2)      # per channel, given the image
    return maps + (np.mean(sd, axis=2) ** 2, np.mean(sd * scale, axis=2) ** 2)


def noise_free(img, ref, stderr, eps: float = REL_MSE_EPS, mask=None) -> dict:
    """The noise-free error of ``img`` against the Monte Carlo estimate ``ref`` with standard error
    ``stderr`` (module docstring): mean over pixels of mean_c (e^2 - s^2), e = img - ref, and the
    same relative, each term divided by ref^2 + eps, each with its standard error std / sqrt(P) and
    the standard error of the reference's noise alone (module docstring).

    Returns {"pixels", "mse", "mse_stderr", "mse_noise_stderr", "rel_mse", "rel_mse_stderr",
    "rel_mse_noise_stderr", "rel_mse_eps"} (None where the mask selects no pixel; std / sqrt(P)
    needs two). Computed in float64."""
    absolute, relative, v_abs, v_rel = noise_free_maps(img, ref, stderr, eps, noise=True)
    m = as_mask(mask, absolute.shape)
    if m is not None:
        absolute, relative, v_abs, v_rel = absolute[m], relative[m], v_abs[m], v_rel[m]
    mse, mse_se = _mean_and_stderr(absolute.ravel())
    rel, rel_se = _mean_and_stderr(relative.ravel())
    n = absolute.size
    return {"pixels": int(n), "mse": mse, "mse_stderr": mse_se, "mse_noise_stderr": _noise_stderr(v_abs),
            "rel_mse": rel, "rel_mse_stderr": rel_se, "rel_mse_noise_stderr": _noise_stderr(v_rel),
            "rel_mse_eps": float(eps)}


def relative_noise_floor(ref, stderr, eps: float = REL_MSE_EPS, mask=None) -> float | None:
    """The share of a relMSE against ``ref`` that is its own noise, mean over pixels of
    mean_c s^2 / (ref^2 + eps): what :func:`noise_free`'s relative error takes out (None where the
    mask selects no pixel)."""
    _, relative = noise_free_maps(ref, ref, stderr, eps)     # the reference against itself: e = 0, -s^2 terms
    return masked_mean(-relative, as_mask(mask, relative.shape))


def _noise_stderr(v: np.ndarray) -> float | None:
    """sqrt(sum_p v_p) / P: the standard error of a mean of P independent terms of variances v_p."""
    return float(math.sqrt(float(v.sum())) / v.size) if v.size else None


# ---------------------------------------------------------------------------------------------
# CIEDE2000


def ciede2000_exposure(ref, img=None) -> float:
    """The factor k that :func:`ciede2000` multiplies both images by before the colour conversion.

        k = 1 / Y_99,   Y_99 = 99th percentile of the reference's luminance over its pixels with Y > 0

    i.e. a display exposed so that the 99th-percentile reference pixel is white (a black background
    does not count, so a small object on black still sets the exposure). k scales inversely with the
    images, so ``ciede2000(c img, c ref)`` equals ``ciede2000(img, ref)`` for any c > 0.
    If the reference is all black, Y_99 is taken from ``img`` instead (so that anything the image
    shows is measured against black); if both are black, k = 1.
    """
    ref = as_image(ref, "reference")
    for a in (ref, None if img is None else as_image(img, "image")):
        if a is None:
            continue
        y = luminance(a)
        y = y[y > 0]
        if y.size:
            y99 = float(np.percentile(y, CIEDE_PERCENTILE))
            if y99 > 0 and math.isfinite(1.0 / y99):
                return 1.0 / y99
    return 1.0


def _to_lab(rgb: np.ndarray, k: float) -> np.ndarray:
    import colour

    x = np.maximum(rgb.astype(np.float64) * k, 0.0)  # no upper clip: see ciede2000()
    cs = colour.RGB_COLOURSPACES["sRGB"]  # Rec. 709 primaries, D65 white
    xyz = colour.RGB_to_XYZ(x, cs, apply_cctf_decoding=False)  # linear values, no adaptation
    return colour.XYZ_to_Lab(xyz, cs.whitepoint)  # D65


def ciede2000(img, ref, exposure: float | None = None) -> tuple[float, float, np.ndarray]:
    """CIEDE2000 colour difference (Sharma et al. 2005) per pixel: returns (mean, p95, map).

    HDR radiance has no absolute Lab, so both images are first multiplied by one factor k, the
    same for both (the white of the Lab conversion is a radiance of 1/k):

        rgb' = max(k * rgb, 0),  k = exposure if given, else ciede2000_exposure(ref, img)
                                 (k = 1 / 99th-percentile reference luminance over Y > 0)

    then rgb' (linear, Rec. 709 / sRGB primaries) -> CIE XYZ -> CIE L*a*b* with the D65 white,
    through colour-science, and ``colour.delta_E(Lab_img, Lab_ref, method="CIE 2000")``.
    With the default k the result is invariant to a common scale of both images.
    rgb' is NOT clipped to [0, 1]: pixels brighter than the white get L* > 100 (the CIE formula
    extrapolated; about 1 % of the reference's lit pixels, and whatever the image over-shoots).
    Clipping would make an image that is uniformly too bright (e.g. 2x) compare as identical.
    map is (H, W) float32; mean and p95 are over all pixels.
    """
    img, ref = as_pair(img, ref)
    if exposure is None:
        k = ciede2000_exposure(ref, img)
    else:
        k = float(exposure)
        if not (k > 0 and math.isfinite(k)):
            raise ValueError(f"ciede2000: exposure must be a positive finite number, got {exposure}")
    import colour

    de = colour.delta_E(_to_lab(img, k), _to_lab(ref, k), method="CIE 2000")
    # not expected (finite inputs, k * rgb < 1e90), but never return NaN / Inf
    de = np.nan_to_num(np.asarray(de, dtype=np.float64), nan=0.0, posinf=F32_MAX)
    de = np.minimum(de, F32_MAX)
    dmap = de.astype(np.float32)
    return float(np.mean(de)), float(np.percentile(de, 95)), dmap


# ---------------------------------------------------------------------------------------------
# FLIP


_XMAX: list[float] = []


def _flip_module():
    """flip_evaluator, imported with OpenMP's threads told to sleep when idle (OMP_WAIT_POLICY =
    passive, unless set): with the default busy-waiting, a machine whose cores are busy with other
    work makes FLIP several times slower (0.2 s -> 1-2.7 s per 128 x 128 image measured here, on 2
    busy cores; 0.4 s passive). libgomp reads the variable when it loads, at the first import."""
    import os
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    import flip_evaluator
    return flip_evaluator


def _flip_xmax() -> float:
    """FLIP's tone-mapper constant x_max: it sets start exposure = log2(x_max / Y_max).

    Read back from FLIP itself on a 1x1 white image (Y_max = 1), so it follows the library."""
    if not _XMAX:
        flip_evaluator = _flip_module()
        one = np.ones((1, 1, 3), np.float32)
        _, _, p = flip_evaluator.evaluate(one, one, "HDR", applyMagma=False, computeMeanError=False)
        _XMAX.append(2.0 ** float(p["startExposure"]) * float(luminance(one).max()))
    return _XMAX[0]


def _flip_exposure_range(a: np.ndarray) -> tuple[float, float]:
    """FLIP's own automatic exposure range for ``a`` as a reference (HDR-FLIP, Andersson et al. 2021):

        start = log2(x_max / Y_max),  stop = log2(x_max / max(Y_median, float32 eps))"""
    y = luminance(a).astype(np.float32).ravel()
    ymax = float(y.max())
    ymed = float(np.partition(y, y.size // 2)[y.size // 2])  # FLIP: nth_element at n/2
    xmax = _flip_xmax()
    return math.log2(xmax / ymax), math.log2(xmax / max(ymed, F32_EPS))


def _flip(img, ref) -> tuple[float, np.ndarray, dict]:
    img, ref = as_pair(img, ref)
    check_non_negative(img, "image", "FLIP needs non-negative radiance")
    h, w = ref.shape[:2]
    ymax_ref = float(luminance(ref).max())
    ymax_img = float(luminance(img).max())
    params: dict = {}
    if ymax_ref < _FLIP_BLACK_Y:
        # FLIP would take start = log2(x_max / Y_max) > stop and call exit(-1): pick the range
        # from the image instead, or, when both are black, report zero error.
        if ymax_img < _FLIP_BLACK_Y:
            return 0.0, np.zeros((h, w), np.float32), {"start": None, "stop": None, "count": 0,
                                                        "source": "black"}
        start, stop = _flip_exposure_range(img)
        params = {"startExposure": start, "stopExposure": stop}
        source = "image"
    else:
        source = "reference"
    flip_evaluator = _flip_module()
    fmap, _, used = flip_evaluator.evaluate(
        ref, img, "HDR", applyMagma=False, computeMeanError=False, parameters=params
    )
    fmap = np.asarray(fmap, dtype=np.float32).reshape(h, w)
    if not np.isfinite(fmap).all():  # FLIP hides NaN intermediates by its max; be sure
        raise ValueError("FLIP produced non-finite values (radiance range too large for HDR-FLIP)")
    info = {
        "start": float(used["startExposure"]),
        "stop": float(used["stopExposure"]),
        "count": int(used["numExposures"]),
        "source": source,
    }
    return float(np.mean(fmap, dtype=np.float64)), fmap, info


def flip(img, ref) -> tuple[float, np.ndarray]:
    """HDR-FLIP (Andersson et al. 2021) of ``img`` against ``ref``: returns (mean, map (H, W) float32).

    ``flip_evaluator.evaluate(ref, img, "HDR")`` with its defaults (67 pixels per degree, ACES tone
    mapper, exposures from log2(x_max / Y_max) to log2(x_max / max(Y_median, eps)) of the reference,
    max over exposures). The mean is recomputed here from the map in float64.
    The library exits the process on some inputs and crashes on empty ones, so this validates first
    (ValueError): same (H, W, 3) shape, at least 1x1, finite, non-negative (both images).
    An all-black reference (max luminance < 2 float32 eps) has no exposure range: the range of the
    image is used instead, and if the image is black too the map is all zeros.
    Note: when more than half the reference is black (background), FLIP's stop exposure is about
    24 stops, so it evaluates ~25+ exposures (slower) and weighs faint differences heavily.
    """
    mean, fmap, _ = _flip(img, ref)
    return mean, fmap


# ---------------------------------------------------------------------------------------------
# an exposure scale, a signed map, a combined standard error


def fit_scale(x, y, mask) -> float:
    """The least-squares exposure scale s = sum(x y) / sum(x x) over mask's pixels, all channels
    (1 where it is not a finite positive number): what makes a unitless model's image comparable."""
    xs, ys = np.asarray(x, np.float64)[mask], np.asarray(y, np.float64)[mask]
    xx = float(np.sum(xs * xs))
    s = float(np.sum(xs * ys)) / xx if xx > 0 else 1.0
    return s if math.isfinite(s) and s > 0 else 1.0


def signed_map(a, b, level: float) -> np.ndarray:
    """(H, W) float32 d = (Y(a) - Y(b)) / (Y(b) + 0.01 level): the relative luminance difference,
    ``level`` the scale below which a dark pixel of b does not blow it up."""
    ya, yb = luminance(a), luminance(b)
    return ((ya - yb) / (yb + 0.01 * level)).astype(np.float32)


def combined_stderr(*errs) -> np.ndarray | None:
    """sqrt(sum sigma_i^2) of the standard errors given (None entries are native: 0), float32;
    None where none is given."""
    es = [np.asarray(e, np.float64) for e in errs if e is not None]
    if not es:
        return None
    return np.sqrt(sum(e * e for e in es)).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# everything at once


def summarise(pixel: Mapping[str, np.ndarray], mask: np.ndarray | None) -> dict:
    """The metrics of :func:`compare` over ``mask``'s pixels (all when None), from its per-pixel
    maps: "rel_se", "se", "ciede2000", and "flip" / "z" when present. An empty mask gives None."""
    n = int(mask.sum()) if mask is not None else int(pixel["rel_se"].size)
    mse = masked_mean(pixel["se"], mask)
    fmap, z = pixel.get("flip"), pixel.get("z")
    r = {
        "pixels": n,
        "rel_mse": masked_mean(pixel["rel_se"], mask),
        "rmse": None if mse is None else math.sqrt(mse),
        "ciede2000_mean": masked_mean(pixel["ciede2000"], mask),
        "ciede2000_p95": masked_percentile(pixel["ciede2000"], mask, 95),
        "flip_mean": None if fmap is None else masked_mean(fmap, mask),
    }
    if z is not None:
        r["z_mean"] = masked_mean(z, mask)
        r["z_p99"] = masked_percentile(z, mask, 99)
        v = z if mask is None else z[mask]
        r["z_sentinel_pixels"] = int((v >= Z_SENTINEL).sum())
    return r


def compare(img, ref, stderr=None, buffers: Mapping[str, np.ndarray] | None = None,
            eps: float = REL_MSE_EPS, flip: bool = True,
            extra_regions: Mapping[str, np.ndarray] | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    """All metrics of ``img`` against ``ref``: returns (summary, maps).

    summary (JSON-serialisable; floats, ints, None, never NaN):
        "pixels", "rel_mse", "rmse", "ciede2000_mean", "ciede2000_p95", "flip_mean"
        ("z_mean", "z_p99", "z_sentinel_pixels" if stderr is given): over the whole image;
        "rel_mse_eps": eps; "ciede2000_exposure": k of ciede2000();
        "noise_free" (if stderr is given): :func:`noise_free` over the whole image;
        "flip_exposure": {"start", "stop", "count", "source"} (source: reference | image | black);
        with buffers: "foreground" (the same metrics over object != -1, if "object" is given) and
        "regions": {name: {"pixels": n, same metric keys (None when n == 0)}} in REGIONS order,
        then the ``extra_regions`` masks (which may overlap the others).
    maps (full resolution): "rel_se" (H, W) relative squared error and "se" squared error, averaged
    over channels (float64), "ciede2000", "flip" (H, W) float32, "z" (if stderr: the agreement
    test's z, validation.measure.agreement.z_map, max over channels), and with buffers "region"
    (H, W) int8, the index into REGIONS.
    flip=False skips HDR-FLIP (the slowest metric: ~25 exposures when much of the reference is
    black): "flip_mean" is then None everywhere, "flip_exposure" None and maps has no "flip".
    """
    img, ref = as_pair(img, ref)
    h, w = img.shape[:2]
    k = ciede2000_exposure(ref, img)
    pixel: dict[str, np.ndarray] = {"rel_se": _rel_se_map(img, ref, eps), "se": _se_map(img, ref),
                                    "ciede2000": ciede2000(img, ref, exposure=k)[2]}
    finfo = None
    if flip:
        _, pixel["flip"], finfo = _flip(img, ref)
    if stderr is not None:
        pixel["z"] = z_map(img, ref, stderr).max(axis=2).astype(np.float32)

    summary = summarise(pixel, None)
    summary["rel_mse_eps"] = float(eps)
    summary["ciede2000_exposure"] = float(k)
    summary["flip_exposure"] = finfo
    if stderr is not None:
        summary["noise_free"] = noise_free(img, ref, stderr, eps)
    maps = dict(pixel)
    if buffers is not None:
        masks = regions(buffers, (h, w))
        if "background" in masks:
            summary["foreground"] = summarise(pixel, ~masks["background"])
        summary["regions"] = {name: summarise(pixel, m) for name, m in masks.items()}
        label = np.full((h, w), -1, np.int8)
        for name, m in masks.items():
            label[m] = REGIONS.index(name)
        maps["region"] = label
    for name, m in (extra_regions or {}).items():
        summary.setdefault("regions", {})[name] = summarise(pixel, as_mask(m, (h, w)))
    return summary, maps
