"""Spectra: a light's emission or a surface's reflectance as a function of wavelength, and the RGB it
stands for.

The lecture multiplies "the RGB components of each colour separately": per channel, light times
reflectance. The physical product is per wavelength lambda, and the eye (the CIE 1931 2 degree
observer xbar, ybar, zbar) integrates it afterwards. This module holds the measured spectra (from
colour-science: the CIE illuminants A, D65, the F series, the LEDs, ...; the ColorChecker charts'
patches as ``"ColorChecker N Ohta: dark skin"``), tabulated ones (``nm``, ``values``), and the RGB
each one becomes on the RGB side (the native renderer and Mitsuba's RGB variants).

A spectrum is sampled on 360-830 nm at 1 nm (the observer's own table): a named one with
colour-science's interpolation, a table linearly between its points and constant beyond them.
Named emission spectra (illuminants, light sources) are scaled to a luminance Y = 1 (times
``scale``), so that ``{ spectrum = "FL11", scale = 3 }`` is as bright as the grey ``3``; a
reflectance or a table is taken as is (times ``scale``).

The RGB of a spectrum, linear sRGB (Rec. 709 primaries, D65 white), M the XYZ -> linear sRGB
matrix, sums over lambda at 1 nm:

    emission S:     XYZ = sum S xyz_bar / sum ybar                         RGB = M XYZ
    reflectance R:  XYZ = sum D65 R xyz_bar / sum D65 ybar                 RGB = M XYZ

The emission formula is what Mitsuba's spectral film records for a surface of radiance S (its
XYZ divide by the integral of ybar), so an emitter's RGB is the colour the spectral truth shows.
Reflectances are seen under D65, not under the equal-energy E, because D65 is sRGB's white: a
D65 light is RGB (1, 1, 1) times its luminance, a perfect white reflector is (1, 1, 1), and under a
D65 light the per-channel product of the two RGBs is exactly the colour of the reflection (a
reflectance's RGB under E would tint every white). It is also the convention of Mitsuba's RGB
upsampling (Jakob and Hanika 2019): an RGB reflectance becomes the smooth spectrum that shows
that RGB under D65. Under any other light the per-channel product is an approximation, the
``rgb_transport`` rung of the ladder measures it. A conductor's ``eta`` and ``k`` take the
reflectance formula too (a weighted mean per channel; an approximation of its own, on the RGB
side only). A colour outside the sRGB gamut has a channel below 0: it is clipped to 0 (on the
truth's side too, validation.mitsuba.reference), one more loss of RGB that the rung counts.

:func:`metamer` builds a reflectance that looks the same as another under one light and
different under another (patch + a spectrum of the observer's null space under that light).
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from functools import lru_cache

import colour
import numpy as np

__all__ = ["Spectrum", "SpectralColor", "named", "tabulated", "names", "rgb", "xyz", "metamer",
           "NM", "NM_MIN", "NM_MAX", "OBSERVER", "CHARTS"]

NM_MIN, NM_MAX = 360.0, 830.0
NM = np.arange(NM_MIN, NM_MAX + 0.5, 1.0)
OBSERVER = "CIE 1931 2 Degree Standard Observer"
SHAPE = colour.SpectralShape(NM_MIN, NM_MAX, 1.0)
#: the ColorChecker charts whose patches are named "CHART: patch"
CHARTS = ("ColorChecker N Ohta", "BabelColor Average", "ISO 17321-1")
KINDS = ("emission", "reflectance")


@dataclass(frozen=True, eq=False)
class Spectrum:
    """A spectrum on NM (360-830 nm, 1 nm): ``values`` (float64, >= 0), where it came from (``name``, a
    colour-science name or "table"), and whether it is an ``emission`` (W m^-2 sr^-1 nm^-1 up to a
    constant, as the key it stands for) or a ``reflectance`` (unitless)."""
    name: str
    values: np.ndarray
    kind: str
    scale: float = 1.0

    @property
    def rgb(self) -> tuple[float, float, float]:
        """The linear sRGB it stands for (module docstring)."""
        return rgb(self.values, self.kind)

    def pairs(self) -> list[tuple[float, float]]:
        """(nm, value) for every nm of NM: what Mitsuba's ``spectrum`` takes."""
        return [(float(w), float(v)) for w, v in zip(NM, self.values, strict=True)]

    def __repr__(self) -> str:
        return f"Spectrum({self.name!r}, {self.kind}, scale={self.scale:g})"


class SpectralColor(tuple):
    """A colour (r, g, b) that stands for a spectrum: a tuple for every RGB consumer, with ``spectrum``
    for the spectral truth."""
    spectrum: Spectrum | None

    def __new__(cls, rgb_, spectrum: Spectrum | None = None):
        self = super().__new__(cls, tuple(float(x) for x in rgb_))
        self.spectrum = spectrum
        return self

    def __reduce__(self):
        return (SpectralColor, (tuple(self), self.spectrum))


# --------------------------------------------------------------------------- the observer and the RGB

@lru_cache(maxsize=1)
def _cmfs() -> np.ndarray:
    """xbar, ybar, zbar on NM, (471, 3)."""
    return np.asarray(colour.MSDS_CMFS[OBSERVER].copy().align(SHAPE).values, dtype=np.float64)


@lru_cache(maxsize=1)
def _d65() -> np.ndarray:
    return _aligned(colour.SDS_ILLUMINANTS["D65"])


def _aligned(sd) -> np.ndarray:
    return np.asarray(sd.copy().align(SHAPE).values, dtype=np.float64)


def xyz(values: np.ndarray, kind: str) -> np.ndarray:
    """CIE XYZ of a spectrum on NM: emission sum S xyz_bar / sum ybar; reflectance under D65."""
    cmfs = _cmfs()
    if kind == "emission":
        return values @ cmfs / cmfs[:, 1].sum()
    d65 = _d65()
    return (d65 * values) @ cmfs / (d65 @ cmfs[:, 1])


def rgb(values: np.ndarray, kind: str) -> tuple[float, float, float]:
    """Linear sRGB of a spectrum on NM (module docstring): M xyz(values, kind), a channel below 0 (a
    colour outside the sRGB gamut) clipped to 0."""
    m = np.asarray(colour.models.RGB_COLOURSPACE_sRGB.matrix_XYZ_to_RGB, dtype=np.float64)
    return tuple(max(0.0, float(x)) for x in m @ xyz(values, kind))


# --------------------------------------------------------------------------- named and tabulated spectra

@lru_cache(maxsize=1)
def _catalogue() -> dict:
    """name -> (colour-science SpectralDistribution, kind)."""
    out = {}
    for name, sd in colour.SDS_ILLUMINANTS.items():
        out[name] = (sd, "emission")
    for name, sd in colour.SDS_LIGHT_SOURCES.items():
        out.setdefault(name, (sd, "emission"))
    for chart in CHARTS:
        for patch, sd in colour.SDS_COLOURCHECKERS[chart].items():
            out[f"{chart}: {patch}"] = (sd, "reflectance")
    return out


def names() -> list[str]:
    """Every name :func:`named` takes."""
    return list(_catalogue())


def close_names(name: str, n: int = 3) -> list[str]:
    """The valid names nearest to ``name`` (for an error message)."""
    catalogue = names()
    lower = {c.lower(): c for c in catalogue}
    hits = difflib.get_close_matches(name.lower(), list(lower), n=n, cutoff=0.5)
    return [lower[h] for h in hits]


def named(name: str, scale: float = 1.0) -> Spectrum:
    """A colour-science spectrum by name; an emission is scaled to Y = 1, then times ``scale``.
    KeyError for an unknown name."""
    sd, kind = _catalogue()[name]
    values = np.maximum(_aligned(sd), 0.0)     # colour's interpolation may dip below 0 near a zero
    if kind == "emission":
        values = values / xyz(values, "emission")[1]
    return Spectrum(name, values * scale, kind, scale)


def tabulated(nm, values, kind: str, scale: float = 1.0) -> Spectrum:
    """A table: linear between its points (nm strictly increasing, in [NM_MIN, NM_MAX]), constant
    beyond them, times ``scale``. ValueError (with the reason) for a table that is not one."""
    nm, values = np.asarray(nm, dtype=np.float64), np.asarray(values, dtype=np.float64)
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    if nm.ndim != 1 or nm.shape != values.shape or nm.size < 2:
        raise ValueError("expected nm and values of the same length, at least 2")
    if not (np.isfinite(nm).all() and np.isfinite(values).all()):
        raise ValueError("expected finite numbers")
    if not (np.diff(nm) > 0).all():
        raise ValueError("expected nm strictly increasing")
    if nm[0] < NM_MIN or nm[-1] > NM_MAX:
        raise ValueError(f"expected nm within [{NM_MIN:g}, {NM_MAX:g}]")
    if (values < 0).any():
        raise ValueError("expected values >= 0")
    return Spectrum("table", np.interp(NM, nm, values) * scale, kind, scale)


# --------------------------------------------------------------------------- metamers

def _hat(nm: np.ndarray) -> np.ndarray:
    """(NM, len(nm)): linear interpolation from the nodes nm onto NM (what a table becomes)."""
    return np.stack([np.interp(NM, nm, np.eye(len(nm))[i]) for i in range(len(nm))], axis=1)


def metamer(patch: Spectrum, under: str = "D65", against: str = "FL11", step: float = 5.0,
            margin: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """(nm, values): a reflectance table with the very XYZ of ``patch`` under the light ``under``
    and as different as it can be under ``against``, every value in [margin, 1 - margin].

    On the nodes nm (every ``step`` nm), with H the interpolation onto NM, A = (xyz_bar * S_under)^T H
    (3 x nodes): the metamer is p + t d, p the patch at the nodes, d in the null space of A (so
    A d = 0: the same XYZ under ``under``) along which the XYZ under ``against`` changes the most (the
    first right singular vector of B N, N a basis of null(A), B as A for ``against``), and t the
    largest step that keeps the table inside [margin, 1 - margin]."""
    nm = np.arange(NM_MIN, NM_MAX + step / 2, step)
    hat = _hat(nm)
    p = np.interp(nm, NM, patch.values)
    cmfs = _cmfs()

    def response(light: str) -> np.ndarray:
        s = _aligned(colour.SDS_ILLUMINANTS[light])
        return (cmfs * s[:, None]).T @ hat
    a, b = response(under), response(against)
    _, _, vt = np.linalg.svd(a)
    null = vt[3:].T                                       # nodes x (nodes - 3)
    _, _, wt = np.linalg.svd(b @ null, full_matrices=False)
    d = null @ wt[0]
    lo, hi = margin, 1.0 - margin
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(d > 0, (hi - p) / d, np.where(d < 0, (lo - p) / d, np.inf))
    t = float(np.min(up))
    return nm, np.clip(p + t * d, 0.0, 1.0)
