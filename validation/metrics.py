"""Image-difference metrics between a native HDR image and a reference.

Every image is a numpy array (H, W, 3) of linear Rec. 709 radiance (HDR: values may exceed 1).
``img`` is the native (test) image, ``ref`` the reference (Mitsuba mean), ``stderr`` the reference's
per-pixel standard error. Metrics are computed over the whole image and over named, disjoint
regions derived from the native renderer's auxiliary buffers (see :func:`regions`).

This module is pure numpy + colour-science + flip-evaluator; it never imports mitsuba or drjit.

Conventions
-----------
* Luminance is Rec. 709 ``Y = 0.2126 R + 0.7152 G + 0.0722 B``.
* Bad input (shape mismatch, NaN/Inf, negative radiance where it is not allowed, empty images)
  raises :class:`ValueError` with a message that names the argument and the problem; the command
  line turns it into exit status 2. No function returns NaN or Inf.
* Per-region numbers are the full-image per-pixel maps averaged inside the region; a region with no
  pixels gets ``None`` (JSON ``null``) for every metric.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

__all__ = [
    "REGIONS",
    "REL_MSE_EPS",
    "Z_SENTINEL",
    "ciede2000",
    "ciede2000_exposure",
    "compare",
    "flip",
    "luminance",
    "regions",
    "relative_mse",
    "rmse",
    "zscore",
]

#: eps of :func:`relative_mse`: (img - ref)^2 / (ref^2 + eps), as in Rousselle et al. 2011 / Mitsuba.
REL_MSE_EPS = 1e-2

#: z value given where stderr == 0 but the difference is not (a large, finite "infinitely unlikely").
Z_SENTINEL = 1e6
#: where stderr == 0, a difference |d| <= Z_ZERO_RTOL * |mean| counts as zero (float32 rounding).
Z_ZERO_RTOL = 1e-5

#: CIEDE2000 exposure: the reference's luminance at this percentile (over pixels with Y > 0) maps to 1.
CIEDE_PERCENTILE = 99.0

#: Region names in priority order: a pixel belongs to the first region whose test it passes.
REGIONS = ("background", "silhouette", "unlit", "highlight", "grazing", "rest")
#: "unlit": shadow fraction above this ...
SHADOW_THRESHOLD = 0.5
#: ... or direct (diffuse + specular) luminance <= UNLIT_REL * the image's level (see regions()).
UNLIT_REL = 1e-3
#: "highlight": specular luminance > diffuse luminance and > HIGHLIGHT_REL * the image's level.
HIGHLIGHT_REL = 1e-2
#: "grazing": 0 < n . s < GRAZING_COS.
GRAZING_COS = 0.2

_REC709_Y = np.array([0.2126, 0.7152, 0.0722])
_F32_EPS = float(np.finfo(np.float32).eps)
_F32_MAX = float(np.finfo(np.float32).max)
#: FLIP clamps the reference's median luminance to float32 eps; a reference whose maximum
#: luminance is below this (2 eps, a margin for rounding) is treated as black (see flip()).
_FLIP_BLACK_Y = 2.0 * _F32_EPS


# ---------------------------------------------------------------------------------------------
# input validation


def _as_image(x, name: str) -> np.ndarray:
    """``x`` as a C-contiguous float32 (H, W, 3) array of finite values, else ValueError."""
    try:
        a = np.asarray(x)
    except Exception as e:  # pragma: no cover - exotic inputs
        raise ValueError(f"{name}: not an array ({e})") from None
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"{name}: expected a real numeric array, got dtype {a.dtype}")
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"{name}: expected shape (H, W, 3), got {a.shape}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"{name}: empty image, shape {a.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        a = np.ascontiguousarray(a, dtype=np.float32)
    _check_finite(a, name)
    return a


def _check_finite(a: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name}: {int(bad.sum())} non-finite value(s) (NaN/Inf, or beyond float32 range), "
            f"first at index {idx}"
        )


def _check_non_negative(a: np.ndarray, name: str, why: str = "") -> None:
    neg = a < 0
    if neg.any():
        idx = tuple(int(i) for i in np.argwhere(neg)[0])
        raise ValueError(
            f"{name}: {int(neg.sum())} negative value(s) (min {float(a.min()):.6g}, first at index {idx})"
            + (f"; {why}" if why else "")
        )


def _as_pair(img, ref) -> tuple[np.ndarray, np.ndarray]:
    """Validated (img, ref): same (H, W, 3) shape, finite, ref non-negative."""
    ref = _as_image(ref, "reference")
    img = _as_image(img, "image")
    if img.shape != ref.shape:
        raise ValueError(f"image shape {img.shape} does not match reference shape {ref.shape}")
    _check_non_negative(ref, "reference", "radiance cannot be negative")
    return img, ref


def _as_mask(mask, shape: tuple[int, int]) -> np.ndarray | None:
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.dtype != bool:
        raise ValueError(f"mask: expected a bool array, got dtype {m.dtype}")
    if m.shape != shape:
        raise ValueError(f"mask: shape {m.shape} does not match the image's (H, W) = {shape}")
    return m


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` of (..., 3) linear RGB, in float64."""
    return np.asarray(rgb, dtype=np.float64) @ _REC709_Y


def _masked_mean(pixel_map: np.ndarray, mask: np.ndarray | None) -> float | None:
    v = pixel_map if mask is None else pixel_map[mask]
    return float(np.mean(v, dtype=np.float64)) if v.size else None


def _masked_percentile(pixel_map: np.ndarray, mask: np.ndarray | None, q: float) -> float | None:
    v = pixel_map if mask is None else pixel_map[mask]
    return float(np.percentile(v.astype(np.float64), q)) if v.size else None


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
    img, ref = _as_pair(img, ref)
    if not (eps > 0 and math.isfinite(eps)):
        raise ValueError(f"relative_mse: eps must be a positive finite number, got {eps}")
    m = _as_mask(mask, img.shape[:2])
    v = _masked_mean(_rel_se_map(img, ref, eps), m)
    if v is None:
        raise ValueError("relative_mse: the mask selects no pixels")
    return v


def rmse(img, ref, mask=None) -> float:
    """Root mean squared error over pixels p and channels c:

        RMSE = sqrt( mean_{p,c} (img[p,c] - ref[p,c])^2 )

    in radiance units. ``mask`` (H, W) bool restricts the mean; an empty mask is a ValueError.
    """
    img, ref = _as_pair(img, ref)
    m = _as_mask(mask, img.shape[:2])
    v = _masked_mean(_se_map(img, ref), m)
    if v is None:
        raise ValueError("rmse: the mask selects no pixels")
    return math.sqrt(v)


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
    ref = _as_image(ref, "reference")
    for a in (ref, None if img is None else _as_image(img, "image")):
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
    img, ref = _as_pair(img, ref)
    if exposure is None:
        k = ciede2000_exposure(ref, img)
    else:
        k = float(exposure)
        if not (k > 0 and math.isfinite(k)):
            raise ValueError(f"ciede2000: exposure must be a positive finite number, got {exposure}")
    import colour

    de = colour.delta_E(_to_lab(img, k), _to_lab(ref, k), method="CIE 2000")
    # not expected (finite inputs, k * rgb < 1e90), but never return NaN / Inf
    de = np.nan_to_num(np.asarray(de, dtype=np.float64), nan=0.0, posinf=_F32_MAX)
    de = np.minimum(de, _F32_MAX)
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
    return math.log2(xmax / ymax), math.log2(xmax / max(ymed, _F32_EPS))


def _flip(img, ref) -> tuple[float, np.ndarray, dict]:
    img, ref = _as_pair(img, ref)
    _check_non_negative(img, "image", "FLIP needs non-negative radiance")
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
# z-score against Monte Carlo noise


def zscore(img, mean, stderr) -> np.ndarray:
    """Per-pixel z-score of the native image against the reference's Monte Carlo estimate:

        z[p] = max over channels c of |img[p,c] - mean[p,c]| / stderr[p,c]

    (the max, so a pixel counts as off if any channel is). ``stderr`` is (H, W, 3) or (H, W)
    (one value for all channels), finite and >= 0. Guard where stderr == 0: z = 0 if the difference
    is zero to float32 rounding (|d| <= 1e-5 |mean|), else Z_SENTINEL = 1e6; every z is capped at
    Z_SENTINEL, so the map is finite. Returns (H, W) float32.
    """
    img, mean = _as_pair(img, mean)
    s = np.asarray(stderr)
    if s.ndim == 2:
        s = s[:, :, None]
    if s.ndim != 3 or s.shape[:2] != img.shape[:2] or s.shape[2] not in (1, 3):
        raise ValueError(f"stderr: shape {np.asarray(stderr).shape} does not match image shape {img.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        s = s.astype(np.float64)
    _check_finite(s, "stderr")
    _check_non_negative(s, "stderr", "a standard error cannot be negative")
    s = np.broadcast_to(s, img.shape)
    d = np.abs(img.astype(np.float64) - mean.astype(np.float64))
    zero_d = d <= Z_ZERO_RTOL * np.abs(mean.astype(np.float64))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        z = np.where(s > 0, d / np.where(s > 0, s, 1.0), np.where(zero_d, 0.0, Z_SENTINEL))
    z = np.minimum(np.nan_to_num(z, nan=Z_SENTINEL, posinf=Z_SENTINEL), Z_SENTINEL)
    return z.max(axis=2).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# regions


def _buffer(buffers: Mapping, key: str, shape: tuple[int, int] | None, rgb: bool):
    if key not in buffers or buffers[key] is None:
        return None
    a = np.asarray(buffers[key])
    want = "(H, W, 3)" if rgb else "(H, W)"
    if a.ndim != (3 if rgb else 2) or (rgb and a.shape[2] != 3):
        raise ValueError(f"buffers[{key!r}]: expected shape {want}, got {a.shape}")
    if shape is not None and a.shape[:2] != shape:
        raise ValueError(f"buffers[{key!r}]: shape {a.shape} does not match (H, W) = {shape}")
    if a.dtype != bool and np.issubdtype(a.dtype, np.floating):
        _check_finite(a, f"buffers[{key!r}]")
    return a


def regions(buffers: Mapping[str, np.ndarray], shape: tuple[int, int] | None = None) -> dict[str, np.ndarray]:
    """Disjoint named regions (H, W) bool from the native renderer's auxiliary buffers.

    A pixel goes to the first region of this priority order whose test it passes:

    1. ``silhouette``: the pixel's footprint holds more than one object or the background (first,
       so a pixel that an object covers in part is a silhouette even where its centre misses);
    2. ``background``: object == -1 (needs "object"; reported, but not counted as foreground).
    3. ``unlit``: shadow > 0.5, or Y(diffuse + specular) <= 1e-3 * level (no direct light), where
       level = 99th percentile over foreground pixels of Y(ambient + diffuse + specular).
    4. ``highlight``: Y(specular) > Y(diffuse) and Y(specular) > 1e-2 * level.
    5. ``grazing``: 0 < n_dot_s < 0.2.
    6. ``rest``: everything else (always present).

    Y is Rec. 709 luminance. A region whose buffers are absent is missing from the result (unlit
    needs "shadow" or a direct term; highlight needs "specular", a missing "diffuse" counts as 0;
    grazing needs "n_dot_s"); when "object" is absent, every pixel is foreground. ``shape`` (H, W)
    checks the buffers against an image; otherwise it is taken from the buffers.
    """
    if not isinstance(buffers, Mapping):
        raise ValueError(f"buffers: expected a dict of arrays, got {type(buffers).__name__}")
    shp = tuple(shape) if shape is not None else None
    spec = {"ambient": True, "diffuse": True, "specular": True, "n_dot_s": False, "shadow": False,
            "silhouette": False, "object": False}
    got: dict[str, np.ndarray] = {}
    for key, rgb in spec.items():
        a = _buffer(buffers, key, shp, rgb)
        if a is not None:
            got[key] = a
            shp = a.shape[:2]
    if shp is None:
        raise ValueError("buffers: none of " + ", ".join(spec) + " present, cannot find the image size")

    out: dict[str, np.ndarray] = {}
    free = np.ones(shp, bool)  # pixels not yet assigned

    def take(name: str, test: np.ndarray) -> None:
        m = free & test
        out[name] = m
        free[m] = False

    if "silhouette" in got:
        take("silhouette", got["silhouette"].astype(bool))
    if "object" in got:
        take("background", got["object"] == -1)
    fg = ~out["background"] if "background" in out else np.ones(shp, bool)

    y = {k: luminance(got[k]) for k in ("ambient", "diffuse", "specular") if k in got}
    total = sum(y.values()) if y else None
    level = 0.0
    if total is not None and fg.any():
        level = float(np.percentile(total[fg], 99))
    direct = None
    if "diffuse" in y or "specular" in y:
        direct = y.get("diffuse", 0.0) + y.get("specular", 0.0)
        direct = np.broadcast_to(direct, shp)
    if "shadow" in got or direct is not None:
        unlit = np.zeros(shp, bool)
        if "shadow" in got:
            unlit |= got["shadow"] > SHADOW_THRESHOLD
        if direct is not None:
            unlit |= direct <= UNLIT_REL * level
        take("unlit", unlit)
    if "specular" in y:
        ys, yd = y["specular"], y.get("diffuse", np.zeros(shp))
        take("highlight", (ys > yd) & (ys > HIGHLIGHT_REL * level))
    if "n_dot_s" in got:
        nds = got["n_dot_s"]
        take("grazing", (nds > 0) & (nds < GRAZING_COS))
    take("rest", np.ones(shp, bool))
    return {name: out[name] for name in REGIONS if name in out}


# ---------------------------------------------------------------------------------------------
# everything at once


def _summarise(mask, rel_se, se, de, fmap, z) -> dict:
    n = int(mask.sum()) if mask is not None else int(rel_se.size)
    mse = _masked_mean(se, mask)
    r = {
        "pixels": n,
        "rel_mse": _masked_mean(rel_se, mask),
        "rmse": None if mse is None else math.sqrt(mse),
        "ciede2000_mean": _masked_mean(de, mask),
        "ciede2000_p95": _masked_percentile(de, mask, 95),
        "flip_mean": None if fmap is None else _masked_mean(fmap, mask),
    }
    if z is not None:
        r["z_mean"] = _masked_mean(z, mask)
        r["z_p99"] = _masked_percentile(z, mask, 99)
        v = z if mask is None else z[mask]
        r["z_sentinel_pixels"] = int((v >= Z_SENTINEL).sum())
    return r


def compare(img, ref, stderr=None, buffers: Mapping[str, np.ndarray] | None = None,
            eps: float = REL_MSE_EPS, flip: bool = True) -> tuple[dict, dict[str, np.ndarray]]:
    """All metrics of ``img`` against ``ref``: returns (summary, maps).

    summary (JSON-serialisable; floats, ints, None, never NaN):
        "pixels", "rel_mse", "rmse", "ciede2000_mean", "ciede2000_p95", "flip_mean"
        ("z_mean", "z_p99", "z_sentinel_pixels" if stderr is given): over the whole image;
        "rel_mse_eps": eps; "ciede2000_exposure": k of ciede2000();
        "flip_exposure": {"start", "stop", "count", "source"} (source: reference | image | black);
        with buffers: "foreground" (the same metrics over object != -1, if "object" is given) and
        "regions": {name: {"pixels": n, same metric keys (None when n == 0)}} in REGIONS order.
    maps (full resolution, for false-colour images): "rel_se" (H, W) float32 relative squared error
    averaged over channels (capped at the float32 maximum), "abs_err" (H, W, 3) float32 |img - ref|, "ciede2000", "flip" (H, W)
    float32, "z" (if stderr), and with buffers "region" (H, W) int8, the index into REGIONS.
    flip=False skips HDR-FLIP (the slowest metric: ~25 exposures when much of the reference is
    black): "flip_mean" is then None everywhere, "flip_exposure" None and maps has no "flip".
    """
    img, ref = _as_pair(img, ref)
    h, w = img.shape[:2]
    rel_se = _rel_se_map(img, ref, eps)
    se = _se_map(img, ref)
    k = ciede2000_exposure(ref, img)
    _, _, de = ciede2000(img, ref, exposure=k)
    fmap, finfo = _flip(img, ref)[1:] if flip else (None, None)
    z = None if stderr is None else zscore(img, ref, stderr)

    summary = _summarise(None, rel_se, se, de, fmap, z)
    summary["rel_mse_eps"] = float(eps)
    summary["ciede2000_exposure"] = float(k)
    summary["flip_exposure"] = finfo
    maps: dict[str, np.ndarray] = {
        "rel_se": np.minimum(rel_se, _F32_MAX).astype(np.float32),
        "abs_err": np.abs(img - ref),
        "ciede2000": de,
    }
    if fmap is not None:
        maps["flip"] = fmap
    if z is not None:
        maps["z"] = z
    if buffers is not None:
        masks = regions(buffers, (h, w))
        if "background" in masks:
            summary["foreground"] = _summarise(~masks["background"], rel_se, se, de, fmap, z)
        summary["regions"] = {name: _summarise(m, rel_se, se, de, fmap, z) for name, m in masks.items()}
        label = np.full((h, w), -1, np.int8)
        for name, m in masks.items():
            label[m] = REGIONS.index(name)
        maps["region"] = label
    return summary, maps
