"""Numerical stability of a scene's renders: finite, non-negative, continuous, float64-accurate,
and a Mitsuba reference that can be trusted pixel by pixel.

    result = stability.check(scene, frames, reference)     # one scene
    result["checks"]   # [{"name", "what", "passed", "worst", "limit"}, ...]
    result["passed"], result["verdict"]                    # all passed; "pass" | "fail"

The checks, each with the worst value seen and the limit it is held to (``passed`` is None for an
informational row):

- ``native finite`` / ``native non-negative`` (per frame given, and for every shading and model of
  the checker's own renders): the image and its ambient, diffuse and specular buffers. The
  renderer maps a non-finite pixel to 0 on its way out, so a NaN can only be seen in the buffers:
  they are checked before that. Worst: the number of bad values / the most negative one.
- ``float64 <shading> <model>``: the native float32 image (k = 1, shadow maps off) against a
  plain float64 numpy evaluation of the same model on the triangle each pixel sees
  (tests/numpy_model.py, found beside the package in a source checkout; skipped, with a note,
  when it is not there). Worst: max |x32 - x64| / (rtol |x64| + atol max |x64|); passes at <= 1.
  ``rtol`` / ``atol`` are 2e-4 / 2e-5 unless :data:`FLOAT64_TOLERANCE` states more, with the
  reason (an exponent that multiplies rounding by alpha, positions 2 km from the eye, ...).
- ``reference finite`` / ``reference non-negative`` / ``reference fireflies`` (per reference
  given): see :func:`fireflies`. A reference that failed to render (validation.reference raises
  ReferenceError on NaN / Inf) is passed as ``reference_error`` and reported as a failed check.
- ``reference precision: ...`` (informational): where Mitsuba's float32 arithmetic limits the
  reference (:func:`reference_limits`): its absolute ray offset against the scene's size, its
  float32 world coordinates, its float32 spot-cone angle.
- the scene's own checks (:data:`CASES`, by scene name, for scenes/hard/): continuity where the
  physics is continuous (a light crossing the horizon, the edge of a spot cone, d -> 0),
  invariance (scale, translation, coincident lights, an up vector near the view), coverage
  (every sample covered exactly once under degenerate, sliver and sub-pixel triangles).

Scenes the loader refuses (scenes/hard/refused/) are checked by :func:`check_refused`: refused
with a one-line ``phong.SceneError`` that names the file and the key, never a NaN image.

``phong-validate run`` calls :func:`scene_result_hook` for every scene (validation/run.py) and
puts the result under the scene's ``"stability"`` entry; templates/stability.html renders it.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np

import phong
from phong import camera as cam_mod
from phong import geometry
from phong.materials import phong_params
from phong.scene import (AreaLight, DirectionalLight, PointLight, Scene, SceneError,
                         SpotLight)

__all__ = ["Check", "check", "check_refused", "refused_cases", "scene_result_hook", "fireflies",
           "firefly_report", "trusted_pixels", "reference_checks", "native_checks", "float64_checks",
           "rescaled", "reference_limits", "CASES", "FLOAT64_TOLERANCE", "FIREFLY_Z", "FIREFLY_DOMINANCE", "EPS32"]

#: float32 unit roundoff
EPS32 = 2.0 ** -24
#: a firefly is at least this many neighbourhood standard errors above its neighbourhood's median
FIREFLY_Z = 10.0
#: ... and its own standard error is at least this share of its value (a few samples carry it)
FIREFLY_DOMINANCE = 0.5
#: the float64 check's default tolerance: |x32 - x64| <= rtol |x64| + atol max|x64|
RTOL, ATOL = 2e-4, 2e-5


@dataclass
class Check:
    """One row of the stability table."""
    name: str
    what: str
    passed: bool | None          # None: informational / skipped
    worst: float | None = None
    limit: float | None = None
    note: str = ""

    def as_dict(self) -> dict:
        d = {"name": self.name, "what": self.what, "passed": None if self.passed is None else bool(self.passed),
             "worst": _json_number(self.worst), "limit": _json_number(self.limit)}
        if self.note:
            d["note"] = self.note
        return d


def _json_number(x):
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "Inf" if x > 0 else "-Inf"
    return x


# --------------------------------------------------------------------------- references

def _neighbours(a: np.ndarray) -> np.ndarray:
    """(8, H, W) the 8 neighbours of every pixel of a (H, W) array, NaN beyond the border."""
    H, W = a.shape
    p = np.pad(a.astype(np.float64), 1, constant_values=np.nan)
    return np.stack([p[1 + dy:1 + dy + H, 1 + dx:1 + dx + W]
                     for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx])


def _nanmedian(a: np.ndarray, axis: int = 0) -> np.ndarray:
    with np.errstate(all="ignore"):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmedian(a, axis=axis)


def _floor(m0: np.ndarray) -> float:
    lit = m0[m0 > 0]
    return 1e-2 * float(np.percentile(lit, 99)) if lit.size else 1e-300


def fireflies(mean, stderr, *, z: float = FIREFLY_Z, dominance: float = FIREFLY_DOMINANCE) -> np.ndarray:
    """(H, W) bool: the reference pixels that are fireflies.

    Per channel c, with m the mean and s the standard error, over the 8-neighbourhood N(p):

        excess    = m(p) - median_N m
        scale     = max(median_N s, 1e-2 P99(m))         the neighbourhood's standard error
        firefly   = excess > z scale  and  s(p) >= dominance m(p)

    P99(m) is the 99th percentile of the image's nonzero finite means: a neighbourhood whose
    samples all agreed (s = 0: background, shadow) still needs an excess of z % of the image's
    bright level, so that a pixel too faint to move any metric is not called a firefly.
    The first condition is "isolated and many standard errors above its neighbourhood". The
    second tells a firefly from a small bright feature (a sharp highlight): when one sample of N
    carries a pixel, its standard error is as large as its mean (s / m -> 1; k samples: ~1 / sqrt k),
    while a pixel whose samples agree has s << m. Its own error bar cannot be trusted, so the
    neighbourhood's stands in. A pixel is a firefly when any channel is. NaN / Inf pixels are not
    fireflies (see :func:`firefly_report`, which counts them apart).
    """
    m = np.asarray(mean, dtype=np.float64)
    s = np.asarray(stderr, dtype=np.float64)
    if m.ndim == 2:
        m, s = m[..., None], s[..., None]
    if s.shape != m.shape:
        s = np.broadcast_to(s, m.shape)
    finite = np.isfinite(m) & np.isfinite(s)
    m0, s0 = np.where(finite, m, 0.0), np.where(finite, s, 0.0)
    floor = _floor(m0)
    out = np.zeros(m.shape[:2], dtype=bool)
    for c in range(m.shape[2]):
        mc = np.where(finite[..., c], m0[..., c], np.nan)
        sc = np.where(finite[..., c], s0[..., c], np.nan)
        med = _nanmedian(_neighbours(mc))
        scale = np.maximum(np.nan_to_num(_nanmedian(_neighbours(sc)), nan=0.0), floor)
        med = np.nan_to_num(med, nan=0.0)
        excess = m0[..., c] - med
        out |= finite[..., c] & (excess > z * scale) & (s0[..., c] >= dominance * m0[..., c]) & (m0[..., c] > 0)
    return out


def firefly_report(mean, stderr, **kw) -> dict:
    """Counts and where: {"nonfinite", "negative", "fireflies", "worst_excess" (in neighbourhood
    standard errors), "pixels": [[x, y], ...] (up to 20), "mask": (H, W) bool of untrusted pixels}."""
    m = np.asarray(mean, dtype=np.float64)
    s = np.asarray(stderr, dtype=np.float64)
    nonfinite = ~(np.isfinite(m) & np.isfinite(s))
    nonfinite = nonfinite.any(-1) if nonfinite.ndim == 3 else nonfinite
    mf = np.where(np.isfinite(m), m, 0.0)
    negative = (mf < 0).any(-1) if mf.ndim == 3 else mf < 0
    ff = fireflies(m, s, **kw)
    worst = 0.0
    if ff.any():
        mm = mf if mf.ndim == 3 else mf[..., None]
        ss = np.where(np.isfinite(s), s, 0.0)
        ss = ss if ss.ndim == 3 else ss[..., None]
        floor = _floor(mm)
        for c in range(mm.shape[2]):
            med = np.nan_to_num(_nanmedian(_neighbours(mm[..., c])), nan=0.0)
            sc = np.maximum(np.nan_to_num(_nanmedian(_neighbours(ss[..., c])), nan=0.0), floor)
            worst = max(worst, float(((mm[..., c] - med) / sc)[ff].max()))
    ys, xs = np.nonzero(ff | nonfinite)
    return {"nonfinite": int(nonfinite.sum()), "negative": int(negative.sum()), "fireflies": int(ff.sum()),
            "worst_excess": worst, "pixels": [[int(x), int(y)] for x, y in zip(xs[:20], ys[:20])],
            "mask": ff | nonfinite | negative}


def trusted_pixels(mean, stderr, **kw) -> np.ndarray:
    """(H, W) bool: the pixels a metric may average: finite, non-negative, not a firefly. Pass it
    as ``mask`` to validation.consistency.agreement (and to metrics) so that no firefly, NaN or
    Inf is averaged into a number silently; report how many were left out."""
    return ~firefly_report(mean, stderr, **kw)["mask"]


def _mean_stderr(ref):
    if hasattr(ref, "mean") and not callable(ref.mean):
        return np.asarray(ref.mean), np.asarray(ref.stderr)
    if hasattr(ref, "image"):                     # a validation.divergence.Render
        return np.asarray(ref.image), np.asarray(ref.stderr)
    if isinstance(ref, tuple) and len(ref) == 2:
        return np.asarray(ref[0]), np.asarray(ref[1])
    raise TypeError(f"reference: expected a Reference, a Render or (mean, stderr), got {type(ref).__name__}")


def reference_checks(reference, label: str = "reference") -> list[Check]:
    """Finite, non-negative, no fireflies, for one Mitsuba reference (mean and stderr)."""
    mean, stderr = _mean_stderr(reference)
    if stderr is None:
        stderr = np.zeros_like(mean)
    rep = firefly_report(mean, stderr)
    where = f"; first at (x, y) = {tuple(rep['pixels'][0])}" if rep["pixels"] else ""
    finite_m = np.where(np.isfinite(mean), mean, 0.0)
    return [
        Check(f"{label} finite", "every pixel of the Mitsuba mean and standard error is finite (pixels)",
              rep["nonfinite"] == 0, rep["nonfinite"], 0, where if rep["nonfinite"] else ""),
        Check(f"{label} non-negative", "no negative radiance in the Mitsuba mean (most negative value)",
              rep["negative"] == 0, float(min(0.0, finite_m.min(initial=0.0))), 0.0),
        Check(f"{label} fireflies",
              f"no isolated pixel > {FIREFLY_Z:g} neighbourhood standard errors above its neighbours and carried by a "
              f"few samples (stderr >= {FIREFLY_DOMINANCE:g} x value); found pixels are left out of the metrics "
              "(worst: excess in standard errors)",
              rep["fireflies"] == 0, rep["worst_excess"], FIREFLY_Z,
              (f"{rep['fireflies']} firefly pixel(s){where}" if rep["fireflies"] else "")),
    ]


#: Mitsuba 3's ray offset: a ray leaving p starts (1 + max|p|) x this along the normal
MITSUBA_RAY_EPSILON = 1500 * 2.0 ** -24


def reference_limits(scene: Scene) -> list[Check]:
    """Where Mitsuba's own float32 arithmetic limits the reference (informational rows; the note
    says when the limit bites and the reference cannot be trusted there):

    - ray offset: Mitsuba starts a shadow ray (1 + max|p|) 8.9e-5 m off the surface (its
      RayEpsilon, absolute in world units): against the smallest object's size;
    - world precision: Mitsuba's vertices and hits are float32 world coordinates, ulp(max|p|)
      apart: against the smallest triangle edge;
    - spot cone: its falloff needs theta from a float32 cos theta, good to sqrt(2 eps32) =
      3.5e-4 rad (0.02 degrees): against the narrower of cutoff and cutoff - beam (beam < cutoff).
    """
    geo = geometry.scene_geometry(scene)
    pts = [geo.positions] + [np.asarray([getattr(L, "position", getattr(L, "center", (0, 0, 0)))], float)
                             for L in scene.lights if not isinstance(L, DirectionalLight)]
    reach = float(max(np.abs(p).max() for p in pts))
    sizes = [float(np.linalg.norm(np.ptp(m.positions, axis=0))) for m in geo.meshes]
    smallest = max(min(sizes), 1e-300)
    offset = (1 + reach) * MITSUBA_RAY_EPSILON
    q = geo.positions[geo.faces]
    edge = float(np.sqrt(np.min(np.einsum("ij,ij->i", q[:, 1] - q[:, 0], q[:, 1] - q[:, 0]))))
    ulp = float(np.spacing(np.float32(reach)))
    rows = [Check("reference precision: ray offset", f"Mitsuba offsets rays by (1 + max|p|) x {MITSUBA_RAY_EPSILON:.3g} "
                  f"= {offset:.3g} m; worst: that / the smallest object ({smallest:.3g} m)", None, offset / smallest,
                  1e-2, "Mitsuba's shadows are not trustworthy here" if offset > 1e-2 * smallest else ""),
            Check("reference precision: world coordinates", f"Mitsuba's float32 world coordinates are {ulp:.3g} m apart "
                  f"at {reach:.3g} m; worst: that / the shortest edge ({edge:.3g} m)", None, ulp / max(edge, 1e-300),
                  1e-3, "Mitsuba's float32 coordinates do not resolve the shortest edges here" if ulp > 1e-3 * edge else "")]
    spots = [L for L in scene.lights if isinstance(L, SpotLight)]
    if spots:
        res = math.degrees(math.sqrt(2 * EPS32))
        narrow = min(min(L.cutoff, L.cutoff - L.beam if L.beam < L.cutoff else L.cutoff) for L in spots)
        rows.append(Check("reference precision: spot cone", f"Mitsuba resolves a spot's angle to {res:.2g} degrees "
                          f"(float32 acos); worst: that / the narrowest cone feature ({narrow:.3g} degrees)", None,
                          res / narrow, 1e-2, "Mitsuba's cone edge is not trustworthy here" if res > 1e-2 * narrow else ""))
    return rows


# --------------------------------------------------------------------------- native frames

def _image_and_terms(frame):
    if isinstance(frame, np.ndarray):
        return frame, {}
    if hasattr(frame, "buffers") and hasattr(frame, "image") and isinstance(getattr(frame, "buffers"), dict):
        return frame.image, {k: frame.buffers[k] for k in ("ambient", "diffuse", "specular") if k in frame.buffers}
    if hasattr(frame, "image"):                   # a validation.divergence.Render
        return np.asarray(frame.image), {}
    raise TypeError(f"frame: expected a phong.Frame or an image, got {type(frame).__name__}")


def native_checks(frames: Mapping[str, object] | Iterable, prefix: str = "native") -> list[Check]:
    """Finite and non-negative images and term buffers (ambient, diffuse, specular)."""
    items = frames.items() if isinstance(frames, Mapping) else enumerate(frames)
    nonfinite, negative, worst_neg, where = 0, 0, 0.0, []
    n = 0
    for label, frame in items:
        image, terms = _image_and_terms(frame)
        for name, a in [("image", image)] + list(terms.items()):
            a = np.asarray(a, dtype=np.float64)
            bad = int((~np.isfinite(a)).sum())
            neg = a[np.isfinite(a) & (a < 0)]
            nonfinite += bad
            negative += int(neg.size)
            if neg.size:
                worst_neg = min(worst_neg, float(neg.min()))
            if bad or neg.size:
                where.append(f"{label}:{name}")
            n += 1
    note = ", ".join(dict.fromkeys(where)) if where else ""
    return [Check(f"{prefix} finite", f"no NaN / Inf in the images nor in their ambient, diffuse, specular buffers "
                  f"({n} arrays; worst: bad values)", nonfinite == 0, nonfinite, 0, note),
            Check(f"{prefix} non-negative", "no negative value in the images nor in their term buffers "
                  "(worst: most negative)", negative == 0, worst_neg, 0.0, note)]


# --------------------------------------------------------------------------- float64 model

_ORACLE = None


def _oracle():
    """tests/numpy_model.py (a source checkout), or None."""
    global _ORACLE
    if _ORACLE is None:
        _ORACLE = False
        mod = sys.modules.get("tests.numpy_model")
        if mod is None:
            path = Path(__file__).resolve().parents[1] / "tests" / "numpy_model.py"
            if path.is_file():
                spec = importlib.util.spec_from_file_location("phong_stability_numpy_model", path)
                mod = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(mod)
        _ORACLE = mod or False
    return _ORACLE or None


def without_shadows(scene: Scene) -> Scene:
    return dataclasses.replace(scene, effects=dataclasses.replace(scene.effects, shadows=False))


#: per scene name, or "name/shading": (rtol, atol, share of pixels allowed beyond it, why).
#: The defaults (RTOL, ATOL, none) hold elsewhere.
FLOAT64_TOLERANCE: dict[str, tuple[float, float, float, str]] = {
    "million-triangles/flat": (2e-2, 5e-4, 0.0, "flat takes the face normal of float32 eye-relative vertices: on "
                               "3 mm triangles 3 m from the eye it carries ~1.2e-4 rad, so n . s moves by that much "
                               "and the lobe (r . b)^40 by 2 x 40 x tan(angle) x 1.2e-4 relative"),
    "subpixel-triangles/flat": (1e-2, 2e-4, 0.0, "flat takes the face normal of float32 eye-relative vertices: on "
                                "6 mm triangles 3 m from the eye it carries ~6e-5 rad (n . s and the lobe move "
                                "with it)"),
    "exponent-10000": (5e-3, 2e-5, 0.0, "pow(r . b, 10000) multiplies the float32 rounding of r . b (~2.4e-7) "
                       "by alpha: 2.4e-3 relative at the highlight"),
    "exponent-0": (2e-4, 2e-5, 0.01, "max(0, r . b)^0 is a step at r . b = 0: where float32 rounding puts a "
                   "sample on the other side, the pixel jumps by ks / pi E cos (up to 1% of pixels)"),
    "fov-0.1": (3e-2, 1e-2, 0.0, "the sphere is 2 km from the eye: float32 eye-relative vertices are 1.2e-4 m apart "
                "on 0.075 m triangles, so face normals (flat) carry up to 1.6e-3 rad, barycentrics (Phong, Gouraud) "
                "1.5e-3: n . s moves by that much "
                "(an absolute error, large relative to n . s near the terminator) and the lobe (r . b)^30 by "
                "2 x 30 x tan(angle) x 1.6e-3 relative"),
    "light-near-surface": (2e-3, 2e-5, 0.0, "the light is 1e-4 m from the plane and 3 m from the eye: s = (x - p) / d "
                           "loses eps32 |p - eye| / d ~ 3e-3 of its length near the light's foot"),
    "spot-beam-equals-cutoff": (2e-4, 2e-5, 0.01, "the step at theta = cutoff: float32 may put a sample on the "
                                "other side (up to 1% of pixels)"),
}


def float64_checks(scene: Scene, shadings=("phong", "gouraud", "flat"), models=("physical", "classic"),
                   renderer=None) -> list[Check]:
    """The float32 native image against the float64 numpy model, shadow maps off (the model has
    none), k = 1, for each shading and model."""
    oracle = _oracle()
    if oracle is None:
        return [Check("float64 model", "float32 native against a float64 numpy evaluation", None,
                      note="skipped: tests/numpy_model.py is not beside this installation")]
    s = without_shadows(scene)
    r = renderer or phong.Renderer(s)
    out = []
    for shading in shadings:
        rtol, atol, share, why = FLOAT64_TOLERANCE.get(
            f"{scene.name}/{shading}", FLOAT64_TOLERANCE.get(scene.name, (RTOL, ATOL, 0.0, "")))
        for model in models:
            f = r.render(shading, model, 1, buffers=True)
            with np.errstate(all="ignore"):
                expected = oracle.shade(s, f.buffers["triangle"], shading, model)
            x = f.image.astype(np.float64)
            scale = float(np.nanmax(np.abs(expected), initial=0.0))
            tol = rtol * np.abs(expected) + atol * scale
            with np.errstate(all="ignore"):
                ratio = np.where(tol > 0, np.abs(x - expected) / np.where(tol > 0, tol, 1.0),
                                 np.where(np.abs(x - expected) > 0, np.inf, 0.0))
            ratio = np.where(np.isfinite(expected), ratio, np.inf).max(-1)
            lit = (f.buffers["triangle"] >= 0)
            beyond = int((ratio > 1).sum())
            allowed = int(math.floor(share * max(int(lit.sum()), 1)))
            worst = float(ratio.max()) if ratio.size else 0.0
            what = (f"{shading} / {model}: |x32 - x64| <= {rtol:g} |x64| + {atol:g} max|x64| (worst: error / tolerance)"
                    + (f"; {why}" if why else ""))
            note = f"{beyond} pixel(s) beyond the tolerance, {allowed} allowed" if beyond else ""
            out.append(Check(f"float64 {shading} {model}", what, beyond <= allowed, worst, 1.0, note))
    return out


# --------------------------------------------------------------------------- scene transforms

def _map_vec(v, f, o):
    return None if v is None else tuple(float(x) * f + oo for x, oo in zip(v, o))


def rescaled(scene: Scene, factor: float = 1.0, offset=(0.0, 0.0, 0.0)) -> Scene:
    """The scene with every length times ``factor`` and every position moved by ``offset``;
    point and spot intensities times factor^2, so that every radiance stays the same (primitive
    objects only: a mesh file's vertices cannot be scaled here)."""
    o = tuple(float(x) for x in offset)
    z = (0.0, 0.0, 0.0)
    c = scene.camera
    cam = dataclasses.replace(c, eye=_map_vec(c.eye, factor, o), target=_map_vec(c.target, factor, o))
    objs = []
    for ob in scene.objects:
        if ob.shape == "mesh":
            raise ValueError("rescaled: mesh objects are not supported")
        kw = {"center": _map_vec(ob.center, factor, o)}
        for k in ("radius", "height", "major_radius", "minor_radius"):
            if getattr(ob, k, None) is not None:
                kw[k] = getattr(ob, k) * factor
        if getattr(ob, "size", None) is not None:
            kw["size"] = tuple(x * factor for x in ob.size)
        t = ob.transform
        kw["transform"] = dataclasses.replace(t, translate=_map_vec(t.translate, factor, z))
        objs.append(dataclasses.replace(ob, **kw))
    lights = []
    for L in scene.lights:
        if isinstance(L, PointLight):
            L = dataclasses.replace(L, position=_map_vec(L.position, factor, o),
                                    intensity=tuple(x * factor ** 2 for x in L.intensity))
        elif isinstance(L, SpotLight):
            L = dataclasses.replace(L, position=_map_vec(L.position, factor, o), target=_map_vec(L.target, factor, o),
                                    intensity=tuple(x * factor ** 2 for x in L.intensity))
        elif isinstance(L, AreaLight):
            kw = {"center": _map_vec(L.center, factor, o)}
            if L.size is not None:
                kw["size"] = tuple(x * factor for x in L.size)
            if L.radius is not None:
                kw["radius"] = L.radius * factor
            L = dataclasses.replace(L, **kw)
        lights.append(L)
    return dataclasses.replace(scene, camera=cam, objects=tuple(objs), lights=tuple(lights))


def _with_lights(scene, lights) -> Scene:
    return dataclasses.replace(scene, lights=tuple(lights))


def _render(scene, shading="phong", model="physical", k=1, buffers=False, **kw):
    return phong.Renderer(scene).render(shading, model, k, buffers=buffers, **kw)


def _brdf_max(scene) -> float:
    """max over materials and channels of kd / pi + ks (alpha + 2) / (2 pi): f <= this."""
    best = 0.0
    for m in scene.materials:
        p = phong_params(m)
        best = max(best, max(p.kd) / math.pi + max(p.ks) * (p.alpha + 2) / (2 * math.pi))
    return best


def _rel_diff(a, b) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    scale = max(float(np.abs(b).max(initial=0.0)), 1e-300)
    return float(np.abs(a - b).max(initial=0.0) / scale)


# --------------------------------------------------------------------------- the catalogue's own checks

def _grazing(scene: Scene) -> list[Check]:
    """The directional light swept through the horizon: the physical image moves by at most
    f_max E |delta(n . s)| per step; the classic specular term may jump (the model is not continuous)."""
    (L,) = [l for l in scene.lights if isinstance(l, DirectionalLight)]
    d = np.asarray(L.direction, np.float64)
    horiz = np.array([d[0], 0.0, d[2]])
    horiz /= np.linalg.norm(horiz)
    E = max(L.irradiance)
    steps = np.linspace(-3e-5, 3e-5, 13)       # elevations (rad) through 0
    imgs = []
    for e in steps:
        dd = horiz * math.cos(e) + np.array([0.0, -math.sin(e), 0.0])
        imgs.append(_render(_with_lights(scene, [dataclasses.replace(L, direction=tuple(dd))])).image)
    jumps = [float(np.abs(b.astype(np.float64) - a).max()) for a, b in zip(imgs, imgs[1:])]
    de = float(steps[1] - steps[0])
    bound = _brdf_max(scene) * E * abs(math.sin(de)) * 1.001 + 1e-7 * max(float(np.abs(i).max()) for i in imgs)
    below = max(float(np.abs(i).max()) for i, e in zip(imgs, steps) if e <= 0)
    return [
        Check("horizon continuity", f"the light swept through the horizon in steps of {de:.1e} rad: the physical image "
              "moves by at most f_max E sin(step) per step (worst: largest change)", max(jumps) <= bound,
              max(jumps), bound),
        Check("below the horizon", "with n . s <= 0 nothing is lit (worst: largest value)", below == 0.0, below, 0.0),
    ]


def _light_descends(scene: Scene) -> list[Check]:
    """A point light lowered towards the plane: finite, and never above the analytic peak f_max I / h^2."""
    (L,) = [l for l in scene.lights if isinstance(l, PointLight)]
    I = max(L.intensity)
    worst_ratio, bad = 0.0, 0
    for h in (1e-2, 1e-4, 1e-6, 1e-8, 0.0):
        pos = (L.position[0], h, L.position[2])
        f = _render(_with_lights(scene, [dataclasses.replace(L, position=pos)]), buffers=True)
        terms = sum(f.buffers[k].astype(np.float64) for k in ("ambient", "diffuse", "specular"))
        bad += int((~np.isfinite(terms)).sum()) + int((terms < 0).sum())
        if h > 0:
            worst_ratio = max(worst_ratio, float(terms.max()) / (_brdf_max(scene) * I / h ** 2))
    return [Check("light descends to the surface", "the light at heights 1e-2 ... 1e-8, 0 m: every term finite and "
                  "non-negative, the peak at most f_max I / h^2 (worst: peak / bound)", bad == 0 and worst_ratio <= 1.0,
                  worst_ratio, 1.0, f"{bad} bad value(s)" if bad else "")]


def _black(what: str) -> Callable[[Scene], list[Check]]:
    def run(scene: Scene) -> list[Check]:
        worst = 0.0
        for shading in ("phong", "gouraud", "flat"):
            worst = max(worst, float(_render(scene, shading).image.max()))
        return [Check("black", what + " (worst: brightest pixel, every shading)", worst == 0.0, worst, 0.0)]
    return run


def _invariance(factor: float, offset) -> Callable[[Scene], list[Check]]:
    def run(scene: Scene) -> list[Check]:
        unit = rescaled(scene, factor, offset)
        out = []
        for shading in ("phong", "gouraud", "flat"):
            a, b = _render(scene, shading).image, _render(unit, shading).image
            d = _rel_diff(a, b)
            out.append(Check(f"invariance {shading}", "the image equals that of the unit scene at the origin "
                             "(radiance is invariant; worst: max |difference| / max)", d <= 1e-4, d, 1e-4))
        return out
    return run


def _coincident(scene: Scene) -> list[Check]:
    seen, single = [], []
    for L in scene.lights:
        if L not in seen:
            seen.append(L)
            single.append(L)
    one = _render(_with_lights(scene, single), buffers=True)
    two = _render(scene, buffers=True)
    d = _rel_diff(two.image, 2 * one.image.astype(np.float64))
    sh = float(np.abs(two.buffers["shadow"] - one.buffers["shadow"]).max())
    return [Check("light adds", "the image is twice that of one light of each pair (worst: max |difference| / max)",
                  d <= 1e-5, d, 1e-5),
            Check("coincident shadow maps", "the shadowed share is the same with one light or two of each "
                  "(worst: max difference)", sh <= 1e-6, sh, 1e-6)]


def _up_vector(scene: Scene) -> list[Check]:
    c = scene.camera
    d = np.subtract(c.target, c.eye)
    d = d / np.linalg.norm(d)
    up = np.asarray(c.up, np.float64)
    perp = up - (up @ d) * d
    clean = dataclasses.replace(scene, camera=dataclasses.replace(c, up=tuple(perp / np.linalg.norm(perp))))
    diff = _rel_diff(_render(scene).image, _render(clean).image)
    return [Check("up vector", "the image equals that with the up vector's component perpendicular to the view "
                  "(worst: max |difference| / max)", diff <= 1e-5, diff, 1e-5)]


def _thin_image(axis: int) -> Callable[[Scene], list[Check]]:
    """1 x H (axis 1) or W x 1 (axis 0): the line through the centre of a 3-pixel-wide image."""
    def run(scene: Scene) -> list[Check]:
        c = scene.camera
        if axis == 1:   # 1 x H -> 3 x H: same tan_y, tan_x = tan_y W / H; column 1 has u = 0
            wide = dataclasses.replace(c, width=3)
        else:           # W x 1 -> W x 3: tan_x = tan_y W / H must stay, so tan_y grows 3-fold
            fov = 2 * math.degrees(math.atan(3 * math.tan(math.radians(c.fov) / 2)))
            wide = dataclasses.replace(c, height=3, fov=fov)
        a = _render(scene).image
        b = _render(dataclasses.replace(scene, camera=wide)).image
        b = b[:, 1:2] if axis == 1 else b[1:2, :]
        d = _rel_diff(a, b)
        return [Check("thin image", f"the {c.width} x {c.height} image equals the centre "
                      f"{'column' if axis == 1 else 'row'} of a {wide.width} x {wide.height} one "
                      "(worst: max |difference| / max)", d <= 1e-5, d, 1e-5)]
    return run


def _coverage_counts(scene: Scene, k: int = 1, cull: bool = True):
    from phong import raster
    r = phong.Renderer(scene)
    v = cam_mod.view(scene.camera, k)
    vis = raster.rasterize(r.t, v, k, r.dev.positions, r.dev.faces, r._cull_mask(v) if cull else None, count=True)
    H, W = scene.camera.height, scene.camera.width
    return np.asarray(vis.counts).reshape(H, W) if k == 1 else np.asarray(vis.counts), r


def _plane_hits(scene: Scene, y0: float = 0.0):
    d = cam_mod.ray_direction(cam_mod.view(scene.camera), *np.meshgrid(np.arange(scene.camera.width) + 0.5,
                                                                       np.arange(scene.camera.height) + 0.5))
    eye = np.asarray(scene.camera.eye, np.float64)
    with np.errstate(all="ignore"):
        t = (y0 - eye[1]) / d[..., 1]
    return eye + t[..., None] * d, t


def _coverage_grid(scene: Scene) -> list[Check]:
    """Every sample whose ray meets the grid's square (0.02 m away from its border) is covered
    exactly once; no sample twice; no zero-area triangle wins one."""
    counts, r = _coverage_counts(scene)
    p, t = _plane_hits(scene)
    inside = (t > 0) & (np.abs(p[..., 0]) < 0.98) & (np.abs(p[..., 2]) < 0.98)
    c = counts.reshape(inside.shape)
    holes, twice = int((c[inside] == 0).sum()), int((c > 1).sum())
    geo = r.geometry
    P = geo.positions[geo.faces]
    area = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    f = r.render("phong", "physical", 1, buffers=True)
    tri = f.buffers["triangle"]
    degenerate = int((area[tri[tri >= 0]] <= 1e-12 * np.max(area)).sum())
    return [Check("covered exactly once", "samples inside the square: none uncovered, none covered twice "
                  "(worst: holes + overlaps)", holes == 0 and twice == 0, holes + twice, 0,
                  f"{holes} hole(s), {twice} overlap(s)" if holes or twice else ""),
            Check("no degenerate winner", "no pixel shows a zero-area triangle (worst: pixels)", degenerate == 0,
                  degenerate, 0)]


def _coverage_slivers(scene: Scene) -> list[Check]:
    counts, r = _coverage_counts(scene)
    p, t = _plane_hits(scene)
    x, z = p[..., 0], p[..., 2]
    disk = np.hypot(x + 1.1, z) < 0.99                    # the fan's disk, 1 cm inside its rim (the polygon)
    square = (x > 0.11) & (x < 1.09) & (z > -0.49) & (z < 0.49)
    inside = (t > 0) & (disk | square)
    c = counts.reshape(inside.shape)
    holes, twice = int((c[inside] == 0).sum()), int((c > 1).sum())
    f = r.render("phong", "physical", 1, buffers=True)
    nl = np.linalg.norm(f.buffers["normal"], axis=-1)[f.buffers["triangle"] >= 0]
    dev = float(np.abs(nl - 1).max(initial=0.0))
    return [Check("covered exactly once", f"{int(inside.sum())} samples under the fan and the needles: none "
                  "uncovered, none twice (worst: holes + overlaps)", holes == 0 and twice == 0, holes + twice, 0),
            Check("unit normals", "the shading normal of every visible sample is unit (worst: max | |n| - 1 |)",
                  dev <= 1e-5, dev, 1e-5)]


def _coverage_sphere(scene: Scene) -> list[Check]:
    """A closed sphere of many tiny triangles, back faces culled. Inside the inscribed sphere
    (the facets' planes, less 0.1 pixel for snapping) no sample is left uncovered. Triangles
    smaller than the 1/16-sample snapping grid can fold over when snapped (a vertex crosses an
    edge), so near the silhouette, where they are seen edge-on, a sample may be covered twice
    (the depth test picks one): overlaps are counted there, and must not occur a pixel inside."""
    t0 = time.perf_counter()
    counts, r = _coverage_counts(scene)
    seconds = time.perf_counter() - t0
    (ob,) = scene.objects
    c = scene.camera
    d = cam_mod.ray_direction(cam_mod.view(c), *np.meshgrid(np.arange(c.width) + 0.5, np.arange(c.height) + 0.5))
    eye = np.asarray(c.eye, np.float64) - np.asarray(ob.center, np.float64)
    geo = r.geometry
    P = geo.positions[geo.faces] - np.asarray(ob.center)
    ng = geometry.unit_face_normals(geo.positions, geo.faces)
    inner = float(np.min(np.abs(np.einsum("ij,ij->i", ng, P[:, 0]))))      # the facets' planes
    pixel = 2 * float(np.linalg.norm(eye)) * math.tan(math.radians(c.fov) / 2) / c.height
    b = np.sum(eye * d, -1)

    def hits(radius):
        return b * b - (eye @ eye - radius ** 2) > 0

    inside, interior = hits(inner - 0.1 * pixel), hits(inner - 1.5 * pixel)
    holes = int((counts[inside] == 0).sum())
    twice_inside = int((counts[interior] > 1).sum())
    twice_edge = int((counts[~interior] > 1).sum())
    return [Check("no hole", f"{geo.triangle_count} triangles: every sample inside the inscribed sphere is covered "
                  "(worst: uncovered samples)", holes == 0, holes, 0, f"raster {seconds:.2f} s"),
            Check("no overlap inside", "a pixel or more inside the silhouette no sample is covered twice "
                  "(worst: samples)", twice_inside == 0, twice_inside, 0),
            Check("overlaps at the silhouette", "samples covered twice near the silhouette, where sub-sample "
                  "triangles seen edge-on fold when snapped (informational)", None, twice_edge, None)]


def _spot_edge(scene: Scene) -> list[Check]:
    """The spot axis tilted by tiny angles: f(theta) is Lipschitz, 1 / (cutoff - beam) per radian,
    so the image moves by at most f_max I / h^2 delta / (cutoff - beam); outside the cone, 0."""
    (L,) = [l for l in scene.lights if isinstance(l, SpotLight)]
    h = L.position[1]
    I = max(L.intensity)
    delta = 1e-5
    imgs = []
    for k in range(-2, 3):
        tgt = (L.target[0] + k * delta * h, L.target[1], L.target[2])
        imgs.append(_render(_with_lights(scene, [dataclasses.replace(L, target=tgt)])).image.astype(np.float64))
    jump = max(float(np.abs(b - a).max()) for a, b in zip(imgs, imgs[1:]))
    bound = _brdf_max(scene) * I / h ** 2 * delta / math.radians(L.cutoff - L.beam) * 1.01 + 1e-6 * imgs[2].max()
    p, t = _plane_hits(scene)
    v = np.asarray(L.position) - p
    theta = np.degrees(np.arccos(np.clip(v[..., 1] / np.linalg.norm(v, axis=-1), -1, 1)))
    outside = float(imgs[2][theta > L.cutoff + 1e-3].max(initial=0.0))
    return [Check("cone edge continuity", f"the axis tilted in steps of {delta:g} rad: the image moves by at most "
                  "f_max I / h^2 delta / (cutoff - beam) (worst: largest change)", jump <= bound, jump, bound),
            Check("outside the cone", "beyond the cutoff nothing is lit (worst: brightest pixel)", outside == 0.0,
                  outside, 0.0)]


def _spot_step(scene: Scene) -> list[Check]:
    """beam = cutoff: every pixel is either the full (unattenuated) spot or 0."""
    (L,) = [l for l in scene.lights if isinstance(l, SpotLight)]
    full = _render(_with_lights(scene, [dataclasses.replace(L, cutoff=90.0, beam=90.0)])).image.astype(np.float64)
    img = _render(scene).image.astype(np.float64)
    scale = max(float(full.max()), 1e-300)
    err = np.minimum(np.abs(img - full), np.abs(img)).max() / scale
    return [Check("a step", "every pixel is either the unattenuated spot or 0, never in between nor NaN "
                  "(worst: distance from both / max)", err <= 1e-5, float(err), 1e-5)]


def _exponent_peak(scene: Scene) -> list[Check]:
    f = _render(scene, buffers=True)
    (L,) = [l for l in scene.lights if isinstance(l, PointLight)]
    p = phong_params(scene.materials[0])
    # at the mirror point (the origin): d = |light|, cos = light.y / d
    d = float(np.linalg.norm(L.position))
    peak = max(p.ks) * (p.alpha + 2) / (2 * math.pi) * max(L.intensity) / d ** 2 * (L.position[1] / d)
    got = float(f.buffers["specular"].max())
    return [Check("highlight peak", "the specular peak is ks (alpha + 2) / (2 pi) E cos at the mirror point, "
                  "within 1% (worst: peak / analytic)", 0.99 <= got / peak <= 1.0 + 1e-4, got / peak, 1.0)]


def _inside_box(scene: Scene) -> list[Check]:
    f = _render(scene, buffers=True)
    box = f.buffers["object"] == 0
    sphere = f.buffers["object"] == 1
    inside = float(f.image[box].max(initial=0.0))
    lit = float(f.image[sphere].max(initial=0.0))
    covered = int((f.buffers["triangle"] < 0).sum())
    return [Check("enclosure reflects nothing", "the box's inside (back faces) is black (worst: brightest pixel)",
                  inside == 0.0, inside, 0.0),
            Check("no pixel uncovered", "from inside a closed mesh every pixel sees it (worst: background pixels)",
                  covered == 0, covered, 0),
            Check("the sphere is lit", "the sphere inside the box is lit (worst: its brightest pixel)", lit > 0, lit,
                  None)]


def _near_plane(scene: Scene) -> list[Check]:
    f = _render(scene, buffers=True)
    uncovered = int((f.buffers["triangle"] < 0).sum())
    return [Check("near plane cuts", "triangles are clipped, none dropped whole: every pixel sees the sphere's "
                  "inside through the cut (worst: background pixels)", uncovered == 0 and f.stats["clipped"] > 0,
                  uncovered, 0, f"{f.stats['clipped']} triangle(s) clipped")]


def _zero_normals(scene: Scene) -> list[Check]:
    geo = geometry.scene_geometry(scene)
    zero = int((np.linalg.norm(geo.normals, axis=1) == 0).sum())
    ph = _render(scene, "phong", buffers=True)
    go = _render(scene, "gouraud")
    nl = np.linalg.norm(ph.buffers["normal"], axis=-1)[ph.buffers["triangle"] >= 0]
    return [Check("zero-length vertex normals", "the mesh really has them (informational: vertices)", None, zero, None),
            Check("Phong falls back to the face normal", "the shading normal is unit where the vertex normals are 0 "
                  "(worst: max | |n| - 1 |)", bool(np.abs(nl - 1).max(initial=0) <= 1e-5),
                  float(np.abs(nl - 1).max(initial=0)), 1e-5),
            Check("Gouraud has nothing to shade with", "at vertices without a normal Gouraud reflects nothing "
                  "(worst: brightest pixel)", float(go.image.max()) == 0.0, float(go.image.max()), 0.0)]


#: scene name -> its own checks (scenes/hard/)
CASES: dict[str, Callable[[Scene], list[Check]]] = {
    "grazing-light-above": _grazing,
    "grazing-light-below": _grazing,
    "light-near-surface": _light_descends,
    "light-on-surface": _light_descends,
    "light-inside-object": _black("a light inside a closed sphere lights nothing outside it"),
    "area-light-facing-away": _black("an area light turned away lights nothing"),
    "zero-radiance": _black("zero radiance everywhere gives exactly 0"),
    "tiny-scene": _invariance(1e4, (0.0, 0.0, 0.0)),
    "huge-scene": _invariance(1e-4, (0.0, 0.0, 0.0)),
    "far-from-origin": _invariance(1.0, (-1e5, -1e5, -1e5)),
    "coincident-lights": _coincident,
    "up-nearly-parallel": _up_vector,
    "image-1x512": _thin_image(1),
    "image-512x1": _thin_image(0),
    "degenerate-triangles": _coverage_grid,
    "sliver-triangles": _coverage_slivers,
    "subpixel-triangles": _coverage_sphere,
    "million-triangles": _coverage_sphere,
    "spot-at-cutoff": _spot_edge,
    "spot-beam-equals-cutoff": _spot_step,
    "exponent-10000": _exponent_peak,
    "camera-inside-mesh": _inside_box,
    "near-plane-cut": _near_plane,
    "zero-length-normals": _zero_normals,
}


# --------------------------------------------------------------------------- putting it together

def _result(name: str, checks: list[Check], seconds: float) -> dict:
    passed = all(c.passed is not False for c in checks)
    return {"scene": name, "checks": [c.as_dict() for c in checks], "passed": passed,
            "verdict": "pass" if passed else "fail", "seconds": round(seconds, 3)}


def check(scene: Scene, frames: Mapping[str, object] | None = None, reference=None, *,
          reference_error: Exception | None = None, float64: bool = True, case: bool = True) -> dict:
    """The stability checks of one scene (module docstring).

    frames: label -> phong.Frame (buffers=True gives the term buffers too) or (H, W, 3) image, or a
    validation.divergence.Render; reference: a validation.reference.Reference, a Render (image and
    stderr), (mean, stderr), or a mapping label -> any of these; reference_error: the exception
    a reference render raised (ReferenceError on NaN / Inf), reported as a failed check.
    float64 / case: run the float64-model checks and the scene's own checks (:data:`CASES`); both
    render natively (small scenes: a second or two).

    Returns {"scene", "checks": [{"name", "what", "passed", "worst", "limit"[, "note"]}], "passed",
    "verdict": "pass" | "fail", "seconds"}. An exception inside a check is a failed check, never
    an exception out of here.
    """
    t0 = time.perf_counter()
    checks: list[Check] = []

    def guarded(name, fn):
        try:
            checks.extend(fn())
        except Exception as e:  # noqa: BLE001 - a check that crashes is a failed check
            checks.append(Check(name, "the check ran", False, note=f"{type(e).__name__}: {e}"))

    own = {}
    if float64 or case:
        def native():
            for shading in ("phong", "gouraud", "flat"):
                for model in ("physical", "classic"):
                    own[f"{shading}/{model}"] = _render(scene, shading, model, buffers=True)
            return native_checks(own, "native (every shading and model)")
        guarded("native", native)
    if frames:
        guarded("frames", lambda: native_checks(frames, "frames given"))
    if reference is not None:
        refs = reference.items() if isinstance(reference, Mapping) else [("reference", reference)]
        for label, ref in refs:
            guarded(f"{label}", lambda label=label, ref=ref: reference_checks(ref, label))
    if reference_error is not None:
        checks.append(Check("reference renders", "Mitsuba returned a finite image", False,
                            note=f"{type(reference_error).__name__}: {reference_error}"))
    guarded("reference precision", lambda: reference_limits(scene))
    if float64:
        guarded("float64", lambda: float64_checks(scene))
    if case and scene.name in CASES:
        guarded(scene.name, lambda: CASES[scene.name](scene))
    return _result(scene.name, checks, time.perf_counter() - t0)


def check_refused(path) -> dict:
    """A scene file that must be refused: phong.load_scene raises SceneError whose one-line message
    names the file and the key."""
    t0 = time.perf_counter()
    path = Path(path)
    try:
        scene = phong.load_scene(path)
    except SceneError as e:
        text = str(e)
        ok = text.startswith(f"{path}: ") and len(text.splitlines()) == 1 and bool(e.key)
        c = Check("refused", "phong.load_scene raises one line of SceneError that names the file and the key",
                  ok, note=text)
    except Exception as e:  # noqa: BLE001
        c = Check("refused", "phong.load_scene raises SceneError", False, note=f"{type(e).__name__}: {e}")
    else:
        img = phong.render(scene, width=8, height=8)
        c = Check("refused", "phong.load_scene raises SceneError", False,
                  note=f"accepted; an 8 x 8 render has {int((~np.isfinite(img)).sum())} non-finite value(s)")
    return _result(path.stem, [c], time.perf_counter() - t0)


def refused_cases(folder) -> list[dict]:
    """:func:`check_refused` for every FOLDER/refused/*.toml (or FOLDER/*.toml if FOLDER is that)."""
    folder = Path(folder)
    sub = folder / "refused"
    files = sorted((sub if sub.is_dir() else folder).glob("*.toml"))
    return [check_refused(f) for f in files]


def scene_result_hook(scene: Scene, ladder, entry: dict) -> dict | None:
    """validation/run.py's result hook: {"stability": check(...)} from a divergence ladder."""
    renders = getattr(ladder, "renders", {}) or {}
    frames = {rid: r for rid, r in renders.items() if getattr(r, "side", "") == "native" and r.same_as is None}
    refs = {rid: r for rid, r in renders.items()
            if getattr(r, "side", "") == "mitsuba" and r.stderr is not None and r.same_as is None}
    return {"stability": check(scene, frames, refs or None)}
