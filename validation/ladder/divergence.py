"""The divergence ladder: the gap between native Phong shading and the physical truth, in steps.

Each rung is one render that changes one thing from its base rung, and each is measured on its
own: against its base (the step's own gap) and against the truth (the gap so far).

| step    | render                                                        | changes from its base   |
|---------|---------------------------------------------------------------|-------------------------|
| 1       | Mitsuba, the scene's BSDFs (the truth): ``volpath`` for media, | -                       |
|         | ``path`` for transmission or indirect light, else ``direct``;  |                         |
|         | spectral (``llvm_ad_spectral``) when a colour is a spectrum    |                         |
| 1r      | Mitsuba RGB, every spectrum as its RGB (spectral scenes only)  | the per-channel product |
| 1a      | Mitsuba, transmissive materials as their opaque Phong (if any) | transmission off        |
| 1b      | Mitsuba, media as their opaque approximation (if any; base 1a, | subsurface off          |
|         | else 1)                                                        |                         |
| 2       | Mitsuba ``direct`` of the scene with 1a's and 1b's stand-ins   | indirect light off      |
|         | (the very render of the rung before when that is ``direct``)   |                         |
| 2a      | Mitsuba ``direct``, every material as the ``phong`` plugin with | the BRDF model, at its  |
|         | its *fitted* coefficients (base: 2)                            | best                    |
| 3       | Mitsuba ``direct``, every material as the ``phong`` plugin     | the BRDF model           |
| 4       | native, Phong shading, physical model, k x k supersampled      | the renderer             |
| 5       | native Gouraud shading                                         | shading (base: 4)        |
| 6       | native flat shading                                            | shading (base: 5)        |
| 7       | native Phong shading, classic model, times a fitted scale s    | the model (base: 4)      |
| 8       | native Phong shading, the ``blinn-phong`` model                 | the lobe (base: 4)       |
| ambient | native ka La (buffers["ambient"]) against Mitsuba's ``constant`` emitter alone | (see below) |

The ambient row's Mitsuba side: the scene with its lights removed, ``direct``, the scene's BSDFs;
its gap is the occlusion and the glossy reflection of the environment that ka La leaves out.

A scene read from Mitsuba 3 XML (``scene.source``) has the file itself as step 1 (its integrator,
sensor, film, filter and visible emitters), and every other Mitsuba rung is that file with only
what the rung changes changed (validation.mitsuba.xml_rungs: the integrator for step 2, each BSDF
for steps 2a and 3, dielectrics for 1a and 1b, the lights for the ambient row), so the user's
sensor, film, filter, shapes, emitters and transforms are in every rung; what the native side
draws differently (a tessellated sphere, no emitter shape, a box filter) is step 4's gap, and the
translation names it.

Rung 1r (``rgb_transport``) is the truth's very scene in the RGB variant, every spectrum replaced
by the RGB it stands for (phong.spectra): light times reflectance per channel instead of per
wavelength, the lecture's product of colours; its gap is metamerism (zero for a D65 light, which is
RGB white), and the rungs below it render in RGB as before.

Rungs 1a and 1b are the scene with ``[effects] transmission = false`` and then ``subsurface =
false`` (dataclasses.replace): Mitsuba draws the same opaque stand-ins as the native renderer
(phong/materials.py), so their gaps are what transmission and subsurface transport add beyond the
Phong model, and the rest of the ladder (step 2 on) measures the scene the native side can draw.
A rung absent from a scene is skipped: the next rung's base is the one before it. Step 2 onwards
render the scene with the stand-ins. Subsurface scenes are also measured over the regions of
:func:`validation.measure.regions.medium_regions` (the lit side, the terminator, the dark side and
the thin parts of the medium-filled objects), which overlap the others.

Step 2's gap is the indirect light that Phong's ambient term stands in for; step 3's the BRDF
model (Phong lobe against microfacets and Fresnel: zero for ``phong`` / ``diffuse`` materials),
which step 2a splits in two: 2a renders every material as the Phong lobe that best fits its BSDF
(validation.fit: kd, ks per channel and alpha fitted to Mitsuba's own BSDF in the cosine-weighted
log metric; a ``phong`` material, and a dielectric's opaque stand-in, is its own fit), so that 2a
against 2 is what *no* Phong can reach and 3 against 2a what the mapping of phong.materials loses
(the ladder's ``brdf_gap``). 2a is the very render of step 3 (``identical``) when every fit
recovers the mapping (scenes of ``phong`` and ``diffuse`` materials); step 4's the native
approximations of light (area-light samples, shadow maps, ka La) and its agreement test
(validation/measure/agreement.py) is the verdict; steps 5 and 6 the interpolation the lecture
compares; step 7 the classic model after one least-squares exposure scale

    s = sum(x y) / sum(x x)     over foreground pixels p (object != -1) and channels,

x the classic image and y the truth (s = 1 when x is black there); step 8 replaces Phong's mirror
lobe by Blinn-Phong's normalized half-vector lobe (the mapped parameters, like step 4: most
engines' choice, measured against the truth like every rung). The native rungs always use the
mapped parameters; a scene whose own ``[render]`` setting is no rung (``phong_parameters =
"fitted"``, a classic or Blinn-Phong model in flat or Gouraud shading) gets a render of its own,
``native_default``, measured against the truth.

Measures of an image a against an image b (validation.measure.metrics.compare): relMSE, RMSE, CIEDE2000
mean and p95 (with the exposure used), HDR-FLIP (against the truth only: it is the slowest metric,
and a rung's own gap is read from the others), the z-score against the combined standard error
sqrt(sigma_a^2 + sigma_b^2) (0 for a native image), over the whole image and the regions of
validation.measure.regions from step 4's buffers, plus a ``shadow`` region (overlapping the others):
pixels that either renderer shows (partly) in shadow (regions.shadow_region, with the native image
rendered with shadows forced off and step 3's Mitsuba image). A rung whose base is a
Mitsuba render also gets a noise test: the agreement test with the combined standard error.

Native renders are made 1 + R times (R = ``timing_runs``): the first frame (tracing, kernels
compiled or loaded from Dr.Jit's cache) and R warm frames, whose per-pass timings are kept, every
sample (``timing_samples``: {pass: [seconds, ...]}), and whose medians are the render's time and
``timings`` (the first frame is reported apart). Each warm frame is followed by one sample of
validation.machine.speed_probe (``speed_probe``: [seconds, ...]): how fast the machine ran then;
``machine_key`` (validation.machine.machine_key) names the machine and software that timed them (a
cluster worker's, in a distributed run: timings compare only within one key).

The signed map of a rung against b is d = (Y(a) - Y(b)) / (Y(b) + 0.01 level), level the 99th
percentile of the truth's luminance over lit foreground pixels: > 0 where a is brighter.

The ladder's wall time is kept by phase (``Ladder.phases``, validation.phases): the fits, the
references, the native renders, the effect costs and the metrics (everything measured after them).

Which tests must pass (``must_pass`` = "auto"): step 3's, when every material is ``phong`` or
``diffuse``; step 4's, when the scene calls for no native approximation of light: no shadows
(neither simulated nor possible: one convex object), no area light, an ambient term that is
exact (no [ambient], or ks = 0 and ka = kd everywhere), and no step in the shading inside a
surface (a Phong exponent of 0, a spot light with beam = cutoff), where a k x k box filter does
not converge to the pixel integral, and a reference that Mitsuba's float32 arithmetic can
compute (validation.stability.limits: not a tiny scene, one far from the origin, a
spot cone narrower than float32 resolves), and no triangle on the very vertices of another (a
surface drawn twice, once per winding: which one is seen is undefined), and, for a scene
translated from a Mitsuba XML file, no approximation of the translation between step 3 and native
shading (validation.mitsuba.xml_rungs.step4_approximations: a tessellated sphere, a filter, a
mask, ...); the ambient row's when ka La is exact. "all" requires
every test, "none" none. A test not required is still run and reported.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

import phong
from phong import effects as phong_effects
from phong import geometry
from phong.materials import phong_params
from phong.scene import AUTO_SPP, MODEL_LOBE, EffectOverrides, Scene
from validation.fit import scene as fit_scene
from validation.fit import table as fit_table
from validation.ladder import costs
from validation.ladder.settings import DEFAULT_SUPERSAMPLE, MUST_PASS_MODES, LadderSettings
from validation.machine import machine_key, speed_probe
from validation.measure import agreement, metrics
from validation.measure.images import bright_level
from validation.measure.regions import medium_regions, regions, shadow_region
from validation.mitsuba import xml_rungs
from validation.mitsuba.probe import chord_lengths
from validation.mitsuba.reference import render_reference
from validation.mitsuba.scene import choose_integrator
from validation.phases import Phases
from validation.progress import NoProgress
from validation.stability.limits import reference_limits
from validation.timings import median

__all__ = ["LadderSettings", "Render", "Rung", "AgreementCheck", "Ladder", "ladder",
           "required_tests", "default_render", "DEFAULT_SUPERSAMPLE", "STEPS", "NATIVE_RUNGS", "scene_fits",
           "brdf_gap"]

#: (step, rung id, title, what changes, what the gap is)
STEPS = (
    ("1", "truth", "Mitsuba, the scene's BSDFs", "-", "the truth"),
    ("1r", "rgb_transport", "Mitsuba RGB, every spectrum as its RGB", "spectra -> RGB",
     "the per-channel product of RGB colours against light times reflectance per wavelength (metamerism)"),
    ("1a", "no_transmission", "Mitsuba, transmissive materials as their opaque Phong", "transmission off",
     "light through glass and water: refraction, caustics, what lies behind (native: kd = 0, ks = F0)"),
    ("1b", "no_media", "Mitsuba, media as their opaque approximation", "subsurface off",
     "subsurface transport against an opaque Lambertian with kd = R_d (Jensen et al.'s dipole), ks = F0"),
    ("2", "direct", "Mitsuba, direct light only", "indirect light off",
     "the indirect light that Phong's ambient term stands in for"),
    ("2a", "fitted_brdf", "Mitsuba, materials as their fitted phong BRDF", "the BRDF model, at its best",
     "what no Phong reaches: the BSDF against the Phong lobe that fits it best (0 for phong / diffuse materials)"),
    ("3", "phong_brdf", "Mitsuba, materials as the phong BRDF", "the BRDF model",
     "Phong lobe against microfacets and Fresnel (0 for phong / diffuse materials)"),
    ("4", "native_phong", "native, Phong shading, physical model", "the renderer",
     "the native approximations of light (area samples, shadow maps, ka La)"),
    ("5", "native_gouraud", "native, Gouraud shading", "shading: Phong -> Gouraud",
     "colours interpolated from the vertices"),
    ("6", "native_flat", "native, flat shading", "shading: Gouraud -> flat", "one evaluation per triangle"),
    ("7", "native_classic", "native, Phong shading, classic model (scaled)", "the model: physical -> classic",
     "the lecture's unitless model, after one fitted exposure scale"),
    ("8", "native_blinn", "native, Phong shading, Blinn-Phong model", "the lobe: Phong -> Blinn-Phong",
     "the normalized half-vector lobe most engines ship instead of the mirror lobe"),
)
BASES = {"truth": None, "rgb_transport": "truth", "no_transmission": "rgb_transport",
         "no_media": "no_transmission", "direct": "no_media",
         "fitted_brdf": "direct", "phong_brdf": "direct", "native_phong": "phong_brdf",
         "native_gouraud": "native_phong", "native_flat": "native_gouraud", "native_classic": "native_phong",
         "native_blinn": "native_phong"}
#: the native rungs: (id, label, shading, model), mapped parameters
NATIVE_RUNGS = (("native_phong", "4 · native Phong shading", "phong", "physical"),
                ("native_gouraud", "5 · native Gouraud shading", "gouraud", "physical"),
                ("native_flat", "6 · native flat shading", "flat", "physical"),
                ("native_classic", "7 · native classic model", "phong", "classic"),
                ("native_blinn", "8 · native Blinn-Phong model", "phong", "blinn-phong"))


@dataclass
class Render:
    """One image of the ladder: a Mitsuba estimate (with its standard error) or a native frame."""
    id: str
    label: str
    side: str                      # "mitsuba" | "native"
    image: np.ndarray              # (H, W, 3) float32 linear radiance
    stderr: np.ndarray | None      # Mitsuba only
    seconds: float                 # the render's own time (of the original render when cached)
    meta: dict = field(default_factory=dict)
    same_as: str | None = None     # the id of the render this one is (no render of its own)

    def as_dict(self) -> dict:
        return {"id": self.id, "label": self.label, "side": self.side, "seconds": float(self.seconds),
                "same_as": self.same_as, **self.meta}


@dataclass
class Rung:
    """A step of the ladder and its measurements."""
    step: str
    id: str
    title: str
    changes: str
    gap: str
    render: str                    # a Render id
    base: str | None               # the rung (or render) it is measured against
    expected: str                  # "truth" | "identical" | "noise" | "gap"
    vs_base: dict | None = None    # metrics.compare summary (+ "shadow" region)
    vs_truth: dict | None = None
    noise_test: dict | None = None # agreement against the base within Monte Carlo noise
    scale: float | None = None     # step 7's fitted exposure scale
    note: str = ""
    maps: dict = field(default_factory=dict, repr=False)   # "base", "truth" signed maps; "z"

    def as_dict(self) -> dict:
        return {"step": self.step, "id": self.id, "title": self.title, "changes": self.changes, "gap": self.gap,
                "render": self.render, "base": self.base, "expected": self.expected, "vs_base": self.vs_base,
                "vs_truth": self.vs_truth, "noise_test": self.noise_test, "scale": self.scale, "note": self.note}


@dataclass
class AgreementCheck:
    """An agreement test of the ladder and whether it must pass."""
    id: str                        # "brdf" | "agreement" | "ambient"
    step: str
    title: str
    must_pass: bool
    why: str
    agreement: dict

    @property
    def verdict(self) -> str:
        return self.agreement["verdict"]

    def as_dict(self) -> dict:
        return {"id": self.id, "step": self.step, "title": self.title, "must_pass": self.must_pass,
                "why": self.why, "verdict": self.verdict, "agreement": self.agreement}


@dataclass
class Ladder:
    """Every render, rung and test of one scene."""
    scene: Scene
    spp: int
    supersample: int
    effects: phong_effects.Effects
    renders: dict[str, Render]
    rungs: list[Rung]
    checks: list[AgreementCheck]
    costs: dict
    regions: dict[str, np.ndarray] = field(repr=False, default_factory=dict)
    buffers: dict = field(repr=False, default_factory=dict)
    seconds: float = 0.0
    external: list = field(default_factory=list)    # other renderers' rungs (validation.ladder.external)
    brdf_gap: dict = field(default_factory=dict)    # step 3 against 2a, 2a against 2 (brdf_gap())
    phases: Phases = field(default_factory=Phases)  # where its time went (validation.phases)

    @property
    def verdict(self) -> str:
        """fail: a test that must pass failed (another renderer's only with --must-pass all);
        diverges: only tests not required failed; pass; untested: the step-4 test had no pixel to test."""
        if any(c.must_pass and c.verdict != "pass" for c in self.checks if c.verdict != "untested"):
            return "fail"
        if any(e.must_pass and e.verdict == "fail" for e in self.external):
            return "fail"
        if any(c.verdict == "fail" for c in self.checks):
            return "diverges"
        if any(c.id == "agreement" and c.verdict == "untested" for c in self.checks):
            return "untested"
        return "pass"

    def rung(self, rid: str) -> Rung:
        return next(r for r in self.rungs if r.id == rid)

    def as_dict(self) -> dict:
        return {"spp": self.spp, "supersample": self.supersample, "verdict": self.verdict,
                "seconds": float(self.seconds),
                "renders": [r.as_dict() for r in self.renders.values()],
                "ladder": [r.as_dict() for r in self.rungs if r.step != "ambient"],
                "ambient": next((r.as_dict() for r in self.rungs if r.step == "ambient"), None),
                "checks": [c.as_dict() for c in self.checks],
                "external": [e.as_dict() for e in self.external],
                "region_pixels": {k: int(v.sum()) for k, v in self.regions.items()},
                "brdf_gap": self.brdf_gap}


# --------------------------------------------------------------------------- measures

def truth_level(truth: np.ndarray, foreground: np.ndarray) -> float:
    """The 99th percentile of the truth's luminance over lit foreground pixels (1 when none)."""
    return bright_level(truth, foreground)


def measure(a: Render, b: Render, buffers, extra_regions: dict, level: float, scale: float = 1.0,
            flip: bool = True):
    """(summary, signed map, z map) of render a (times scale) against render b (module docstring)."""
    img = a.image * np.float32(scale) if scale != 1.0 else a.image
    err = metrics.combined_stderr(a.stderr, b.stderr)
    same = np.array_equal(img, b.image)       # FLIP of an image against itself is 0: skip its cost
    summary, maps = metrics.compare(img, b.image, err, buffers, flip=flip and not same, extra_regions=extra_regions)
    if flip and same:
        for part in [summary, summary.get("foreground", {}), *summary.get("regions", {}).values()]:
            if part:
                part["flip_mean"] = 0.0 if part.get("pixels") else None
    return summary, metrics.signed_map(img, b.image, level), maps.get("z")


def noise_test(a: Render, b: Render, buffers, scale: float = 1.0) -> dict:
    """The agreement test of a against b with the combined standard error (b must be Mitsuba)."""
    img = a.image * np.float32(scale) if scale != 1.0 else a.image
    err = metrics.combined_stderr(a.stderr, b.stderr)
    return agreement.agreement(img, b.image, err, buffers=buffers).as_dict()


# --------------------------------------------------------------------------- which tests must pass

def _used_materials(scene: Scene):
    names = {o.material for o in scene.objects}
    return [m for m in scene.materials if m.name in names]


def _steps_in_shading(scene: Scene, mats, effects: phong_effects.Effects) -> str:
    """What makes the shaded radiance jump inside a surface (not at a silhouette), or "": a lobe
    max(0, r . b)^0 (exponent 0 with ks > 0) or a spot light whose beam equals its cutoff."""
    why = []
    if effects.specular and any(max(phong_params(m).ks) > 0 and phong_params(m).alpha == 0 for m in mats):
        why.append("a Phong exponent of 0 (the lobe is a step at r . b = 0)")
    if any(getattr(light, "type", "") == "spot" and light.beam >= light.cutoff for light in scene.lights):
        why.append("a spot light with beam = cutoff (a step at the cone's edge)")
    return " and ".join(why)


def _reference_limits(scene: Scene) -> list[str]:
    """Where Mitsuba's own float32 arithmetic makes the reference untrustworthy (a tiny scene,
    one far from the origin, a spot cone narrower than float32 acos resolves):
    validation.stability.limits' rows that carry a note."""
    try:
        rows = reference_limits(scene)
    except Exception:  # noqa: BLE001 - a check that cannot run leaves the rule as it is
        return []
    return [f"the reference's precision: {r.note}" for r in rows if r.note]


def _coincident_faces(scene: Scene) -> int:
    """How many triangles of the scene lie on the very vertices of another (a sheet drawn once per
    winding, on shared vertices): which of the two a renderer shows is undefined, so native and
    Mitsuba may differ."""
    try:
        geo = geometry.scene_geometry(scene)
    except Exception:  # noqa: BLE001 - a scene whose geometry cannot load fails where it renders
        return 0
    f = np.sort(geo.faces.astype(np.int64), axis=1)
    v = int(geo.faces.max()) + 1 if len(f) else 1
    keys = (f[:, 0] * v + f[:, 1]) * v + f[:, 2] if v < 1 << 21 else f      # one int64 a face while v^3 < 2^63
    _, counts = np.unique(keys, axis=0, return_counts=True)
    return int(counts[counts > 1].sum())


def required_tests(scene: Scene, effects: phong_effects.Effects, mode: str = "auto") -> dict[str, tuple[bool, str]]:
    """{"brdf" | "agreement" | "ambient": (must pass, why)} (rules of the module docstring)."""
    if mode not in MUST_PASS_MODES:
        raise ValueError(f"must_pass: expected one of {', '.join(MUST_PASS_MODES)}, got {mode!r}")
    if mode != "auto":
        why = f"--must-pass {mode}"
        return {k: (mode == "all", why) for k in ("brdf", "agreement", "ambient")}
    mats = _used_materials(scene)
    other = sorted({m.bsdf for m in mats if m.bsdf not in ("phong", "diffuse")})
    brdf = (not other, "every material is phong or diffuse: the BRDF gap must be zero" if not other
            else f"{', '.join(other)} materials: the Phong lobe only approximates them")
    inferred = phong_effects.infer(replace(scene, effects=EffectOverrides()))
    approx = []
    if effects.shadows:
        approx.append("shadow maps approximate exact visibility")
    elif inferred.shadows:
        approx.append("objects can occlude each other, but native shadows are off")
    if effects.area:
        approx.append("area lights are sampled at N points")
    steps = _steps_in_shading(scene, mats, effects)
    if steps:
        approx.append(f"{steps}: the k x k box filter does not converge to the pixel integral at a step")
    exact_ambient = all((not effects.specular or max(phong_params(m).ks) == 0)
                        and phong_params(m).ka == phong_params(m).kd for m in mats)
    occluded = inferred.shadows
    if effects.ambient and not (exact_ambient and not occluded):
        approx.append("ka La is exact only for an unoccluded Lambertian surface with ka = kd")
    approx += _reference_limits(scene)
    translated = xml_rungs.step4_approximations(scene)
    if translated:
        approx.append(f"the translation of the scene's file approximates {'; '.join(translated)}")
    twins = _coincident_faces(scene)
    if twins:
        approx.append(f"{twins} triangles lie on the vertices of another (one surface drawn twice): which one "
                      f"a renderer shows is undefined")
    agreement = (not approx, "no native approximation of light: native Phong must agree within noise"
                 if not approx else "not required: " + "; ".join(approx))
    amb_ok = exact_ambient and not occluded
    ambient = (amb_ok, "one convex object, ks = 0 and ka = kd: ka La is exact" if amb_ok else
               "not required: " + ("objects can occlude the environment" if occluded
                                   else "ka La misses the glossy reflection of the environment, or ka != kd"))
    return {"brdf": brdf, "agreement": agreement, "ambient": ambient}


# --------------------------------------------------------------------------- rendering

def _reference(scene, rid, label, settings: LadderSettings, spp, progress, **kw) -> Render:
    t0 = time.perf_counter()
    with progress.render(label, scene.reference.max_spp if spp == AUTO_SPP else spp) as advance:
        ref = render_reference(scene, spp, settings.seed, backend=settings.backend, cache=settings.cache,
                               progress=advance, **kw)
    meta = ref.meta()
    meta.pop("versions", None)
    meta.update(kind="reference", wall_s=time.perf_counter() - t0)
    return Render(rid, label, "mitsuba", ref.mean, ref.stderr, ref.seconds, meta)


def _native(renderer, rid, label, shading, model, k, progress, buffers=False, runs=1, backend="llvm"):
    """A native render: the first frame (tracing, kernels compiled or loaded from Dr.Jit's cache)
    and ``runs`` warm ones, whose per-pass timings are kept, every sample and their medians, each
    followed by a sample of the machine's speed."""
    with progress.render(label, 1 + runs) as advance:
        first = renderer.render(shading, model, k, buffers=buffers)
        if buffers:   # a frame with buffers takes another path: record the frozen pixel pass untimed too,
            renderer.render(shading, model, k)   # or the first timed frame pays its recording and compile
        speed_probe(backend)                           # its kernel compiles once, untimed
        advance(1)
        samples: dict[str, list[float]] = {}
        probe = []
        for i in range(runs):
            frame = renderer.render(shading, model, k)
            for key, v in frame.timings.items():
                samples.setdefault(key, []).append(float(v))
            probe.append(speed_probe(backend))
            advance(2 + i)
    frame.buffers = first.buffers
    st = frame.stats
    medians = {key: median(v) for key, v in samples.items()}
    meta = {"kind": "native", "shading": shading, "model": model, "supersample": k,
            "phong_parameters": renderer.phong_parameters,
            "first_frame_s": float(first.timings["total"]), "timings": medians, "timing_samples": samples,
            "speed_probe": probe, "machine_key": machine_key(None, backend),
            "stats": {key: st[key] for key in ("triangles", "screen_triangles", "fragments", "samples",
                                               "backend") if key in st}}
    return Render(rid, label, "native", frame.image, None, medians["total"], meta), frame


def _same(render: Render, rid: str, label: str) -> Render:
    return Render(rid, label, render.side, render.image, render.stderr, 0.0, dict(render.meta),
                  same_as=render.id)


def opaque(scene: Scene, *names: str) -> Scene:
    """The scene with ``[effects] NAME = false`` for each name (transmission, subsurface)."""
    return replace(scene, effects=replace(scene.effects, **{n: False for n in names}))


def base_of(rid: str, renders: dict) -> str | None:
    """A rung's base: BASES', or, when that rung is absent from the scene, its own base."""
    b = BASES[rid]
    while b is not None and b not in renders:
        b = BASES[b]
    return b


def scene_fits(scene: Scene, settings: LadderSettings) -> dict:
    """Material name -> {lobe: Fit} of the scene's materials that have a fit (validation.fit): the
    phong lobe (step 2a), and the scene's own lobe when its [render] asks for fitted parameters.
    Recorded in the fitted-parameters table phong reads (unless the cache is off)."""
    lobes = ["phong"]
    if scene.render.phong_parameters == "fitted" and MODEL_LOBE[scene.render.model] not in lobes:
        lobes.append(MODEL_LOBE[scene.render.model])
    fits = fit_scene.scene_fits(scene, tuple(lobes), settings.fit_metric, settings.fit_samples, settings.cache,
                                settings.backend)
    if fits and settings.cache:
        fit_table.record([(scene.material(name), f) for name, by in fits.items() for f in by.values()])
    return fits


def _fit_meta(scene: Scene, fits: dict) -> dict:
    return {name: {"bsdf": scene.material(name).bsdf, "metric": f["phong"].metric,
                   "mapped": f["phong"].mapped.as_dict(), "fitted": f["phong"].fitted.as_dict(),
                   "converged": f["phong"].converged} for name, f in fits.items()}


def references(scene: Scene, effects: phong_effects.Effects, settings: LadderSettings, progress,
               fits: dict | None = None) -> dict[str, Render]:
    """Steps 1-3 (1r for a spectral scene, 1a, 1b when the scene calls for them, 2a) and the ambient
    row's Mitsuba renders (step 2 is the rung before it when that is already direct; 2a is step 3 when every fit
    recovers the mapping). ``fits``: scene_fits(scene, settings)."""
    spp = settings.spp_for(scene)
    fits = scene_fits(scene, settings) if fits is None else fits
    if scene.spectral:
        out = {"truth": _reference(scene, "truth", "1 · Mitsuba spectral, the scene's BSDFs and spectra (truth)",
                                   settings, spp, progress, spectral=True, truth=True),
               "rgb_transport": _reference(scene, "rgb_transport", "1r · Mitsuba RGB, spectra as their RGB",
                                           settings, spp, progress)}
    else:
        out = {"truth": _reference(scene, "truth", "1 · Mitsuba, the scene's BSDFs (truth)", settings, spp, progress,
                                   truth=True)}
    dropped = []
    for name, rid, label in (("transmission", "no_transmission", "1a · Mitsuba, transmission off (opaque Phong)"),
                             ("subsurface", "no_media", "1b · Mitsuba, subsurface off (opaque R_d)")):
        if getattr(effects, name):
            dropped.append(name)
            out[rid] = _reference(opaque(scene, *dropped), rid, label, settings, spp, progress)
    drawable = opaque(scene, *dropped) if dropped else scene
    integ, _ = choose_integrator(drawable)
    before = out[base_of("direct", out)]
    if integ == "direct":
        out["direct"] = _same(before, "direct", "2 · Mitsuba, direct light")
    else:
        out["direct"] = _reference(drawable, "direct", "2 · Mitsuba, direct light", settings, spp, progress,
                                   integrator="direct")
    p3 = _reference(drawable, "phong_brdf", "3 · Mitsuba, phong BRDF", settings, spp, progress,
                    integrator="direct", materials="phong")
    d = out["direct"]
    if np.array_equal(p3.image, d.image) and np.array_equal(p3.stderr, d.stderr):
        p3.same_as = d.same_as or d.id      # the same Mitsuba scene (phong materials): the same image
    label = "2a · Mitsuba, fitted phong BRDF"
    if fit_scene.recovers_mapping(scene, fits):
        p2a = _same(out[p3.same_as] if p3.same_as else p3, "fitted_brdf", label)
    else:
        p2a = _reference(fit_scene.phong_scene(drawable, fits), "fitted_brdf", label, settings, spp, progress,
                         integrator="direct")
    p2a.meta["fits"] = _fit_meta(scene, fits)
    out["fitted_brdf"], out["phong_brdf"] = p2a, p3
    if effects.ambient:
        env = replace(drawable, lights=())
        out["mitsuba_ambient"] = _reference(env, "mitsuba_ambient", "Mitsuba, the environment alone", settings, spp,
                                            progress, integrator="direct")
    return out


def own_setting(scene: Scene) -> tuple[str, str, str]:
    """(shading, model, phong_parameters) of the scene's own [render] setting."""
    return scene.render.shading, scene.render.model, scene.render.phong_parameters


def natives(scene: Scene, settings: LadderSettings, progress, fits: dict | None = None):
    """(renderer, {id: Render}, step-4 frame with buffers): steps 4-8 (mapped parameters), and the
    scene's own [render] setting when the ladder has no rung for it (``native_default``; fitted
    parameters from ``fits``, scene_fits(scene, settings))."""
    k = settings.k_for(scene)
    r = phong.Renderer(scene, settings.backend, phong_parameters="mapped")
    out = {}
    frame = None
    for rid, label, shading, model in NATIVE_RUNGS:
        out[rid], f = _native(r, rid, label, shading, model, k, progress, buffers=rid == "native_phong",
                              runs=settings.timing_runs, backend=settings.backend)
        frame = frame or f
    shading, model, parameters = own_setting(scene)
    if default_render(scene) == "native_default":
        own = r
        if parameters == "fitted":
            fits = scene_fits(scene, settings) if fits is None else fits
            own = phong.Renderer(scene, settings.backend, phong_parameters="fitted",
                                 fitted=fit_scene.table(scene, fits))
        label = f"scene default: {shading} {model}" + (", fitted parameters" if parameters == "fitted" else "")
        out["native_default"], _ = _native(own, "native_default", label, shading, model, k, progress,
                                           runs=settings.timing_runs, backend=settings.backend)
    return r, out, frame


def default_render(scene: Scene) -> str:
    """The id of the render in the scene's own [render] shading, model and parameters."""
    shading, model, parameters = own_setting(scene)
    if parameters == "mapped" or not fit_scene.has_fits(scene):
        for rid, _, sh, mo in NATIVE_RUNGS:
            if (sh, mo) == (shading, model):
                return rid
    return "native_default"


def _expected(rid: str, renders: dict, required: dict) -> str:
    if rid == "truth":
        return "truth"
    if rid == "direct" and renders["direct"].same_as:
        return "identical"
    if rid in ("phong_brdf", "fitted_brdf"):
        if renders[rid].same_as:
            return "identical"
        return "noise" if required["brdf"][0] else "gap"
    if rid == "native_phong":
        return "noise" if required["agreement"][0] else "gap"
    return "gap"


def _origin(r: Render) -> str:
    return r.same_as or r.id


def _rungs(renders, buffers, extra, level, required) -> list[Rung]:
    truth = renders["truth"]
    rungs = []
    memo: dict = {}

    def measured(a, b, scale, flip):
        key = (_origin(a), _origin(b), scale)
        if key not in memo or (flip and memo[key][0]["flip_mean"] is None):
            memo[key] = measure(a, b, buffers, extra, level, scale, flip)
        return memo[key]

    for step, rid, title, changes, gap in STEPS:
        if rid not in renders:
            continue
        base = base_of(rid, renders)
        rung = Rung(step, rid, title, changes, gap, rid, base, _expected(rid, renders, required))
        a = renders[rid]
        if rid == "native_classic":
            rung.scale = metrics.fit_scale(a.image, truth.image, np.asarray(buffers["object"]) >= 0)
            rung.note = (f"the classic image times s = {rung.scale:.6g} (least squares against the truth "
                         f"over foreground pixels), then compared")
        scale = rung.scale or 1.0
        if base is not None:
            b = renders[base]
            rung.vs_base, rung.maps["base"], z = measured(a, b, scale, base == "truth")
            if b.side == "mitsuba":
                rung.noise_test = noise_test(a, b, buffers, scale)
                rung.maps["z"] = z
            rung.vs_truth, rung.maps["truth"], _ = measured(a, truth, scale, True)
        if rid == "direct" and a.same_as:
            rung.note = ("the truth is already direct light only (the scene calls for no indirect light)"
                         if base == "truth"
                         else f"step {renders[base].label.split(' ')[0]} is already direct light only")
        if rid == "fitted_brdf" and a.same_as:
            rung.note = "every fit recovers the mapping (phong and diffuse materials): the very render of step 3"
        rungs.append(rung)
    return rungs


def brdf_gap(renders, rungs, buffers, extra, level) -> dict:
    """The BRDF gap split in two (module docstring): what the mapping loses (step 3 against 2a), what no
    Phong can reach (2a against 2), and the whole gap (3 against 2), with a sentence that says it."""
    by = {r.id: r for r in rungs}
    summary, _, _ = measure(renders["phong_brdf"], renders["fitted_brdf"], buffers, extra, level, flip=False)

    def part(s):
        return {k: s.get(k) for k in ("rel_mse", "rmse", "ciede2000_mean")}
    mapping, reach, whole = part(summary), part(by["fitted_brdf"].vs_base), part(by["phong_brdf"].vs_base)
    return {"mapping": mapping, "irreducible": reach, "total": whole,
            "sentence": (f"the mapping loses relMSE {mapping['rel_mse']:.3g} (step 3 against 2a), no Phong can reach "
                         f"{reach['rel_mse']:.3g} (2a against 2); the whole BRDF gap is {whole['rel_mse']:.3g} "
                         f"(3 against 2)"),
            "fits": renders["fitted_brdf"].meta.get("fits", {})}


def _ambient_rung(renders, frame, buffers, extra, level, required) -> Rung:
    m = renders["mitsuba_ambient"]
    native = Render("native_ambient", "native ambient term ka La", "native",
                    np.ascontiguousarray(frame.buffers["ambient"], dtype=np.float32), None, 0.0,
                    {"kind": "native", "term": "ambient", "from": "native_phong"}, same_as=None)
    renders["native_ambient"] = native
    rung = Rung("ambient", "ambient", "native ambient term ka La against Mitsuba's constant environment",
                "lights removed: the environment alone", "occlusion and glossy reflection of the environment",
                "native_ambient", "mitsuba_ambient", "noise" if required["ambient"][0] else "gap")
    rung.vs_base, rung.maps["base"], rung.maps["z"] = measure(native, m, buffers, extra, level)
    rung.noise_test = noise_test(native, m, buffers)
    return rung


def _checks(rungs, required) -> list[AgreementCheck]:
    by = {r.id: r for r in rungs}
    out = []
    if by["phong_brdf"].expected != "identical":
        out.append(AgreementCheck("brdf", "3", "BRDF model: Mitsuba with the phong plugin against the scene's BSDFs",
                         *required["brdf"], by["phong_brdf"].noise_test))
    else:
        ident = dict(by["phong_brdf"].noise_test, note="the same Mitsuba scene: identical images")
        out.append(AgreementCheck("brdf", "3", "BRDF model: the materials are already phong", *required["brdf"], ident))
    out.append(AgreementCheck("agreement", "4",
                              "agreement test: native Phong (physical) against Mitsuba with the phong BRDF",
                              *required["agreement"], by["native_phong"].noise_test))
    if "ambient" in by:
        out.append(AgreementCheck("ambient", "ambient", "ambient term against the constant environment",
                         *required["ambient"], by["ambient"].noise_test))
    return out


def _render_steps(scene: Scene, effects: phong_effects.Effects) -> int:
    """How many progress steps ladder() reports: references, native renders, cost runs."""
    dropped = [n for n in ("transmission", "subsurface") if getattr(effects, n)]
    drawable = opaque(scene, *dropped) if dropped else scene
    refs = (3 + scene.spectral + len(dropped) + (choose_integrator(drawable)[0] != "direct") + bool(effects.ambient))
    own = default_render(scene) == "native_default"
    return refs + len(NATIVE_RUNGS) + own + costs.render_count(effects)


def ladder(scene: Scene, settings: LadderSettings | None = None, progress=None) -> Ladder:
    """Render and measure every rung of ``scene``'s ladder (module docstring)."""
    settings = settings or LadderSettings()
    progress = progress or NoProgress()
    t0 = time.perf_counter()
    effects = phong_effects.infer(scene)
    required = required_tests(scene, effects, settings.must_pass)
    k = settings.k_for(scene)
    progress.scene_total(_render_steps(scene, effects))
    phases = Phases()
    with phases.timed("fits"):
        fits = scene_fits(scene, settings)
    with phases.timed("references"):
        renders = references(scene, effects, settings, progress, fits)
    with phases.timed("native renders"):
        renderer, nat, frame = natives(scene, settings, progress, fits)
    renders.update(nat)
    buffers = frame.buffers
    with phases.timed("effect costs"):
        cost, off = costs.effect_costs(scene, renderer, effects, renders, k, settings, progress)
    t_metrics = time.perf_counter()
    fg = np.asarray(buffers["object"]) >= 0
    masks = regions(buffers, fg.shape)
    extra = {}
    if "shadows" in off:
        p3 = renders["phong_brdf"]
        extra["shadow"] = shadow_region(buffers, off["shadows"], p3.image, p3.stderr)
        masks["shadow"] = extra["shadow"]
    if effects.subsurface:
        filled = [i for i, o in enumerate(scene.objects) if scene.material(o.material).interior is not None]
        chord = chord_lengths(scene, filled, backend=settings.backend)
        for name, mask in medium_regions(buffers, scene, filled, chord).items():
            extra[name] = masks[name] = mask
    level = truth_level(renders["truth"].image, fg)
    rungs = _rungs(renders, buffers, extra, level, required)
    gap = brdf_gap(renders, rungs, buffers, extra, level)
    if effects.ambient:
        rungs.append(_ambient_rung(renders, frame, buffers, extra, level, required))
    checks = _checks(rungs, required)
    phases.add("metrics", time.perf_counter() - t_metrics)
    spp = settings.spp_for(scene)
    if spp == AUTO_SPP:             # the spp the truth reached (each reference's own is in its render's meta)
        spp = int(renders["truth"].meta["spp"])
    return Ladder(scene, spp, k, effects, renders, rungs, checks, cost,
                  masks, buffers, time.perf_counter() - t0, brdf_gap=gap, phases=phases)
