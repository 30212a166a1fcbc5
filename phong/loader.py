"""Loading a scene: a TOML file (format version 1) read into the frozen model of :mod:`phong.scene`.

A colour is a number (grey) or ``[r, g, b]``; directions are normalized on load. Every error is a
:class:`~phong.scene.SceneError` that names the file, the key path (``light[2].cutoff``) and what
was expected: unknown keys, NaN / Inf, numbers beyond the model's limits (``phong.scene.MAX_*``),
negative radiometric quantities, zero-length directions, an up vector parallel to the view,
``beam > cutoff``, unknown material or conductor names and missing mesh files are all errors.
Media (``[[medium]]``, the interior of a dielectric): an unknown medium or preset name, a medium on
a material that is not a (thick) dielectric, a negative or huge coefficient, |g| >= 1, and a preset
given together with its own coefficients are errors too. Bounds that keep the renderers' formulas
finite (phong.scene: a roughness whose Phong exponent would pass MAX_EXPONENT, a field of view below
MIN_FOV or a spot cutoff below MIN_CUTOFF, an albedo above 1, a light whose value times the
brightest material's peak reflectance passes MAX_RADIANCE) are errors as well. Mesh files are only
checked to exist here; :mod:`phong.geometry` reads them, except that a mesh with
``materials = "file"`` is read here to become one object per material group (phong.mesh_materials;
what it ignores goes to ``Scene.warnings``). A material colour may be ``{ texture = ... }``
(phong.textures, read and checked here) or a spectrum (phong.spectra). A mesh file given as the
scene itself is :func:`scene_of_mesh` (phong.mesh_scene).
"""
from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path
from typing import Any

from . import mesh_materials, mesh_scene, spectra, textures
from .conductors import CONDUCTORS
from .materials import peak_reflectance
from .media import PRESETS, preset_coefficients
from .scene import (
    AUTO_SPP,
    BSDFS,
    DEFAULT_MAX_SPP,
    DIELECTRICS,
    DISTRIBUTIONS,
    INTEGRATORS,
    MATERIAL_SOURCES,
    MAX_ANISOTROPY,
    MAX_AREA_RESOLUTION,
    MAX_AREA_SAMPLES,
    MAX_CUTOFF,
    MAX_EXPONENT,
    MAX_FOV,
    MAX_IMAGE_SIZE,
    MAX_IOR,
    MAX_LENGTH,
    MAX_MAGNITUDE,
    MAX_MEDIUM_COEFFICIENT,
    MAX_MEDIUM_IOR,
    MAX_MEDIUM_SCALE,
    MAX_PCF,
    MAX_RADIANCE,
    MAX_REFERENCE_DEPTH,
    MAX_SHADOW_BIAS,
    MAX_SHADOW_RESOLUTION,
    MAX_SPHERE_SUBDIVISIONS,
    MAX_SPP,
    MAX_SUBDIVISIONS,
    MAX_SUPERSAMPLE,
    MIN_CUTOFF,
    MIN_FOV,
    MIN_ROUGHNESS,
    MIN_SHADOW_RESOLUTION,
    MODELS,
    NORMALS,
    PHONG_PARAMETERS,
    SHADINGS,
    SHAPES,
    Ambient,
    AreaLight,
    Camera,
    Color,
    DirectionalLight,
    EffectOverrides,
    Light,
    Material,
    Medium,
    Object,
    PointLight,
    ReferenceSettings,
    RenderSettings,
    Scene,
    SceneError,
    ShadowSettings,
    SphereLight,
    SpotLight,
    Transform,
    one_line,
)
from .spectra import SpectralColor


class _Reader:
    """Typed access to one TOML table that tracks the key path and rejects unknown keys."""

    def __init__(self, file, table: Any, path: str):
        self.file, self.path = file, path
        if not isinstance(table, dict):
            self.fail("", f"expected a table, got {_kind(table)}")
        self.table, self.used = table, set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def fail(self, k: str, message: str):
        raise SceneError(self.file, self.key(k) if k else self.path, message)

    def has(self, k: str) -> bool:
        return k in self.table

    def raw(self, k: str, default=None):
        self.used.add(k)
        return self.table.get(k, default)

    def done(self):
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            self.fail(unknown[0], "unknown key" + (f" (also: {', '.join(unknown[1:])})" if unknown[1:] else ""))

    # ---- typed getters
    def number(self, k, default=None, *, lo=None, hi=None, lo_open=False, required=False) -> float:
        if k not in self.table:
            if required:
                self.fail(k, "missing; expected a number")
            self.used.add(k)
            return default
        v = self.raw(k)
        return _check_number(self, k, v, lo, hi, lo_open)

    def integer(self, k, default=None, *, lo=None, hi=None, required=False) -> int:
        if k not in self.table:
            if required:
                self.fail(k, "missing; expected an integer")
            self.used.add(k)
            return default
        v = self.raw(k)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(k, f"expected an integer, got {_kind(v)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(k, f"expected an integer in [{lo}, {hi if hi is not None else 'inf'}], got {_num(v)}")
        return v

    def string(self, k, default=None, *, choices=None, required=False) -> str:
        if k not in self.table:
            if required:
                self.fail(k, "missing; expected " + (_one_of(choices) if choices else "a string"))
            self.used.add(k)
            return default
        v = self.raw(k)
        if not isinstance(v, str):
            self.fail(k, f"expected {_one_of(choices) if choices else 'a string'}, got {_kind(v)}")
        if choices and v not in choices:
            self.fail(k, f"expected {_one_of(choices)}, got {v!r}")
        return v

    def boolean(self, k, default=None) -> bool | None:
        if k not in self.table:
            self.used.add(k)
            return default
        v = self.raw(k)
        if not isinstance(v, bool):
            self.fail(k, f"expected true or false, got {_kind(v)}")
        return v

    def vector(self, k, default=None, *, n=3, required=False, unit=False, lo=None, lo_open=False) -> tuple:
        if k not in self.table:
            if required:
                self.fail(k, f"missing; expected a list of {n} numbers")
            self.used.add(k)
            return default
        v = self.raw(k)
        if not isinstance(v, list) or len(v) != n:
            self.fail(k, f"expected a list of {n} numbers, got {_kind(v)}")
        out = tuple(_check_number(self, f"{k}[{i}]", x, lo, None, lo_open) for i, x in enumerate(v))
        if unit:
            length = math.sqrt(sum(x * x for x in out))
            if not length > 1e-12:
                self.fail(k, "expected a non-zero direction, got a zero-length vector")
            out = tuple(x / length for x in out)
        return out

    def color(self, k, default=None, *, required=False, spectrum: str | None = None, texture=False):
        """A colour: a number (grey), [r, g, b], or, where ``spectrum`` names the kind ("emission" or
        "reflectance"), a spectrum table (phong.spectra): its RGB, carrying the spectrum; where
        ``texture``, also ``{ texture = "file.png", filter, wrap, raw }`` (a phong.textures.TextureMap)."""
        expected = "a non-negative number or [r, g, b]" + (" or a spectrum table" if spectrum else "") \
            + (" (or { texture = ... })" if texture else "")
        if k not in self.table:
            if required:
                self.fail(k, f"missing; expected {expected}")
            self.used.add(k)
            return default
        v = self.raw(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            x = _check_number(self, k, v, 0.0, None, False)
            return (x, x, x)
        if isinstance(v, list) and len(v) == 3:
            return tuple(_check_number(self, f"{k}[{i}]", x, 0.0, None, False) for i, x in enumerate(v))
        if isinstance(v, dict) and spectrum and v.keys() & SPECTRUM_KEYS:
            return _spectrum(_Reader(self.file, v, self.key(k)), spectrum)
        if isinstance(v, dict) and texture:
            return _texture(self.sub(k))
        self.fail(k, f"expected {expected}, got {_kind(v)}")

    def sub(self, k) -> "_Reader | None":
        if k not in self.table:
            self.used.add(k)
            return None
        return _Reader(self.file, self.raw(k), self.key(k))

    def tables(self, k) -> list["_Reader"]:
        v = self.raw(k, [])
        if not isinstance(v, list):
            self.fail(k, f"expected an array of tables ([[{k}]]), got {_kind(v)}")
        return [_Reader(self.file, table, f"{self.key(k)}[{i}]") for i, table in enumerate(v)]


def _kind(v) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, (int, float)):
        return f"number {_num(v)}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "a table"
    return type(v).__name__


def _num(v) -> str:
    """A number for a message: as is when short, never thousands of digits (TOML integers are unbounded)."""
    if isinstance(v, int) and abs(v) >= 10 ** 16:
        return f"{float(v):g}" if abs(v) < 1e308 else "an integer beyond the float range"
    return str(v)


def _limit(x: float) -> str:
    """A limit for a message: 1e30 and 1e6, not Python's 1e+30 and 1e+06."""
    return re.sub(r"e\+0*", "e", f"{x:g}")


def _one_of(choices) -> str:
    return "one of " + ", ".join(f'"{c}"' for c in choices)


def _check_number(r: _Reader, k, v, lo, hi, lo_open) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        r.fail(k, f"expected a number, got {_kind(v)}")
    if isinstance(v, float) and not math.isfinite(v):
        r.fail(k, f"expected a finite number, got {v}")
    if abs(v) > MAX_MAGNITUDE:   # exact for Python ints of any size, which float() would overflow on
        r.fail(k, f"expected a number of reasonable magnitude (|x| <= {_limit(MAX_MAGNITUDE)}), got {_num(v)}")
    v = float(v)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        r.fail(k, f"expected a number {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        r.fail(k, f"expected a number <= {hi:g}, got {v:g}")
    return v


#: the keys that make a table a spectrum (any other table of a colour that may be a texture is one)
SPECTRUM_KEYS = {"spectrum", "nm", "values"}


def _spectrum(r: _Reader, kind: str) -> SpectralColor:
    """``{ spectrum = NAME, scale = s }`` (colour-science's name) or ``{ nm = [..], values = [..], scale = s }``."""
    scale = r.number("scale", 1.0, lo=0.0)
    if r.has("spectrum"):
        for k in ("nm", "values"):
            if r.has(k):
                r.fail(k, "give either spectrum (a name) or nm and values (a table), not both")
        name = r.string("spectrum")
        try:
            s = spectra.named(name, scale)
        except KeyError:
            near = spectra.close_names(name)
            r.fail("spectrum", f"unknown spectrum {name!r}" + (f"; did you mean {', '.join(map(repr, near))}?" if near
                               else "; expected a colour-science illuminant (D65, A, FL11, LED-B1, ...) or "
                                    '"ColorChecker N Ohta: dark skin"'))
    elif r.has("nm") or r.has("values"):
        nm, values = (_numbers(r, k) for k in ("nm", "values"))
        try:
            s = spectra.tabulated(nm, values, kind, scale)
        except ValueError as e:
            r.fail("values" if str(e).startswith("expected values") else "nm", str(e))
    else:
        r.fail("", "expected a spectrum: { spectrum = NAME } or { nm = [...], values = [...] }")
    r.done()
    if s.kind != kind:
        r.fail("spectrum", f"{s.name!r} is {'a reflectance' if s.kind == 'reflectance' else 'an emission'} "
               f"spectrum; expected {'a reflectance' if kind == 'reflectance' else 'an emission'}")
    return SpectralColor(s.rgb, s)


def _numbers(r: _Reader, k: str) -> list[float]:
    v = r.raw(k)
    if not isinstance(v, list):
        r.fail(k, f"missing; expected a list of numbers, got {_kind(v)}" if v is None
               else f"expected a list of numbers, got {_kind(v)}")
    return [_check_number(r, f"{k}[{i}]", x, None, None, False) for i, x in enumerate(v)]


def _texture(r: _Reader, raw: bool = False) -> textures.TextureMap:
    """``{ texture = "file", filter = "bilinear", wrap = "repeat", raw = false }``, the file relative
    to the scene file, read and checked now (``raw``: the default of ``raw``)."""
    rel = r.string("texture", required=True)
    path = (Path(r.file).parent / rel) if r.file else Path(rel)
    t = dict(filter=r.string("filter", "bilinear", choices=textures.FILTERS),
             wrap=r.string("wrap", "repeat", choices=textures.WRAPS), raw=r.boolean("raw", raw))
    r.done()
    return textures.load(path, **t, file=r.file, key=r.key("texture"))


def _exponent(r: _Reader) -> dict:
    """A phong material's ``exponent``: a number in [0, MAX_EXPONENT], or a grey map scaled to a
    range, ``{ texture = "gloss.png", range = [lo, hi], filter, wrap, raw = true }`` (phong.textures):
    the Material fields ``exponent`` (the map's mean grey's), ``exponent_map``, ``exponent_range``."""
    if not isinstance(r.raw("exponent"), dict):
        return {"exponent": r.number("exponent", 1.0, lo=0.0, hi=MAX_EXPONENT)}
    sub = r.sub("exponent")
    bounds = _numbers(sub, "range")
    if len(bounds) != 2:
        sub.fail("range", f"expected [lo, hi], two exponents, got {len(bounds)} number(s)")
    lo, hi = bounds
    if not 0.0 <= lo <= hi <= MAX_EXPONENT:
        sub.fail("range", f"expected 0 <= lo <= hi <= {_limit(MAX_EXPONENT)}, got [{lo:g}, {hi:g}]")
    tex = _texture(sub, raw=True)
    m = Material("", exponent_range=(lo, hi))
    return {"exponent": float(textures.exponent_of(m, textures.mean_grey(tex))), "exponent_map": tex,
            "exponent_range": (lo, hi)}


def _colour_or_map(r: _Reader, k: str, default):
    """(colour, texture or None) of a material key that may be a texture: a texture's colour is its mean."""
    c = r.color(k, default, texture=True, spectrum="reflectance")
    if isinstance(c, textures.TextureMap):
        return c.mean, c
    return c, None


def _camera(r: _Reader | None, file) -> Camera:
    if r is None:
        raise SceneError(file, "camera", "missing; expected a [camera] table")
    c = Camera(
        eye=r.vector("eye", Camera.eye), target=r.vector("target", Camera.target),
        up=r.vector("up", Camera.up, unit=True),
        fov=r.number("fov", Camera.fov, lo=0.0, hi=MAX_FOV, lo_open=True),
        width=r.integer("width", Camera.width, lo=1, hi=MAX_IMAGE_SIZE),
        height=r.integer("height", Camera.height, lo=1, hi=MAX_IMAGE_SIZE),
    )
    r.done()
    if c.fov < MIN_FOV:
        r.fail("fov", f"expected a field of view >= {_limit(MIN_FOV)} degrees (tan(fov / 2) and its reciprocal "
               f"in float32), got {c.fov!r}")
    view = [target - eye for target, eye in zip(c.target, c.eye, strict=True)]
    vlen = math.sqrt(sum(x * x for x in view))
    if vlen < 1e-12:
        r.fail("target", "expected a target different from the eye")
    d = [x / vlen for x in view]
    cross = (d[1] * c.up[2] - d[2] * c.up[1], d[2] * c.up[0] - d[0] * c.up[2], d[0] * c.up[1] - d[1] * c.up[0])
    if math.sqrt(sum(x * x for x in cross)) < 1e-6:
        r.fail("up", "expected an up vector that is not parallel to the view direction (target - eye)")
    return c


def _render(r: _Reader | None) -> RenderSettings:
    if r is None:
        return RenderSettings()
    s = RenderSettings(shading=r.string("shading", "phong", choices=SHADINGS),
                       model=r.string("model", "physical", choices=MODELS),
                       supersample=r.integer("supersample", 1, lo=1, hi=MAX_SUPERSAMPLE),
                       phong_parameters=r.string("phong_parameters", "mapped", choices=PHONG_PARAMETERS))
    r.done()
    return s


def _reference(r: _Reader | None) -> ReferenceSettings:
    if r is None:
        return ReferenceSettings()
    if isinstance(r.raw("spp"), str) and r.raw("spp") != AUTO_SPP:
        r.fail("spp", f"expected \"{AUTO_SPP}\" or an integer in [1, {MAX_SPP}], got {r.raw('spp')!r}")
    spp = AUTO_SPP if r.raw("spp") == AUTO_SPP else r.integer("spp", AUTO_SPP, lo=1, hi=MAX_SPP)
    s = ReferenceSettings(spp=spp, integrator=r.string("integrator", "auto", choices=INTEGRATORS),
                          max_depth=r.integer("max_depth", None, lo=1, hi=MAX_REFERENCE_DEPTH),
                          max_spp=r.integer("max_spp", DEFAULT_MAX_SPP, lo=2, hi=MAX_SPP))
    r.done()
    return s


def _shadows(r: _Reader | None) -> ShadowSettings:
    if r is None:
        return ShadowSettings()
    d = ShadowSettings()
    s = ShadowSettings(resolution=r.integer("resolution", d.resolution, lo=MIN_SHADOW_RESOLUTION,
                                            hi=MAX_SHADOW_RESOLUTION),
                       area_resolution=r.integer("area_resolution", d.area_resolution, lo=MIN_SHADOW_RESOLUTION,
                                                 hi=MAX_AREA_RESOLUTION),
                       bias=r.number("bias", d.bias, lo=0.0, hi=MAX_SHADOW_BIAS),
                       slope_bias=r.number("slope_bias", d.slope_bias, lo=0.0, hi=MAX_SHADOW_BIAS),
                       pcf=r.integer("pcf", d.pcf, lo=1, hi=MAX_PCF))
    if s.pcf % 2 == 0:
        r.fail("pcf", f"expected an odd number of texels (1, 3, 5, ...), got {s.pcf}")
    r.done()
    return s


def _effects(r: _Reader | None) -> EffectOverrides:
    if r is None:
        return EffectOverrides()
    e = EffectOverrides(shadows=r.boolean("shadows"), indirect=r.boolean("indirect"),
                        specular=r.boolean("specular"), ambient=r.boolean("ambient"),
                        transmission=r.boolean("transmission"), subsurface=r.boolean("subsurface"))
    r.done()
    return e


def _medium(r: _Reader) -> Medium:
    """A [[medium]]: name, and either preset (+ scale) or sigma_a, sigma_s (1/m) and g."""
    name = r.string("name", required=True)
    preset = r.string("preset", None)
    if preset is not None:
        for k in ("sigma_a", "sigma_s", "g"):
            if r.has(k):
                r.fail(k, "a preset gives the coefficients (and g = 0); give either preset or sigma_a, sigma_s, g")
        key = preset.lower()
        if key not in PRESETS:
            r.fail("preset", f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)} "
                   "(Jensen et al. 2001's measured table)")
        scale = r.number("scale", 1.0, lo=0.0, hi=MAX_MEDIUM_SCALE, lo_open=True)
        sigma_a, sigma_s = preset_coefficients(key, scale)
        m = Medium(name, sigma_a, sigma_s, 0.0, key, scale)
    else:
        if r.has("scale"):
            r.fail("scale", "scale multiplies a preset's coefficients; without a preset give sigma_a and sigma_s")
        sigma_a = _coefficients(r, "sigma_a")
        sigma_s = _coefficients(r, "sigma_s")
        g = r.number("g", 0.0)
        if not abs(g) <= MAX_ANISOTROPY:
            r.fail("g", f"expected the phase function's mean cosine in (-1, 1) (|g| <= {MAX_ANISOTROPY:g}), got {g:g}")
        m = Medium(name, sigma_a, sigma_s, g)
    r.done()
    return m


def _coefficients(r: _Reader, k: str):
    """An RGB coefficient in 1/m: required, non-negative, at most MAX_MEDIUM_COEFFICIENT."""
    c = r.color(k, required=True)
    for i, x in enumerate(c):
        if x > MAX_MEDIUM_COEFFICIENT:
            r.fail(f"{k}[{i}]" if isinstance(r.table[k], list) else k,
                   f"expected a coefficient <= {MAX_MEDIUM_COEFFICIENT:g} 1/m, got {x:g}")
    return c


def _material(r: _Reader, media: dict[str, Medium]) -> Material:
    name = r.string("name", required=True)
    bsdf = r.string("bsdf", "phong", choices=BSDFS)
    if r.has("interior") and bsdf not in DIELECTRICS:
        r.fail("interior", f"only a dielectric ({', '.join(DIELECTRICS)}) has an interior medium, not {bsdf}")
    maps = {}

    def colour(k, default):
        c, maps[f"{k}_map"] = _colour_or_map(r, k, default)
        return c
    if bsdf in DIELECTRICS:
        m = _dielectric(r, name, bsdf, media)
    elif bsdf == "phong":
        m = Material(name, bsdf, diffuse=colour("diffuse", (0.5,) * 3), specular=colour("specular", (0.0,) * 3),
                     ambient=colour("ambient", None), **_exponent(r))
    elif bsdf == "diffuse":
        m = Material(name, bsdf, diffuse=_albedo(r, colour("diffuse", (0.5,) * 3)), ambient=colour("ambient", None))
    elif bsdf == "principled":
        m = Material(name, bsdf, diffuse=_albedo(r, colour("diffuse", (0.5,) * 3)),
                     metallic=r.number("metallic", 0.0, lo=0.0, hi=1.0),
                     roughness=r.number("roughness", 0.5, lo=0.0, hi=1.0), ambient=colour("ambient", None))
    elif bsdf == "roughplastic":
        m = Material(name, bsdf, diffuse=_albedo(r, colour("diffuse", (0.5,) * 3)),
                     alpha=_roughness(r),
                     distribution=r.string("distribution", "beckmann", choices=DISTRIBUTIONS),
                     ior=r.number("ior", 1.49, lo=1.0, hi=MAX_IOR, lo_open=True), ambient=colour("ambient", None))
    else:
        conductor = r.string("conductor", None)
        eta, k = _reflectance(r, "eta"), _reflectance(r, "k")
        if conductor is not None and (eta is not None or k is not None):
            r.fail("conductor", "give either conductor or eta and k, not both")
        if conductor is None and (eta is None or k is None):
            if eta is None and k is None:
                conductor = "Al"
            else:
                r.fail("k" if k is None else "eta", "expected both eta and k (or a conductor name)")
        if conductor is not None and conductor not in CONDUCTORS:
            r.fail("conductor", f"unknown conductor {conductor!r}; expected one of {', '.join(sorted(CONDUCTORS))}")
        m = Material(name, bsdf, diffuse=(0.0,) * 3,
                     alpha=_roughness(r),
                     distribution=r.string("distribution", "beckmann", choices=DISTRIBUTIONS),
                     conductor=conductor, eta=eta, k=k, ambient=_reflectance(r, "ambient"))
    r.done()
    maps = {k: t for k, t in maps.items() if t is not None}
    return dataclasses.replace(m, **maps) if maps else m


def _albedo(r: _Reader, c: Color) -> Color:
    """``c``, the ``diffuse`` of a diffuse, principled or roughplastic material (a texture's: its mean),
    checked as an albedo, each channel in [0, 1] (Mitsuba's plugins refuse a reflectance above 1; a
    phong material's kd may pass it, as the classic model's do)."""
    for i, x in enumerate(c):
        if x > 1.0:
            r.fail(f"diffuse[{i}]" if isinstance(r.table.get("diffuse"), list) else "diffuse",
                   f"expected an albedo in [0, 1], got {x!r}")
    return c


def _roughness(r: _Reader) -> float:
    """A microfacet roughness ``alpha`` in [MIN_ROUGHNESS, 1]: below, its Phong exponent 2 / a^2 - 2
    would pass MAX_EXPONENT (and a^2 underflow to 0 for a denormal a)."""
    a = r.number("alpha", 0.1, lo=0.0, hi=1.0, lo_open=True)
    if a < MIN_ROUGHNESS:
        r.fail("alpha", f"expected a roughness in [{_limit(MIN_ROUGHNESS)}, 1] (its Phong exponent 2 / a^2 - 2 at "
               f"most {_limit(MAX_EXPONENT)}), got {a!r}")
    return a


def _dielectric(r: _Reader, name: str, bsdf: str, media: dict[str, Medium]) -> Material:
    """dielectric (ior), thindielectric (ior), roughdielectric (alpha, distribution, ior);
    ``interior`` names a [[medium]] (not for a thin sheet, which has no inside)."""
    ior = r.number("ior", 1.5, lo=1.0, hi=MAX_IOR, lo_open=True)
    interior = None
    if r.has("interior"):
        if bsdf == "thindielectric":
            r.fail("interior", "a thin dielectric is a sheet with no inside; use dielectric or roughdielectric")
        medium = r.string("interior")
        if medium not in media:
            r.fail("interior", f"unknown medium {medium!r}; defined: {', '.join(media) or 'none'}")
        interior = media[medium]
        if ior > MAX_MEDIUM_IOR:
            r.fail("ior", f"expected ior <= {_limit(MAX_MEDIUM_IOR)} for a dielectric with an interior medium "
                   f"(the dipole's diffuse Fresnel fit), got {ior!r}")
    kw = dict(diffuse=(0.0,) * 3, ior=ior, interior=interior, ambient=_reflectance(r, "ambient"))
    if bsdf == "roughdielectric":
        kw.update(alpha=_roughness(r),
                  distribution=r.string("distribution", "beckmann", choices=DISTRIBUTIONS))
    return Material(name, bsdf, **kw)


def _reflectance(r: _Reader, k: str, default=None) -> Color:
    """A material's colour: a number, [r, g, b] or a reflectance spectrum."""
    return r.color(k, default, spectrum="reflectance")


def _emission(r: _Reader, k: str) -> Color:
    """A light's colour (required): a number, [r, g, b] or an emission spectrum."""
    return r.color(k, required=True, spectrum="emission")


def _transform(r: _Reader | None) -> Transform:
    if r is None:
        return Transform()
    translate = r.vector("translate", (0.0, 0.0, 0.0))
    axis, angle = (0.0, 1.0, 0.0), 0.0
    rot = r.sub("rotate")
    if rot is not None:
        axis = rot.vector("axis", required=True, unit=True)
        angle = rot.number("angle", required=True)
        rot.done()
    scale = (1.0, 1.0, 1.0)
    if r.has("scale"):
        v = r.table["scale"]
        if isinstance(v, list):
            scale = r.vector("scale", lo=0.0, lo_open=True)
        else:
            s = r.number("scale", lo=0.0, lo_open=True)
            scale = (s, s, s)
    r.done()
    return Transform(translate, axis, angle, scale)


def _object(r: _Reader, file, materials: dict[str, Material]) -> tuple[Object, bool]:
    """(the object, whether a mesh takes its file's own materials: ``materials = "file"``)."""
    shape = r.string("shape", required=True, choices=SHAPES)
    from_file = shape == "mesh" and r.string("materials", "scene", choices=MATERIAL_SOURCES) == "file"
    material = r.string("material", None, required=not from_file)
    if material is not None and material not in materials:
        r.fail("material", f"unknown material {material!r}; defined: {', '.join(materials) or 'none'}")
    normals = r.string("normals", "smooth", choices=NORMALS)
    kw: dict[str, Any] = dict(shape=shape, material=material, normals=normals, name=r.string("name", ""),
                              transform=_transform(r.sub("transform")))
    positive = dict(lo=0.0, lo_open=True)
    if shape != "mesh":
        kw["center"] = r.vector("center", (0.0, 0.0, 0.0))
        default = 0 if shape in ("plane", "box") else 3
        kw["subdivisions"] = r.integer("subdivisions", default, lo=0,
                                       hi=MAX_SPHERE_SUBDIVISIONS if shape == "sphere" else MAX_SUBDIVISIONS)
    if shape == "sphere":
        kw["radius"] = r.number("radius", 1.0, **positive)
    elif shape == "plane":
        kw["normal"] = r.vector("normal", (0.0, 1.0, 0.0), unit=True)
        kw["size"] = r.vector("size", (1.0, 1.0), n=2, **positive)
    elif shape == "box":
        kw["size"] = r.vector("size", (1.0, 1.0, 1.0), n=3, **positive)
    elif shape == "cylinder":
        kw["radius"] = r.number("radius", 0.5, **positive)
        kw["height"] = r.number("height", 1.0, **positive)
    elif shape == "torus":
        kw["major_radius"] = r.number("major_radius", 1.0, **positive)
        kw["minor_radius"] = r.number("minor_radius", 0.25, **positive)
        if kw["minor_radius"] >= kw["major_radius"]:
            r.fail("minor_radius", "expected minor_radius < major_radius (a ring torus)")
    else:
        rel = r.string("file", required=True)
        path = (Path(file).parent / rel) if file else Path(rel)
        if not _is_file(path):
            r.fail("file", f"mesh file not found: {path}")
        kw["file"] = path
        if normals == "analytic":
            r.fail("normals", 'analytic normals need a primitive shape; use "smooth" or "face" for a mesh')
    r.done()
    return Object(**kw), from_file


def _is_file(path: Path) -> bool:
    """Path.is_file, but False (not OSError) for names the OS refuses, e.g. too long."""
    try:
        return path.is_file()
    except OSError:
        return False


def _light(r: _Reader) -> Light:
    kind = r.string("type", required=True, choices=("point", "directional", "spot", "area", "sphere"))
    if kind == "sphere":
        light = SphereLight(r.vector("center", required=True), r.number("radius", required=True, lo=0.0, lo_open=True),
                            _emission(r, "radiance"), r.integer("samples", 16, lo=1, hi=MAX_AREA_SAMPLES))
    elif kind == "point":
        light = PointLight(r.vector("position", required=True), _emission(r, "intensity"))
    elif kind == "directional":
        light = DirectionalLight(r.vector("direction", required=True, unit=True), _emission(r, "irradiance"))
    elif kind == "spot":
        position, target = r.vector("position", required=True), r.vector("target", required=True)
        if math.dist(position, target) < 1e-12:
            r.fail("target", "expected a target different from the position (the spot axis has zero length)")
        intensity = _emission(r, "intensity")
        cutoff = r.number("cutoff", required=True, lo=0.0, hi=MAX_CUTOFF, lo_open=True)
        if cutoff < MIN_CUTOFF:
            r.fail("cutoff", f"expected a cutoff >= {_limit(MIN_CUTOFF)} degrees (the shadow map's view of "
                   f"tan(cutoff) in float32), got {cutoff!r}")
        beam = r.number("beam", 0.75 * cutoff, lo=0.0)
        if beam > cutoff:
            r.fail("beam", f"expected beam <= cutoff ({cutoff:g}), got {beam:g}")
        light = SpotLight(position, target, intensity, cutoff, beam)
    else:
        shape = r.string("shape", "rectangle", choices=("rectangle", "disk"))
        center = r.vector("center", required=True)
        normal = r.vector("normal", required=True, unit=True)
        radiance = _emission(r, "radiance")
        samples = r.integer("samples", 16, lo=1, hi=MAX_AREA_SAMPLES)
        if shape == "rectangle":
            if r.has("radius"):
                r.fail("radius", "a rectangle has size = [w, h], not radius")
            size = r.vector("size", (1.0, 1.0), n=2, lo=0.0, lo_open=True)
            light = AreaLight(shape, center, normal, radiance, size=size, samples=samples)
        else:
            if r.has("size"):
                r.fail("size", "a disk has radius, not size")
            light = AreaLight(shape, center, normal, radiance, radius=r.number("radius", 0.5, lo=0.0, lo_open=True),
                              samples=samples)
    r.done()
    return light


def _check_lengths(scene: Scene, file) -> None:
    """Positions and sizes beyond MAX_LENGTH would overflow float32 arithmetic (d^2, cross
    products) in the renderers: refuse them, naming the key."""
    def check(key, values):
        for v in values if isinstance(values, (tuple, list)) else (values,):
            if abs(v) > MAX_LENGTH:
                raise SceneError(file, key, f"expected a length within {MAX_LENGTH:g} m, got {v:g}")
    c = scene.camera
    check("camera.eye", c.eye), check("camera.target", c.target)
    for i, o in enumerate(scene.objects):
        for name in ("center", "radius", "size", "height", "major_radius", "minor_radius"):
            check(f"object[{i}].{name}", getattr(o, name))
        check(f"object[{i}].transform.translate", o.transform.translate)
        check(f"object[{i}].transform.scale", o.transform.scale)
    for i, light in enumerate(scene.lights):
        for name in ("position", "target", "center", "size", "radius"):
            if hasattr(light, name):
                check(f"light[{i}].{name}", getattr(light, name))


def _check_radiance(scene: Scene, file) -> None:
    """Each light's largest value (pi L for radiances) times the largest peak reflectance of a material
    in use at most MAX_RADIANCE, naming the light's key (the product overflows, not either factor)."""
    used = {o.material for o in scene.objects}
    peak, name = max((peak_reflectance(m), m.name) for m in scene.materials if m.name in used)
    if peak <= 0.0:
        return  # every material in use is black: no light value can overflow the product
    emitters = [(f"light[{i}]", light) for i, light in enumerate(scene.lights)]
    emitters += [("ambient", scene.ambient)] if scene.ambient is not None else []
    for where, light in emitters:
        key = next(k for k in ("intensity", "irradiance", "radiance") if hasattr(light, k))
        value = max(getattr(light, key))
        limit = MAX_RADIANCE / peak / (math.pi if key == "radiance" else 1.0)
        if value > limit:
            raise SceneError(file, f"{where}.{key}", f"expected at most {limit:.3g} with material {name!r} (its peak "
                             f"reflectance {peak:.3g}/sr times this stays within {_limit(MAX_RADIANCE)} W/m^2/sr, "
                             f"whose square float32 holds), got {value:g}")


def parse_scene(data: dict, file: str | Path | None = None) -> Scene:
    """Build a Scene from an already-parsed TOML document (``file`` is only used in messages)."""
    r = _Reader(file, data, "")
    name = r.string("name", Path(file).stem if file else "scene")
    description = r.string("description", "")
    version = r.integer("version", 1, lo=1)
    if version != 1:
        r.fail("version", f"expected 1, got {version}")
    camera = _camera(r.sub("camera"), file)
    render = _render(r.sub("render"))
    reference = _reference(r.sub("reference"))
    effects = _effects(r.sub("effects"))
    shadows = _shadows(r.sub("shadows"))
    media: dict[str, Medium] = {}
    for md in r.tables("medium"):
        medium = _medium(md)
        if medium.name in media:
            md.fail("name", f"duplicate medium name {medium.name!r}")
        media[medium.name] = medium
    materials: dict[str, Material] = {}
    for mr in r.tables("material"):
        m = _material(mr, media)
        if m.name in materials:
            mr.fail("name", f"duplicate material name {m.name!r}")
        materials[m.name] = m
    objects, file_lights, warnings = [], [], []
    for i, o in enumerate(r.tables("object")):
        obj, from_file = _object(o, file, materials)
        if from_file:
            parts, lights = mesh_materials.expand(obj, file, f"object[{i}]", materials, warnings.append)
            objects.extend(parts)
            file_lights.extend(x if not isinstance(x, dict) else _light(_Reader(file, x, f"object[{i}].file.light"))
                               for x in lights)
        else:
            objects.append(obj)
    objects = tuple(objects)
    if not objects:
        r.fail("object", "expected at least one [[object]]")
    lights = tuple(_light(lr) for lr in r.tables("light")) + tuple(file_lights)
    ambient = None
    ar = r.sub("ambient")
    if ar is not None:
        ambient = Ambient(_emission(ar, "radiance"))
        ar.done()
    r.done()
    scene = Scene(name=name, description=description, camera=camera, materials=tuple(materials.values()),
                  objects=objects, lights=lights, ambient=ambient, render=render, reference=reference,
                  effects=effects, shadows=shadows, path=Path(file) if file else None, media=tuple(media.values()),
                  warnings=tuple(one_line(w) for w in dict.fromkeys(warnings)))
    _check_lengths(scene, file)
    _check_radiance(scene, file)
    return scene


def scene_of_mesh(path: str | Path) -> Scene:
    """A mesh file alone as a scene (phong.mesh_scene): default camera, lights, floor and materials."""
    return parse_scene(mesh_scene.scene_doc(path), Path(path))


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene file (a mesh file, by its suffix, as :func:`scene_of_mesh`);
    raises SceneError naming the file and the key."""
    path = Path(path)
    if mesh_scene.is_mesh(path):
        if not _is_file(path):
            raise SceneError(path, "", "file not found")
        return scene_of_mesh(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError(path, "", "file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(path, "", f"cannot read the file ({e})") from None
    try:
        data = tomllib.loads(text)
    except ValueError as e:   # TOMLDecodeError, or an integer of more than 4300 digits
        raise SceneError(path, "", f"invalid TOML: {e}") from None
    except RecursionError:
        raise SceneError(path, "", "invalid TOML: arrays or tables nested too deeply") from None
    return parse_scene(data, path)
