"""Materials mapped to the Phong model's coefficients (kd, ks, alpha, ka).

The native renderer only knows the Phong model; physical materials are mapped to it:

- ``phong``: kd = diffuse, ks = specular, alpha = exponent.
- ``diffuse``: kd = diffuse, ks = 0.
- ``roughplastic``: kd = diffuse, ks = F0 = ((ior - 1) / (ior + 1))^2, the Fresnel reflectance at
  normal incidence, alpha = 2 / a^2 - 2 for the microfacet roughness a (the Beckmann-to-Phong
  correspondence of Walter et al. 2007; used for GGX too, where it is only approximate).
- ``roughconductor``: kd = 0, ks = F0 = ((eta - 1)^2 + k^2) / ((eta + 1)^2 + k^2) per channel,
  alpha as above. Named conductors use Mitsuba's RGB eta / k (table below).

ka, the ambient coefficient, is ``ambient`` when given, else kd (for a conductor, which has no
diffuse term, ks). What the mapping misses (Fresnel's angular dependence, the microfacet shape,
the plastic's internal scattering) is the divergence the harness reports as the BRDF-model gap.
"""
from __future__ import annotations

from dataclasses import dataclass

from .scene import Color, Material

# Mitsuba 3.9's conductor IOR data reduced to linear RGB, as its `llvm_ad_rgb` variant uses them
# (read from mi.traverse(roughconductor(material=name))): name -> ((eta r, g, b), (k r, g, b)).
CONDUCTORS: dict[str, tuple[Color, Color]] = {
    'a-C': ((2.94405, 2.22714, 1.96816), (0.88746, 0.79930, 0.81529)),
    'Ag': ((0.15528, 0.11673, 0.13839), (4.82835, 3.12222, 2.14690)),
    'Al': ((1.65750, 0.88040, 0.52124), (9.22381, 6.26950, 4.83700)),
    'AlAs': ((3.60530, 3.23294, 2.21632), (0.00068, 0.00000, 0.00751)),
    'Au': ((0.14304, 0.37531, 1.44205), (3.98300, 2.38556, 1.60336)),
    'Be': ((4.18501, 3.18503, 2.78406), (3.83547, 3.01012, 2.86899)),
    'Cr': ((4.36967, 2.91651, 1.65490), (5.20655, 4.23131, 3.75470)),
    'CsI': ((2.14490, 1.70232, 1.66243), (0.00000, 0.00000, 0.00000)),
    'Cu': ((0.20101, 0.92375, 1.10222), (3.91326, 2.45305, 2.14209)),
    'Cu2O': ((3.55177, 2.94987, 2.75188), (0.11421, 0.19390, 0.60613)),
    'CuO': ((3.24754, 2.44781, 2.21022), (0.52109, 0.57003, 0.72218)),
    'd-C': ((2.70872, 2.31883, 2.22890), (0.00000, 0.00000, 0.00000)),
    'Hg': ((2.39894, 1.44003, 0.90957), (6.32759, 4.37192, 3.42176)),
    'HgTe': ((4.77904, 3.23120, 2.65990), (1.63161, 1.58081, 1.72929)),
    'Ir': ((3.08630, 2.08219, 1.61791), (5.59215, 4.06709, 3.26731)),
    'K': ((0.06404, 0.04641, 0.03818), (2.10420, 1.34894, 0.91313)),
    'Li': ((0.26579, 0.19562, 0.22095), (3.54015, 2.31112, 1.66861)),
    'MgO': ((2.08958, 1.65072, 1.59488), (0.00000, 0.00000, 0.00000)),
    'Mo': ((4.48397, 3.52513, 2.77631), (4.11144, 3.42083, 3.15061)),
    'Na_palik': ((0.06027, 0.05614, 0.06199), (3.17927, 2.11249, 1.57904)),
    'Nb': ((3.42007, 2.79009, 2.39563), (3.44139, 2.73767, 2.57975)),
    'Ni_palik': ((2.36730, 1.66337, 1.46708), (4.49881, 3.05015, 2.34544)),
    'Rh': ((2.58579, 1.86022, 1.55426), (6.78226, 4.70299, 3.97607)),
    'Se': ((4.05831, 2.84294, 2.82085), (0.75405, 0.63844, 0.52181)),
    'SiC': ((3.17234, 2.52597, 2.47937), (0.00000, 0.00000, 0.00001)),
    'SnTe': ((4.52425, 1.98164, 1.28159), (0.00000, 0.00000, 0.00000)),
    'Ta': ((2.06272, 2.39294, 2.62793), (2.40836, 1.74149, 1.94703)),
    'Te': ((7.39023, 4.48210, 2.63711), (3.25602, 3.52706, 3.29205)),
    'ThF4': ((1.83071, 1.44223, 1.38765), (0.00000, 0.00000, 0.00000)),
    'TiC': ((3.70053, 2.83742, 2.58229), (3.26564, 2.35159, 2.17279)),
    'TiN': ((1.64845, 1.15052, 1.37982), (3.36833, 1.94350, 1.10207)),
    'TiO2': ((3.45661, 2.80174, 2.90517), (0.00011, 0.00000, 0.00065)),
    'VC': ((3.65757, 2.75274, 2.53267), (3.06830, 2.19869, 1.96319)),
    'V_palik': ((4.27758, 3.51295, 2.76107), (3.49130, 2.88945, 3.11152)),
    'VN': ((2.86560, 2.11919, 1.94009), (3.03224, 2.05612, 1.61631)),
    'W': ((4.37082, 3.30025, 2.99841), (3.50064, 2.60487, 2.27323)),
}


@dataclass(frozen=True)
class PhongParams:
    """The Phong model's coefficients for one material (linear RGB; alpha >= 0)."""
    kd: Color
    ks: Color
    alpha: float
    ka: Color


def roughness_to_exponent(a: float) -> float:
    """alpha = 2 / a^2 - 2 (Walter et al. 2007, Beckmann roughness a in (0, 1])."""
    return max(0.0, 2.0 / (a * a) - 2.0)


def dielectric_f0(ior: float) -> float:
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def conductor_f0(eta: Color, k: Color) -> Color:
    return tuple(((n - 1) ** 2 + kk ** 2) / ((n + 1) ** 2 + kk ** 2) for n, kk in zip(eta, k))


def conductor_ior(m: Material) -> tuple[Color, Color]:
    """(eta, k) of a roughconductor, from its name or its explicit values."""
    if m.conductor is not None:
        return CONDUCTORS[m.conductor]
    return m.eta, m.k


def phong_params(m: Material) -> PhongParams:
    """Map a scene material to (kd, ks, alpha, ka) as the module docstring states."""
    if m.bsdf == "phong":
        kd, ks, alpha = m.diffuse, m.specular, m.exponent
    elif m.bsdf == "diffuse":
        kd, ks, alpha = m.diffuse, (0.0, 0.0, 0.0), 1.0
    elif m.bsdf == "roughplastic":
        f0 = dielectric_f0(m.ior)
        kd, ks, alpha = m.diffuse, (f0, f0, f0), roughness_to_exponent(m.alpha)
    elif m.bsdf == "roughconductor":
        kd, ks, alpha = (0.0, 0.0, 0.0), conductor_f0(*conductor_ior(m)), roughness_to_exponent(m.alpha)
    else:  # the loader only admits the four above
        raise ValueError(f"unknown bsdf {m.bsdf!r}")
    ka = m.ambient if m.ambient is not None else (ks if m.bsdf == "roughconductor" else kd)
    return PhongParams(tuple(map(float, kd)), tuple(map(float, ks)), float(alpha), tuple(map(float, ka)))
