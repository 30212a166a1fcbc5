"""Numerical stability of a scene's renders: finite, non-negative, float64-accurate, and a
Mitsuba reference that can be trusted pixel by pixel.

    result = checks.check(scene, frames, reference)     # one scene
    result["checks"]   # [{"name", "what", "passed", "worst", "limit"}, ...]
    result["passed"], result["verdict"]                 # all passed; "pass" | "fail"

The checks, each with the worst value seen and the limit it is held to (``passed`` is None for an
informational row):

- ``native finite`` / ``native non-negative`` (per frame given, and for every shading and model of
  the checker's own renders): the image and its ambient, diffuse and specular buffers. The
  renderer maps a non-finite pixel to 0 on its way out, so a NaN can only be seen in the buffers:
  they are checked before that. Worst: the number of bad values / the most negative one.
- ``float64 <shading> <model>``: the native float32 image (k = 1, shadow maps off) against a
  plain float64 numpy evaluation of the same model on the triangle each pixel sees
  (validation.stability.oracle). Worst: max |x32 - x64| / (rtol |x64| + atol max |x64|); passes
  at <= 1. ``rtol`` / ``atol`` are 2e-4 / 2e-5 unless the catalogue's FLOAT64_TOLERANCE states
  more, with the reason (an exponent that multiplies rounding by alpha, positions 2 km from the eye);
  a scene with a Phong exponent alpha > 400 on a material with ks > 0 gets rtol >= EXPONENT_RTOL alpha
  (pow(r . b, alpha) multiplies the float32 rounding of r . b by alpha).
  The model is given what the renderer is given: the vertex positions (eye-relative) and normals
  rounded to float32 (oracle.held_geometry), so a flat triangle's face normal is the same
  number on both sides and the check measures the renderer's arithmetic. A sample's ray is
  float32 too: its direction carries about eps32 of rounding, and Moller-Trumbore's dot products
  of eye-relative vectors err by as much again (d . U, with U = p0 x e2, errs by about eps32
  |d| |U|, the change of d . U when d turns by eps32). So each pixel's tolerance also takes the
  model's own largest change when the sample moves by RAY_ULPS = 2 eps32 of angle (one for the
  rounding, one for the arithmetic; :func:`ray_rounding`, 4.2e-5 pixel at fov 40 and 128 px).
  That change is negligible on a surface seen face-on; it is what a float32 renderer cannot help
  where the view grazes a triangle far smaller than the distance to the eye (a real scan's
  sub-millimetre triangles at its silhouette: the barycentrics move by eps32 t / (cos theta
  |edge|)), and where a step of the model (n . b = 0, a cone's edge) lies that close to the sample.
- ``reference finite`` / ``reference non-negative`` / ``reference fireflies`` (per reference
  given): see validation.measure.trust. In a scene with transmission or subsurface scattering the
  fireflies row is informational: unidirectional path tracing through dielectrics finds caustic
  paths rarely, and a smooth dielectric's stand-in (a Phong exponent of 10^4) has sub-pixel
  highlights; the fireflies are still found and left out of the metrics. Fireflies on a pixel
  that sees a near-mirror surface (a Phong exponent >= NEAR_MIRROR = 500 with ks > 0, by the
  native object buffer) are counted in the note and do not fail the row: such a lobe is under 3
  degrees wide, so a point light's highlight on a curved surface is smaller than a pixel and
  carried by the few samples that see it (the Cornell box's mirror sphere, Ns 1000). A reference that failed
  to render (ReferenceError on NaN / Inf) is passed as ``reference_error`` and reported as a failed check.
- ``reference precision: ...`` (informational): validation.stability.limits.
- the scene's own checks (validation.stability.catalogue, by scene name, for scenes/hard/).

Scenes the loader refuses (scenes/hard/refused/) are checked by :func:`check_refused`: refused
with a one-line ``phong.SceneError`` that names the file and the key, never a NaN image.

``phong-validate run`` puts :func:`scene_stability` of every scene under its ``"stability"``
entry; a scene whose stability verdict is "fail" fails, and the run exits 1.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

import phong
from phong import camera
from phong.materials import phong_params
from phong.scene import MODELS, Scene, SceneError
from validation.measure.trust import FIREFLY_DOMINANCE, FIREFLY_Z, fireflies, firefly_report
from validation.stability import oracle
from validation.stability.catalogue import CASES, FLOAT64_TOLERANCE
from validation.stability.limits import reference_limits
from validation.stability.result import Finding, result
from validation.stability.transforms import without_shadows

__all__ = ["check", "check_refused", "refused_cases", "scene_stability", "reference_checks", "native_checks",
           "float64_checks", "ray_rounding", "RTOL", "ATOL", "RAY_ULPS"]

#: the float64 check's default tolerance: |x32 - x64| <= rtol |x64| + atol max|x64|
RTOL, ATOL = 2e-4, 2e-5
#: the sample ray's float32 error, in units of eps32 of angle (module docstring)
RAY_ULPS = 2.0
#: a Phong exponent from which a lobe is a near mirror: under 3 degrees wide at half maximum
#: (sqrt(2 ln 2 / alpha) rad), so a point light's highlight on a curved surface covers a few of
#: a pixel's samples, and a reference's pixel at its edge is a firefly by the test's definition
NEAR_MIRROR = 500.0
#: rtol per unit of Phong exponent (float32 eps 1.2e-7 times alpha, times the few roundings in r . b)
EXPONENT_RTOL = 5e-7


def _exponent_rtol(scene: Scene) -> tuple[float, str]:
    """(rtol, why) that the scene's largest Phong exponent (of a material with ks > 0) needs."""
    alpha = max((p.alpha for p in (phong_params(m) for m in scene.materials) if max(p.ks) > 0), default=0.0)
    if EXPONENT_RTOL * alpha <= RTOL:
        return RTOL, ""
    return EXPONENT_RTOL * alpha, (f"pow(r . b, {alpha:g}) multiplies the float32 rounding of r . b by alpha: "
                                   f"rtol {EXPONENT_RTOL:g} alpha")


def _mean_stderr(ref):
    if hasattr(ref, "mean") and not callable(ref.mean):
        return np.asarray(ref.mean), np.asarray(ref.stderr)
    if hasattr(ref, "image"):                     # a validation.ladder.divergence.Render
        return np.asarray(ref.image), np.asarray(ref.stderr)
    if isinstance(ref, tuple) and len(ref) == 2:
        return np.asarray(ref[0]), np.asarray(ref[1])
    raise TypeError(f"reference: expected a Reference, a Render or (mean, stderr), got {type(ref).__name__}")


def reference_checks(reference, label: str = "reference", fireflies_expected: str = "",
                     near_mirror=None) -> list[Finding]:
    """Finite, non-negative, no fireflies, for one Mitsuba reference (mean and stderr).
    ``near_mirror``: (H, W) bool of the pixels that see a near-mirror surface (:func:`near_mirror_pixels`),
    where fireflies are counted but do not fail the row."""
    mean, stderr = _mean_stderr(reference)
    if stderr is None:
        stderr = np.zeros_like(mean)
    rep = firefly_report(mean, stderr)
    where = f"; first at (x, y) = {tuple(rep['pixels'][0])}" if rep["pixels"] else ""
    finite_m = np.where(np.isfinite(mean), mean, 0.0)
    mirrored = 0
    if near_mirror is not None and rep["fireflies"] and near_mirror.shape == mean.shape[:2]:
        ff = fireflies(mean, stderr)
        mirrored = int((ff & near_mirror).sum())
    failing = rep["fireflies"] - mirrored
    note = f"{rep['fireflies']} firefly pixel(s){where}" if rep["fireflies"] else ""
    if mirrored:
        note += (f"; {mirrored} on near-mirror surfaces (Phong exponent >= {NEAR_MIRROR:g}; informational: "
                 "a point light's highlight there is smaller than a pixel, carried by the few samples that see it)")
    return [
        Finding(f"{label} finite", "every pixel of the Mitsuba mean and standard error is finite (pixels)",
              rep["nonfinite"] == 0, rep["nonfinite"], 0, where if rep["nonfinite"] else ""),
        Finding(f"{label} non-negative", "no negative radiance in the Mitsuba mean (most negative value)",
              rep["negative"] == 0, float(min(0.0, finite_m.min(initial=0.0))), 0.0),
        Finding(f"{label} fireflies",
              f"no isolated pixel > {FIREFLY_Z:g} neighbourhood standard errors above its neighbours and carried by a "
              f"few samples (stderr >= {FIREFLY_DOMINANCE:g} x value); found pixels are left out of the metrics "
              "(worst: excess in standard errors)",
              None if fireflies_expected else failing == 0, rep["worst_excess"], FIREFLY_Z,
              note + (f" (informational: {fireflies_expected})" if fireflies_expected else "")),
    ]


def near_mirror_pixels(scene: Scene, frame) -> np.ndarray | None:
    """(H, W) bool: the pixels of a native frame (k = 1, with buffers) whose object's material is a
    near mirror, a Phong lobe of exponent >= NEAR_MIRROR with ks > 0 (None when there is none)."""
    near = [i for i, o in enumerate(scene.objects)
            if (p := phong_params(scene.material(o.material))).alpha >= NEAR_MIRROR and max(p.ks) > 0]
    if not near or frame is None:
        return None
    return np.isin(frame.buffers["object"], near)


def _image_and_terms(frame):
    if isinstance(frame, np.ndarray):
        return frame, {}
    if hasattr(frame, "buffers") and hasattr(frame, "image") and isinstance(frame.buffers, dict):
        return frame.image, {k: frame.buffers[k] for k in ("ambient", "diffuse", "specular") if k in frame.buffers}
    if hasattr(frame, "image"):                   # a validation.ladder.divergence.Render
        return np.asarray(frame.image), {}
    raise TypeError(f"frame: expected a phong.Frame or an image, got {type(frame).__name__}")


def native_checks(frames: Mapping[str, object] | Iterable, prefix: str = "native") -> list[Finding]:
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
    return [Finding(f"{prefix} finite", f"no NaN / Inf in the images nor in their ambient, diffuse, specular buffers "
                  f"({n} arrays; worst: bad values)", nonfinite == 0, nonfinite, 0, note),
            Finding(f"{prefix} non-negative", "no negative value in the images nor in their term buffers "
                  "(worst: most negative)", negative == 0, worst_neg, 0.0, note)]


def ray_rounding(scene) -> float:
    """RAY_ULPS eps32 as a displacement of a sample in pixels: in perspective an angle of eps32
    turns the ray by eps32 (H / 2) / tan(fov / 2) pixels; an orthographic ray's origin (at most
    the half extents from the eye, in float32) moves by eps32 H / 2 pixels."""
    v = camera.view(scene.camera, 1)
    eps = float(np.finfo(np.float32).eps)
    return RAY_ULPS * eps * (v.height / 2) * (math.sqrt(2) if v.ortho else 1.0 / v.tan_y)


def float64_checks(scene: Scene, shadings=("phong", "gouraud", "flat"), models=MODELS,
                   renderer=None) -> list[Finding]:
    """The float32 native image against the float64 numpy model, shadow maps off (the model has
    none), k = 1, for each shading and model. The model shades the geometry as the renderer holds
    it (oracle.held_geometry); each pixel's tolerance also takes the model's own change when the
    sample moves by :func:`ray_rounding` (module docstring)."""
    s = without_shadows(scene)
    r = renderer or phong.Renderer(s)
    geo = oracle.held_geometry(s)
    delta = ray_rounding(s)
    moves = [(delta, 0.0), (-delta, 0.0), (0.0, delta), (0.0, -delta)]
    out = []
    for shading in shadings:
        rtol, atol, share, why = FLOAT64_TOLERANCE.get(
            f"{scene.name}/{shading}", FLOAT64_TOLERANCE.get(scene.name, (RTOL, ATOL, 0.0, "")))
        need, because = _exponent_rtol(scene)
        if need > rtol:
            rtol, why = need, "; ".join(x for x in (why, because) if x)
        # flat shading without textures does not depend on where the sample lies on its triangle
        moved = moves if shading != "flat" or geo.uv is not None else []
        for model in models:
            f = r.render(shading, model, 1, buffers=True)
            with np.errstate(all="ignore"):
                expected, *around = oracle.shade(s, f.buffers["triangle"], shading, model, geo,
                                                 [(0.0, 0.0)] + moved)
                change = np.maximum.reduce([np.abs(a - expected) for a in around]) if around else 0.0
            x = f.image.astype(np.float64)
            scale = float(np.nanmax(np.abs(expected), initial=0.0))
            tol = rtol * np.abs(expected) + atol * scale + change
            with np.errstate(all="ignore"):
                ratio = np.where(tol > 0, np.abs(x - expected) / np.where(tol > 0, tol, 1.0),
                                 np.where(np.abs(x - expected) > 0, np.inf, 0.0))
            ratio = np.where(np.isfinite(expected), ratio, np.inf).max(-1)
            lit = (f.buffers["triangle"] >= 0)
            beyond = int((ratio > 1).sum())
            allowed = int(math.floor(share * max(int(lit.sum()), 1)))
            worst = float(ratio.max()) if ratio.size else 0.0
            what = (f"{shading} / {model}: |x32 - x64| <= {rtol:g} |x64| + {atol:g} max|x64| + the model's change "
                    f"over {delta:.2g} pixel (worst: error / tolerance)" + (f"; {why}" if why else ""))
            note = f"{beyond} pixel(s) beyond the tolerance, {allowed} allowed" if beyond else ""
            out.append(Finding(f"float64 {shading} {model}", what, beyond <= allowed, worst, 1.0, note))
    return out


def check(scene: Scene, frames: Mapping[str, object] | None = None, reference=None, *,
          reference_error: Exception | None = None, float64: bool = True, case: bool = True,
          fireflies_expected: str = "") -> dict:
    """The stability checks of one scene (module docstring).

    frames: label -> phong.Frame (buffers=True gives the term buffers too) or (H, W, 3) image, or a
    validation.ladder.divergence.Render; reference: a validation.mitsuba.reference.Reference, a Render (image and
    stderr), (mean, stderr), or a mapping label -> any of these; reference_error: the exception
    a reference render raised (ReferenceError on NaN / Inf), reported as a failed check.
    float64 / case: run the float64-model checks and the scene's own checks (:data:`CASES`); both
    render natively (small scenes: a second or two).

    Returns {"scene", "checks": [{"name", "what", "passed", "worst", "limit"[, "note"]}], "passed",
    "verdict": "pass" | "fail", "seconds"}. An exception inside a check is a failed check, never
    an exception out of here.
    """
    t0 = time.perf_counter()
    checks: list[Finding] = []

    def guarded(name, fn):
        try:
            checks.extend(fn())
        except Exception as e:  # noqa: BLE001 - a check that crashes is a failed check
            checks.append(Finding(name, "the check ran", False, note=f"{type(e).__name__}: {e}"))

    own = {}
    if float64 or case:
        def native():
            renderer = phong.Renderer(scene)       # one upload, one set of shadow maps for every frame
            for shading in ("phong", "gouraud", "flat"):
                for model in MODELS:
                    own[f"{shading}/{model}"] = renderer.render(shading, model, 1, buffers=True)
            return native_checks(own, "native (every shading and model)")
        guarded("native", native)
    if frames:
        guarded("frames", lambda: native_checks(frames, "frames given"))
    if reference is not None:
        refs = reference.items() if isinstance(reference, Mapping) else [("reference", reference)]
        for label, ref in refs:
            guarded(f"{label}", lambda label=label, ref=ref: reference_checks(
                ref, label, fireflies_expected, near_mirror_pixels(scene, own.get("phong/physical"))))
    if reference_error is not None:
        checks.append(Finding("reference renders", "Mitsuba returned a finite image", False,
                            note=f"{type(reference_error).__name__}: {reference_error}"))
    guarded("reference precision", lambda: reference_limits(scene))
    if float64:
        guarded("float64", lambda: float64_checks(scene))
    if case and scene.name in CASES:
        guarded(scene.name, lambda: CASES[scene.name](scene))
    return result(scene.name, checks, time.perf_counter() - t0)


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
        c = Finding("refused", "phong.load_scene raises one line of SceneError that names the file and the key",
                  ok, note=text)
    except Exception as e:  # noqa: BLE001
        c = Finding("refused", "phong.load_scene raises SceneError", False, note=f"{type(e).__name__}: {e}")
    else:
        img = phong.render(scene, width=8, height=8)
        c = Finding("refused", "phong.load_scene raises SceneError", False,
                  note=f"accepted; an 8 x 8 render has {int((~np.isfinite(img)).sum())} non-finite value(s)")
    return result(path.stem, [c], time.perf_counter() - t0)


def refused_cases(folder) -> list[dict]:
    """:func:`check_refused` for every FOLDER/refused/*.toml (or FOLDER/*.toml if FOLDER is that)."""
    folder = Path(folder)
    sub = folder / "refused"
    files = sorted((sub if sub.is_dir() else folder).glob("*.toml"))
    return [check_refused(f) for f in files]


def scene_stability(scene: Scene, ladder) -> dict:
    """:func:`check` of a scene from its divergence ladder (validation.ladder): every native render
    of its own and every Mitsuba reference with a standard error."""
    frames = {rid: r for rid, r in ladder.renders.items() if r.side == "native" and r.same_as is None}
    refs = {rid: r for rid, r in ladder.renders.items()
            if r.side == "mitsuba" and r.stderr is not None and r.same_as is None}
    fx = getattr(ladder, "effects", None)
    expected = ("path tracing through dielectrics and their near-mirror stand-ins make fireflies"
                if fx is not None and (fx.transmission or fx.subsurface) else "")
    return check(scene, frames, refs or None, fireflies_expected=expected)
