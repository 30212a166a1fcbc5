"""What each effect a scene calls for costs in time, and what dropping it would cost in accuracy.

For every effect the native renderer simulates (phong/effects.py), the physical Phong-shaded frame
(step 4 of the ladder) is rendered with the effect and without it:

| effect   | "without"                                                                  |
|----------|----------------------------------------------------------------------------|
| shadows  | ``[effects] shadows = false`` (dataclasses.replace): no shadow-map pass     |
| specular | ``[effects] specular = false``: no specular term in the kernel             |
| ambient  | ``[effects] ambient = false``: no ambient term                             |
| area     | one sample per area light instead of N (``phong.Renderer(area_samples=1)``; a sphere |
|          | light's one sample is the point light at its centre)                       |
| indirect | Mitsuba ``direct`` instead of ``path`` (the ladder's step 2 against its base) |
| transmission | Mitsuba with clear dielectrics as their opaque Phong (rung 1a against 1) |
| subsurface | Mitsuba with media as their opaque approximation (rung 1b against its base) |

Native times are warm wall times (``Frame.timings["total"]``), the median of R runs each, the
runs of all variants alternated so that a busy machine slows them alike (each variant renders once
untimed first: its kernels compile or load from Dr.Jit's cache). R is at least ``--timing-runs``
and large enough for 0.1 s of frames per variant (at most 15). The cost of an effect is

    cost = t_with - t_without          (seconds; may come out slightly negative within noise)
    noise = hypot(MAD(t_with runs), MAD(t_without runs))      (MAD: median absolute deviation, unscaled)

Every time is a next frame: a Renderer keeps its shadow maps across frames, so a shadow's cost is
its build, once per Renderer (``build_s``: the median of ``timings["shadows"]`` over R first
frames, each after ``Renderer.drop_shadow_maps``; ``first_frame_s``: their median total), and its
lookups in every frame (``cost_s``). The accuracy
is the relative MSE (validation.measure.metrics.relative_mse) of each image against the truth (step 1):
``rel_mse_with`` and ``rel_mse_without``. Indirect light, transmission and subsurface scattering
are Mitsuba's: the seconds of the two references at the same spp (the original renders' when
cached), the integrator of each (``volpath`` against ``path`` against ``direct``: what the effect
costs in Mitsuba time), and the relMSE of each against the truth (what dropping it adds).
"""
from __future__ import annotations

import math
from dataclasses import replace

import phong
from phong import effects as phong_effects
from validation.measure import metrics
from validation.timings import mad, median

__all__ = ["effect_costs", "render_count", "NATIVE_EFFECTS"]

NATIVE_EFFECTS = ("shadows", "specular", "ambient", "area")
MIN_TIMED_S = 0.1       # seconds of timed frames per variant at least ...
MAX_RUNS = 15           # ... but no more runs than this


def _variants(effects: phong_effects.Effects) -> list[str]:
    return [e for e in NATIVE_EFFECTS if getattr(effects, e)]


def render_count(effects: phong_effects.Effects) -> int:
    """How many progress steps effect_costs reports: a warm-up per variant, then the timing runs."""
    v = len(_variants(effects))
    return v + 1 if v else 0


def timing_runs(least: int, frame_s: float) -> int:
    """R: at least ``least``, and enough that the runs of one variant take MIN_TIMED_S (a frame
    of a few milliseconds is timed many times), at most MAX_RUNS."""
    want = math.ceil(MIN_TIMED_S / max(frame_s, 1e-4))
    return int(min(max(least, want), max(least, MAX_RUNS)))


def _without(scene, effect: str, backend: str):
    """A Renderer of ``scene`` with ``effect`` dropped (table of the module docstring)."""
    if effect == "area":
        return phong.Renderer(scene, backend, area_samples=1)
    return phong.Renderer(replace(scene, effects=replace(scene.effects, **{effect: False})), backend)


def _median(xs) -> float | None:
    return median(xs) if xs else None


def _native_costs(scene, renderer, effects, truth, k, settings, progress, frame_s):
    """{effect: entry}, {effect: image without it}."""
    names = _variants(effects)
    if not names:
        return {}, {}
    others = {e: _without(scene, e, settings.backend) for e in names}
    images = {}
    for e, r in others.items():
        with progress.render(f"cost: without {e} (warm-up)") as advance:
            images[e] = r.render("phong", "physical", k).image
            advance(1)
    times = {e: [] for e in ["with", *names]}
    builds, firsts = [], []
    with_image = None
    runs = timing_runs(settings.timing_runs, frame_s)
    with progress.render(f"cost: {runs} timing runs of {len(names) + 1} variants", runs) as advance:
        for i in range(runs):
            if "shadows" in names:   # a first frame: the maps built again, then kept for the next
                renderer.drop_shadow_maps()
                first = renderer.render("phong", "physical", k)
                builds.append(first.timings.get("shadows", 0.0))
                firsts.append(first.timings["total"])
            f = renderer.render("phong", "physical", k)
            times["with"].append(f.timings["total"])
            with_image = f.image
            for e in names:
                times[e].append(others[e].render("phong", "physical", k).timings["total"])
            advance(i + 1)
    t_with = _median(times["with"])
    rel_with = metrics.relative_mse(with_image, truth)
    out = {}
    for e in names:
        t_without = _median(times[e])
        noise = math.hypot(mad(times["with"]), mad(times[e]))
        out[e] = {"with_s": t_with, "without_s": t_without, "cost_s": t_with - t_without, "noise_s": noise,
                  "rel_mse_with": rel_with, "rel_mse_without": metrics.relative_mse(images[e], truth),
                  "without": ("1 sample per area light instead of "
                              + ", ".join(str(light.samples) for light in scene.lights
                                          if light.type in ("area", "sphere"))
                              if e == "area" else f"[effects] {e} = false"),
                  "runs": runs}
    if "shadows" in out:
        out["shadows"].update(build_s=_median(builds), first_frame_s=_median(firsts))
    return out, images


#: effect -> (the render without it, the renders it is measured against in order of preference, "without" text)
MITSUBA_EFFECTS = {
    "indirect": ("direct", ("no_media", "no_transmission", "rgb_transport", "truth"),
                 "Mitsuba direct instead of path"),
    "transmission": ("no_transmission", ("rgb_transport", "truth"),
                     "Mitsuba with clear dielectrics as their opaque Phong"),
    "subsurface": ("no_media", ("no_transmission", "rgb_transport", "truth"),
                   "Mitsuba with media as their opaque approximation"),
}


def _mitsuba_cost(renders, effect: str) -> dict | None:
    """The cost entry of an effect that only Mitsuba simulates, from the ladder's renders."""
    without_id, bases, text = MITSUBA_EFFECTS[effect]
    if without_id not in renders:
        return None
    truth, without = renders["truth"], renders[without_id]
    w = renders[next(b for b in bases if b in renders)]
    t_without = without.seconds if not without.same_as else renders[without.same_as].seconds
    return {"with_s": w.seconds, "without_s": t_without, "cost_s": w.seconds - t_without,
            "rel_mse_with": metrics.relative_mse(w.image, truth.image) if w is not truth else 0.0,
            "rel_mse_without": metrics.relative_mse(without.image, truth.image),
            "with_integrator": w.meta.get("integrator"), "without_integrator": without.meta.get("integrator"),
            "spp": without.meta.get("spp"), "without": text, "side": "mitsuba", "note": _note(w, without)}


def _note(w, without) -> str:
    """What the two references' times compare: equal spp, or (spp "auto") each its own."""
    cached = "of the original renders when loaded from the cache"
    if w.meta.get("spp") == without.meta.get("spp"):
        return f"reference render times at equal spp ({cached})"
    return (f"reference render times, each at the spp its precision asked for ({w.meta.get('spp')} and "
            f"{without.meta.get('spp')}: [reference] spp = \"auto\"; {cached})")


def effect_costs(scene, renderer, effects: phong_effects.Effects, renders: dict, k: int, settings, progress):
    """(effects dict, {effect: native image without it}).

    The dict: {name: {"on", "why", "simulated_by", "cost": entry | None}} for every effect of
    phong.effects, entry as the module docstring states (native: with_s, without_s, cost_s,
    rel_mse_with, rel_mse_without, runs; shadows: build_s, first_frame_s)."""
    truth = renders["truth"].image
    native, images = _native_costs(scene, renderer, effects, truth, k, settings, progress,
                                   renders["native_phong"].seconds)
    out = {}
    sides = {"shadows": "native shadow maps; Mitsuba traces exact visibility",
             "area": "native: N point samples per light; Mitsuba: the area (or sphere) emitter",
             "specular": "the specular term (native kernel; Mitsuba's BSDF lobe)",
             "ambient": "native ka La; Mitsuba's constant emitter",
             "indirect": "Mitsuba path tracing (native: none, the ambient term stands in)",
             "transmission": "Mitsuba path tracing through dielectrics (native: an opaque Phong stand-in, kd = 0, "
                             "ks = F0)",
             "subsurface": "Mitsuba volumetric path tracing in the media (native: an opaque Lambertian stand-in, "
                           "kd = R_d of the dipole, ks = F0)"}
    for name, entry in effects.as_dict().items():
        cost = native.get(name)
        if name in MITSUBA_EFFECTS and entry["on"]:
            cost = _mitsuba_cost(renders, name)
        out[name] = {"on": bool(entry["on"]), "why": entry["why"], "simulated_by": sides[name], "cost": cost}
    return out, images
