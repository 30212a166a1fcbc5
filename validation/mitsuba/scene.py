"""A ``phong.Scene`` as a Mitsuba 3 scene: the same camera, triangles, materials and lights.

Two steps. :func:`scene_spec` builds a plain description (dicts, lists, numbers and numpy
arrays: no Mitsuba object), which is also what the reference cache hashes; :func:`build` turns
it into the dict ``mi.load_dict`` takes (``mi.Mesh`` objects, ``mi.ScalarTransform4f``), and
:func:`load` does both. A Mitsuba variant must be set before :func:`build` (see
validation.mitsuba.variant).

The mapping (the physics conventions of README.md, side by side):

- camera eye / target / up, fov: ``perspective``, ``to_world = look_at(eye, target, up)``,
  ``fov_axis = "y"``, ``near_clip`` = phong.camera.near_clip, ``far_clip`` beyond the scene; an
  orthographic camera (half_height h): ``orthographic``, ``to_world = look_at(...) scale(h W/H, h W/H, 1)``
  (Mitsuba's sensor sees [-1, 1] x [-H/W, H/W] of its camera space);
- width x height: ``hdrfilm``, ``rfilter = box`` (a translated scene's camera may have a tent or
  gaussian filter, and a shifted principal point: ``principal_point_offset_x`` / ``_y``),
  ``pixel_format = rgb``, float32;
- an object (any shape): ``mi.Mesh`` from phong.geometry's arrays, the very triangles and vertex
  normals; ``normals = "face"`` gives no vertex normals (Mitsuba shades with the geometric normal);
- bsdf phong (kd, ks, alpha): the ``phong`` plugin (validation/mitsuba/bsdf.py), ``diffuse``,
  ``specular``, ``exponent``;
- bsdf diffuse (kd): ``diffuse``, ``reflectance`` = kd;
- bsdf principled (base colour, metallic, roughness): ``principled``, ``base_color``, ``metallic``,
  ``roughness``, ``specular`` = 0.5 (F0 = 0.04, ior 1.5); a texture is a ``bitmap`` (any colour slot);
- bsdf roughplastic: ``roughplastic``, ``diffuse_reflectance``, ``alpha``, ``distribution``,
  ``int_ior`` = ior, ``ext_ior`` = 1 (the native F0 assumes vacuum outside);
- bsdf roughconductor: ``roughconductor``, ``alpha``, ``distribution``, ``material`` = name, or
  ``eta`` / ``k`` RGB;
- bsdf dielectric / thindielectric (ior): the plugins of those names, ``int_ior`` = ior,
  ``ext_ior`` = 1; roughdielectric also ``alpha``, ``distribution``;
- a dielectric's ``interior`` medium (sigma_a, sigma_s in 1/m, g): ``interior`` on the object's
  shape, a ``homogeneous`` medium inside its boundary with ``sigma_t`` = (sigma_a + sigma_s) / m,
  ``scale`` = m (m the largest channel of sigma_t: Mitsuba's RGB values must lie in [0, 1]),
  ``albedo`` = sigma_s / sigma_t, and an ``hg`` phase function of mean cosine g (``isotropic`` for
  g = 0);
- point (I, W/sr): ``point``, ``intensity`` = I;
- spot (I, cutoff, beam): ``spot``, ``intensity`` = I, ``cutoff_angle``, ``beam_width``, aimed by
  look_at(position, target);
- directional (E, direction): ``directional``, ``irradiance`` = E, ``direction`` (where the light
  travels);
- area rectangle (size, normal): ``rectangle`` + ``area`` emitter, ``radiance`` = L; to_world
  columns (t w/2, b h/2, n) with (t, b, n) = phong.geometry.frame(normal): Mitsuba's [-1, 1]^2
  square emitting towards +z;
- area disk (radius): ``disk`` + ``area``, to_world columns (t r, b r, n);
- sphere light (center, radius, L): a ``sphere`` shape with an ``area`` emitter, ``radiance`` = L;
- [ambient] La: ``constant``, ``radiance`` = La.

Emitters are hidden from camera rays (``hide_emitters``): the native image shows no light source
and a black background, so the reference does too (an environment still lights the scene; camera
rays pass a sphere light's shape and show what lies behind it, as the native side does
(tests/validation/ladder/test_transport.py); a light seen through glass or in a mirror is not
hidden). The light shapes reflect nothing
(black ``diffuse``).

Effects (phong.effects.infer, ``[effects]`` overrides) choose the integrator: ``subsurface`` ->
``volpath``; else ``transmission`` or ``indirect`` -> ``path``; else ``direct``. The scene's
``[reference] integrator`` and the caller override that, but never with one that cannot render the
scene's effects (``direct`` with transmission or subsurface, ``path`` with subsurface: a
MitsubaSceneError). ``max_depth`` (path and volpath) is ``[reference] max_depth`` or the caller's
when given, else the rule of :func:`max_depth_rule`: 8 (as for indirect light alone); with
transmission max(8, 2 n + 6) for n transmissive objects (a path crosses each object's boundary
twice, in and out, on its way from the camera to a diffuse surface; 6 more vertices for total
internal reflection and the diffuse bounce behind); with subsurface -1, no limit (every
scattering event inside a medium counts as a vertex, a dense medium's paths take hundreds, and
Russian roulette ends them without bias). ``transmission`` off -> each clear dielectric as its
opaque Phong stand-in (the ``phong`` plugin with phong.materials.phong_params); ``subsurface``
off -> each medium-filled dielectric likewise (kd = R_d, ks = F0), with no medium. ``ambient``
off -> no ``constant`` emitter. ``specular`` off -> ks = 0 in every ``phong``
material (rough plastics and conductors keep their coating: it cannot be switched off without
changing the material). Shadows are always traced by Mitsuba (it has no switch for visibility).

``materials = "phong"`` maps every material to the ``phong`` plugin through
phong.materials.phong_params (kd, ks, alpha): the harness's "BRDF model" ladder step;
``materials = "blinnphong"`` maps it to the ``blinnphong`` plugin with the same coefficients (what
native shading with the ``blinn-phong`` model computes).
"""
from __future__ import annotations

import mitsuba as mi
import numpy as np

from phong import camera, geometry
from phong import effects as phong_effects
from phong.materials import conductor_ior, phong_params
from phong.scene import (
    DIELECTRICS,
    AreaLight,
    DirectionalLight,
    Material,
    Medium,
    PointLight,
    Scene,
    SphereLight,
    SpotLight,
)
from validation.errors import MitsubaSceneError

__all__ = ["choose_integrator", "max_depth_rule", "bsdf_spec", "simulated", "medium_spec", "light_spec",
           "scene_spec", "build", "load", "MATERIAL_MODES", "INTEGRATORS", "DEFAULT_MAX_DEPTH"]

MATERIAL_MODES = ("scene", "phong", "blinnphong")
INTEGRATORS = ("direct", "path", "volpath")
DEFAULT_MAX_DEPTH = 8


# --------------------------------------------------------------------------- pieces

def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def _color(c, spectral: bool = False) -> dict:
    """A colour for Mitsuba: its spectrum (nm, value pairs, phong.spectra's 1 nm table) in a spectral
    variant when it stands for one, else its RGB (in a spectral variant Mitsuba upsamples an RGB)."""
    s = getattr(c, "spectrum", None)
    if spectral and s is not None:
        return {"type": "spectrum", "value": s.pairs()}
    return _rgb(c)


def _transmissive_objects(scene: Scene) -> int:
    return sum(scene.material(o.material).transmissive for o in scene.objects)


def max_depth_rule(scene: Scene, effects: phong_effects.Effects) -> int:
    """max_depth when neither the scene nor the caller gives one (the module docstring's rule)."""
    if effects.subsurface:
        return -1
    if effects.transmission:
        return max(DEFAULT_MAX_DEPTH, 2 * _transmissive_objects(scene) + 6)
    return DEFAULT_MAX_DEPTH


def _needed(effects: phong_effects.Effects) -> str:
    if effects.subsurface:
        return "volpath"
    return "path" if (effects.transmission or effects.indirect) else "direct"


def choose_integrator(scene: Scene, integrator: str | None = None, max_depth: int | None = None,
                      effects: phong_effects.Effects | None = None) -> tuple[str, int | None]:
    """(integrator, max_depth): ``volpath`` for subsurface scattering, ``path`` for transmission or
    indirect light, else ``direct``; the scene's ``[reference] integrator`` (unless "auto") and
    then ``integrator`` override, within what the effects allow. max_depth is only meaningful for
    ``path`` and ``volpath`` (None for ``direct``)."""
    effects = effects or phong_effects.infer(scene)
    name = _needed(effects)
    if scene.reference.integrator != "auto":
        name = scene.reference.integrator
    if integrator not in (None, "auto"):
        name = integrator
    if name not in INTEGRATORS:
        raise MitsubaSceneError(f"unknown integrator {name!r}; expected direct, path or volpath")
    if name == "direct" and (effects.transmission or effects.subsurface):
        what = "subsurface scattering" if effects.subsurface else "transmission"
        raise MitsubaSceneError(f"{scene.name}: integrator direct cannot render {what}; use "
                                f"{_needed(effects)} (or auto), or [effects] "
                                f"{'subsurface' if effects.subsurface else 'transmission'} = false")
    if name == "path" and effects.subsurface:
        raise MitsubaSceneError(f"{scene.name}: integrator path ignores the interior media; use volpath (or auto), "
                                "or [effects] subsurface = false")
    if name == "direct":
        return name, None
    depth = max_depth if max_depth is not None else scene.reference.max_depth
    if depth is None:
        depth = max_depth_rule(scene, effects)
    if depth < 1 and depth != -1:
        raise MitsubaSceneError(f"max_depth: expected >= 1 (or -1 for no limit), got {depth}")
    return name, int(depth)


def simulated(m: Material, effects: phong_effects.Effects | None) -> bool:
    """Whether a dielectric is rendered as itself (its effect is on), not as its opaque stand-in."""
    if effects is None:
        return True
    return effects.subsurface if m.interior is not None else effects.transmission


def texture_spec(t) -> dict:
    """Mitsuba's ``bitmap`` of a phong.textures.TextureMap: the same file, filter, wrap mode and
    colour handling (``raw``); ``digest`` (the file's content, for the reference cache) is
    dropped by :func:`build`."""
    return {"type": "bitmap", "filename": str(t.path), "filter_type": t.filter, "wrap_mode": t.wrap,
            "raw": bool(t.raw), "digest": t.digest}


def _reflectance(c, t, spectral: bool = False) -> dict:
    """A colour slot: the texture where there is one, else the colour (its spectrum in a spectral variant)."""
    return texture_spec(t) if t is not None else _color(c, spectral)


def bsdf_spec(m: Material, materials: str = "scene", specular: bool = True,
              effects: phong_effects.Effects | None = None, spectral: bool = False) -> dict:
    """The Mitsuba BSDF dict of a material (see the module table); a dielectric whose effect is off
    in ``effects`` is its opaque stand-in."""
    if materials not in MATERIAL_MODES:
        raise MitsubaSceneError(f"materials: expected one of {', '.join(MATERIAL_MODES)}, got {materials!r}")
    if m.bsdf in DIELECTRICS and materials == "scene" and simulated(m, effects):
        d = {"type": m.bsdf, "int_ior": float(m.ior), "ext_ior": 1.0}
        if m.bsdf == "roughdielectric":
            d.update(distribution=m.distribution, alpha=float(m.alpha))
        return d
    if materials in ("phong", "blinnphong") or m.bsdf == "phong" or m.bsdf in DIELECTRICS:
        p = phong_params(m)
        ks = p.ks if specular else (0.0, 0.0, 0.0)
        plugin = "blinnphong" if materials == "blinnphong" else "phong"
        kd_map = m.diffuse_map if m.bsdf in ("phong", "diffuse", "roughplastic", "principled") else None
        ks_map = m.specular_map if (m.bsdf == "phong" and specular) else None
        d = {"type": plugin, "diffuse": texture_spec(kd_map) if kd_map is not None else list(p.kd),
             "specular": texture_spec(ks_map) if ks_map is not None else list(ks), "exponent": p.alpha}
        if m.bsdf == "phong" and m.exponent_map is not None:      # a grey map scaled to its range
            d.update(exponent=texture_spec(m.exponent_map), exponent_lo=float(m.exponent_range[0]),
                     exponent_hi=float(m.exponent_range[1]))
        return d
    if m.bsdf == "diffuse":
        return {"type": "diffuse", "reflectance": _reflectance(m.diffuse, m.diffuse_map, spectral)}
    if m.bsdf == "principled":
        return {"type": "principled", "base_color": _reflectance(m.diffuse, m.diffuse_map, spectral),
                "metallic": float(m.metallic), "roughness": float(m.roughness), "specular": 0.5}
    if m.bsdf == "roughplastic":
        return {"type": "roughplastic", "distribution": m.distribution, "alpha": float(m.alpha),
                "int_ior": float(m.ior), "ext_ior": 1.0,
                "diffuse_reflectance": _reflectance(m.diffuse, m.diffuse_map, spectral)}
    if m.bsdf == "roughconductor":
        d = {"type": "roughconductor", "distribution": m.distribution, "alpha": float(m.alpha)}
        if m.conductor is not None:
            d["material"] = m.conductor
        else:
            eta, k = conductor_ior(m)
            d["eta"], d["k"] = _color(eta, spectral), _color(k, spectral)
        return d
    raise MitsubaSceneError(f"material {m.name!r}: unknown bsdf {m.bsdf!r}")


def medium_spec(medium: Medium) -> dict | None:
    """The ``homogeneous`` medium of a [[medium]] (module docstring), None when nothing is in it."""
    sigma_t = np.asarray(medium.sigma_t, dtype=np.float64)
    top = float(sigma_t.max())
    if not top > 0.0:
        return None
    albedo = np.divide(np.asarray(medium.sigma_s, dtype=np.float64), sigma_t, out=np.zeros(3), where=sigma_t > 0)
    phase = {"type": "isotropic"} if medium.g == 0.0 else {"type": "hg", "g": float(medium.g)}
    return {"type": "homogeneous", "albedo": _rgb(np.clip(albedo, 0.0, 1.0)), "sigma_t": _rgb(sigma_t / top),
            "scale": top, "phase": phase}


def _any_perpendicular(v) -> list[float]:
    v = np.asarray(v, dtype=np.float64)
    a = np.array([0.0, 1.0, 0.0]) if abs(v[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(v, a)
    return (u / np.linalg.norm(u)).tolist()


def _frame_matrix(center, normal, sx: float, sy: float) -> list[list[float]]:
    """4x4: Mitsuba's unit rectangle / disk (xy plane, normal +z) to the light's frame."""
    t, b, n = geometry.frame(normal)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = t * sx, b * sy, n, np.asarray(center, dtype=np.float64)
    return m.tolist()


def light_spec(light, spectral: bool = False) -> dict:
    """The Mitsuba emitter (or emitting shape) dict of a light (see the module table); ``spectral``: its
    spectrum, if it has one (a spectral variant)."""
    if isinstance(light, PointLight):
        return {"type": "point", "position": [float(x) for x in light.position],
                "intensity": _color(light.intensity, spectral)}
    if isinstance(light, SpotLight):
        axis = np.subtract(light.target, light.position)
        return {"type": "spot", "intensity": _color(light.intensity, spectral), "cutoff_angle": float(light.cutoff),
                "beam_width": float(light.beam),
                "to_world": {"look_at": {"origin": list(map(float, light.position)),
                                         "target": list(map(float, light.target)),
                                         "up": _any_perpendicular(axis)}}}
    if isinstance(light, DirectionalLight):
        return {"type": "directional", "direction": [float(x) for x in light.direction],
                "irradiance": _color(light.irradiance, spectral)}
    if isinstance(light, SphereLight):
        return {"type": "sphere", "center": [float(x) for x in light.center], "radius": float(light.radius),
                "bsdf": {"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))},
                "emitter": {"type": "area", "radiance": _color(light.radiance, spectral)}}
    if isinstance(light, AreaLight):
        if light.shape == "rectangle":
            shape, matrix = "rectangle", _frame_matrix(light.center, light.normal, light.size[0] / 2, light.size[1] / 2)
        else:
            shape, matrix = "disk", _frame_matrix(light.center, light.normal, light.radius, light.radius)
        return {"type": shape, "to_world": {"matrix": matrix},
                "bsdf": {"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))},
                "emitter": {"type": "area", "radiance": _color(light.radiance, spectral)}}
    raise MitsubaSceneError(f"unknown light {light!r}")


def _far_clip(scene: Scene, geo) -> float:
    """Beyond the scene, and beyond the near plane, which Mitsuba requires (a target far away puts the
    near plane, a fraction of the eye-target distance, past every object: both images are black)."""
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    far = float(np.linalg.norm(geo.positions - eye, axis=1).max()) if geo.positions.size else 1.0
    return max(1e4, 4.0 * far, 2.0 * camera.near_clip(scene.camera))


# --------------------------------------------------------------------------- the scene

def _projection(c) -> dict:
    """The sensor's type and field of view (module docstring), and a shifted principal point."""
    if c.ortho:
        return {"type": "orthographic"}
    shift = {f"principal_point_offset_{a}": float(v) for a, v in zip("xy", c.shift, strict=True)} if any(c.shift) \
        else {}
    return {"type": "perspective", "fov": float(c.fov), "fov_axis": "y", **shift}


def _rfilter(c) -> dict:
    """The film's reconstruction filter: the camera's (box unless a translated scene's says otherwise)."""
    f = c.filter
    if f.name == "tent":
        return {"type": "tent", "radius": float(f.radius)}
    if f.name == "gaussian":
        return {"type": "gaussian", "stddev": float(f.stddev)}
    return {"type": "box"}


def _sensor_to_world(c, width, height) -> dict:
    """The sensor's to_world: the look-at frame, scaled to the extent of an orthographic view."""
    if not c.ortho:
        return {"look_at": {"origin": list(map(float, c.eye)), "target": list(map(float, c.target)),
                            "up": list(map(float, c.up))}}
    right, up, forward = camera.frame(c)
    s = float(c.half_height) * int(width or c.width) / int(height or c.height)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = -right * s, up * s, forward, c.eye   # Mitsuba's x: left
    return {"matrix": m.tolist()}


def scene_spec(scene: Scene, *, integrator: str | None = None, max_depth: int | None = None,
               materials: str = "scene", spp: int = 64, seed: int = 0,
               width: int | None = None, height: int | None = None, spectral: bool = False) -> dict:
    """A plain description of the Mitsuba scene (no Mitsuba objects; hashable by validation.store.digest).
    ``spectral``: every colour that stands for a spectrum as that spectrum (for a spectral variant).

    Meshes are ``{"type": "arrays", "positions", "normals" (or None for face normals), "faces",
    "bsdf"}``; transforms are ``{"matrix": 4x4}`` or ``{"look_at": {origin, target, up}}``.
    """
    effects = phong_effects.infer(scene)
    name, depth = choose_integrator(scene, integrator, max_depth, effects)
    c = scene.camera
    geo = geometry.scene_geometry(scene)
    integ = {"type": name, "hide_emitters": True}
    if name != "direct":
        integ["max_depth"] = depth
    spec = {
        "type": "scene",
        "integrator": integ,
        "sensor": {
            **_projection(c),
            "near_clip": float(camera.near_clip(c)), "far_clip": _far_clip(scene, geo),
            "to_world": _sensor_to_world(c, width, height),
            "film": {"type": "hdrfilm", "width": int(width or c.width), "height": int(height or c.height),
                     "rfilter": _rfilter(c), "pixel_format": "rgb", "component_format": "float32"},
            "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
        },
    }
    for i, (obj, mesh) in enumerate(zip(scene.objects, geo.meshes, strict=True)):
        m = scene.material(obj.material)
        bsdf = bsdf_spec(m, materials, effects.specular, effects, spectral)
        if spectral and bsdf["type"] in ("phong", "blinnphong"):
            raise MitsubaSceneError(f"material {m.name!r}: the {bsdf['type']} plugin renders in RGB only, and a scene "
                                    f"with spectra renders its truth spectrally; give it bsdf diffuse, roughplastic, "
                                    f"roughconductor or a dielectric")
        spec[f"object_{i:03d}"] = {
            "type": "arrays",
            "positions": mesh.positions, "faces": mesh.faces,
            "normals": None if obj.normals == "face" else mesh.normals,
            "bsdf": bsdf,
        }
        if mesh.uv is not None:
            spec[f"object_{i:03d}"]["uv"] = mesh.uv
        if m.interior is not None and materials == "scene" and effects.subsurface:
            medium = medium_spec(m.interior)
            if medium is not None:
                spec[f"object_{i:03d}"]["interior"] = medium
    for i, light in enumerate(scene.lights):
        spec[f"light_{i:03d}"] = light_spec(light, spectral)
    if effects.ambient and scene.ambient is not None:
        spec["ambient"] = {"type": "constant", "radiance": _color(scene.ambient.radiance, spectral)}
    return spec


def _transform(t: dict):
    if "look_at" in t:
        la = t["look_at"]
        return mi.ScalarTransform4f().look_at(origin=la["origin"], target=la["target"], up=la["up"])
    return mi.ScalarTransform4f(np.asarray(t["matrix"], dtype=np.float64))


def _mesh(name: str, d: dict, bsdf, interior=None):
    p, f, n, uv = d["positions"], d["faces"], d["normals"], d.get("uv")
    props = mi.Properties()
    if interior is not None:
        props["interior"] = interior
    mesh = mi.Mesh(name, int(p.shape[0]), int(f.shape[0]), props=props, has_vertex_normals=n is not None,
                   has_vertex_texcoords=uv is not None)
    params = mi.traverse(mesh)

    def put(key, array, dtype):
        params[key] = type(params[key])(np.ascontiguousarray(array, dtype=dtype).ravel())

    put("vertex_positions", p, np.float32)
    put("faces", f, np.uint32)
    if n is not None:
        put("vertex_normals", n, np.float32)
    if uv is not None:
        put("vertex_texcoords", uv, np.float32)
    params.update()
    mesh.set_bsdf(bsdf)
    return mesh


def build(spec: dict) -> dict:
    """The dict for ``mi.load_dict`` from a :func:`scene_spec` (a variant must be set)."""
    if mi.variant() is None:
        raise MitsubaSceneError("set a Mitsuba variant first (validation.mitsuba.variant.use_variant())")

    def convert(key, x):
        if isinstance(x, dict):
            if x.get("type") == "arrays":
                interior = mi.load_dict(convert("interior", x["interior"])) if "interior" in x else None
                return _mesh(key, x, mi.load_dict(convert("bsdf", x["bsdf"])), interior)
            return {k: (_transform(v) if k == "to_world" else convert(k, v)) for k, v in x.items()
                    if not (k == "digest" and x.get("type") == "bitmap")}
        return x

    return convert("scene", spec)


def load(scene: Scene, **kw):
    """``mi.load_dict(build(scene_spec(scene, **kw)))``: a Mitsuba scene ready to render."""
    return mi.load_dict(build(scene_spec(scene, **kw)))
