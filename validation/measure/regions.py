"""Regions of an image, from the native renderer's buffers: where the Phong approximation is
measured apart (a silhouette, a shadow, a highlight, light at a grazing angle).

:func:`regions` gives disjoint masks, listed in the order of :data:`REGIONS` (a pixel is assigned
in another, silhouette first: see :func:`regions`);
:func:`shadow_region` gives ``shadow``, which overlaps them, and :func:`medium_regions` the parts
of medium-filled objects where subsurface transport differs most from a Lambertian stand-in (they
overlap the others too). :data:`REGION_TEXT` says in words what
each one is (the report quotes it).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from validation.measure.images import check_finite, luminance

__all__ = ["REGIONS", "REGION_TEXT", "regions", "shadow_region", "medium_regions", "MEDIUM_REGIONS",
           "SHADOW_THRESHOLD", "UNLIT_REL", "HIGHLIGHT_REL", "GRAZING_COS", "SHADOW_BUFFER_MIN", "THIN_MFP"]

#: Region names in the order they are listed (metrics.json, the tables, the pages). A pixel is
#: assigned in another order, to the first of silhouette, background, unlit, highlight, grazing,
#: rest whose test it passes (regions()): a silhouette pixel whose centre misses every object is
#: a silhouette, not background.
REGIONS = ("background", "silhouette", "unlit", "highlight", "grazing", "rest")
#: "unlit": shadow fraction above this ...
SHADOW_THRESHOLD = 0.5
#: ... or direct (diffuse + specular) luminance <= UNLIT_REL * the image's level (see regions()).
UNLIT_REL = 1e-3
#: "highlight": specular luminance > diffuse luminance and > HIGHLIGHT_REL * the image's level.
HIGHLIGHT_REL = 1e-2
#: "grazing": 0 < n . s < GRAZING_COS.
GRAZING_COS = 0.2
#: "shadow": the native shadow buffer above this (or a dark step in Mitsuba, see shadow_region()).
SHADOW_BUFFER_MIN = 0.05
#: "medium_thin": a chord shorter than this many transport mean free paths 1 / sigma_t'.
THIN_MFP = 8.0
MEDIUM_REGIONS = ("medium_lit", "medium_terminator", "medium_dark", "medium_thin")

REGION_TEXT = {
    "background": "no object in the pixel's centre sample",
    "silhouette": "the pixel's footprint holds more than one object or the background",
    "unlit": "in shadow (shadow > 0.5) or no direct light",
    "highlight": "the specular term dominates the diffuse term",
    "grazing": "light at a grazing angle, 0 < n . s < 0.2",
    "rest": "everything else",
    "shadow": "either renderer shows the pixel (partly) in shadow (overlaps the regions above)",
    "medium_lit": "a medium-filled object, lit side: n . s >= 0.2",
    "medium_terminator": "a medium-filled object near the terminator: 0 < n . s < 0.2",
    "medium_dark": "a medium-filled object facing away from every light (n . s = 0): lit only through the medium",
    "medium_thin": f"a medium-filled object whose chord along the view ray is under {THIN_MFP:g} transport mean "
                   "free paths (light can pass through)",
}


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
        check_finite(a, f"buffers[{key!r}]")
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


def shadow_region(buffers, unshadowed, m3, s3) -> np.ndarray:
    """(H, W) bool: the pixels that either renderer shows (partly) in shadow,

        shadow = foreground & (shadow buffer > 0.05  |  Y(U) - Y(m3) > 0.1 Y(U) + 4 sigma_Y(m3)),

    U being the native image with shadows forced off, m3 the Mitsuba image of the same BRDF and
    sigma its standard error (s3; None counts as 0)."""
    fg = np.asarray(buffers["object"]) >= 0
    yu, ym = luminance(unshadowed), luminance(m3)
    sy = luminance(s3) if s3 is not None else 0.0
    dark = (yu - ym) > 0.1 * yu + 4.0 * sy
    return fg & ((np.asarray(buffers["shadow"]) > SHADOW_BUFFER_MIN) | dark)


def medium_regions(buffers, scene, objects: list[int], chord=None) -> dict[str, np.ndarray]:
    """Overlapping (H, W) masks over the objects (indices) whose material has an interior medium:

        medium_lit        = on & (n_dot_s >= GRAZING_COS)
        medium_terminator = on & (0 < n_dot_s < GRAZING_COS)
        medium_dark       = on & (n_dot_s == 0)
        medium_thin       = on & (chord * sigma_t' < THIN_MFP)      (when ``chord`` is given)

    ``on``: the pixel's object is one of them and the pixel is no silhouette; n_dot_s the native
    step-4 buffer (the largest max(0, n . s) over the lights); chord the length (m) of the view
    ray's chord through the object (validation.mitsuba.probe.chord_lengths); sigma_t' =
    sigma_a + sigma_s (1 - g), the object's medium's reduced extinction averaged over RGB."""
    obj = np.asarray(buffers["object"])
    on = np.isin(obj, list(objects)) & ~np.asarray(buffers.get("silhouette", np.zeros(obj.shape, bool)), bool)
    nds = np.asarray(buffers["n_dot_s"])
    out = {"medium_lit": on & (nds >= GRAZING_COS), "medium_terminator": on & (nds > 0) & (nds < GRAZING_COS),
           "medium_dark": on & (nds <= 0)}
    if chord is not None:
        extinction = np.zeros(obj.shape)
        for i in objects:
            m = scene.material(scene.objects[i].material).interior
            reduced = np.mean([a + s_ * (1.0 - m.g) for a, s_ in zip(m.sigma_a, m.sigma_s, strict=True)])
            extinction[obj == i] = reduced
        out["medium_thin"] = on & (np.asarray(chord) > 0) & (np.asarray(chord) * extinction < THIN_MFP)
    return out
