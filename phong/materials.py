"""Materials as the Phong model's coefficients (kd, ks, alpha, ka): mapped, or fitted by the harness.

The native renderer only knows the Phong family of models; physical materials become coefficients
in one of two ways (``[render] phong_parameters``, ``phong render --phong-parameters``).

**mapped** (the default), a heuristic per BSDF:

- ``phong``: kd = diffuse, ks = specular, alpha = exponent.
- ``diffuse``: kd = diffuse, ks = 0.
- ``roughplastic``: kd = diffuse, ks = F0 = ((ior - 1) / (ior + 1))^2, the Fresnel reflectance at
  normal incidence, alpha = 2 / a^2 - 2 for the microfacet roughness a (Walter et al. 2007's
  correspondence between a Beckmann distribution of roughness a and a Phong distribution of the
  microfacet normals, i.e. of the half vector: exact in spirit for the Blinn-Phong lobe, used as is
  for the mirror lobe too, and for GGX, where it is only approximate).
- ``roughconductor``: kd = 0, ks = F0 = ((eta - 1)^2 + k^2) / ((eta + 1)^2 + k^2) per channel,
  alpha as above. Named conductors use Mitsuba's RGB eta / k (:mod:`phong.conductors`).

The Phong model has no transmission and no subsurface transport, so dielectrics are drawn by
opaque stand-ins (the harness measures what they miss, validation/ladder/divergence.py rungs 1a
and 1b):

- ``dielectric`` / ``roughdielectric`` with nothing inside (glass, water): an opaque Phong
  surface, kd = 0, ks = F0 = ((ior - 1) / (ior + 1))^2, alpha = 2 / a^2 - 2 for a rough one and
  alpha = SMOOTH_EXPONENT (10^4: the lobe falls to half 0.67 degrees from the mirror
  direction) for smooth glass.
- ``thindielectric`` (a sheet): as above with ks = 2 F0 / (1 + F0), the reflectance of a sheet's
  two faces with every inter-reflection (Mitsuba's ``thindielectric``), alpha = SMOOTH_EXPONENT.
- a dielectric with an ``interior`` medium (milk, skin): opaque diffuse, kd = R_d, the total
  diffuse reflectance of Jensen et al.'s dipole (SIGGRAPH 2001, eq. 6 integrated over the
  surface), per channel, and ks = F0 as above:

      sigma_s' = sigma_s (1 - g),  sigma_t' = sigma_a + sigma_s',  alpha' = sigma_s' / sigma_t'
      F_dr = -1.440 / eta^2 + 0.710 / eta + 0.668 + 0.0636 eta    (diffuse Fresnel reflectance)
      A = (1 + F_dr) / (1 - F_dr)
      R_d = alpha' / 2 (1 + exp(-4/3 A sqrt(3 (1 - alpha')))) exp(-sqrt(3 (1 - alpha')))

  with eta = ior (R_d = 0 where sigma_t' = 0: nothing scatters back). R_d is the reflectance of a
  semi-infinite slab lit uniformly; what it misses (light bleeding past the terminator, thin parts
  that let light through, the Fresnel transmittance at entry and exit, the blur of shadow edges)
  is the gap rung 1b measures.

The same numbers serve every model (the Phong and the Blinn-Phong lobe). What the mapping misses
(Fresnel's angular dependence, the microfacet shape, the plastic's internal scattering) is the
divergence the harness reports as the BRDF-model gap.

**fitted**: the normalized coefficients that best fit the material's own BSDF in Mitsuba, one set
per lobe (``phong`` for the physical and classic models, ``blinn-phong`` for the Blinn-Phong ones),
as ``phong-validate fit`` (and its divergence ladder) found them and wrote them to the fitted-
parameters table, :func:`fitted_table_path` (``$PHONG_CACHE/fits/params.json``, default
``~/.cache/phong-validation/fits/params.json``), for the BSDFs of FITTED_BSDFS. A ``phong``
material is its own fit (its numbers are the truth for both lobes), and so is a dielectric's
opaque stand-in (what it misses is transmission and subsurface transport, not a lobe's shape);
any other material without an entry is a SceneError that names the material and the command that
makes one. The table is plain JSON, keyed by
:func:`material_digest`, so that this package reads it without the harness::

    {"format": "phong-validation/fitted-parameters", "version": 1,
     "materials": {"<material digest>": {
         "material": "gold", "bsdf": "roughconductor",          # for people: where it was fitted
         "lobes": {"phong":       {"kd": [r, g, b], "ks": [r, g, b], "alpha": 812.0,
                                   "metric": "log", "error": 0.021, "converged": true},
                   "blinn-phong": {...}}}}}

kd and ks are linear RGB in [0, inf), alpha in [0, phong.scene.MAX_EXPONENT]; other keys are
information. ka, the ambient coefficient, is ``ambient`` when given, else kd (for a conductor or
clear glass, kd + ks: their mapped kd is 0, so the mapping's ka is ks), of whichever parameter set
is used.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from .conductors import CONDUCTORS
from .scene import (
    DIELECTRICS,
    LOBES,
    MAX_EXPONENT,
    MODEL_LOBE,
    PHONG_PARAMETERS,
    Color,
    Material,
    Medium,
    Scene,
    SceneError,
)

TABLE_FORMAT = "phong-validation/fitted-parameters"
TABLE_VERSION = 1
#: the BSDFs whose coefficients the harness fits (the others are their own fit)
FITTED_BSDFS = ("diffuse", "roughplastic", "roughconductor")
#: the Phong exponent of a smooth dielectric's stand-in: cos^alpha falls to 1/2 at 0.67 degrees
SMOOTH_EXPONENT = 1.0e4


@dataclass(frozen=True)
class PhongParams:
    """The Phong model's coefficients for one material (linear RGB; alpha >= 0)."""
    kd: Color
    ks: Color
    alpha: float
    ka: Color


def roughness_to_exponent(a: float) -> float:
    """alpha = 2 / a^2 - 2 (Walter et al. 2007, Beckmann roughness a in (0, 1]), at most MAX_EXPONENT:
    the loader admits a >= MIN_ROUGHNESS, where it is below; a smaller a (a Material made in code)
    gets MAX_EXPONENT, never a division by an a^2 that underflowed to 0."""
    if not a * a > 2.0 / (MAX_EXPONENT + 2.0):
        return MAX_EXPONENT
    return max(0.0, 2.0 / (a * a) - 2.0)


def dielectric_f0(ior: float) -> float:
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def conductor_f0(eta: Color, k: Color) -> Color:
    return tuple(((n - 1) ** 2 + kk ** 2) / ((n + 1) ** 2 + kk ** 2) for n, kk in zip(eta, k, strict=True))


def conductor_ior(m: Material) -> tuple[Color, Color]:
    """(eta, k) of a roughconductor, from its name or its explicit values."""
    if m.conductor is not None:
        return CONDUCTORS[m.conductor]
    return m.eta, m.k


def diffuse_fresnel_reflectance(eta: float) -> float:
    """F_dr, the hemispherical average of the Fresnel reflectance from inside (Egan and Hilgeman's
    fit, as Jensen et al. 2001 use it)."""
    return -1.440 / eta ** 2 + 0.710 / eta + 0.668 + 0.0636 * eta


def dipole_reflectance(sigma_a: float, sigma_s: float, g: float, eta: float) -> float:
    """R_d of one channel (module docstring); coefficients in any one unit of 1/length."""
    reduced = sigma_s * (1.0 - g)
    extinction = sigma_a + reduced
    if not extinction > 0.0:
        return 0.0
    albedo = reduced / extinction
    F = diffuse_fresnel_reflectance(eta)
    A = (1.0 + F) / (1.0 - F)
    root = math.sqrt(3.0 * max(0.0, 1.0 - albedo))
    return 0.5 * albedo * (1.0 + math.exp(-4.0 / 3.0 * A * root)) * math.exp(-root)


def medium_reflectance(medium: Medium, eta: float) -> Color:
    """R_d per RGB channel of a medium behind a boundary of relative index eta."""
    return tuple(dipole_reflectance(a, s, medium.g, eta) for a, s in zip(medium.sigma_a, medium.sigma_s, strict=True))


def _dielectric(m: Material) -> tuple[Color, Color, float]:
    """(kd, ks, alpha) of a dielectric's opaque stand-in (module docstring)."""
    f0 = dielectric_f0(m.ior)
    if m.bsdf == "thindielectric":
        f0 = 2.0 * f0 / (1.0 + f0)
    alpha = roughness_to_exponent(m.alpha) if m.bsdf == "roughdielectric" else SMOOTH_EXPONENT
    kd = medium_reflectance(m.interior, m.ior) if m.interior is not None else (0.0, 0.0, 0.0)
    return kd, (f0, f0, f0), alpha


def principled_params(m: Material) -> tuple[Color, Color, float]:
    """(kd, ks, alpha) of a principled (glTF metallic-roughness) material: the dielectric part's
    F0 = 0.04 (ior 1.5) and the metal's base colour mixed by ``metallic``,

        kd = base (1 - metallic),  ks = 0.04 (1 - metallic) + base metallic,
        alpha = 2 / a^2 - 2 with a = max(roughness^2, 1e-3) (GGX's alpha, as Walter's correspondence)."""
    t = m.metallic
    kd = tuple(c * (1.0 - t) for c in m.diffuse)
    ks = tuple(0.04 * (1.0 - t) + c * t for c in m.diffuse)
    return kd, ks, roughness_to_exponent(max(m.roughness ** 2, 1e-3))


def with_ambient(m: Material, kd, ks, alpha) -> PhongParams:
    """PhongParams with ka by the module's rule: ``ambient`` when given, else kd (for a conductor or
    clear glass kd + ks: their mapped kd is 0, a fitted one may not be)."""
    if m.ambient is not None:
        ka = m.ambient
    elif m.bsdf == "roughconductor" or (m.bsdf in DIELECTRICS and m.interior is None):
        ka = tuple(float(d) + float(s) for d, s in zip(kd, ks, strict=True))
    else:
        ka = kd
    return PhongParams(tuple(map(float, kd)), tuple(map(float, ks)), float(alpha), tuple(map(float, ka)))


def phong_params(m: Material) -> PhongParams:
    """The mapped (kd, ks, alpha, ka) of a scene material, as the module docstring states."""
    if m.bsdf in DIELECTRICS:
        kd, ks, alpha = _dielectric(m)
    elif m.bsdf == "phong":
        kd, ks, alpha = m.diffuse, m.specular, m.exponent
    elif m.bsdf == "diffuse":
        kd, ks, alpha = m.diffuse, (0.0, 0.0, 0.0), 1.0
    elif m.bsdf == "roughplastic":
        f0 = dielectric_f0(m.ior)
        kd, ks, alpha = m.diffuse, (f0, f0, f0), roughness_to_exponent(m.alpha)
    elif m.bsdf == "roughconductor":
        kd, ks, alpha = (0.0, 0.0, 0.0), conductor_f0(*conductor_ior(m)), roughness_to_exponent(m.alpha)
    elif m.bsdf == "principled":
        kd, ks, alpha = principled_params(m)
    else:  # the loader only admits the BSDFs above
        raise ValueError(f"unknown bsdf {m.bsdf!r}")
    return with_ambient(m, kd, ks, alpha)


def peak_reflectance(m: Material) -> float:
    """An upper bound, 1/sr, of what the material's mapped Phong terms (:func:`phong_params`) reflect of an
    irradiance of 1 in any model: kd / pi + ks (alpha + 2) / (2 pi) (the normalized lobes) or kd + ks
    (the classic ones), the largest channel; ka, which an ambient light sees, counts as kd."""
    p = phong_params(m)
    kd = max(max(p.kd), max(p.ka))
    ks = max(p.ks)
    return max(kd / math.pi + ks * (p.alpha + 2.0) / (2.0 * math.pi), kd + ks)


# --------------------------------------------------------------------------- fitted parameters

def material_digest(m: Material) -> str:
    """SHA-256 (hex) of what defines a material's BSDF: every field but its name and ``ambient``
    (which no BSDF sees), as canonical JSON. Two materials with the same BSDF share their fit; a
    textured material's is that of its textures' means (the fit's)."""
    skip = ("name", "ambient", "diffuse_map", "specular_map", "ambient_map", "exponent_map", "exponent_range")
    if m.bsdf != "principled":
        skip += ("metallic", "roughness")        # only principled has them: the other digests stay as they were
    fields = {k: v for k, v in dataclasses.asdict(m.untextured).items() if k not in skip}
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def fitted_table_path(root=None) -> Path:
    """``ROOT/fits/params.json``, ROOT the cache folder given, else ``$PHONG_CACHE`` (else
    ``~/.cache/phong-validation``)."""
    if root is None:
        env = os.environ.get("PHONG_CACHE")
        root = Path(env).expanduser() if env else Path.home() / ".cache" / "phong-validation"
    return Path(root) / "fits" / "params.json"


class FittedTable:
    """The fitted-parameters table (module docstring): digest -> {"material", "bsdf", "lobes": {lobe: fit}}."""

    def __init__(self, materials: dict | None = None, path: Path | None = None):
        self.materials = dict(materials or {})
        self.path = Path(path) if path is not None else None

    @classmethod
    def read(cls, path: Path | None = None, missing_ok: bool = True) -> "FittedTable":
        """The table at ``path`` (default :func:`fitted_table_path`); an empty one when the file
        does not exist (and ``missing_ok``). A malformed file is a SceneError naming it and the key."""
        path = Path(path) if path is not None else fitted_table_path()
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            if missing_ok:
                return cls({}, path)
            raise SceneError(path, "", "file not found") from None
        except (OSError, UnicodeDecodeError) as e:
            raise SceneError(path, "", f"cannot read the file ({e})") from None
        try:
            doc = json.loads(text, parse_constant=lambda c: float("nan"))
        except ValueError as e:
            raise SceneError(path, "", f"invalid JSON: {e}") from None
        except RecursionError:
            raise SceneError(path, "", "invalid JSON: arrays or objects nested too deeply") from None
        return cls(_check_table(doc, path), path)

    def as_dict(self) -> dict:
        return {"format": TABLE_FORMAT, "version": TABLE_VERSION, "materials": self.materials}

    def put(self, m: Material, lobe: str, kd: Color, ks: Color, alpha: float, **info) -> None:
        """Record a fit of material ``m`` for ``lobe`` (other lobes of the entry are kept)."""
        if lobe not in LOBES:
            raise ValueError(f"lobe: expected one of {', '.join(LOBES)}, got {lobe!r}")
        entry = self.materials.setdefault(material_digest(m), {"material": m.name, "bsdf": m.bsdf, "lobes": {}})
        entry.update(material=m.name, bsdf=m.bsdf)
        entry["lobes"][lobe] = {"kd": [float(x) for x in kd], "ks": [float(x) for x in ks], "alpha": float(alpha),
                                **info}

    def lookup(self, m: Material, lobe: str) -> PhongParams | None:
        """The fitted parameters of ``m`` for ``lobe``, or None when the table has none."""
        fit = self.materials.get(material_digest(m), {}).get("lobes", {}).get(lobe)
        if fit is None:
            return None
        return with_ambient(m, fit["kd"], fit["ks"], fit["alpha"])


def _check_table(doc, path) -> dict:
    """The ``materials`` of a parsed table, every fit checked (finite, non-negative, alpha in range)."""
    def fail(key, message):
        raise SceneError(path, key, message)
    if not isinstance(doc, dict) or doc.get("format") != TABLE_FORMAT:
        fail("format", f"expected a table of format {TABLE_FORMAT!r}")
    if doc.get("version") != TABLE_VERSION:
        fail("version", f"expected {TABLE_VERSION}, got {doc.get('version')!r}")
    mats = doc.get("materials")
    if not isinstance(mats, dict):
        fail("materials", "expected an object of material digests")
    for digest, entry in mats.items():
        lobes = entry.get("lobes") if isinstance(entry, dict) else None
        if not isinstance(lobes, dict):
            fail(f"materials.{digest}.lobes", "expected an object of lobes")
        for lobe, fit in lobes.items():
            key = f"materials.{digest}.lobes.{lobe}"
            if not isinstance(fit, dict):
                fail(key, "expected an object with kd, ks and alpha")
            for name in ("kd", "ks"):
                v = fit.get(name)
                if not (isinstance(v, list) and len(v) == 3 and all(_number(x) and x >= 0 for x in v)):
                    fail(f"{key}.{name}", f"expected a list of 3 finite non-negative numbers, got {v!r}")
            a = fit.get("alpha")
            if not (_number(a) and 0 <= a <= MAX_EXPONENT):
                fail(f"{key}.alpha", f"expected a finite number in [0, {MAX_EXPONENT:g}], got {a!r}")
    return mats


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def material_params(scene: Scene, parameters: str | None = None, model: str | None = None,
                    table: FittedTable | None = None) -> dict[str, PhongParams]:
    """Material name -> PhongParams for every material an object of ``scene`` uses, by
    ``parameters`` ("mapped" | "fitted", default the scene's ``[render] phong_parameters``) for
    ``model``'s lobe (default the scene's model). Fitted parameters come from ``table`` (default:
    :meth:`FittedTable.read` of :func:`fitted_table_path`); one missing is a SceneError that names
    the table, the material and ``phong-validate fit``."""
    parameters = parameters or scene.render.phong_parameters
    if parameters not in PHONG_PARAMETERS:
        raise ValueError(f"phong_parameters: expected one of {', '.join(PHONG_PARAMETERS)}, got {parameters!r}")
    used = dict.fromkeys(o.material for o in scene.objects)
    out = {}
    for name in used:
        m = scene.material(name)
        if parameters == "mapped" or m.bsdf not in FITTED_BSDFS:
            out[name] = phong_params(m)
            continue
        lobe = MODEL_LOBE[model or scene.render.model]
        if table is None:
            table = FittedTable.read()
        p = table.lookup(m, lobe)
        if p is None:
            where = table.path or fitted_table_path()
            raise SceneError(scene.path, "render.phong_parameters",
                             f"no fitted {lobe} parameters for material {name!r} in {where}: "
                             f"run phong-validate fit {scene.path or 'SCENE'}")
        out[name] = p
    return out
