"""Colour per object: each object's mean colour in every render, and its CIEDE2000 against the truth's.

Where colour is the point (a ColorChecker chart, a metamer pair) the error that matters is the
colour of a patch, not of a pixel: per object i, over its interior pixels P_i (the native step-4
object buffer equal to i at the pixel and its four neighbours, so that no edge pixel mixes in the
background), the mean linear RGB

    c_i(a) = sum_{p in P_i} a(p) / |P_i|

of each render a, and dE_i(a) = CIEDE2000(c_i(a), c_i(truth)) with both colours exposed by the one
factor k of validation.measure.metrics.ciede2000_exposure of the truth image (so a white patch has
L* near 100). Averaging first takes the Monte Carlo noise out of the colour (a pixel's own CIEDE2000,
in the image metrics, counts the noise too). A scene of exactly two objects also gets, per render,
the CIEDE2000 between the two objects' colours (``pair``): for a metamer pair, whether the render
tells them apart.
"""
from __future__ import annotations

import numpy as np

from validation.measure import metrics

__all__ = ["interior", "object_colours"]


def interior(ids: np.ndarray, i: int) -> np.ndarray:
    """(H, W) bool: pixels of object i whose four neighbours are object i too."""
    m = ids == i
    out = m.copy()
    out[1:, :] &= m[:-1, :]
    out[:-1, :] &= m[1:, :]
    out[:, 1:] &= m[:, :-1]
    out[:, :-1] &= m[:, 1:]
    out[0, :] = out[-1, :] = False
    out[:, 0] = out[:, -1] = False
    return out


def _name(scene, i: int) -> tuple[str, str | None]:
    o = scene.objects[i]
    kd = scene.material(o.material).diffuse
    spectrum = getattr(kd, "spectrum", None)
    return o.name or o.material, spectrum.name if spectrum is not None else None


def _delta_e(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """CIEDE2000 of the colours a[j] against b[j] ((n, 3) linear RGB), exposed by k."""
    _, _, de = metrics.ciede2000(a[None].astype(np.float32), b[None].astype(np.float32), exposure=k)
    return de[0].astype(np.float64)


def object_colours(scene, renders: dict, order: list[str], object_ids: np.ndarray,
                   scales: dict | None = None) -> dict | None:
    """{"exposure", "objects": [{object, name, spectrum, pixels, rgb: {render: [r, g, b]},
    ciede2000: {render: dE vs truth}}], "pair": {render: dE between the two objects} (two objects
    only)}, renders in ``order`` (ids of ``renders``, the truth first), each times its factor in
    ``scales`` if any (the classic model's fitted exposure); None when no object has an interior pixel."""
    scales = scales or {}
    ids = np.asarray(object_ids)
    truth = renders["truth"].image
    k = metrics.ciede2000_exposure(truth)
    rows, means = [], {rid: [] for rid in order}
    for i in range(len(scene.objects)):
        mask = interior(ids, i)
        n = int(mask.sum())
        if n == 0:
            continue
        name, spectrum = _name(scene, i)
        rows.append({"object": i, "name": name, "spectrum": spectrum, "pixels": n, "rgb": {}, "ciede2000": {}})
        for rid in order:
            c = renders[rid].image[mask].astype(np.float64).mean(axis=0) * scales.get(rid, 1.0)
            means[rid].append(c)
            rows[-1]["rgb"][rid] = [float(x) for x in c]
    if not rows:
        return None
    ref = np.array(means["truth"])
    for rid in order:
        de = _delta_e(np.array(means[rid]), ref, k)
        for row, d in zip(rows, de, strict=True):
            row["ciede2000"][rid] = float(d)
    out = {"exposure": float(k), "objects": rows}
    if len(scene.objects) == 2 and len(rows) == 2:
        out["pair"] = {rid: float(_delta_e(np.array(means[rid][:1]), np.array(means[rid][1:]), k)[0])
                       for rid in order}
    return out
