"""A Mitsuba 3 XML scene, as it stands, as a ``phong.Scene``: the native side's translation of it,
plugin by plugin, with every approximation named.

The file is read by Mitsuba's own parser (``mi.parser.parse_file`` with the ``-D`` defines, then its
upgrade and reference-resolving passes): includes, ``<default>``, ``<ref>``, ``<path>``, transforms
and file paths resolve as Mitsuba resolves them. Meshes (``obj``, ``ply``, ``serialized``, ``cube``)
are instantiated by Mitsuba (``mi.load_dict`` of the shape's own properties) and their world-space
vertex positions, normals and faces taken from ``mi.traverse``; the analytic shapes are tessellated
here in their local frame and moved by their ``to_world``:

- sphere (center, radius): an icosphere of level 4 with its analytic normals;
- rectangle: the square [-1, 1]^2 at z = 0 facing +z; disk: the unit disk, 64 sections;
- cylinder (p0, p1, radius): an open tube of 64 sections, as Mitsuba's (no caps);
- shapegroup / instance: the group's shapes moved by the instance's ``to_world``.

BSDFs become materials (phong.scene.Material) that the native side maps to Phong coefficients as it
maps TOML materials: diffuse, roughplastic, roughconductor, dielectric, thindielectric and
roughdielectric as themselves; plastic and conductor (a delta lobe) as their rough forms with
alpha = DELTA_ALPHA; principled as roughplastic (metallic < 0.5) or roughconductor, alpha =
roughness^2; blendbsdf as its heavier component; twosided, mask, bumpmap and normalmap as the BSDF
inside; the harness's own ``phong`` and ``blinnphong`` as a ``phong`` material. A texture on a
colour is its mean (bitmap: the mean texel; checkerboard: the mean of its two colours). Emitters:
point, spot, directional as themselves; ``constant`` is the Phong ambient term; ``envmap`` is an
ambient of its mean radiance (solid-angle weighted); an ``area`` emitter on a rectangle or disk is
that area light, on a sphere a sphere light, on any other shape a square of the shape's area at its
centroid facing its mean normal. Sensor: ``perspective`` (its fov through Mitsuba's ``parse_fov``,
every ``fov_axis``, ``focal_length``), ``thinlens`` (as a pinhole) and ``orthographic`` (the native
orthographic camera: half extents |x axis| and |y axis| H / W of its to_world), a perspective
``principal_point_offset`` as the native camera's shift; film width and height; a box, tent or
gaussian filter (hdrfilm's default: gaussian, stddev 0.5) as the native film's (phong.film), any
other as the box. What differs is one :class:`phong.scene.Approximation`
{object, plugin, native, reason}; a plugin with no native counterpart at all is a SceneError naming
the file, the element and the plugin, unless ``skip_unsupported`` (then it is left out, named).

The truth is the XML itself (validation.mitsuba.reference renders ``scene.source``), and so are the
ladder's other Mitsuba rungs, with only what each rung changes changed (validation.mitsuba.xml_rungs);
this translation is what the native side draws.
"""
from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import mitsuba as mi
import numpy as np

from phong import geometry
from phong.camera import NEAR_FRACTION
from phong.conductors import CONDUCTORS
from phong.scene import (
    DIELECTRICS,
    MAX_IMAGE_SIZE,
    MAX_LENGTH,
    MAX_SPP,
    Ambient,
    Approximation,
    AreaLight,
    Camera,
    DirectionalLight,
    EffectOverrides,
    Material,
    Medium,
    MeshArrays,
    Object,
    PixelFilter,
    PointLight,
    ReferenceSettings,
    RenderSettings,
    Scene,
    SceneError,
    Source,
    SphereLight,
    SpotLight,
)
from validation.mitsuba import variant as mitsuba_variant

__all__ = ["load_xml", "parse", "namer", "DELTA_ALPHA", "FORMAT", "WRAPPERS"]

FORMAT = "mitsuba-xml"
#: the roughness that stands in for a delta (smooth) lobe: a Phong exponent of 2 / a^2 - 2 = 19998
DELTA_ALPHA = 0.01
MESH_PLUGINS = ("obj", "ply", "serialized", "cube")
GEOMETRY_KEYS = ("filename", "to_world", "face_normals", "flip_normals", "shape_index")
WRAPPERS = ("twosided", "mask", "bumpmap", "normalmap")
INTEGRATOR_WRAPPERS = ("moment", "aov")


class _Reader:
    """One XML file's translation: the parsed nodes, and what the native side does with each."""

    def __init__(self, path: Path, state, skip_unsupported: bool):
        self.path, self.state, self.skip = path, state, skip_unsupported
        self.approximations: list[Approximation] = []
        self.materials: dict[int, Material] = {}
        self.objects: list[Object] = []
        self.lights: list = []
        self.ambient: list = []
        self.names: dict[int, str] = {}
        self.owner: dict[int, int] = {}             # a texture's node -> the node that uses it
        self.position: dict[int, int] = {}          # a node's place among the nodes of its tag, in file order
        counts: dict[str, int] = {}
        for i, node in enumerate(state.nodes):
            tag = _tag(node)
            self.position[i] = counts.get(tag, 0)
            counts[tag] = self.position[i] + 1

    # ------------------------------------------------------------------ naming and errors
    def name(self, index: int) -> str:
        """``shape[id=teapot]``, or ``shape[3]`` (the fourth ``<shape>`` of the parse, in file order), with
        the file and line."""
        if index not in self.names:
            node = self.state.nodes[index]
            tag, i = _tag(node), self.position[index]
            ident = node.props.id()
            files = self.state.files
            f = Path(str(files[node.file_index])) if node.file_index < len(files) else self.path
            self.names[index] = f"{tag}[id={ident}]" if ident else f"{tag}[{i}]"
            self.names[index] += f" ({f.name}:{_line(f, node.offset)})"
        return self.names[index]

    def note(self, index: int, native: str, reason: str):
        self.approximations.append(Approximation(self.name(index), self.plugin(index), native, reason))

    def plugin(self, index: int) -> str:
        return self.state.nodes[index].props.plugin_name()

    def unsupported(self, index: int, what: str):
        if not self.skip:
            raise SceneError(self.path, self.name(index), f"plugin {self.plugin(index)!r}: {what} "
                                                          f"(--skip-unsupported renders the rest)")
        self.note(index, "left out", what)

    def error(self, index: int, key: str, message: str):
        raise SceneError(self.path, f"{self.name(index)}.{key}", message)

    # ------------------------------------------------------------------ values
    def props(self, index: int):
        return self.state.nodes[index].props

    def children(self, index: int) -> list[int]:
        p = self.props(index)
        return [p[k].index() for k in p.keys() if p.type(k) == mi.Properties.Type.ResolvedReference]

    def child(self, index: int, key: str) -> int | None:
        p = self.props(index)
        if (key in p) and p.type(key) == mi.Properties.Type.ResolvedReference:
            return p[key].index()
        return None

    def number(self, index: int, key: str, default: float | None = None) -> float:
        p = self.props(index)
        if key not in p:
            if default is None:
                self.error(index, key, "missing")
            return float(default)
        try:
            v = float(p[key])
        except (TypeError, ValueError):
            self.error(index, key, f"expected a number, got {p[key]!r}")
        if not (math.isfinite(v) and abs(v) <= MAX_LENGTH):
            self.error(index, key, f"expected a finite number of magnitude <= {MAX_LENGTH:g}, got {v!r}")
        return v

    def exponent(self, index: int) -> float:
        """A phong plugin's exponent: a number, or an exponent map (a texture) as its mean grey g
        scaled to [exponent_lo, exponent_hi] (validation.mitsuba.bsdf), named."""
        p = self.props(index)
        if "exponent" not in p or p.type("exponent") != mi.Properties.Type.ResolvedReference:
            return self.number(index, "exponent", 30.0)
        self.owner.setdefault(p["exponent"].index(), index)
        g = float(np.mean(self.texture_mean(p["exponent"].index(), "exponent")))
        lo, hi = self.number(index, "exponent_lo", 0.0), self.number(index, "exponent_hi", 1000.0)
        return lo + (hi - lo) * g

    def vector(self, index: int, key: str, default=None) -> np.ndarray:
        p = self.props(index)
        if key not in p:
            if default is None:
                self.error(index, key, "missing")
            return np.asarray(default, dtype=np.float64)
        return self._finite(index, key, np.asarray(list(p[key]), dtype=np.float64).reshape(3))

    def _finite(self, index: int, key: str, v: np.ndarray) -> np.ndarray:
        if not (np.isfinite(v).all() and np.abs(v).max(initial=0.0) <= MAX_LENGTH):
            self.error(index, key, f"expected finite values of magnitude <= {MAX_LENGTH:g}, got {v.tolist()}")
        return v

    def matrix(self, index: int, key: str = "to_world") -> np.ndarray:
        p = self.props(index)
        if key not in p:
            return np.eye(4)
        return self._finite(index, key, np.asarray(p[key].matrix, dtype=np.float64).reshape(4, 4))

    def color(self, index: int, key: str, default, role: str) -> tuple[float, float, float]:
        """An RGB value, a spectrum's RGB, or a texture's mean (named)."""
        p = self.props(index)
        if key not in p:
            c = np.broadcast_to(np.asarray(default, dtype=np.float64), 3)
        elif p.type(key) == mi.Properties.Type.ResolvedReference:
            self.owner.setdefault(p[key].index(), index)
            c = self.texture_mean(p[key].index(), role)
        elif p.type(key) in (mi.Properties.Type.Float, mi.Properties.Type.Integer):
            c = np.full(3, float(p[key]))
        elif p.type(key) == mi.Properties.Type.Spectrum:
            c = self.spectrum(index, key, p[key])
        else:
            c = np.asarray(list(p[key]), dtype=np.float64).reshape(3)
        return tuple(float(x) for x in self._finite(index, key, c))

    def spectrum(self, index: int, key: str, s) -> np.ndarray:
        """A ``<spectrum>`` value in RGB: a uniform one as is, a sampled one by Mitsuba's own conversion."""
        values = [float(x) for x in s.values]
        if s.is_uniform or len(values) == 1:
            return np.full(3, values[0])
        try:
            return np.asarray(list(mi.spectrum_list_to_srgb([float(x) for x in s.wavelengths], values,
                                                            bounded=False, d65=False)), dtype=np.float64)
        except Exception as e:  # noqa: BLE001 - Mitsuba's conversion of a malformed list
            raise SceneError(self.path, f"{self.name(index)}.{key}", _first_line(e)) from None

    def texture_mean(self, index: int, role: str) -> np.ndarray:
        plugin = self.plugin(index)
        try:
            if plugin == "checkerboard":
                a = self.color(index, "color0", 0.4, role)
                b = self.color(index, "color1", 0.2, role)
                mean = (np.asarray(a) + np.asarray(b)) / 2
            elif plugin == "bitmap":
                mean = self.bitmap_mean(index)
            elif self.plugin(index) in ("srgb", "d65", "uniform", "irregular", "regular", "blackbody"):
                t = mi.load_dict(self.as_dict(index))
                mean = np.full(3, float(np.asarray(t.mean()).ravel()[0]))
            else:
                self.unsupported(index, "a texture the native side cannot average")
                return np.full(3, 0.5)
        except SceneError:
            raise
        except Exception as e:  # noqa: BLE001 - Mitsuba's loaders raise RuntimeError and friends
            raise SceneError(self.path, self.name(index),
                             f"cannot load the {plugin} texture: {_redacted(_first_line(e), plugin)}") from None
        owner = self.owner.get(index, index)
        self.approximations.append(Approximation(self.name(owner), plugin, f"the texture's mean colour {_fmt(mean)}",
                                                 f"{role}: no native textures yet (texture {self.name(index)})"))
        return mean

    def bitmap_mean(self, index: int) -> np.ndarray:
        """The mean linear RGB of a bitmap, decoded as Mitsuba decodes it (sRGB unless ``raw``)."""
        p = self.props(index)
        bitmap = mi.Bitmap(str(self.resolve(index, str(p["filename"]))))
        raw = ("raw" in p) and bool(p["raw"])
        linear = bitmap.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32,
                                srgb_gamma=bitmap.srgb_gamma() if raw else False)
        data = np.asarray(linear, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(data).all():
            self.error(index, "filename", "the image holds NaN or Inf")
        return data.mean(axis=0)

    def as_dict(self, index: int, keys=None) -> dict:
        """The node's own properties (no nested objects) as a ``mi.load_dict`` dict, file names resolved."""
        p = self.props(index)
        d = {"type": p.plugin_name()}
        for k in p.keys():
            if keys is not None and k not in keys:
                continue
            t = p.type(k)
            if t == mi.Properties.Type.ResolvedReference:
                continue
            v = p[k]
            if k == "filename":
                v = str(self.resolve(index, v))
            d[k] = v
        return d

    def resolve(self, index: int, name: str) -> Path:
        f = self.resolver.resolve(name)
        if not Path(str(f)).is_file():
            self.error(index, "filename", f"file not found: {name}")
        return Path(str(f))

    # ------------------------------------------------------------------ the scene
    def read(self, defines: dict) -> Scene:
        root = 0
        integrator = sensor = None
        for c in self.children(root):
            kind = str(self.state.nodes[c].type).rsplit(".", 1)[-1]
            if kind == "Shape":
                self.shape(c, np.eye(4))
            elif kind == "Emitter":
                self.emitter(c)
            elif kind == "Integrator":
                integrator = c
            elif kind == "Sensor":
                sensor = sensor if sensor is not None else c
            elif kind in ("BSDF", "Texture", "Medium"):
                continue        # declared for <ref>: translated where used
            else:
                self.note(c, "left out", f"a {kind.lower()} has no native counterpart")
        if sensor is None:
            raise SceneError(self.path, "sensor", "the scene has no sensor (Mitsuba's default camera is not supported)")
        camera, render, spp = self.sensor(sensor)
        reference, effects = self.integrator(integrator, spp)
        if not self.objects:
            raise SceneError(self.path, "shape", "the scene has no shape the native side can draw")
        materials = tuple(dict.fromkeys(self.materials.values()))
        media = tuple(dict.fromkeys(m.interior for m in materials if m.interior is not None))
        return Scene(media=media, name=self.path.stem, camera=camera, materials=materials, objects=tuple(self.objects),
                     lights=tuple(self.lights), ambient=self.ambient_light(), render=render, reference=reference,
                     effects=effects, description=f"Mitsuba 3 scene {self.path.name}", path=self.path,
                     source=Source(FORMAT, self.path, tuple(sorted((str(k), str(v)) for k, v in defines.items()))),
                     approximations=tuple(self.approximations))

    def ambient_light(self):
        if not self.ambient:
            return None
        return Ambient(tuple(float(x) for x in np.sum(self.ambient, axis=0)))

    # ------------------------------------------------------------------ sensor
    def sensor(self, index: int):
        plugin = self.plugin(index)
        if plugin not in ("perspective", "thinlens", "orthographic"):
            raise SceneError(self.path, self.name(index), f"plugin {plugin!r}: the native camera is a pinhole or "
                                                          f"orthographic (perspective, thinlens or orthographic)")
        if plugin == "thinlens":
            self.note(index, "a pinhole camera", "no depth of field natively")
        film = next((c for c in self.children(index) if self.plugin(c) in ("hdrfilm", "specfilm")), None)
        width = int(self.number(film, "width", 768)) if film is not None else 768
        height = int(self.number(film, "height", 576)) if film is not None else 576
        for key, v in (("width", width), ("height", height)):
            if not 1 <= v <= MAX_IMAGE_SIZE:
                self.error(film, key, f"expected 1 to {MAX_IMAGE_SIZE} pixels, got {v}")
        supersample = 1
        pixel_filter = self.film(film) if film is not None else PixelFilter("gaussian")    # hdrfilm's default
        p = self.props(index)
        m = self.matrix(index)
        fov_y, half_height = (40.0, self.half_height(index, m, width / height)) if plugin == "orthographic" \
            else (self.fov(index, p, width, height), 1.0)
        eye, forward, up = m[:3, 3], m[:3, 2], m[:3, 1]
        if not (np.linalg.norm(forward) > 0 and np.linalg.norm(up) > 0):
            self.error(index, "to_world", "a degenerate camera frame")
        left = np.cross(up, forward)
        if np.dot(left, m[:3, 0]) < 0:
            self.note(index, "the mirror image", "a to_world that flips the image has no native counterpart")
        self.clip_planes(index, eye, forward / np.linalg.norm(forward))
        shift = (0.0, 0.0)
        if plugin == "perspective":
            shift = tuple(self.number(index, f"principal_point_offset_{a}", 0.0) for a in "xy")
            for a, v in zip("xy", shift, strict=True):
                if abs(v) > 1e3:
                    self.error(index, f"principal_point_offset_{a}", f"expected at most 1000 image sizes, got {v:g}")
        sampler = next((c for c in self.children(index) if str(self.state.nodes[c].type).endswith("Sampler")), None)
        spp = int(self.number(sampler, "sample_count", 4)) if sampler is not None else 4
        if not 1 <= spp <= MAX_SPP:
            self.error(sampler, "sample_count", f"expected 1 to {MAX_SPP}, got {spp}")
        camera = Camera(eye=_vec(eye), target=_vec(eye + forward / np.linalg.norm(forward)), up=_vec(up),
                        fov=fov_y, width=width, height=height, projection=plugin if plugin == "orthographic"
                        else "perspective", half_height=half_height, shift=shift, filter=pixel_filter)
        return camera, RenderSettings(supersample=supersample), spp

    def clip_planes(self, index: int, eye: np.ndarray, forward: np.ndarray):
        """The sensor's near_clip and far_clip, named where they cut the scene: where a vertex in front
        of the camera lies nearer than the file's near plane or the native one (NEAR_FRACTION of the
        translation's unit eye-target distance, phong.camera.near_clip), or beyond the far plane (the
        native camera has none)."""
        p = self.props(index)
        z = np.concatenate([(o.arrays.positions - eye) @ forward for o in self.objects]) if self.objects \
            else np.zeros(0)
        z = z[z > 0]
        for key in ("near_clip", "far_clip"):
            if key not in p:
                continue
            v = self.number(index, key)
            near = key == "near_clip"
            if z.size and (z.min() < max(v, NEAR_FRACTION) if near else z.max() > v):
                self.note(index, f"{key} ignored", "the native camera has its own clipping planes, and some of the "
                                                   f"scene lies {'nearer' if near else 'beyond'} ({key} {v:g})")

    def fov(self, index: int, p, width: int, height: int) -> float:
        """A perspective sensor's vertical field of view in degrees, through Mitsuba's ``parse_fov``."""
        try:
            fov_x = float(mi.parse_fov(p, width / height))
        except Exception as e:  # noqa: BLE001 - Mitsuba's check of fov / fov_axis / focal_length
            raise SceneError(self.path, f"{self.name(index)}.fov", _first_line(e)) from None
        fov_y = math.degrees(2 * math.atan(math.tan(math.radians(fov_x) / 2) * height / width))
        if not (0 < fov_y < 179):
            self.error(index, "fov", f"expected a vertical field of view in (0, 179) degrees, got {fov_y:g}")
        return fov_y

    def half_height(self, index: int, m: np.ndarray, aspect: float) -> float:
        """An orthographic sensor's half extent of the image's height (metres): Mitsuba's sensor sees
        [-1, 1] x [-1/aspect, 1/aspect] of its camera space, scaled by to_world, so h_y = |y axis| / aspect
        (and h_x = |x axis|); unequal scales of x and y would stretch the image: named."""
        sx, sy = float(np.linalg.norm(m[:3, 0])), float(np.linalg.norm(m[:3, 1]))
        h = sy / aspect
        if not (math.isfinite(h) and h > 1e-6):
            self.error(index, "to_world", f"expected a positive orthographic extent, got a y scale of {sy:g}")
        if abs(sx - sy) > 1e-6 * max(sx, sy):
            self.note(index, f"the y scale {sy:g} for x too", "the native orthographic view keeps square pixels")
        return h

    def film(self, index: int):
        p = self.props(index)
        crop = [k for k in ("crop_width", "crop_height", "crop_offset_x", "crop_offset_y") if k in p]
        if crop:        # the truth would be the crop, the native image the whole film: no pixel would match
            self.error(index, crop[0], "a crop window is not supported (the native renderer draws the whole film)")
        rf = next((c for c in self.children(index)), None)
        if rf is None:
            return PixelFilter("gaussian")              # the film's default: stddev 0.5
        plugin = self.plugin(rf)
        if plugin == "tent":
            r = self.number(rf, "radius", 1.0)
            if not 0 < r <= 16:
                self.error(rf, "radius", f"expected (0, 16] pixels, got {r:g}")
            return PixelFilter("tent", radius=r)
        if plugin == "gaussian":
            sd = self.number(rf, "stddev", 0.5)
            if not 0 < sd <= 4:
                self.error(rf, "stddev", f"expected (0, 4] pixels, got {sd:g}")
            return PixelFilter("gaussian", stddev=sd)
        if plugin != "box":
            self.note(rf, "a box filter (k x k supersampling)", "the native film reconstructs with a box, tent or "
                                                                "gaussian filter")
        return PixelFilter("box")

    # ------------------------------------------------------------------ integrator
    def integrator(self, index: int | None, spp: int):
        if index is None:
            return ReferenceSettings(spp=max(2, spp), integrator="direct"), EffectOverrides()
        while self.plugin(index) in INTEGRATOR_WRAPPERS:
            inner = [c for c in self.children(index) if str(self.state.nodes[c].type).endswith("Integrator")]
            if not inner:
                self.error(index, "integrator", f"a {self.plugin(index)} integrator with no integrator inside")
            index = inner[0]
        plugin = self.plugin(index)
        if plugin == "direct":
            return ReferenceSettings(spp=max(2, spp), integrator="direct"), EffectOverrides(indirect=False)
        if plugin in ("path", "volpath", "volpathmis", "prb", "prbvolpath"):
            depth = int(self.number(index, "max_depth", -1))
            indirect = depth == -1 or depth > 2
            name = "volpath" if plugin.startswith(("vol", "prbvol")) else "path"
            return (ReferenceSettings(spp=max(2, spp), integrator=name, max_depth=depth if depth != 0 else 1),
                    EffectOverrides(indirect=indirect))
        self.note(index, "indirect light assumed", "an integrator the harness does not know: the rungs before step 2 "
                                                   "keep it, step 2 on render direct light")
        return ReferenceSettings(spp=max(2, spp), integrator="path"), EffectOverrides()

    # ------------------------------------------------------------------ shapes
    def shape(self, index: int, outer: np.ndarray):
        plugin = self.plugin(index)
        if plugin == "shapegroup":
            return      # drawn by its instances
        if plugin == "instance":
            group = next(iter(self.children(index)), None)
            if group is None or self.plugin(group) != "shapegroup":
                self.error(index, "shapegroup", "an instance needs a shapegroup")
            m = outer @ self.matrix(index)
            for c in self.children(group):
                self.shape(c, m)
            return
        arrays = self.mesh(index, plugin, outer)
        if arrays is None:
            return
        emitter = next((c for c in self.children(index) if str(self.state.nodes[c].type).endswith("Emitter")), None)
        if emitter is not None:
            self.area_light(emitter, index, plugin, arrays, outer)
            return          # the native side draws no emitter shapes
        bsdf = next((c for c in self.children(index) if str(self.state.nodes[c].type).endswith("BSDF")), None)
        material = self.material(bsdf) if bsdf is not None else self.default_material(index)
        if material is None:
            return
        medium = self.child(index, "interior")
        if medium is not None:
            material = self.with_interior(material, medium)
        normals = "face" if arrays.normals is None else "smooth"
        f = self.props(index)["filename"] if ("filename" in self.props(index)) else None
        file = self.resolve(index, f) if f else None
        self.objects.append(Object(shape="mesh", material=material.name, normals=normals, file=file,
                                   arrays=arrays, name=self.name(index)))

    def mesh(self, index: int, plugin: str, outer: np.ndarray) -> MeshArrays | None:
        m = outer @ self.matrix(index)
        p = self.props(index)
        flip = ("flip_normals" in p) and bool(p["flip_normals"])
        if plugin in MESH_PLUGINS:
            d = self.as_dict(index, GEOMETRY_KEYS)
            d.pop("to_world", None)
            try:
                mesh = mi.load_dict(d)
            except Exception as e:  # noqa: BLE001 - Mitsuba's mesh loaders raise RuntimeError and friends
                raise SceneError(self.path, self.name(index), f"Mitsuba cannot load the {plugin}: " + _redacted(
                    _first_line(e), plugin, d.get("filename", ""), Path(str(d.get("filename", ""))).name)) from None
            params = mi.traverse(mesh)
            pos = np.asarray(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
            faces = np.asarray(params["faces"], dtype=np.int64).reshape(-1, 3)
            nrm = np.asarray(params["vertex_normals"], dtype=np.float64).reshape(-1, 3) \
                if mesh.has_vertex_normals() else None
            if not (np.isfinite(pos).all() and len(faces) > 0):
                self.error(index, "filename", "the mesh holds no triangles or non-finite vertices")
            pos = geometry.transform_points(pos, m)
            if nrm is not None:
                nrm = geometry.transform_normals(nrm, m) * (-1.0 if flip and not d.get("flip_normals") else 1.0)
            if np.linalg.det(m[:3, :3]) < 0:
                faces = faces[:, ::-1]
            return MeshArrays(pos, faces.astype(np.int32), nrm)
        if plugin == "sphere":
            center = self.vector(index, "center", (0, 0, 0))
            r = self.number(index, "radius", 1.0)
            pos, faces, nrm = geometry.sphere(1.0, 4)
            nrm = pos.copy()
            local = np.eye(4)
            local[:3, :3] *= r
            local[:3, 3] = center
            m = m @ local
        elif plugin == "rectangle":
            pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
            faces, nrm = np.array([[0, 1, 2], [0, 2, 3]]), np.tile([0.0, 0.0, 1.0], (4, 1))
        elif plugin == "disk":
            a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
            pos = np.vstack([[0, 0, 0], np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)])
            faces = np.array([[0, 1 + i, 1 + (i + 1) % 64] for i in range(64)])
            nrm = np.tile([0.0, 0.0, 1.0], (65, 1))
        elif plugin == "cylinder":
            p0, p1 = self.vector(index, "p0", (0, 0, 0)), self.vector(index, "p1", (0, 0, 1))
            r = self.number(index, "radius", 1.0)
            pos, faces, nrm = _tube(p0, p1, r)
        else:
            self.unsupported(index, "a shape the native side cannot draw")
            return None
        if flip:
            nrm = -nrm
            faces = faces[:, ::-1]
        pos_w = geometry.transform_points(np.asarray(pos, dtype=np.float64), m)
        nrm_w = geometry.transform_normals(np.asarray(nrm, dtype=np.float64), m)
        faces = np.asarray(faces)
        if np.linalg.det(m[:3, :3]) < 0:
            faces = faces[:, ::-1]
        if plugin != "rectangle":       # a rectangle is exactly its two triangles
            self.note(index, "a triangle mesh", "the native rasterizer draws triangles; Mitsuba's shape is analytic")
        return MeshArrays(pos_w, faces.astype(np.int32), nrm_w)

    def area_light(self, emitter: int, shape: int, plugin: str, arrays: MeshArrays, outer: np.ndarray):
        L = self.color(emitter, "radiance", 1.0, "radiance")
        m = outer @ self.matrix(shape)
        if plugin in ("rectangle", "disk"):
            u, v, n = m[:3, 0], m[:3, 1], np.cross(m[:3, 0], m[:3, 1])
            center = m[:3, 3]
            if plugin == "rectangle":
                size = (2 * float(np.linalg.norm(u)), 2 * float(np.linalg.norm(v)))
                self.lights.append(AreaLight("rectangle", _vec(center), _vec(n / np.linalg.norm(n)), L, size=size))
                if abs(np.dot(u, v)) > 1e-6 * np.linalg.norm(u) * np.linalg.norm(v):
                    self.note(emitter, "a rectangle", "the emitter's shape is sheared")
            else:
                self.lights.append(AreaLight("disk", _vec(center), _vec(n / np.linalg.norm(n)), L,
                                             radius=float(np.sqrt(np.linalg.norm(u) * np.linalg.norm(v)))))
            return
        if plugin == "sphere":
            c = geometry.transform_points(self.vector(shape, "center", (0, 0, 0))[None], m)[0]
            r = self.number(shape, "radius", 1.0) * abs(np.linalg.det(m[:3, :3])) ** (1 / 3)
            self.lights.append(SphereLight(_vec(c), float(r), L))
            return
        q = arrays.positions[arrays.faces]
        cross = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
        area = float(np.linalg.norm(cross, axis=1).sum() / 2)
        centroid = (q.mean(axis=1) * np.linalg.norm(cross, axis=1)[:, None]).sum(axis=0) / max(2 * area, 1e-30)
        n = cross.sum(axis=0)
        if not (area > 0 and np.linalg.norm(n) > 0):
            self.error(shape, "emitter", "an area emitter on a shape of no area")
        side = math.sqrt(area)
        self.lights.append(AreaLight("rectangle", _vec(centroid), _vec(n / np.linalg.norm(n)), L, size=(side, side)))
        self.note(emitter, f"a {side:.3g} m square area light at its centroid facing its mean normal",
                  f"the native area lights are rectangles, disks and spheres, not {plugin} shapes")

    # ------------------------------------------------------------------ materials
    def with_interior(self, material: Material, index: int) -> Material:
        """A dielectric's ``interior`` medium: ``homogeneous`` (albedo, sigma_t, scale, an ``hg`` or
        ``isotropic`` phase) as sigma_s = albedo sigma_t scale, sigma_a = sigma_t scale - sigma_s (1/m)."""

        if self.plugin(index) != "homogeneous" or material.bsdf not in DIELECTRICS:
            self.note(index, "no medium", "the native side has a homogeneous medium inside a dielectric only")
            return material
        sigma_t = np.asarray(self.color(index, "sigma_t", 1.0, "sigma_t")) * self.number(index, "scale", 1.0)
        albedo = np.clip(np.asarray(self.color(index, "albedo", 0.75, "albedo")), 0.0, 1.0)
        phase = self.child(index, "phase")
        g = 0.0
        if phase is not None and self.plugin(phase) == "hg":
            g = self.number(phase, "g", 0.8)
        elif phase is not None and self.plugin(phase) != "isotropic":
            self.note(phase, "isotropic", "the native media have Henyey-Greenstein phase functions")
        if not (np.all(sigma_t >= 0) and abs(g) < 1):
            self.error(index, "sigma_t", "expected sigma_t >= 0 and |g| < 1")
        name = f"{material.name}+{self.props(index).id() or f'medium-{index}'}"
        medium = Medium(name, tuple(float(x) for x in sigma_t * (1 - albedo)),
                        tuple(float(x) for x in sigma_t * albedo), g=float(g))
        key = (material.name, index)
        if key not in self.materials:
            self.materials[key] = replace(material, name=name, interior=medium)
        return self.materials[key]

    def default_material(self, shape: int) -> Material:
        key = -1
        if key not in self.materials:
            self.materials[key] = Material(name="default", bsdf="diffuse", diffuse=(0.5, 0.5, 0.5))
        return self.materials[key]

    def material(self, index: int) -> Material | None:
        if index not in self.materials:
            m = self.bsdf(index)
            if m is None:
                return None
            ident = self.props(index).id() or f"bsdf[{self.position[index]}]"   # as the element is named
            self.materials[index] = replace(m, name=ident)
        return self.materials[index]

    def bsdf(self, index: int) -> Material | None:
        plugin = self.plugin(index)
        name = "?"
        if plugin in WRAPPERS:
            inner = [c for c in self.children(index) if str(self.state.nodes[c].type).endswith("BSDF")]
            if not inner:
                self.error(index, "bsdf", f"a {plugin} with no BSDF inside")
            if plugin != "twosided":
                self.note(index, "the BSDF inside", f"the native side has no {plugin}")
            return self.bsdf(inner[0])
        if plugin == "blendbsdf":
            inner = [c for c in self.children(index) if str(self.state.nodes[c].type).endswith("BSDF")]
            if len(inner) != 2:
                self.error(index, "bsdf", "a blendbsdf needs two BSDFs")
            w = self.props(index)
            weight = float(w["weight"]) if ("weight" in w) and w.type("weight") != \
                mi.Properties.Type.ResolvedReference else 0.5
            pick = inner[1] if weight >= 0.5 else inner[0]
            self.note(index, f"its heavier BSDF ({self.plugin(pick)}, weight {max(weight, 1 - weight):.3g})",
                      "a native material is one BSDF")
            return self.bsdf(pick)
        if plugin == "diffuse":
            return Material(name, "diffuse", diffuse=self.color(index, "reflectance", 0.5, "reflectance"))
        if plugin in ("phong", "blinnphong"):
            if plugin == "blinnphong":
                self.note(index, "a phong material", "the native model is chosen per render, not per material")
            return Material(name, "phong", diffuse=self.color(index, "diffuse", 0.5, "diffuse"),
                            specular=self.color(index, "specular", 0.2, "specular"),
                            exponent=self.exponent(index))
        if plugin in ("plastic", "roughplastic"):
            alpha = DELTA_ALPHA if plugin == "plastic" else self.roughness(index)
            if plugin == "plastic":
                self.note(index, f"roughplastic alpha {DELTA_ALPHA}", "a delta (smooth) lobe has no Phong exponent")
            return Material(name, "roughplastic", diffuse=self.color(index, "diffuse_reflectance", 0.5, "diffuse"),
                            alpha=alpha, distribution=self.distribution(index), ior=self.ior(index, 1.49))
        if plugin in ("conductor", "roughconductor"):
            alpha = DELTA_ALPHA if plugin == "conductor" else self.roughness(index)
            if plugin == "conductor":
                self.note(index, f"roughconductor alpha {DELTA_ALPHA}", "a delta (smooth) lobe has no Phong exponent")
            p = self.props(index)
            if ("material" in p) and p.type("material") == mi.Properties.Type.String \
                    and "eta" not in p:
                return self.named_conductor(index, name, str(p["material"]), alpha)
            if "eta" not in p and "k" not in p:
                return self.named_conductor(index, name, "none", alpha)
            return Material(name, "roughconductor", alpha=alpha, distribution=self.distribution(index),
                            eta=self.color(index, "eta", 0.0, "eta"), k=self.color(index, "k", 1.0, "k"))
        if plugin in ("dielectric", "thindielectric", "roughdielectric"):
            m = Material(name, plugin, diffuse=(0.0, 0.0, 0.0), ior=max(1.0 + 1e-6, self.ior(index, 1.5046)))
            if plugin == "roughdielectric":
                m = replace(m, alpha=self.roughness(index), distribution=self.distribution(index))
            return m
        if plugin == "principled":
            base = self.color(index, "base_color", 0.5, "base_color")
            rough = self.number(index, "roughness", 0.5) if self.child(index, "roughness") is None else 0.5
            metallic = self.number(index, "metallic", 0.0) if self.child(index, "metallic") is None else 0.0
            alpha = min(1.0, max(1e-3, rough * rough))
            self.note(index, "roughconductor" if metallic >= 0.5 else "roughplastic",
                      f"principled (metallic {metallic:g}, roughness {rough:g}) as its nearest native BSDF, "
                      f"alpha = roughness^2 = {alpha:.3g}")
            if metallic >= 0.5:
                return Material(name, "roughconductor", alpha=alpha, distribution="ggx",
                                eta=(1.0, 1.0, 1.0), k=tuple(2 * math.sqrt(c) / math.sqrt(max(1e-6, 1 - c))
                                                             for c in np.clip(base, 0, 0.999)))
            return Material(name, "roughplastic", diffuse=base, alpha=alpha, distribution="ggx", ior=1.5)
        self.unsupported(index, "a BSDF the native side cannot approximate")
        return None

    def named_conductor(self, index: int, name: str, material: str, alpha: float) -> Material:
        if material == "none":
            self.note(index, "a perfect mirror as ks = 1", "Mitsuba's material none: eta 0, k 1")
            return Material(name, "roughconductor", alpha=alpha, distribution=self.distribution(index),
                            eta=(0.0, 0.0, 0.0), k=(1.0, 1.0, 1.0))
        if material not in CONDUCTORS:
            self.error(index, "material", f"conductor {material!r} is not in the native table "
                                          f"({', '.join(sorted(CONDUCTORS))})")
        return Material(name, "roughconductor", alpha=alpha, distribution=self.distribution(index),
                        conductor=material)

    def roughness(self, index: int) -> float:
        p = self.props(index)
        if ("alpha_u" in p) or ("alpha_v" in p):
            a = math.sqrt(self.number(index, "alpha_u", 0.1) * self.number(index, "alpha_v", 0.1))
            self.note(index, f"isotropic alpha {a:.3g}", "the native lobe is isotropic (the geometric mean)")
            return max(1e-4, a)
        if self.child(index, "alpha") is not None:
            self.note(index, "alpha 0.1", "a roughness texture has no native counterpart")
            return 0.1
        a = self.number(index, "alpha", 0.1)
        if not 0 < a <= 1:
            self.error(index, "alpha", f"expected a roughness in (0, 1], got {a:g}")
        return a

    def distribution(self, index: int) -> str:
        p = self.props(index)
        d = str(p["distribution"]) if ("distribution" in p) else "beckmann"
        if d not in ("beckmann", "ggx"):
            self.error(index, "distribution", f"expected beckmann or ggx, got {d!r}")
        return d

    def ior(self, index: int, default: float) -> float:
        """int_ior / ext_ior, each a number or a name of Mitsuba's IOR table."""
        p = self.props(index)
        values = []
        for key, d in (("int_ior", default), ("ext_ior", 1.000277)):
            if key not in p:
                values.append(d)
            elif p.type(key) == mi.Properties.Type.String:
                try:
                    values.append(float(mi.lookup_ior(p, key, d)))
                except Exception as e:  # noqa: BLE001 - Mitsuba's IOR table lookup
                    raise SceneError(self.path, f"{self.name(index)}.{key}", _first_line(e)) from None
            else:
                values.append(self.number(index, key))
        eta = values[0] / values[1] if values[1] > 0 else values[0]
        if not (1.0 < eta <= 10.0):
            self.error(index, "int_ior", f"expected a relative index of refraction in (1, 10], got {eta:g}")
        return float(eta)

    # ------------------------------------------------------------------ emitters
    def emitter(self, index: int):
        plugin = self.plugin(index)
        m = self.matrix(index)
        if plugin == "point":
            pos = self.vector(index, "position", m[:3, 3]) if ("position" in self.props(index)) else m[:3, 3]
            self.lights.append(PointLight(_vec(pos), self.color(index, "intensity", 1.0, "intensity")))
        elif plugin in ("spot", "projector"):
            cutoff = self.number(index, "cutoff_angle", 20.0)
            beam = self.number(index, "beam_width", cutoff * 3 / 4)
            if not 0 < cutoff <= 90:
                self.error(index, "cutoff_angle", f"expected (0, 90] degrees, got {cutoff:g}")
            if plugin == "projector" or self.child(index, "texture") is not None:
                self.note(index, "an untextured spot", "the native spot light has no texture")
            if plugin == "projector":
                cutoff = beam = self.number(index, "fov", 45.0) / 2
            intensity = self.color(index, "intensity", 1.0, "intensity") if plugin == "spot" else \
                self.color(index, "irradiance", 1.0, "irradiance")
            pos, axis = m[:3, 3], m[:3, 2]
            self.lights.append(SpotLight(_vec(pos), _vec(pos + axis / np.linalg.norm(axis)), intensity,
                                         cutoff, min(beam, cutoff)))
        elif plugin == "directional":
            d = self.vector(index, "direction") if ("direction" in self.props(index)) else m[:3, 2]
            if not np.linalg.norm(d) > 0:
                self.error(index, "direction", "a zero direction")
            self.lights.append(DirectionalLight(_vec(d / np.linalg.norm(d)),
                                                self.color(index, "irradiance", 1.0, "irradiance")))
        elif plugin == "constant":
            self.ambient.append(self.color(index, "radiance", 1.0, "radiance"))
        elif plugin == "envmap":
            self.ambient.append(self.envmap_mean(index))
        else:
            self.unsupported(index, "an emitter the native side cannot approximate")

    def envmap_mean(self, index: int) -> tuple[float, float, float]:
        try:
            e = mi.load_dict(self.as_dict(index, ("filename", "scale")))
            data = np.asarray(mi.traverse(e)["data"], dtype=np.float64)[..., :3]
        except SceneError:
            raise
        except Exception as ex:  # noqa: BLE001 - Mitsuba's envmap loader
            raise SceneError(self.path, self.name(index),
                             f"cannot load the envmap: {_redacted(_first_line(ex), 'envmap')}") from None
        h = data.shape[0]
        weight = np.sin((np.arange(h) + 0.5) / h * np.pi)[:, None, None]     # latitude-longitude: solid angle
        mean = (data * weight).sum(axis=(0, 1)) / max(float(weight.sum()) * data.shape[1], 1e-30)
        mean = mean * self.number(index, "scale", 1.0)
        self.note(index, f"ambient radiance {_fmt(mean)} (its mean)", "the Phong ambient term is uniform")
        return tuple(float(x) for x in mean)


def _tag(node) -> str:
    return str(node.type).rsplit(".", 1)[-1].lower()


def _tube(p0, p1, r, n: int = 64):
    axis = p1 - p0
    h = float(np.linalg.norm(axis))
    t, b, w = geometry.frame(axis / h) if h > 0 else geometry.frame([0, 0, 1])
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.cos(a)[:, None] * t + np.sin(a)[:, None] * b
    pos = np.vstack([p0 + r * ring, p1 + r * ring])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.vstack([np.stack([i, j, n + j], axis=1), np.stack([i, n + j, n + i], axis=1)])
    return pos, faces, np.vstack([ring, ring])


def _vec(v) -> tuple[float, float, float]:
    return tuple(float(x) for x in np.asarray(v, dtype=np.float64).reshape(3))


def _fmt(c) -> str:
    return "(" + ", ".join(f"{float(x):.3g}" for x in np.asarray(c).ravel()[:3]) + ")"


def _first_line(e: Exception) -> str:
    """Mitsuba's message on one line, without its source locations (``[parser.cpp:451]``), at most 400
    characters (an include loop repeats itself)."""
    text = re.sub(r"\[[\w.]+:\d+\]\s*", "", str(e)).strip() or type(e).__name__
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    out = " ".join(lines[:3])
    return out if len(out) <= 400 else out[:397] + "..."


def _redacted(text: str, *keep: str) -> str:
    """``text`` with every quoted string but the ``keep`` ones as "...": a loader's message may quote
    the bytes of the file it could not read, and a scene may name any file (a key, a password)."""
    allowed = {str(k) for k in keep} | {"root"}

    def sub(m):
        return m.group(0) if m.group(2) in allowed else f"{m.group(1)}...{m.group(1)}"
    return re.sub(r"([\"'])(.*?)\1", sub, text)


def _line(f: Path, offset: int) -> int:
    try:
        return f.read_bytes()[:max(0, int(offset))].count(b"\n") + 1
    except OSError:
        return 0


def namer(path, state):
    """The name of each node of a parse of ``path``, as the translation names its elements
    (``shape[id=teapot] (simple.xml:23)``): a function of the node's index."""
    return _Reader(Path(path), state, True).name


def config(strict: bool = True):
    """Mitsuba's parser configuration for the current variant; ``strict``: a define the file does not
    use is an error (as ``mitsuba -D``), else ignored (one ``-D`` for several files)."""
    if mi.variant() is None:
        mitsuba_variant.use_variant(None)
    c = mi.parser.ParserConfig(mi.variant())
    if not strict:
        c.unused_parameters = mi.LogLevel.Debug
    return c


def parse(path, defines: dict | None = None, strict: bool = True):
    """Mitsuba's parse of the file (upgraded, references resolved) and the file resolver it built;
    SceneError (the file, Mitsuba's message) when Mitsuba refuses it. The thread's resolver is left
    as it was."""
    path = Path(path)
    config_ = config(strict)
    thread = mi.Thread.thread()
    saved = mi.FileResolver(mi.file_resolver())
    try:
        scoped = mi.FileResolver(saved)
        scoped.prepend(str(path.absolute().parent))       # as mi.load_file: names relative to the file first
        thread.set_file_resolver(scoped)
        state = mi.parser.parse_file(config_, str(path), **{str(k): str(v) for k, v in (defines or {}).items()})
        for f, v in zip(state.files, state.versions, strict=False):
            if v.major_version not in (2, 3):
                raise SceneError(Path(str(f)), "version", f"expected a Mitsuba 2.x or 3.x scene, got version {v}")
        mi.parser.transform_upgrade(config_, state)
        mi.parser.transform_resolve(config_, state)
        resolver = mi.FileResolver(mi.file_resolver())
    except SceneError:
        raise
    except Exception as e:  # noqa: BLE001 - Mitsuba's parser raises RuntimeError / ValueError with its message
        raise SceneError(path, "", f"Mitsuba cannot parse it: {_first_line(e)}") from None
    finally:
        thread.set_file_resolver(saved)
    return state, resolver


def load_xml(path, defines: dict | None = None, skip_unsupported: bool = False, strict: bool = True) -> Scene:
    """The native translation of a Mitsuba 3 XML scene (module docstring); SceneError names the file,
    the element and the key. ``strict``: see :func:`config`."""
    path = Path(path)
    state, resolver = parse(path, defines, strict)
    reader = _Reader(path, state, skip_unsupported)
    reader.resolver = resolver
    try:
        return reader.read(defines or {})
    except SceneError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, RuntimeError) as e:
        raise SceneError(path, "", f"cannot translate it: {_first_line(e)}") from None
