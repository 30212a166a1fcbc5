"""What accuracy costs in time: a grid of settings on both sides, timed and scored, and its Pareto front.

    phong-validate sweep SCENE... [-o OUTDIR] [--quick] [--runs N]

For a scene, every setting of the grid below is rendered at the scene's own size, timed (the median of ``runs`` warm
renders, each a frame that builds its shadow maps, so that the map size keeps its cost although a
Renderer keeps its maps across frames; the first render's extra time, tracing and kernel
compilation or kernel-cache loading, is reported apart as ``compile``) and scored against a
converged reference (the scene's own BSDF and integrator, with 16 times the samples of the ladder's
last point, its primitives at the grid's finest tessellation, the closest to their true shape; the
Mitsuba ladder renders that too):

- native: shading {flat, gouraud, phong} x tessellation level (``subdivisions`` of the scene's
  primitives, around the scene's own) x supersample {1, 2, 4} x area-light samples {1, 4, 16, 64}
  (scenes with an area light) x shadow-map size {256, 1024, 2048} (scenes with shadows);
- Mitsuba: spp {1, 2, 4, ...} with the integrator the scene calls for (``mi.render`` of the scene,
  timed warm, no variance bookkeeping).

Each point's time is also given as frames per second (``fps``: 1 / seconds), the rate a user of
that setting gets at that size.

Error is relative MSE (every point), mean CIEDE2000 (every point) and mean HDR-FLIP (the points on
the Pareto front, and the ones the answers quote: FLIP costs ~0.3 s a point). The Pareto front is
the set of points no other point beats in both time and relative MSE. The answers, in words: the
cheapest setting that reaches each error target, and what Mitsuba needs to match the error of
native Phong shading at equal time.

Outputs, per scene: ``OUTDIR/<scene>/sweep.json`` (every point, NaN as null), ``sweep.png`` (the
front, log-log) and ``sweep.html`` (the plot, the answers and the table; validation/perf/sweep_page.py);
``<scene>`` is the scene's report folder (validation.names.folder_name of its name). Measured
sweeps are kept in the ``sweeps`` cache of validation.store, keyed by the scene's content (its mesh
files' bytes included), the grid, the machine and the versions, so a later run reuses the timings
(the page says when they were measured).

On a Dask cluster (:func:`sweeps_on`, ``--workers`` / ``--cluster``) each point is a task:
:func:`converged`, then :func:`native_point` and :func:`mitsuba_point` for every setting, then
:func:`point_flip` where the page shows FLIP. The errors are the same as in one process (the images
are); the times are each worker's, so every point records the ``machine`` key that timed it, and the
page says when a sweep's points come from several machines (their times do not compare).
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import os
import platform
import time
from dataclasses import dataclass

import drjit
import mitsuba as mi
import numpy as np

import phong
from phong import effects as phong_effects
from phong.scene import Scene
from validation.errors import HarnessError
from validation.machine import machine_key
from validation.measure import metrics
from validation.mitsuba import scene as mitsuba_scene
from validation.mitsuba.reference import render_reference
from validation.mitsuba.variant import use_variant
from validation.store import Cache, digest, file_digest
from validation.timings import median

__all__ = ["Setting", "grid", "sweep", "sweeps_on", "pareto", "answers", "sentences", "converged", "native_point",
           "mitsuba_point", "point_flip", "CACHE"]

CACHE = Cache("sweeps")
FORMAT = 1
SHADINGS = ("flat", "gouraud", "phong")
SUPERSAMPLES = (1, 2, 4)
AREA_SAMPLES = (1, 4, 16, 64)
SHADOW_SIZES = (256, 1024, 2048)
TARGETS = (1e-1, 1e-2, 1e-3)        # relative MSE targets the answers quote
PRIMITIVES = ("sphere", "plane", "box", "cylinder", "torus")
MAX_LEVEL = {"sphere": 7, "plane": 6, "box": 5, "cylinder": 6, "torus": 5}


@dataclass(frozen=True)
class Setting:
    """One native point of the grid (None: the dimension does not apply to the scene)."""
    shading: str
    level: int | None
    supersample: int
    area_samples: int | None
    shadow_size: int | None

    def label(self) -> str:
        parts = [self.shading, f"k={self.supersample}"]
        if self.level is not None:
            parts.append(f"s={self.level}")
        if self.area_samples is not None:
            parts.append(f"N={self.area_samples}")
        if self.shadow_size is not None:
            parts.append(f"map={self.shadow_size}")
        return " ".join(parts)


# ------------------------------------------------------------------ the grid

def levels(scene: Scene, quick: bool) -> list[int] | None:
    """Tessellation levels around the scene's own (None without primitives)."""
    prims = [o for o in scene.objects if o.shape in PRIMITIVES]
    if not prims:
        return None
    base = max(o.subdivisions for o in prims)
    top = min(MAX_LEVEL[o.shape] for o in prims)
    span = (base - 1, base) if quick else (base - 2, base - 1, base, base + 1)
    return sorted({min(max(0, s), top) for s in span})


def grid(scene: Scene, quick: bool = False) -> list[Setting]:
    """Every native setting of the sweep (module docstring); dimensions the scene lacks are None."""
    effects = phong_effects.infer(scene)
    lv = levels(scene, quick) or [None]
    ks = (1, 2) if quick else SUPERSAMPLES
    area = ((1, 16) if quick else AREA_SAMPLES) if effects.area else (None,)
    maps = ((256, 1024) if quick else SHADOW_SIZES) if effects.shadows else (None,)
    return [Setting(*p) for p in itertools.product(SHADINGS, lv, ks, area, maps)]


def apply(scene: Scene, st: Setting) -> tuple[Scene, dict]:
    """The scene at this setting's tessellation, and the Renderer's keyword arguments."""
    if st.level is not None:
        objs = tuple(dataclasses.replace(o, subdivisions=min(st.level, MAX_LEVEL[o.shape]))
                     if o.shape in PRIMITIVES else o for o in scene.objects)
        scene = dataclasses.replace(scene, objects=objs)
    kw = {}
    if st.area_samples is not None:
        kw["area_samples"] = st.area_samples
    if st.shadow_size is not None:
        kw["shadow_settings"] = dataclasses.replace(scene.shadows, resolution=st.shadow_size,
                                                    area_resolution=max(64, st.shadow_size // 4))
    return scene, kw


# ------------------------------------------------------------------ timing

def time_native(scene: Scene, st: Setting, runs: int, model: str = "physical"):
    """(median seconds, compile seconds, image) of the native renderer at one setting."""
    s, kw = apply(scene, st)
    r = phong.Renderer(s, **kw)
    t0 = time.perf_counter()
    first = r.render(st.shading, model, st.supersample)
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(runs):
        r.drop_shadow_maps()      # every timed frame pays for its maps, as one image of the setting would
        t0 = time.perf_counter()
        frame = r.render(st.shading, model, st.supersample)
        times.append(time.perf_counter() - t0)
    med = median(times)
    return med, max(0.0, t_first - med), frame.image if runs else first.image


def time_mitsuba(scene: Scene, spp: int, runs: int, seed: int = 7):
    """(median seconds, compile seconds, image) of a plain Mitsuba render at ``spp``."""
    use_variant(None)
    mscene = mitsuba_scene.load(scene, spp=spp, seed=seed)
    t0 = time.perf_counter()
    img = np.asarray(mi.render(mscene, spp=spp, seed=seed), dtype=np.float32)
    t_first = time.perf_counter() - t0
    times = []
    for i in range(runs):
        t0 = time.perf_counter()
        img = np.asarray(mi.render(mscene, spp=spp, seed=seed + 1 + i), dtype=np.float32)
        times.append(time.perf_counter() - t0)
    med = median(times) if times else t_first
    return med, max(0.0, t_first - med), img[..., :3]


def spp_ladder(quick: bool) -> list[int]:
    return [1, 2, 4, 8, 16] if quick else [1, 2, 4, 8, 16, 32, 64, 128, 256]


# ------------------------------------------------------------------ scoring

def score(img, truth, flip: bool = False) -> dict:
    out = {"rel_mse": metrics.relative_mse(img, truth), "ciede2000_mean": metrics.ciede2000(img, truth)[0]}
    if flip:
        out["flip_mean"] = metrics.flip(img, truth)[0]
    return out


def pareto(points: list[dict], key: str = "rel_mse") -> list[int]:
    """Indices of the points that no other point beats in both seconds and ``key``."""
    order = sorted(range(len(points)), key=lambda i: (points[i]["seconds"], points[i][key]))
    front, best = [], math.inf
    for i in order:
        if points[i][key] < best:
            front.append(i)
            best = points[i][key]
    return front


def _interp_loglog(xs, ys, x):
    """y at x on the piecewise log-log line through (xs, ys) (xs increasing), clamped at the ends."""
    lx, ly = np.log(np.maximum(xs, 1e-12)), np.log(np.maximum(ys, 1e-30))
    return float(np.exp(np.interp(math.log(max(x, 1e-12)), lx, ly)))


def answers(native: list[dict], mitsuba: list[dict]) -> dict:
    """The cheapest setting per error target, and Mitsuba at native Phong's time and error."""
    out = {"targets": []}
    for target in TARGETS:
        hit = [p for p in native if p["rel_mse"] <= target]
        mit = [p for p in mitsuba if p["rel_mse"] <= target]
        cheapest = min(hit, key=lambda p: p["seconds"]) if hit else None
        out["targets"].append({
            "rel_mse": target,
            "native": ({"label": cheapest["label"], "seconds": cheapest["seconds"]} if cheapest else None),
            "mitsuba": ({"spp": min(mit, key=lambda p: p["seconds"])["spp"],
                         "seconds": min(mit, key=lambda p: p["seconds"])["seconds"]} if mit else None),
        })
    phongs = [p for p in native if p["shading"] == "phong"]
    if phongs and mitsuba:
        ref = max(phongs, key=lambda p: (p["supersample"], p.get("level") or 0, p.get("area_samples") or 0,
                                         p.get("shadow_size") or 0))
        ms = sorted(mitsuba, key=lambda p: p["seconds"])
        secs = [p["seconds"] for p in ms]
        errs = [p["rel_mse"] for p in ms]
        spps = [p["spp"] for p in ms]
        err_at_time = _interp_loglog(secs, errs, ref["seconds"])
        reach = [p for p in ms if p["rel_mse"] <= ref["rel_mse"]]
        out["phong"] = {
            "label": ref["label"], "seconds": ref["seconds"], "rel_mse": ref["rel_mse"],
            "mitsuba_rel_mse_at_equal_time": err_at_time,
            "mitsuba_spp_at_equal_time": _interp_loglog(secs, spps, ref["seconds"]),
            "mitsuba_to_match": ({"spp": reach[0]["spp"], "seconds": reach[0]["seconds"]} if reach else None),
        }
    return out


def sentences(ans: dict) -> list[str]:
    """The answers in words."""
    lines = []
    for t in ans["targets"]:
        n, m = t["native"], t["mitsuba"]
        native = (f"the cheapest native setting is {n['label']} ({1000 * n['seconds']:.1f} ms)" if n
                  else "no native setting reaches it (the Phong approximation's bias is larger)")
        mit = (f"Mitsuba needs {m['spp']} spp ({1000 * m['seconds']:.1f} ms)" if m
               else "Mitsuba needs more spp than the ladder holds")
        lines.append(f"To reach a relative MSE of {t['rel_mse']:g}: {native}; {mit}.")
    p = ans.get("phong")
    if p:
        match = p["mitsuba_to_match"]
        lines.append(
            f"Native Phong shading ({p['label']}) takes {1000 * p['seconds']:.1f} ms for a relative MSE of "
            f"{p['rel_mse']:.3g}. In that time Mitsuba reaches {p['mitsuba_rel_mse_at_equal_time']:.3g} "
            f"(about {p['mitsuba_spp_at_equal_time']:.1f} spp); to match native Phong's error it needs "
            + (f"{match['spp']} spp ({1000 * match['seconds']:.1f} ms)." if match else
               "more than the ladder's largest spp."))
    return lines


# ------------------------------------------------------------------ the sweep

def cache_key(scene: Scene, quick: bool, runs: int, where: str | None = None) -> str:
    """What the timings and errors of a sweep depend on: the scene (its mesh files' bytes
    included), the grid, the runs, the machine and the versions; ``where`` = "cluster" for a sweep
    whose points were timed on Dask workers (its own entry: other machines' timings)."""
    files = [file_digest(o.file) for o in scene.objects if o.file is not None]
    parts = [repr(dataclasses.replace(scene, path=None)), files, quick, runs, FORMAT, phong.__version__,
             mi.__version__, drjit.__version__, platform.node()]
    return digest(parts + ([where] if where else []))


def fine_scene(scene: Scene, quick: bool) -> tuple[Scene, int | None]:
    """The scene at the grid's finest tessellation (the closest to its true shape) and that level."""
    lv = levels(scene, quick)
    level = max(lv) if lv else None
    return apply(scene, Setting("phong", level, 1, None, None))[0], level


def converged(scene: Scene, quick: bool) -> dict:
    """The truth every point is scored against (module docstring): {"mean": (H, W, 3) float32,
    "spp", "integrator", "seconds", "level"}."""
    fine, level = fine_scene(scene, quick)
    spp = max(scene.reference.spp_or(0), 16 * spp_ladder(quick)[-1])
    truth = render_reference(fine, spp=spp)
    return {"mean": truth.mean, "spp": spp, "integrator": truth.integrator, "seconds": truth.seconds, "level": level}


def _here() -> str:
    return machine_key(None, "llvm")


def native_point(scene: Scene, st: Setting, runs: int, truth: dict) -> dict:
    """One native point of the grid, timed and scored against ``truth`` (converged()); "machine":
    the key of the machine that timed it."""
    sec, comp, img = time_native(scene, st, runs)
    return _native_entry(st, sec, comp, img, truth)


def _native_entry(st: Setting, sec: float, comp: float, img, truth: dict) -> dict:
    return {"label": st.label(), **dataclasses.asdict(st), "seconds": sec, "fps": fps(sec), "compile": comp,
            **score(img, truth["mean"]), "machine": _here()}


def fps(seconds: float) -> float | None:
    """Frames per second of a frame of ``seconds`` (None for no time)."""
    return 1.0 / seconds if seconds and seconds > 0 else None


def mitsuba_point(scene: Scene, quick: bool, spp: int, runs: int, truth: dict) -> dict:
    """One point of the Mitsuba spp ladder (the scene at the finest tessellation), timed and scored."""
    sec, comp, img = time_mitsuba(fine_scene(scene, quick)[0], spp, max(3, runs // 2))
    return {"label": f"mitsuba {spp} spp", "spp": spp, "seconds": sec, "fps": fps(sec), "compile": comp,
            **score(img, truth["mean"]), "machine": _here()}


def point_flip(scene: Scene, st: Setting, runs: int, truth: dict) -> float:
    """HDR-FLIP of a native point's image against ``truth``: the setting rendered again as
    time_native renders it (a first frame, then the warm frame whose image it keeps), which gives
    the very image the point was scored on (the renderer is deterministic)."""
    s, kw = apply(scene, st)
    r = phong.Renderer(s, **kw)
    frame = r.render(st.shading, "physical", st.supersample)
    if runs:
        frame = r.render(st.shading, "physical", st.supersample)
    return metrics.flip(frame.image, truth["mean"])[0]


def needs_flip(native: list[dict], mitsuba: list[dict]) -> list[int]:
    """The native points whose FLIP the page shows: the Pareto front's (each point's ``pareto`` set
    here) and the ones the answers quote."""
    front = pareto(native)
    ans = answers(native, mitsuba)
    quoted = {t["native"]["label"] for t in ans["targets"] if t["native"]}
    if "phong" in ans:
        quoted.add(ans["phong"]["label"])
    for i, p in enumerate(native):
        p["pareto"] = i in front
    return [i for i, p in enumerate(native) if p["pareto"] or p["label"] in quoted]


def result(scene: Scene, quick: bool, runs: int, truth: dict, native: list[dict], mitsuba: list[dict]) -> dict:
    """The JSON-ready sweep (its points' FLIP already set where needs_flip says)."""
    ans = answers(native, mitsuba)
    machines = sorted({p["machine"] for p in native + mitsuba})
    return {"format": FORMAT, "scene": scene.name, "quick": quick, "runs": runs,
            "size": [scene.camera.width, scene.camera.height],   # every point's frame: the scene's own size
            "measured": time.strftime("%Y-%m-%d %H:%M:%S"), "cached": False,
            "reference": {"spp": truth["spp"], "integrator": truth["integrator"], "seconds": truth["seconds"],
                          "level": truth["level"]},
            "native": native, "mitsuba": mitsuba, "pareto": pareto(native), "answers": ans,
            "sentences": sentences(ans), "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
            "machines": machines}


def sweep(scene: Scene, quick: bool = False, runs: int = 5, progress=None, cache: bool = True) -> dict:
    """Measure the grid and the Mitsuba ladder for one scene; returns the JSON-ready result."""
    key = cache_key(scene, quick, runs)
    hit = CACHE.load(key) if cache else None
    if hit is not None:
        return dict(hit.meta, cached=True)
    ladder = spp_ladder(quick)
    settings = grid(scene, quick)
    total = 1 + len(settings) + len(ladder)
    step = progress or (lambda done, total, what: None)
    step(0, total, f"converged reference ({max(scene.reference.spp_or(0), 16 * ladder[-1])} spp)")
    truth = converged(scene, quick)
    native, images = [], []
    for i, st in enumerate(settings):
        step(1 + i, total, st.label())
        sec, comp, img = time_native(scene, st, runs)
        images.append(img)                         # kept for the FLIP of the points the page shows
        native.append(_native_entry(st, sec, comp, img, truth))
    mitsuba = []
    for j, spp in enumerate(ladder):
        step(1 + len(settings) + j, total, f"Mitsuba {spp} spp")
        mitsuba.append(mitsuba_point(scene, quick, spp, runs, truth))
    for i in needs_flip(native, mitsuba):                # FLIP where the page shows it
        native[i]["flip_mean"] = metrics.flip(images[i], truth["mean"])[0]
    step(total, total, "done")
    res = result(scene, quick, runs, truth, native, mitsuba)
    if cache:
        CACHE.store(key, res)
    return res


def sweeps_on(pool, scenes: list[Scene], quick: bool = False, runs: int = 5, cache: bool = True) -> list[dict]:
    """sweep() of every scene with each point a task on a validation.cluster pool: the converged
    references first, every point as soon as its scene's reference is done (the scheduler passes it
    on), then the FLIP of the points that need it, each rendered again on a worker rather than
    shipped; cached sweeps (of earlier cluster sweeps) are kept."""
    out: dict[int, dict] = {}
    keys = {i: cache_key(s, quick, runs, where="cluster") for i, s in enumerate(scenes)}
    plan = {}
    futures = []
    for i, s in enumerate(scenes):
        hit = CACHE.load(keys[i]) if cache else None
        if hit is not None:
            out[i] = dict(hit.meta, cached=True)
            continue
        truth = pool.submit(converged, s, quick, label=f"{s.name} reference", tag=(i, "truth", 0))
        settings, ladder = grid(s, quick), spp_ladder(quick)
        plan[i] = {"settings": settings, "truth": truth, "native": [None] * len(settings),
                   "mitsuba": [None] * len(ladder)}
        futures.append(truth)
        futures += [pool.submit(native_point, s, st, runs, truth, label=f"{s.name} {st.label()}",
                                tag=(i, "native", j)) for j, st in enumerate(settings)]
        futures += [pool.submit(mitsuba_point, s, quick, spp, runs, truth, label=f"{s.name} mitsuba {spp} spp",
                                tag=(i, "mitsuba", j)) for j, spp in enumerate(ladder)]
    _gather(pool, futures, plan, "sweep points", release=False)     # the FLIP tasks take the references
    flips = []
    for i, p in plan.items():
        p["need"] = needs_flip(p["native"], p["mitsuba"])
        flips += [pool.submit(point_flip, scenes[i], p["settings"][j], runs, p["truth"],
                              label=f"{scenes[i].name} {p['settings'][j].label()} FLIP", tag=(i, "flip", j))
                  for j in p["need"]]
    _gather(pool, flips, plan, "FLIP of the fronts")
    for i, p in plan.items():
        res = result(scenes[i], quick, runs, p["truth_value"], p["native"], p["mitsuba"]) | {"cluster": pool.describe()}
        if cache:
            CACHE.store(keys[i], res)
        out[i] = res
    return [out[i] for i in range(len(scenes))]


def _gather(pool, futures, plan, what: str, release: bool = True) -> None:
    """The pool's results into ``plan``; a point that failed fails the sweep (HarnessError)."""
    errors = []
    for o in pool.results(futures, what, release=release):
        i, kind, j = o.tag
        if o.error is not None:
            errors.append(f"{o.label}: {o.error}")
        elif kind == "truth":
            plan[i]["truth_value"] = o.value
        elif kind == "flip":
            plan[i]["native"][j]["flip_mean"] = o.value
        else:
            plan[i][kind][j] = o.value
    if errors:
        raise HarnessError(f"{len(errors)} sweep task(s) failed; nothing was written: {errors[0]}"
                           + (f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""))
