"""The best Phong (or Blinn-Phong) a BSDF allows: normalized kd and ks per RGB channel and one alpha
that minimize a stated error (validation.fit.objective) against Mitsuba's own BSDF.

    fit = fit_material(material, lobe="phong")       # a phong.scene.Material, cached
    fit.fitted.kd, fit.fitted.ks, fit.fitted.alpha, fit.fitted.error
    fit.mapped.error                                 # phong.materials' mapping, same metric, same set

The truth: ``mi.BSDF.eval`` of the material's Mitsuba BSDF (validation.mitsuba.scene.bsdf_spec, the
very plugin a reference renders) in the ``llvm_ad_rgb`` variant, one call over the whole
direction set (validation.fit.directions), giving y = f cos(theta_s) per pair and channel.

The fit, from several starting points (the error is not convex in alpha):

1. for each alpha of a grid (0 and 32 values log-spaced from 1 to 1e4), the best kd, ks >= 0 of
   the linearized problem (y_model is linear in kd and ks: weighted non-negative least squares per
   channel, by its 2 x 2 normal equations, the weights linearizing the log metric around the
   truth); the grid's best alpha, the best one at least a factor 4 from it (another basin), and
   the mapping are the starts;
2. from each, scipy's ``least_squares`` (trust region reflective, analytic Jacobian) on all seven
   parameters within kd, ks >= 0, alpha in [0, 1e4];
3. the best result by the metric, unless the best purely diffuse fit (ks = 0, kd by least squares
   in the same metric) is within 0.1 % of it: then that one (so a Lambertian material gets ks = 0
   exactly, not 1e-9, and alpha is then the mapping's, as it has no effect).

A fit whose every start stopped before converging (the iteration limit) is still reported, with
``converged = false``, its message and its error: never a NaN (an error that is not finite, from
a BSDF that returned NaN, is a FitError).

Cache: ``$PHONG_CACHE/fits/<key>.npz`` (validation.store.Cache), the key a SHA-256 of the material's
BSDF (phong.materials.material_digest), the lobe, the metric, the direction set (samples, seed),
whether the mapping was a start, the Mitsuba, Dr.Jit, scipy and numpy versions and the source of
this package's fitting code and of the BSDF plugins.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from phong.materials import FITTED_BSDFS, PhongParams, material_digest, phong_params, with_ambient
from phong.scene import Material
from validation.errors import HarnessError
from validation.fit import directions, objective
from validation.fit.directions import DEFAULT_SAMPLES, DirectionSet
from validation.fit.objective import DEFAULT_METRIC, MAX_ALPHA, METRICS
from validation.store import Cache, digest

__all__ = ["Params", "Fit", "FitError", "fit_lobe", "fit_material", "truth_values", "mapped_params",
           "FITTED_BSDFS", "CACHE", "FORMAT", "ALPHA_GRID"]

#: version of the fit's method; bump to invalidate old entries
FORMAT = 1
CACHE = Cache("fits")
ALPHA_GRID = np.concatenate([[0.0], np.logspace(0, 4, 32)])
#: a diffuse-only fit wins when within this share of the best one's error
SIMPLER_WITHIN = 1e-3
MAX_EVALUATIONS = 200


class FitError(HarnessError):
    """A BSDF could not be evaluated or fitted (Mitsuba failed, or returned NaN / Inf)."""


@dataclass(frozen=True)
class Params:
    """Phong coefficients and their error in the fit's metric."""
    kd: tuple
    ks: tuple
    alpha: float
    error: float

    def as_dict(self) -> dict:
        return {"kd": [float(x) for x in self.kd], "ks": [float(x) for x in self.ks], "alpha": float(self.alpha),
                "error": float(self.error)}


@dataclass(frozen=True)
class Fit:
    """A material's fit for one lobe: the mapping's parameters and the fitted ones, in one metric."""
    material: str
    bsdf: str
    digest: str
    lobe: str
    metric: str
    samples: int
    mapped: Params
    fitted: Params
    converged: bool
    message: str
    starts: int
    seconds: float
    cached: bool = False
    key: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def improvement(self) -> float:
        """mapped error / fitted error (>= 1; inf for an exact fit of an inexact mapping)."""
        if self.fitted.error > 0:
            return self.mapped.error / self.fitted.error
        return 1.0 if self.mapped.error == 0 else math.inf

    def params(self, m: Material) -> PhongParams:
        """The fitted coefficients as phong.materials.PhongParams (ka by the material's rule)."""
        return with_ambient(m, self.fitted.kd, self.fitted.ks, self.fitted.alpha)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["mapped"], d["fitted"] = self.mapped.as_dict(), self.fitted.as_dict()
        return d


# --------------------------------------------------------------------------- the truth

def truth_values(m: Material, dirs: DirectionSet | tuple, backend: str | None = None) -> np.ndarray:
    """y = f cos(theta_s) of the material's own Mitsuba BSDF on the pairs ``dirs`` ((n, 3) float64)."""
    import drjit as dr
    import mitsuba as mi

    from validation.mitsuba import scene as mitsuba_scene
    from validation.mitsuba import variant
    b, s = (dirs.b, dirs.s) if isinstance(dirs, DirectionSet) else dirs
    variant.use_variant(backend)
    try:
        bsdf = mi.load_dict(mitsuba_scene.bsdf_spec(m.untextured))   # a texture: fitted on its mean
        n = int(np.asarray(b).shape[0])
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(np.ascontiguousarray(np.asarray(b, np.float32).T))
        v = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(np.ascontiguousarray(np.asarray(s, np.float32).T)))
        y = np.stack([np.asarray(v[i], dtype=np.float64) for i in range(3)], -1)
    except Exception as e:  # noqa: BLE001 - Mitsuba raises RuntimeError and friends
        raise FitError(f"material {m.name!r}: Mitsuba cannot evaluate its BSDF ({type(e).__name__}: {e})") from e
    if not np.isfinite(y).all():
        raise FitError(f"material {m.name!r}: Mitsuba's BSDF returned {int((~np.isfinite(y)).sum())} NaN / Inf "
                       f"value(s) on the direction set")
    return np.maximum(y, 0.0)


def mapped_params(m: Material) -> PhongParams:
    """phong.materials' mapping (the same numbers serve both lobes)."""
    return phong_params(m)


# --------------------------------------------------------------------------- the fit (numpy)

def _nnls2(G, r):
    """argmin_{x >= 0} x' G x - 2 r' x for a 1 x 1 or 2 x 2 Gram matrix G (an NNLS by its normal
    equations: the unconstrained solution, else the best with a coordinate at 0)."""
    n = G.shape[0]
    if n == 1 or abs(np.linalg.det(G)) <= 1e-300 * max(1.0, float(np.abs(G).max())) ** 2:
        cands = []
    else:
        cands = [np.linalg.solve(G, r)]
    for i in range(n):
        x = np.zeros(n)
        x[i] = max(0.0, r[i] / G[i, i]) if G[i, i] > 0 else 0.0
        cands.append(x)
    cands = [np.maximum(x, 0.0) if np.all(x >= 0) else None for x in cands]
    cands = [x for x in cands if x is not None]
    return min(cands, key=lambda x: float(x @ G @ x - 2 * r @ x))


def _linear_start(g, y_true, weight, metric: str, alpha: float, specular: bool = True):
    """(kd, ks) >= 0 minimizing the linearized error at fixed alpha, per channel (NNLS)."""
    N, _ = objective.normalization(g.lobe, alpha)
    cols = [g.cos_s / math.pi] + ([N * np.where(g.base > 0, np.exp(alpha * g.log_base), 0.0) * g.cos_s]
                                  if specular else [])
    A = np.stack(cols, -1)
    kd, ks = np.zeros(3), np.zeros(3)
    for c in range(3):
        # log: d ln(1 + y) ~ dy / (1 + y_true); l2: plain weights
        w = weight / (1.0 + y_true[:, c]) ** 2 if metric == "log" else weight
        Aw = A * w[:, None]
        sol = _nnls2(Aw.T @ A, Aw.T @ y_true[:, c])
        kd[c] = sol[0]
        ks[c] = sol[1] if specular else 0.0
    return kd, ks


def _diffuse_only(g, y_true, weight, metric: str):
    """(kd, error) of the best purely diffuse model (ks = 0): least squares on kd from the linear start."""
    kd0, _ = _linear_start(g, y_true, weight, metric, 1.0, specular=False)
    zero = np.zeros(3)

    def fun(kd):
        return objective.residuals(objective.model_values(g, kd, zero, 1.0), y_true, weight, metric)

    def jac(kd):
        return objective.jacobian(g, np.concatenate([kd, zero, [0.0]]), y_true, weight, metric)[:, :3]

    try:
        res = least_squares(fun, kd0, jac=jac, bounds=(np.zeros(3), np.full(3, np.inf)), method="trf",
                            max_nfev=MAX_EVALUATIONS, ftol=1e-10, xtol=1e-10, gtol=1e-10)
        kd = np.maximum(res.x, 0.0)
    except (ValueError, np.linalg.LinAlgError):
        kd = kd0
    return kd, _err(g, y_true, weight, metric, kd, zero, 1.0)


def _err(g, y_true, weight, metric, kd, ks, alpha) -> float:
    return objective.error(objective.model_values(g, kd, ks, alpha), y_true, weight, metric)


def fit_lobe(y_true, dirs: DirectionSet, lobe: str, metric: str = DEFAULT_METRIC,
             mapped: PhongParams | None = None, include_mapped: bool = True) -> tuple[Params, dict]:
    """(fitted Params, {"converged", "message", "starts"}) of the lobe to ``y_true`` on ``dirs``
    (the module docstring's three steps). ``mapped``, when given and ``include_mapped``, is a start.

    BLAS runs on one thread here: the problem is seven parameters wide, and OpenBLAS's threads only
    contend with Dr.Jit's (30x slower on a busy two-core machine)."""
    with threadpool_limits(1, user_api="blas"):
        return _fit_lobe(y_true, dirs, lobe, metric, mapped, include_mapped)


def _fit_lobe(y_true, dirs, lobe, metric, mapped, include_mapped):
    if metric not in METRICS:
        raise ValueError(f"metric: expected one of {', '.join(METRICS)}, got {metric!r}")
    g = objective.geometry(dirs.b, dirs.s, lobe)
    w = dirs.weight
    y_true = np.asarray(y_true, np.float64)
    scored = []
    for alpha in ALPHA_GRID:
        kd, ks = _linear_start(g, y_true, w, metric, float(alpha))
        scored.append((_err(g, y_true, w, metric, kd, ks, alpha), float(alpha), kd, ks))
    scored.sort(key=lambda t: t[0])
    starts = [scored[0]]
    for cand in scored[1:]:           # the next best alpha at least a factor 4 from the first (another basin)
        if abs(math.log1p(cand[1]) - math.log1p(starts[0][1])) > math.log(4):
            starts.append(cand)
            break
    starts = [(kd, ks, a) for _, a, kd, ks in starts]
    if mapped is not None and include_mapped:
        starts.append((np.asarray(mapped.kd, float), np.asarray(mapped.ks, float), min(mapped.alpha, MAX_ALPHA)))
    lo = np.zeros(7)
    hi = np.array([np.inf] * 6 + [objective.u_of(MAX_ALPHA)])

    def fun(x):
        return objective.residuals(objective.model_values(g, x[:3], x[3:6], objective.alpha_of(x[6])), y_true, w,
                                   metric)

    def jac(x):
        return objective.jacobian(g, x, y_true, w, metric)

    best = None
    for kd, ks, alpha in starts:
        x0 = np.clip(np.concatenate([kd, ks, [objective.u_of(alpha)]]), lo, hi)
        try:
            res = least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                                max_nfev=MAX_EVALUATIONS, ftol=1e-10, xtol=1e-10, gtol=1e-10)
        except (ValueError, np.linalg.LinAlgError) as e:
            res = None
            message = f"{type(e).__name__}: {e}"
        if res is not None:
            x = np.clip(res.x, lo, hi)
            e = float(math.sqrt(float(np.dot(fun(x), fun(x)))))
            message = str(res.message)
            ok = res.status > 0
        else:
            x, e, ok = x0, float(math.sqrt(float(np.dot(fun(x0), fun(x0))))), False
        if math.isfinite(e) and (best is None or e < best[0]):
            best = (e, x, ok, message)
    if best is None:
        raise FitError(f"{lobe} fit: no start gave a finite error")
    e, x, ok, message = best
    kd0, e0 = _diffuse_only(g, y_true, w, metric)
    if e0 <= e * (1 + SIMPLER_WITHIN) + 1e-12:
        alpha = float(mapped.alpha) if mapped is not None else 1.0
        fitted = Params(tuple(map(float, kd0)), (0.0, 0.0, 0.0), min(alpha, MAX_ALPHA), e0)
        return fitted, {"converged": True, "message": "diffuse only: the specular lobe improves the error by less "
                        f"than {100 * SIMPLER_WITHIN:g} %", "starts": len(starts)}
    fitted = Params(tuple(map(float, x[:3])), tuple(map(float, x[3:6])), objective.alpha_of(float(x[6])), e)
    return fitted, {"converged": bool(ok), "message": message, "starts": len(starts)}


# --------------------------------------------------------------------------- a material, cached

def _versions() -> dict:
    import drjit as dr
    import mitsuba as mi
    return {"mitsuba": mi.__version__, "drjit": dr.__version__, "scipy": scipy.__version__, "numpy": np.__version__}


def _code_digest() -> str:
    """The source of the fitting code and of the BSDF plugins: a change fits again."""
    from validation.machine import source_digest
    from validation.mitsuba import bsdf
    return source_digest(directions, objective, bsdf, _fit_lobe, _linear_start, _nnls2, _diffuse_only)


def cache_key(m: Material, lobe: str, metric: str, samples: int, seed: int, include_mapped: bool) -> str:
    return digest({"format": FORMAT, "material": material_digest(m), "lobe": lobe, "metric": metric,
                   "samples": int(samples), "seed": int(seed), "include_mapped": bool(include_mapped),
                   "versions": _versions(), "code": _code_digest()})


def _from_meta(meta: dict, m: Material, key: str) -> Fit:
    p = {k: Params(tuple(meta[k]["kd"]), tuple(meta[k]["ks"]), float(meta[k]["alpha"]), float(meta[k]["error"]))
         for k in ("mapped", "fitted")}
    return Fit(material=m.name, bsdf=m.bsdf, digest=meta["digest"], lobe=meta["lobe"], metric=meta["metric"],
               samples=int(meta["samples"]), mapped=p["mapped"], fitted=p["fitted"], converged=bool(meta["converged"]),
               message=meta["message"], starts=int(meta["starts"]), seconds=float(meta["seconds"]), cached=True,
               key=key, extra=meta.get("extra", {}))


_direction_sets: dict = {}


def _directions(samples: int, seed: int) -> DirectionSet:
    if (samples, seed) not in _direction_sets:
        _direction_sets.clear()
        _direction_sets[(samples, seed)] = directions.direction_set(samples, seed)
    return _direction_sets[(samples, seed)]


def fit_material(m: Material, lobe: str = "phong", metric: str = DEFAULT_METRIC, samples: int = DEFAULT_SAMPLES,
                 seed: int = 0, include_mapped: bool = True, cache: bool = True, backend: str | None = None) -> Fit:
    """The fit of material ``m``'s Mitsuba BSDF by the ``lobe`` ("phong" | "blinn-phong") model
    (module docstring), from the cache when it holds it."""
    if metric not in METRICS:
        raise ValueError(f"metric: expected one of {', '.join(METRICS)}, got {metric!r}")
    dirs = _directions(samples, seed)
    key = cache_key(m, lobe, metric, dirs.samples, seed, include_mapped)
    if cache:
        entry = CACHE.load(key)
        if entry is not None:
            try:
                return _from_meta(entry.meta, m, key)
            except (KeyError, TypeError, ValueError) as e:
                CACHE.discard(key, f"the entry's fit is incomplete ({type(e).__name__}: {e})")
    t0 = time.perf_counter()
    y_true = truth_values(m, dirs, backend)
    mp = mapped_params(m)
    g = objective.geometry(dirs.b, dirs.s, lobe)
    # one BLAS thread, as in fit_lobe: a dot product's sum depends on how many threads split it, and
    # one thread gives the same bits in every process (a Dask worker runs BLAS on one)
    with threadpool_limits(1, user_api="blas"):
        e = _err(g, y_true, dirs.weight, metric, mp.kd, mp.ks, mp.alpha)
    mapped = Params(mp.kd, mp.ks, mp.alpha, e)
    fitted, info = fit_lobe(y_true, dirs, lobe, metric, mp, include_mapped)
    fit = Fit(material=m.name, bsdf=m.bsdf, digest=material_digest(m), lobe=lobe, metric=metric,
              samples=len(dirs), mapped=mapped, fitted=fitted, converged=info["converged"], message=info["message"],
              starts=info["starts"], seconds=time.perf_counter() - t0, key=key)
    if cache:
        meta = fit.as_dict()
        meta.pop("cached", None)
        CACHE.store(key, meta)
    return fit
