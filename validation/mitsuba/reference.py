"""Reference renders: the scene in Mitsuba 3, with a per-pixel standard error, cached.

    ref = render_reference(scene, spp=256, seed=0)
    ref.mean, ref.stderr        # (H, W, 3) float32: the estimate and its standard error
    ref.variance                # stderr ** 2, the variance of the mean

How the error bars are made: per-sample second moments. The integrator the scene calls for
(``direct`` or ``path``, see validation/mitsuba/scene.py) is wrapped in a small integrator,
``rgb_moment``, that returns each camera sample's radiance L and, as three AOV channels, L^2 per
RGB channel. The film (``hdrfilm``, box filter: each sample lands in exactly one pixel) averages
both, so a pass of n samples gives per pixel m1 = mean(L) and m2 = mean(L^2). Mitsuba's own
``moment`` integrator is not used because it records the second moment of CIE XYZ, not of the
RGB channels. The render runs in P passes with independent seeds (for the progress bar, and to
bound memory); their moments are pooled in float64:

    M1 = sum_i n_i m1_i / N,   M2 = sum_i n_i m2_i / N,   N = spp = sum_i n_i
    s^2 = (M2 - M1^2) N / (N - 1)          (sample variance of one camera sample, >= 0)
    stderr = sqrt(s^2 / N)                 (standard error of the pixel mean M1)

The sampler is ``independent``, so the N samples of a pixel are i.i.d. and this is an unbiased
variance estimate with N - 1 degrees of freedom: with N >= 64 the z-test of
validation/measure/agreement.py may treat it as exact. Where every sample of a pixel is the same
(background, unlit surface) stderr is 0. M2 - M1^2 loses precision when the per-sample spread is
below ~1e-3 of the mean (float32 accumulation in the film); the agreement test adds a float32
tolerance for that.

``spp = "auto"`` (the scene format's default): the passes come in batches until the agreement test,
given the reference's standard errors, detects a 2 % change of kd with power 0.99, or ``max_spp``
(validation/mitsuba/auto_spp.py: the batches, Chan's merge of their moments, the foreground). The
Reference then carries ``precision`` (auto_spp.Precision.as_dict(): the power reached, the target,
the spp, whether the cap stopped it and why).

Variant: ``llvm_ad_rgb`` by default; ``cuda_ad_rgb`` when asked for and available; ``scalar_rgb``
only as a fallback, with a warning that says why (validation/mitsuba/variant.py). ``spectral=True``
renders in the spectral twin (``llvm_ad_spectral``), every colour that stands for a spectrum as that
spectrum, the film in linear sRGB: there the moment integrator converts each sample's spectrum
at its wavelengths to sRGB as the film does (L / pdf of the wavelengths -> XYZ -> sRGB) before
squaring it, and a pixel mean outside the sRGB gamut (a negative channel) is clipped to 0.

Cache: the ``references`` cache of validation.store (``$PHONG_CACHE/references/<key>.npz``), the
key a SHA-256 of everything that changes the image: the Mitsuba scene description (camera, the mesh
arrays themselves, materials, lights, integrator, max_depth), the bytes of the mesh files, spp,
seed, the pass layout, the variant, the Mitsuba and Dr.Jit versions, and the source of the
harness's BSDF plugins and of this module's integrator; for an auto reference, in place of spp and the
pass layout, its policy (:func:`auto_policy`: the rule's version and source, the batches, the change
and the power, max_spp), and its Reference.key is :func:`image_key`, that key and the spp it reached
(stored in the entry). An entry that does not load, does not
match its checksum or its key, or has the wrong shape is ignored, deleted and rendered again. A
reference is rendered under the cache's lock on its key (validation.store.Cache.lock): two
processes (cluster workers on one machine, or on several sharing the cache) that need the same
reference at once render it once; the second waits and loads the entry the first stored.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import drjit as dr
import mitsuba as mi
import numpy as np

from phong.image import write_exr
from phong.scene import AUTO_SPP, Scene
from validation import progress as progress_bars
from validation.errors import MitsubaSceneError, ReferenceError
from validation.machine import source_digest
from validation.measure import power
from validation.mitsuba import auto_spp, bsdf, xml_rungs, xml_truth
from validation.mitsuba import scene as mitsuba_scene
from validation.mitsuba import variant as mitsuba_variant
from validation.store import Cache, digest, file_digest

__all__ = ["Reference", "render_reference", "cache_key", "write_reference", "stderr_path", "pass_layout",
           "CACHE", "FORMAT", "MAX_LANES"]

#: version of the variance method; bump to invalidate old entries
FORMAT = 2
#: samples per pass at most (pixels x spp per pass): bounds the wavefront's memory
MAX_LANES = 1 << 21
#: passes at least (when spp allows): the progress bar's granularity
MIN_PASSES = 8
CACHE = Cache("references")


@dataclass(frozen=True, eq=False)
class Reference:
    """A Mitsuba reference: the mean image and its per-pixel standard error."""
    mean: np.ndarray            # (H, W, 3) float32 radiance
    stderr: np.ndarray          # (H, W, 3) float32 standard error of mean
    spp: int
    integrator: str             # "direct" | "path"
    max_depth: int | None       # path only
    variant: str                # e.g. "llvm_ad_rgb"
    seconds: float              # wall time of the render (of the original render when cached)
    seed: int = 0
    passes: int = 1
    materials: str = "scene"    # "scene" | "phong" (validation.mitsuba.scene)
    key: str = ""               # the cache key
    cached: bool = False        # loaded from the cache
    warning: str | None = None  # e.g. why scalar_rgb was used
    versions: dict = field(default_factory=dict)
    precision: dict | None = None   # spp "auto": validation.mitsuba.auto_spp.Precision.as_dict()

    @property
    def variance(self) -> np.ndarray:
        """The variance of the pixel mean, stderr ** 2."""
        return np.square(self.stderr.astype(np.float64)).astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        return self.mean.shape[:2]

    def meta(self) -> dict:
        """Everything but the images, JSON-serialisable (the report's "reference" entry)."""
        return {"spp": self.spp, "integrator": self.integrator, "max_depth": self.max_depth,
                "variant": self.variant, "seconds": self.seconds, "seed": self.seed, "passes": self.passes,
                "materials": self.materials, "key": self.key, "cached": self.cached, "warning": self.warning,
                "variance": "per-sample RGB second moments (rgb_moment), N - 1 degrees of freedom",
                "versions": dict(self.versions), "precision": self.precision}


# --------------------------------------------------------------------------- the moment integrator

_integrators: dict[str, type] = {}


def _wavelength_weight(wavelengths):
    """1 / pdf of the sensor's wavelength sample (sample_rgb_spectrum): the weight the film gives
    each sample's spectrum (the ray weight the integrator does not see)."""
    pdf = mi.pdf_rgb_spectrum(wavelengths)
    return dr.select(pdf > 0, dr.rcp(pdf), 0.0)


def _define_integrator(spectral: bool):
    """The ``rgb_moment`` integrator of the current variant: radiance L of the nested integrator,
    plus c^2 per channel as the AOVs m2.R/G/B, c the sample's linear RGB: L itself in an RGB
    variant; in a spectral one, L at its wavelengths as linear sRGB (the film's own conversion,
    L / pdf -> XYZ -> sRGB), so that the film averages L into the same c."""

    class Moment(mi.SamplingIntegrator):

        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.nested = props.get("nested")
            if self.nested is None:
                raise ValueError("rgb_moment: needs a nested integrator")

        def sample(self, scene, sampler, ray, medium=None, active=True):
            L, valid, aovs = self.nested.sample(scene, sampler, ray, medium, active)
            c = mi.spectrum_to_srgb(L * _wavelength_weight(ray.wavelengths), ray.wavelengths, active) \
                if spectral else L
            return L, valid, [c[0] * c[0], c[1] * c[1], c[2] * c[2]] + list(aovs)

        def aov_names(self):
            return ["m2.R", "m2.G", "m2.B"] + list(self.nested.aov_names())

        def traverse(self, callback):
            callback.put("nested", self.nested, mi.ParamFlags.NonDifferentiable)

        def to_string(self):
            return f"{'Spectral' if spectral else 'RGB'}Moment[nested = {self.nested}]"

    return Moment


def _clip_gamut(m1: np.ndarray) -> np.ndarray:
    """A spectral mean outside the sRGB gamut (a channel below 0) clipped to it, as phong.spectra
    clips the RGB of a spectrum."""
    return np.maximum(m1, 0.0)


def _register_integrator():
    v = mi.variant()
    if v not in _integrators:
        cls = _define_integrator(spectral=bool(mi.is_spectral))
        mi.register_integrator("rgb_moment", lambda props: cls(props))
        _integrators[v] = cls


# --------------------------------------------------------------------------- cache

def _versions() -> dict:
    return {"mitsuba": mi.__version__, "drjit": dr.__version__}


def _code_digest(variant: str = "") -> str:
    """The source of the BSDF plugins and of the moment integrator (the spectral one in a spectral
    variant): a change re-renders."""
    if "spectral" in variant:
        return source_digest(bsdf, _define_integrator, _wavelength_weight, _clip_gamut)
    return source_digest(bsdf, _define_integrator)


def cache_key(scene: Scene, spec: dict, spp: int | str, seed: int, passes: int, variant: str,
              max_spp: int | None = None) -> str:
    """The SHA-256 of everything that changes the reference image (see the module docstring); for
    ``spp = "auto"`` the rule (:func:`auto_policy`) and ``max_spp`` in place of the pass layout."""
    meshes = sorted(str(o.file) for o in scene.objects if o.shape == "mesh" and o.file is not None)
    layout = {"passes": int(passes)} if spp != AUTO_SPP else {"auto": auto_policy(int(max_spp))}
    return digest({"format": FORMAT, "spec": digest(spec), "spp": spp if spp == AUTO_SPP else int(spp),
                   "seed": int(seed), **layout, "variant": variant, "versions": _versions(),
                   "code": _code_digest(variant), "mesh_files": [file_digest(p) for p in meshes]})


def auto_policy(max_spp: int) -> dict:
    """What decides where an auto reference stops: the rule's version and source, its batches, the
    change it must detect and with what power, the cap."""
    return {"rule": auto_spp.RULE, "code": source_digest(auto_spp, power), "batches": auto_spp.batches(max_spp),
            "kd_change": power.KD_CHANGE, "power": power.POWER, "max_spp": int(max_spp)}


def image_key(key: str, spp: int) -> str:
    """The key of an auto reference's image: its cache key and the spp it reached."""
    return digest({"cache_key": key, "spp": int(spp)})


def _load_entry(key: str, shape: tuple[int, int]) -> Reference | None:
    """The cached reference, or None (missing, corrupt, or of the wrong shape: then removed)."""
    entry = CACHE.load(key)
    if entry is None:
        return None
    mean, stderr, meta = entry.get("mean"), entry.get("stderr"), entry.meta
    if not (mean is not None and stderr is not None and mean.shape == stderr.shape == (shape[0], shape[1], 3)
            and mean.dtype == stderr.dtype == np.float32 and np.isfinite(mean).all() and np.isfinite(stderr).all()):
        CACHE.discard(key, "the entry's images have the wrong shape or type, or are not finite")
        return None
    precision = meta.get("precision")
    return Reference(mean=mean, stderr=stderr, spp=int(meta["spp"]), integrator=meta["integrator"],
                     max_depth=meta["max_depth"], variant=meta["variant"], seconds=float(meta["seconds"]),
                     seed=int(meta["seed"]), passes=int(meta["passes"]), materials=meta["materials"],
                     key=meta["key"] if precision else key, cached=True, warning=meta.get("warning"),
                     versions=meta.get("versions", {}), precision=precision)


def _store_entry(ref: Reference, key: str) -> None:
    """``ref`` under the cache key ``key`` (an auto reference's own key is its image_key)."""
    meta = ref.meta()
    meta.pop("cached", None)
    CACHE.store(key, meta, mean=ref.mean, stderr=ref.stderr)


# --------------------------------------------------------------------------- rendering

def pass_layout(width: int, height: int, spp: int, min_passes: int | None = None) -> list[int]:
    """Samples per pixel of each pass: at least ``min_passes`` (default MIN_PASSES) passes (if spp
    allows), each with at most MAX_LANES samples in all, equal sizes but for the last."""
    per_pass = max(1, min(math.ceil(spp / (min_passes or MIN_PASSES)), MAX_LANES // max(1, width * height)))
    full, rest = divmod(spp, per_pass)
    return [per_pass] * full + ([rest] if rest else [])


def _pass_seed(seed: int, *path) -> int:
    """A 32-bit seed per (seed, pass) (an auto reference's: per (seed, batch, pass)): distinct seeds
    never share a pass's random numbers."""
    d = hashlib.sha256(":".join(str(x) for x in (seed, *path)).encode()).digest()
    return int.from_bytes(d[:4], "little")


def _pass(mscene, n: int, seed: int, integrator=None) -> tuple[np.ndarray, np.ndarray]:
    """One pass of n spp: the film's per-pixel (m1, m2) = (mean L, mean L^2), float64 (H, W, 3)."""
    mi.render(mscene, integrator=integrator, spp=n, seed=seed)
    dr.sync_thread()
    channels = dict(mscene.sensors()[0].film().bitmap().split())
    return (np.asarray(channels["<root>"], dtype=np.float64)[..., :3],
            np.asarray(channels["m2"], dtype=np.float64)[..., :3])


def _render_moments(mscene, layout: list[int], seed: int, progress, integrator=None) -> tuple[np.ndarray, np.ndarray]:
    """Pooled per-pixel (M1, M2), float64 (H, W, 3), over the passes of ``layout`` (with
    ``integrator`` instead of the scene's own when given)."""
    s1 = s2 = None
    done = 0
    for i, n in enumerate(layout):
        m1, m2 = _pass(mscene, n, _pass_seed(seed, i), integrator)
        s1 = n * m1 if s1 is None else s1 + n * m1
        s2 = n * m2 if s2 is None else s2 + n * m2
        done += n
        progress.advance(done)
    return s1 / done, s2 / done


def _render_auto(mscene, W: int, H: int, max_spp: int, seed: int, progress, integrator=None):
    """(Moments, Precision, passes) of an auto reference (validation.mitsuba.auto_spp): batches, each
    of passes of its own seeds, until the agreement test's power over the foreground reaches 0.99 or
    max_spp is reached."""
    fg = auto_spp.foreground(mscene, _pass_seed(seed, "coverage"))
    passes = []

    def batch(n: int, b: int) -> auto_spp.Moments:
        out = None
        for j, k in enumerate(pass_layout(W, H, n, min_passes=1)):     # the batches are the progress steps
            part = auto_spp.Moments.of_pass(k, *_pass(mscene, k, _pass_seed(seed, f"batch{b}", j), integrator))
            out = part if out is None else out.merge(part)
            passes.append(k)
        return out

    moments, precision = auto_spp.render(batch, fg, max_spp, progress)
    return moments, precision, passes


def render_reference(scene: Scene, spp: int | str | None = None, seed: int = 0, *, integrator: str | None = None,
                     max_depth: int | None = None, materials: str = "scene", backend: str | None = None,
                     cache: bool = True, progress: bool | Callable | object = False,
                     width: int | None = None, height: int | None = None, spectral: bool = False,
                     truth: bool = False, max_spp: int | None = None) -> Reference:
    """Render (or load from the cache) the Mitsuba reference of ``scene``.

    spp: samples per pixel, or "auto" (batches until precise enough, at most ``max_spp``:
    validation.mitsuba.auto_spp); default: the scene's ``[reference] spp`` and ``max_spp``. seed: the base seed.
    integrator / max_depth: override the scene's (validation.mitsuba.scene.choose_integrator).
    materials: "scene" (the scene's BSDFs) or "phong" (every material as the ``phong`` plugin).
    backend: None / "llvm" / "cuda" or a Mitsuba *_rgb variant (validation.mitsuba.variant).
    cache: read and write ``$PHONG_CACHE``. progress: False, True (a rich bar on stderr), a
    ``rich.progress.Progress`` to add a task to, or a callable ``(done_spp, total_spp)``.
    width / height: override the camera's image size. spectral: render in the spectral twin of the
    variant (``llvm_ad_spectral``) with every colour that stands for a spectrum as that spectrum (the
    film in linear sRGB): a spectral scene's truth.
    truth: the render is the scene's truth: a
    scene translated from a Mitsuba XML file (``scene.source``) is then that file itself, as it
    stands (validation.mitsuba.xml_truth), its own integrator, sensor, film and filter; any other
    render of such a scene is the file with only what the arguments and ``scene`` change changed
    (validation.mitsuba.xml_rungs: the ladder's rungs).
    Raises ReferenceError when Mitsuba fails or returns NaN / Inf.
    """
    spp = spp if spp is not None else scene.reference.spp
    spp = spp if spp == AUTO_SPP else int(spp)
    max_spp = int(max_spp if max_spp is not None else scene.reference.max_spp)
    least = max_spp if spp == AUTO_SPP else spp
    if least < 2:
        raise ValueError(f"{'max_spp' if spp == AUTO_SPP else 'spp'}: expected at least 2 (a variance needs two "
                         f"samples), got {least}")
    choice = mitsuba_variant.use_variant(backend, spectral=spectral)
    _register_integrator()
    if scene.source.format == xml_truth.FORMAT:
        rung = {} if truth else {"integrator": integrator, "max_depth": max_depth, "materials": materials,
                                 "width": width, "height": height}
        return _xml_reference(scene, spp, max_spp, seed, choice, cache, progress, rung)
    spec = mitsuba_scene.scene_spec(scene, integrator=integrator, max_depth=max_depth, materials=materials,
                                     spp=max_spp if spp == AUTO_SPP else spp, seed=seed, width=width, height=height,
                                     spectral=spectral)
    W, H = spec["sensor"]["film"]["width"], spec["sensor"]["film"]["height"]
    layout = pass_layout(W, H, spp) if spp != AUTO_SPP else []
    key = cache_key(scene, spec, spp, seed, len(layout), choice.variant, max_spp)
    nested = spec["integrator"]

    def render() -> Reference:
        t0 = time.perf_counter()
        try:
            d = mitsuba_scene.build(spec)
            d["integrator"] = {"type": "rgb_moment", "nested": nested}
            mscene = mi.load_dict(d)
            label = f"{scene.name}: reference {nested['type']} {W}x{H}"
            done = _moments(mscene, spp, max_spp, layout, seed, progress, label, W, H)
        except MitsubaSceneError:
            raise
        except Exception as e:  # noqa: BLE001 - Mitsuba raises RuntimeError and friends
            raise ReferenceError(f"{scene.name}: Mitsuba failed: {type(e).__name__}: {e}") from e
        return _finish(scene, *done, seed, materials, choice, key, time.perf_counter() - t0, nested)

    return _cached_or(render, key, (H, W), materials, scene.name, spp, max_spp, cache, progress)


def _moments(mscene, spp, max_spp: int, layout, seed: int, progress, label: str, W: int, H: int, integrator=None):
    """(mean, variance of one sample, spp, passes, precision) of a fixed or an auto render."""
    with progress_bars.Bar(progress, max_spp if spp == AUTO_SPP else spp, label) as bar:
        if spp == AUTO_SPP:
            m, precision, passes = _render_auto(mscene, W, H, max_spp, seed, bar, integrator)
            return m.mean, m.m2 / (m.n - 1), m.n, passes, precision.as_dict()
        M1, M2 = _render_moments(mscene, layout, seed, bar, integrator)
    return M1, np.maximum(M2 - M1 * M1, 0.0) * (spp / (spp - 1)), spp, layout, None


def _cached_or(render: Callable[[], Reference], key: str, shape, materials: str, name: str, spp, max_spp: int,
               cache: bool, progress) -> Reference:
    """The cached reference of ``key``, else ``render()``, stored under ``key`` (under the cache's lock
    on it: another process rendering this very reference is waited for, then its entry taken)."""
    if not cache:
        return render()
    total = max_spp if spp == AUTO_SPP else spp
    hit = _cached(key, shape, materials, name, total, progress)
    if hit is not None:
        return hit
    with CACHE.lock(key):
        hit = _cached(key, shape, materials, name, total, progress)
        if hit is not None:
            return hit
        ref = render()
        _store_entry(ref, key)
    return ref


def _xml_reference(scene: Scene, spp, max_spp: int, seed: int, choice, cache: bool, progress,
                   rung: dict) -> Reference:
    """A scene read from Mitsuba XML: the file rendered as it stands (``rung`` empty: the truth), or the
    ladder's rung of it that ``scene`` and ``rung`` (render_reference's integrator, max_depth,
    materials, width, height) ask for (validation.mitsuba.xml_rungs)."""
    source = xml_truth.Truth(scene)
    derived = xml_rungs.derive(source, scene, rung["integrator"], rung["max_depth"], rung["materials"],
                               rung["width"], rung["height"]) if rung else None
    W, H = (rung.get("width") or source.size[0], rung.get("height") or source.size[1]) if rung else source.size
    materials = rung.get("materials", "scene")
    nested = derived.integrator if derived is not None else source.integrator
    layout = pass_layout(W, H, spp) if spp != AUTO_SPP else []
    how = {"passes": len(layout)} if spp != AUTO_SPP else {"auto": auto_policy(max_spp)}
    key = digest({"format": FORMAT, "source": source.key(), "spp": spp, "seed": int(seed), **how,
                  "variant": choice.variant, "versions": _versions(), "code": _code_digest(),
                  **({"rung": derived.changes} if derived is not None and derived.changes else {})})

    def render():
        t0 = time.perf_counter()
        what = "truth" if derived is None or not derived.changes else "rung"
        try:
            mscene, integrator = source.load(derived)
            label = f"{scene.name}: {what} {nested['type']} {W}x{H}"
            done = _moments(mscene, spp, max_spp, layout, seed, progress, label, W, H, integrator)
        except Exception as e:  # noqa: BLE001 - Mitsuba raises RuntimeError and friends
            raise ReferenceError(f"{scene.name}: Mitsuba failed on {scene.source.file}: {type(e).__name__}: "
                                 f"{e}") from e
        return _finish(scene, *done, seed, materials, choice, key, time.perf_counter() - t0, nested)

    return _cached_or(render, key, (H, W), materials, scene.name, spp, max_spp, cache, progress)


def _cached(key: str, shape, materials: str, name: str, spp: int, progress) -> Reference | None:
    """The cached entry (its progress bar drawn full), or None."""
    hit = _load_entry(key, shape)
    if hit is None:
        return None
    if progress is not False and progress is not None:
        with progress_bars.Bar(progress, spp, f"{name}: reference (cached)") as bar:
            bar.advance(spp)
    return dataclasses.replace(hit, materials=materials)  # the same image may serve both modes


def _finish(scene: Scene, M1, var, spp: int, layout, precision, seed: int, materials: str, choice, key: str,
            seconds: float, nested: dict) -> Reference:
    """The Reference of the pixel means M1 and the variance of one sample ``var`` over ``spp``
    samples: mean and standard error, refused when not finite. An auto reference's key is its
    image_key (its cache key and the spp it reached)."""
    if "spectral" in choice.variant:
        M1 = _clip_gamut(M1)
    stderr = np.sqrt(var / spp)
    bad = ~(np.isfinite(M1) & np.isfinite(stderr))
    if bad.any():
        y, x = np.argwhere(bad.any(axis=2))[0]
        raise ReferenceError(f"{scene.name}: Mitsuba returned {int(bad.any(axis=2).sum())} pixel(s) with NaN / Inf "
                             f"(first at x={x}, y={y})")
    return Reference(mean=M1.astype(np.float32), stderr=stderr.astype(np.float32), spp=int(spp),
                     integrator=nested["type"], max_depth=nested.get("max_depth"), variant=choice.variant,
                     seconds=seconds, seed=int(seed), passes=len(layout), materials=materials,
                     key=image_key(key, spp) if precision else key, cached=False, warning=choice.warning,
                     versions=_versions(), precision=precision)


def stderr_path(out) -> Path:
    """OUT.exr -> OUT_stderr.exr (beside it)."""
    out = Path(out)
    return out.with_name(f"{out.stem}_stderr{out.suffix}")


def write_reference(ref: Reference, out) -> tuple[Path, Path]:
    """The mean image to ``out`` (.exr) and the standard error to OUT_stderr.exr: both are written
    to temporary names first and renamed only when both are complete."""
    out = Path(out)
    if out.suffix.lower() != ".exr":
        raise ValueError(f"{out}: expected an .exr output file")
    pending = [(out.with_name(f".{target.name}.{os.getpid()}.exr"), target, image)
               for target, image in ((out, ref.mean), (stderr_path(out), ref.stderr))]
    try:
        for tmp, _, image in pending:
            write_exr(tmp, image)
        for tmp, target, _ in pending:
            os.replace(tmp, target)
    finally:
        for tmp, _, _ in pending:
            if tmp.exists():
                tmp.unlink()
    return out, stderr_path(out)
