"""The Mitsuba variant the references render in: ``llvm_ad_rgb`` unless asked otherwise.

| backend asked   | variant                                                             |
|-----------------|---------------------------------------------------------------------|
| None, "llvm"    | ``llvm_ad_rgb``                                                     |
| "cuda"          | ``cuda_ad_rgb`` when a CUDA device is available, else ``llvm_ad_rgb`` with a warning |
| a variant name  | that variant, as is                                                 |

``scalar_rgb`` is used only when neither the requested variant nor ``llvm_ad_rgb`` can start, with
a warning that says why: the Python ``phong`` plugin then runs per sample, about 100x slower.
Choosing a variant registers the harness's BSDF plugins for it (validation.mitsuba.bsdf).
``spectral=True`` takes each name's spectral twin (``llvm_ad_spectral``, ``cuda_ad_spectral``,
``scalar_spectral``): the truth of a scene with spectra (phong.spectra).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi

import phong  # noqa: F401 - points DRJIT_LIBLLVM_PATH at a libLLVM >= 17 before mitsuba loads drjit
from validation.errors import MitsubaSceneError
from validation.mitsuba import bsdf

__all__ = ["VariantChoice", "use_variant", "spectral_name", "DEFAULT_VARIANT", "VARIANTS"]

DEFAULT_VARIANT = "llvm_ad_rgb"
VARIANTS = {"llvm": "llvm_ad_rgb", "cuda": "cuda_ad_rgb", "scalar": "scalar_rgb"}


@dataclass(frozen=True)
class VariantChoice:
    """The variant set, the one asked for, and why they differ (None when they do not)."""
    variant: str
    requested: str
    warning: str | None = None


def _try_variant(name: str) -> str | None:
    """Set the variant; None on success, else why not."""
    if name not in mi.variants():
        return f"this Mitsuba build has no {name} variant"
    try:
        if name.startswith("cuda"):
            if not dr.has_backend(dr.JitBackend.CUDA):
                return "no CUDA device or driver was found"
        if name.startswith("llvm"):
            if not dr.has_backend(dr.JitBackend.LLVM):
                return "Dr.Jit found no usable libLLVM (install Debian's libllvm19)"
        mi.set_variant(name)
    except Exception as e:  # noqa: BLE001 - any failure to start the backend means "not usable"
        return f"{name} failed to start ({e})"
    return None


def spectral_name(name: str) -> str:
    """The spectral twin of an RGB variant (``llvm_ad_rgb`` -> ``llvm_ad_spectral``)."""
    return name[: -len("_rgb")] + "_spectral" if name.endswith("_rgb") else name


def use_variant(backend: str | None = None, spectral: bool = False) -> VariantChoice:
    """Set and return the Mitsuba variant for references.

    ``backend``: None or "llvm" -> ``llvm_ad_rgb``; "cuda" -> ``cuda_ad_rgb`` when a CUDA device is
    available, else ``llvm_ad_rgb`` with a warning; a variant name is taken as is. ``scalar_rgb``
    only when the requested variant and ``llvm_ad_rgb`` both cannot start, with a warning that
    says why (it is slow: the Python ``phong`` plugin then runs per sample). The harness's BSDF
    plugins are registered for the variant chosen. ``spectral``: the spectral twin of each
    (``llvm_ad_spectral``, ``cuda_ad_spectral``, ``scalar_spectral``), for a scene's spectral truth.
    """
    requested = backend or "llvm"
    name = VARIANTS.get(requested, requested)
    if not name.endswith("_rgb"):
        raise MitsubaSceneError(f"unknown backend {requested!r}; expected llvm, cuda, or an *_rgb Mitsuba variant")
    twin = spectral_name if spectral else (lambda v: v)
    name = twin(name)
    notes = []
    why = _try_variant(name)
    chosen = name
    if why is not None:
        notes.append(f"{name} unavailable: {why}")
        chosen = None
        for fallback in (twin(DEFAULT_VARIANT), twin("scalar_rgb")):
            if fallback == name:
                continue
            why2 = _try_variant(fallback)
            if why2 is None:
                chosen = fallback
                break
            notes.append(f"{fallback} unavailable: {why2}")
        if chosen is None:
            raise MitsubaSceneError("no Mitsuba variant can run here: " + "; ".join(notes))
    warning = None
    if notes:
        warning = f"Mitsuba variant {chosen} instead of {name}: " + "; ".join(notes)
        if chosen.startswith("scalar"):
            warning += f" ({chosen} is much slower)"
        warnings.warn(warning, RuntimeWarning, stacklevel=2)
    bsdf.register()
    return VariantChoice(chosen, requested, warning)
