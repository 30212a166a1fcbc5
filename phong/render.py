"""The native renderer: a scene, a shading and a model in; linear radiance out.

``Renderer(scene)`` uploads the scene once (eye-relative positions, normals, per-object Phong
coefficients, lights) and renders frames: vertex pass, clipping and setup, fragments and depth
test (raster.py), one deferred shading pass (shading.py), then the box filter over the k x k
samples of a pixel, or the camera's tent or gaussian filter over the samples around it (film.py).
``phong.render`` is the one-call form.

Shadow maps depend on the lights, the geometry and the shadow settings, not on the image size,
the supersampling, the shading or the model: a Renderer builds them in its first frame that
needs them and keeps them; they are built again only when ``shadow_settings`` changes (lights
and geometry are fixed at upload) or after :meth:`Renderer.drop_shadow_maps`. A frame's
``timings["shadows"]`` is present only when it built them; ``stats["shadow_maps"]`` says
"built", "kept" or "none". The same holds for the per-vertex (Gouraud) and per-triangle (flat)
shading passes, which see the lights, the geometry, the model's materials and the shadow maps
only: a Renderer keeps each (shading, model)'s pass and computes it again only with new shadow
maps; ``stats["pre_pass"]`` says "computed", "kept" or "none" (Phong shading has none).

Where no triangle is wide, a frame first walks its spans storing 4-byte triangle ids (raster's
``ids_first``): if no sample was covered twice, that is the visibility, at half the bytes of
8-byte keys; otherwise it walks again with keys, and the Renderer remembers that this frame size
overlaps and walks keys directly next time. ``stats["depth_test"]`` says which; frames that ask
for ``buffers`` (the depth buffer among them) always walk keys. ``stats["wide"]`` counts the wide
triangles (wide.py) the frame tested per sample instead of walking them.
"""
from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field

import drjit as dr
import numpy as np

from . import backend, camera, effects, film, frozen, geometry, lights, raster, shading, shadows, textures, wide
from .materials import FittedTable, material_params
from .scene import MODEL_LOBE, PHONG_PARAMETERS, AreaLight, Scene, SphereLight, SpotLight

FLOAT32_MAX = 3.4028234e38
FREEZE = os.environ.get("PHONG_FREEZE", "1") != "0"   # Renderer's default: frozen pixel passes (phong.frozen)


class Timer:
    """Per-pass wall time; each pass ends with the device idle (dr.sync_thread)."""

    def __init__(self):
        self.times: dict[str, float] = {}

    def __call__(self, name):
        self._name = name
        return self

    def __enter__(self):
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        dr.sync_thread()
        self.times[self._name] = self.times.get(self._name, 0.0) + time.perf_counter() - self._t0
        return False


@dataclass
class DeviceLight:
    host: object
    x: tuple | None = None       # eye-relative position
    axis: tuple | None = None    # spot axis
    q: object = None             # area samples, Array3f, eye-relative
    q_host: object = None        # the same, numpy float64 (the shadow maps' origins)
    nq: object = None            # sphere light: the samples' outward normals, Array3f
    n: int = 0
    shadow: object = None        # shadows.ShadowMap, when the scene calls for shadows


@dataclass
class DeviceScene:
    positions: object
    normals: object
    faces: list
    face_object: object
    vertex_object: object
    ka: object
    kd: object
    ks: object
    alpha: object
    lights: list
    ambient: tuple
    effects: effects.Effects
    cull: object
    uniform: object = None       # the one PhongParams every object shares, or None
    alpha_shared: float | None = None   # the one exponent of every object with ks > 0, or None
    bounds: tuple = ()           # (lo, hi): the eye-relative bounding box, numpy (shadow maps)
    planes: shading.Planes | None = None   # per triangle: what a sample's barycentrics and normal need
    uv: object = None            # Float, shading.UV_RECORD per triangle: its corners' uv, when a material is textured
    textures: tuple = ()         # Dr.Jit Texture2f of each distinct texture (phong.textures.device_texture)
    texture_index: dict | None = None   # slot (diffuse, specular, ambient, exponent) -> UInt32 per object
    #                                     (~0: none); the slots some object textures only
    vertex_uv: object = None     # Array2f per vertex, where an exponent map is looked up per vertex or centroid
    exponent_lo: object = None   # Float per object: an exponent map's range, lo and hi - lo (phong.textures)
    exponent_span: object = None
    exponent_maps: bool = False  # whether any object's exponent is a map


@dataclass
class Frame:
    """A rendered image and what the harness may want beside it."""
    image: np.ndarray                       # (H, W, 3) float32 linear radiance
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    buffers: dict = field(default_factory=dict)


def _a3(jit, x):
    x = np.ascontiguousarray(x, dtype=np.float32)
    return jit.Array3f(jit.Float(x[:, 0]), jit.Float(x[:, 1]), jit.Float(x[:, 2]))


def _material_arrays(jit, scene: Scene, by_name: dict) -> dict:
    """The DeviceScene fields of the objects' coefficients (``by_name``: material name -> PhongParams);
    a textured coefficient is divided by its texture's mean, so that the texel multiplies it back
    (phong.textures.per_texel)."""
    params = [textures.per_texel(by_name[o.material], scene.material(o.material)) for o in scene.objects]
    return dict(ka=_a3(jit, [p.ka for p in params]), kd=_a3(jit, [p.kd for p in params]),
                ks=_a3(jit, [p.ks for p in params]),
                alpha=jit.Float(np.array([p.alpha for p in params], dtype=np.float32)),
                uniform=params[0] if all(p == params[0] for p in params) else None,
                alpha_shared=_shared_exponent(params))


def _shared_exponent(params) -> float | None:
    """The one exponent of every object with ks > 0 (a number), or None."""
    glossy = {float(p.alpha) for p in params if max(p.ks) > 0}
    return glossy.pop() if len(glossy) == 1 else None


def _texture_arrays(jit, scene: Scene, geo: geometry.SceneGeometry) -> dict:
    """The DeviceScene fields of the textures: each triangle's corner uv (one packet a triangle,
    shading.UV_RECORD floats), each distinct texture on the device, and each object's texture per
    slot, for the slots some object textures (a slot no object textures multiplies by 1: left out)."""
    if geo.uv is None:
        return {}
    maps, index = [], {slot: [] for slot in (*textures.SLOTS, "exponent")}
    for o in scene.objects:
        m = scene.material(o.material)
        for slot, t in {**textures.slots(m), "exponent": m.exponent_map}.items():
            if t is not None and t not in maps:
                maps.append(t)
            index[slot].append(maps.index(t) if t is not None else 0xFFFF_FFFF)
    corners = np.asarray(geo.uv, dtype=np.float32)[geo.faces].reshape(-1, 6)
    record = np.zeros((corners.shape[0], shading.UV_RECORD), dtype=np.float32)
    record[:, :6] = corners
    ranges = np.array([scene.material(o.material).exponent_range or (0.0, 0.0) for o in scene.objects])
    exponent_maps = any(i != 0xFFFF_FFFF for i in index["exponent"])
    uv = np.ascontiguousarray(geo.uv, dtype=np.float32)
    return dict(uv=jit.Float(record.ravel()),
                vertex_uv=jit.Array2f(jit.Float(uv[:, 0]), jit.Float(uv[:, 1])) if exponent_maps else None,
                textures=tuple(textures.device_texture(jit, t) for t in maps),
                texture_index={slot: jit.UInt32(np.array(i, dtype=np.uint32)) for slot, i in index.items()
                               if any(x != 0xFFFF_FFFF for x in i)},
                exponent_lo=jit.Float(ranges[:, 0].astype(np.float32)),
                exponent_span=jit.Float((ranges[:, 1] - ranges[:, 0]).astype(np.float32)),
                exponent_maps=exponent_maps)


def _upload(jit, scene: Scene, geo: geometry.SceneGeometry, enabled: effects.Effects, params: dict,
            area_samples=None) -> DeviceScene:
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    rel = geo.positions - eye  # float64 on the host, float32 only once small

    def a3(x):
        return _a3(jit, x)

    counts = [m.positions.shape[0] for m in geo.meshes]
    device_lights = []
    for h in scene.lights:
        if isinstance(h, AreaLight):
            q = lights.area_samples(h, eye, area_samples)
            device_lights.append(DeviceLight(h, q=a3(q), q_host=q, n=q.shape[0]))
        elif isinstance(h, SphereLight):
            q, normals = lights.sphere_samples(h, eye, area_samples)
            device_lights.append(DeviceLight(h, q=a3(q), q_host=q, n=q.shape[0], nq=a3(normals)))
        elif isinstance(h, SpotLight):
            axis = np.subtract(h.target, h.position)
            device_lights.append(DeviceLight(h, x=tuple(np.subtract(h.position, eye)),
                                             axis=tuple(axis / np.linalg.norm(axis))))
        elif hasattr(h, "position"):
            device_lights.append(DeviceLight(h, x=tuple(np.subtract(h.position, eye))))
        else:
            device_lights.append(DeviceLight(h))
    closed = np.array([m.closed for m in geo.meshes])
    positions, normals = a3(rel), a3(geo.normals)
    faces = [jit.UInt32(np.ascontiguousarray(geo.faces[:, c], dtype=np.uint32)) for c in range(3)]
    return DeviceScene(
        positions=positions, normals=normals, faces=faces,
        planes=shading.triangle_planes(jit, positions, faces, normals),
        face_object=jit.UInt32(geo.face_object.astype(np.uint32)),
        vertex_object=jit.UInt32(np.repeat(np.arange(len(counts), dtype=np.uint32), counts)),
        **_material_arrays(jit, scene, params), **_texture_arrays(jit, scene, geo),
        lights=device_lights, ambient=tuple(scene.ambient.radiance) if scene.ambient else (0.0, 0.0, 0.0),
        effects=enabled, cull=jit.Bool(closed[geo.face_object]) if closed.any() else None,
        bounds=(rel.min(0), rel.max(0)),
    )


class Renderer:
    """A scene uploaded to a Dr.Jit backend, ready to render frames.

    ``phong_parameters`` ("mapped" | "fitted", default the scene's ``[render] phong_parameters``)
    chooses the materials' coefficients (phong.materials); fitted ones come from ``fitted`` (a
    phong.materials.FittedTable) or, by default, the fitted-parameters table on disk, one set per
    lobe: a model of another lobe uploads its own coefficients on first use."""

    def __init__(self, scene: Scene, backend_name: str = "llvm", area_samples: int | None = None,
                 shadow_settings=None, phong_parameters: str | None = None, fitted: FittedTable | None = None,
                 freeze: bool | None = None):
        self.scene = scene
        self.shadow_settings = shadow_settings or scene.shadows
        self.phong_parameters = phong_parameters or scene.render.phong_parameters
        if self.phong_parameters not in PHONG_PARAMETERS:
            raise ValueError(f"phong_parameters: expected one of {', '.join(PHONG_PARAMETERS)}, "
                             f"got {self.phong_parameters!r}")
        self.fitted = fitted
        if self.phong_parameters == "fitted" and fitted is None:
            self.fitted = FittedTable.read()
        self.jit = backend.types_for(backend_name)
        self.geometry = geometry.scene_geometry(scene)
        self.effects = effects.infer(scene)
        lobe = self._lobe(scene.render.model)
        self.dev = _upload(self.jit, scene, self.geometry, self.effects, self._params(scene.render.model),
                           area_samples)
        self._devices = {lobe: self.dev}
        self._cull_cache = {}
        self._views = {}
        self._overlapped = {}        # (k, width, height) -> whether its last ids-first walk found overlaps
        self.ids_first = True          # walk with 4-byte triangle ids first (raster.rasterize; False: keys)
        self._shadow_maps = None     # (shadow settings they were built with, [ShadowMap per light])
        self.max_wide = wide.MAX_WIDE  # wide triangles a frame tests per sample (0: all walked as spans)
        self._kept = {}              # (shading, model) -> the Gouraud / flat pre-pass (render._pre_pass)
        self.freeze = freeze if freeze is not None else FREEZE   # replay the pixel pass's kernels (phong.frozen)
        self._passes = {}            # (shading, model, k, width, height, walked, form, freeze) -> frozen.FrozenPass
        self._maps_built = 0         # shadow maps built so far; a pass made or refreshed after the n-th has n

    def _pixel_pass(self, method: str, model: str, k: int, width, height, walked: bool,
                    form: str, box: bool = True) -> frozen.FrozenPass:
        """The frame's pixel pass (shading, box filter, r, g, b triples; ``box`` False: every
        sample's, for phong.film) for these settings, frozen when ``self.freeze`` (phong.frozen);
        made once, given the arrays of new shadow maps, made again only where those maps' settings changed."""
        key = (method, model, k, width, height, walked, form, self.freeze, box)
        found = self._passes.get(key)
        if found is not None and found.maps != self._maps_built:
            found = found if found.refresh(self._device(model)) else None
        if found is None:
            fn = pixel_pass(self.jit, self._view(k, width, height), k if box else 1, method, model, walked, form,
                            samples=k)
            found = self._passes[key] = frozen.FrozenPass(fn, self._device(model), self.freeze)
        found.maps = self._maps_built
        return found

    def drop_shadow_maps(self):
        """Forget the kept shadow maps: the next frame builds them again (to time a first frame)."""
        self._shadow_maps = None
        self._kept.clear()
        for light in self.dev.lights:
            light.shadow = None

    def _shadows(self, timer) -> str:
        """Attach each light's shadow map, built now ("built") or kept from an earlier frame
        ("kept"); "none" when the scene calls for no shadows."""
        dev = self.dev
        if not (self.effects.shadows and dev.lights):
            return "none"
        state = "kept"
        if self._shadow_maps is None or self._shadow_maps[0] != self.shadow_settings:
            with timer("shadows"):
                self._shadow_maps = (self.shadow_settings, shadows.build_all(self.jit, dev, self.shadow_settings))
            state = "built"
            self._kept.clear()     # the pre-passes saw the old maps
            self._maps_built += 1  # and the pixel passes hold them: refreshed on their next frame
        for light, sm in zip(dev.lights, self._shadow_maps[1], strict=True):
            light.shadow = sm
        return state

    def _lobe(self, model: str) -> str:
        """Which coefficient set a model uses: mapped ones are the same for every lobe."""
        return MODEL_LOBE[model] if self.phong_parameters == "fitted" else "phong"

    def _params(self, model: str) -> dict:
        return material_params(self.scene, self.phong_parameters, model, self.fitted)

    def _device(self, model: str) -> DeviceScene:
        """The uploaded scene with the coefficients of ``model``'s lobe."""
        lobe = self._lobe(model)
        if lobe not in self._devices:
            self._devices[lobe] = dataclasses.replace(self.dev, **_material_arrays(self.jit, self.scene,
                                                                                    self._params(model)))
        return self._devices[lobe]

    def _view(self, k: int, width: int | None, height: int | None):
        """The camera's View at this size, made once per size (the camera is fixed at upload)."""
        key = (k, width, height)
        if key not in self._views:
            self._views[key] = camera.view(self.scene.camera, k, width, height)
        return self._views[key]

    def _cull_mask(self, view):
        """Back faces of a closed mesh can only be seen from inside it or through a near-plane
        cut: cull only the objects the camera is outside of and the near plane does not touch."""
        if self.dev.cull is None:
            return None
        key = (tuple(view.forward), view.near)
        if key not in self._cull_cache:
            self._cull_cache = {key: self._compute_cull(view)}
        return self._cull_cache[key]

    def _compute_cull(self, view):
        ok = []
        for m in self.geometry.meshes:
            z = (m.positions - view.eye) @ view.forward
            ok.append(m.closed and z.min() > view.near)
        ok = np.array(ok)
        if not ok.any():
            return None
        return self.jit.Bool(ok[self.geometry.face_object])

    def render(self, shading: str | None = None, model: str | None = None, supersample: int | None = None,
               width: int | None = None, height: int | None = None, buffers: bool = False) -> Frame:
        s = self.scene
        shading = shading or s.render.shading
        model = model or s.render.model
        k = supersample or s.render.supersample
        jit, dev = self.jit, self._device(model)
        view = self._view(k, width, height)
        W, H = view.width // k, view.height // k
        box = film.is_box(s.camera.filter)
        timer = Timer()
        t_start = time.perf_counter()
        maps = self._shadows(timer)
        # ids first, unless the buffers want depth or this view's last frame had overlaps
        overlap_key = (k, width, height)
        ids_first = self.ids_first and not buffers and not self._overlapped.get(overlap_key, False)
        vis = raster.rasterize(jit, view, k, dev.positions, dev.faces, self._cull_mask(view), timer,
                               max_wide=self.max_wide, ids_first=ids_first, merge_wide=buffers)
        if ids_first or vis.overlapped:
            self._overlapped[overlap_key] = vis.overlapped
        with timer("shade"):
            pre_pass = "none" if shading == "phong" else "kept" if (shading, model) in self._kept else "computed"
            if buffers:
                surf, terms, color = _shade(jit, dev, view, vis, k, shading, model, self._kept)
                color = _box(jit, color, k) if box else color
                dr.eval(color, terms, surf.obj, surf.tri, surf.n, surf.valid)
                rgb = dr.ravel(color)
                dr.eval(rgb)
            else:
                pre = _pre_pass_of(jit, dev, shading, model, self._kept, view)
                form, source = _visibility_source(vis)
                rgb = self._pixel_pass(shading, model, k, width, height, vis.walked, form, box)((source, vis.wide, pre))
                dr.eval(rgb)
        with timer("resolve"):
            image = np.asarray(rgb).reshape(H, W, 3) if box else \
                film.reconstruct(np.asarray(rgb), W, H, k, s.camera.filter)
        total = time.perf_counter() - t_start
        frame = Frame(image, dict(timer.times, total=total),
                      dict(triangles=self.geometry.triangle_count, screen_triangles=vis.triangles,
                           fragments=vis.fragments, clipped=vis.clipped, samples=vis.samples,
                           shading=shading, model=model, supersample=k, width=W, height=H,
                           phong_parameters=self.phong_parameters,
                           backend=jit.name, effects=self.effects.as_dict(), shadow_maps=maps, pre_pass=pre_pass,
                           depth_test=_depth_test(vis), wide=len(vis.wide)))
        if buffers:
            frame.buffers = _buffers(jit, terms, surf, vis, H, W, k)
        return frame


def _box(jit, color, k: int):
    """The box filter: the mean of each pixel's k x k samples (contiguous in the buffer)."""
    if k == 1:
        return color
    inv = 1.0 / (k * k)
    return jit.Array3f(*(dr.block_sum(c, k * k) * inv for c in (color.x, color.y, color.z)))


def _pre_pass_of(jit, dev, method: str, model: str, kept: dict, view=None):
    """The Gouraud (per-vertex) or flat (per-triangle) pre-pass of ``method``, (terms, radiance
    record; a textured scene's: the terms' record, shading.terms_record), computed or kept
    (:func:`_pre_pass`); None for Phong shading (it has none). ``view``: the camera's, whose
    forward is b in an orthographic view."""
    if method not in ("flat", "gouraud", "phong"):
        raise ValueError(f"unknown shading {method!r}; expected flat, gouraud or phong")
    if method == "gouraud":
        record = (lambda terms: shading.terms_record(jit, dev, terms, method)) if dev.textures else (
            lambda terms: shading.gouraud_record(jit, dev, _radiance(terms)))
        return _pre_pass(jit, kept, (method, model), lambda: shading.gouraud_vertices(jit, dev, model, view), record)
    if method == "flat":
        record = (lambda terms: shading.terms_record(jit, dev, terms, method)) if dev.textures else (
            lambda terms: shading.packed(jit, [*_radiance(terms)], 4))
        return _pre_pass(jit, kept, (method, model), lambda: shading.flat_triangles(jit, dev, model, view), record)
    return None


def _visibility_source(vis) -> tuple[str, object]:
    """What a pixel pass builds its keys from (rasterized with ``merge_wide=False``): the 4-byte
    ids of an ids-first walk ("ids"), the walked keys ("keys"), or nothing walked ("none")."""
    if vis.ids is not None:
        return "ids", vis.ids
    return ("keys", vis.keys) if vis.walked else ("none", None)


def pixel_pass(jit, view, k: int, method: str, model: str, walked: bool, form: str, samples: int | None = None):
    """fn(dev, (source, wide, pre)): the r, g, b triples of a frame's pixels from its visibility
    (``source`` of ``form``, :func:`_visibility_source`), its wide triangles and the Gouraud /
    flat pre-pass (:func:`_pre_pass`; None for Phong): the samples' keys (the ids made keys, the
    wide triangles tested in), shaded by ``method`` and box-filtered over k x k samples, as
    :func:`_shade` computes them, all in the kernel that writes the image (no keys buffer in
    between). ``samples``: the view's samples per pixel side when not k (k = 1 with ``samples`` > 1:
    every sample's triples, unfiltered, for phong.film)."""
    n = samples or k
    def f(dev, frame):
        source, wides, pre = frame
        if form == "ids":
            keys = raster.ids_to_keys(jit, source)
        elif form == "keys":
            keys = source
        else:
            keys = dr.full(jit.UInt64, raster.EMPTY, view.width * view.height)
        if wides:
            X, Y = raster.sample_grid(jit, view, n)
            keys, _ = wide.nearest(jit, view, wides, X, Y, keys)
        surf = shading.Surface(jit, dev, keys, shading.sample_rays(jit, view, n, unit=False), wides, walked,
                               shading.sample_origins(jit, view, n))
        return dr.ravel(_box(jit, _sample_radiance(jit, dev, surf, method, model, pre), k))
    return f


def _depth_test(vis) -> str:
    """How the frame's visibility was found: "ids" (4-byte triangle ids, no sample covered twice),
    "ids, then keys" (a sample was, so the walk was done again with keys), "keys", or "wide only"
    (nothing walked)."""
    if not vis.walked:
        return "wide only"
    if vis.overlapped:
        return "ids, then keys"
    return "keys" if vis.depth else "ids"


def _radiance(terms: shading.Terms):
    """The image's value: ambient + diffuse + specular, never NaN or Inf (NaN, a bug upstream, is
    0; an overflow saturates)."""
    color = terms.ambient + terms.diffuse + terms.specular
    return dr.select(dr.isnan(color), 0.0, dr.clip(color, 0.0, FLOAT32_MAX))


def _as_rgb(jit, q):
    return jit.Array3f(q.x, q.y, q.z)


def _shade(jit, dev, view, vis, k: int, method: str, model: str, kept: dict):
    """(surface, terms, radiance) of every sample of the visibility buffer ``vis``, shaded by
    ``method`` (flat, gouraud or phong); the per-vertex and per-triangle passes run first, in
    kernels of their own, or come from ``kept`` (see :func:`_pre_pass`). Lazy: only what the
    caller evaluates is computed. The radiance is the image's value (:func:`_radiance` of the
    terms); flat and Gouraud shading compute it once per triangle or vertex and gather it (flat:
    the same numbers; Gouraud: the vertices' sums interpolated, a third of the gathers, within a
    few float32 ulps of the sum of the interpolated terms)."""
    surf = shading.Surface(jit, dev, vis.keys, shading.sample_rays(jit, view, k, unit=False), vis.wide, vis.walked,
                           shading.sample_origins(jit, view, k))
    pre = _pre_pass_of(jit, dev, method, model, kept, view)
    if method == "phong" or dev.textures:
        terms = _textured_terms(jit, dev, surf, method, model, pre)
        return surf, terms, _radiance(terms)
    if method == "gouraud":
        return surf, shading.gouraud(jit, surf, pre[0]), _sample_radiance(jit, dev, surf, method, model, pre)
    return surf, shading.flat(jit, surf, pre[0]), _sample_radiance(jit, dev, surf, method, model, pre)


def _textured_terms(jit, dev, surf, method: str, model: str, pre) -> shading.Terms:
    """The terms at each sample of ``surf`` with every textured coefficient's texel applied
    (shading.textured; the terms as they are where nothing is textured): Phong's model per sample,
    or the Gouraud / flat pre-pass's terms (``pre``) interpolated or gathered, then modulated."""
    if method == "phong":
        terms = shading.phong(jit, dev, surf, model)
    elif method == "gouraud":
        terms = shading.gouraud(jit, surf, pre[0])
    else:
        terms = shading.flat(jit, surf, pre[0])
    return shading.textured(jit, dev, surf, terms)


def _sample_radiance(jit, dev, surf, method: str, model: str, pre):
    """The image's value at each sample of ``surf``: Phong's model per sample, or the Gouraud /
    flat pre-pass's radiance (``pre``, :func:`_pre_pass_of`) interpolated or gathered; where a
    texture is, the textured terms' sum (:func:`_textured_terms`)."""
    if dev.textures and method != "phong":    # the pre-pass's terms from its record (shading.terms_record)
        return _radiance(shading.textured(jit, dev, surf, shading.recorded_terms(jit, surf, pre[1], method)))
    if dev.textures:
        return _radiance(_textured_terms(jit, dev, surf, method, model, pre))
    if method == "phong":
        return _radiance(shading.phong(jit, dev, surf, model))
    if method == "gouraud":
        return dr.minimum(shading.gouraud_radiance(jit, surf, pre[1]), FLOAT32_MAX)
    return _as_rgb(jit, surf.at_triangle(jit.module.Array4f, pre[1]))


def _pre_pass(jit, kept: dict, key, terms_of, radiance_of):
    """(terms, radiance_of(terms)) of the per-vertex (Gouraud) or per-triangle (flat) pass ``key``,
    evaluated; kept in ``kept`` for the next frames. The pass depends on the lights, the
    geometry, the materials of the model and the shadow maps, none of which a frame changes
    (positions are relative to the camera's eye, fixed at upload): only the image size,
    supersampling and shading do. The Renderer empties ``kept`` when it builds new shadow maps."""
    if key not in kept:
        terms = terms_of()
        kept[key] = (terms, radiance_of(terms))
        dr.eval(kept[key])
    return kept[key]


def _buffers(jit, terms: shading.Terms, surf, vis, H, W, k):
    """The harness's per-pixel buffers: box-filtered terms (reduced on the device), the centre
    sample's object, triangle, depth and normal, and the silhouette mask."""
    kk = k * k

    def mean(x):  # a Float per sample -> (H, W) numpy of the pixel means
        return np.asarray(dr.block_sum(x, kk) * (1.0 / kk) if kk > 1 else x).reshape(H, W)

    def rgb_mean(x):
        return np.stack([mean(x.x), mean(x.y), mean(x.z)], -1).astype(np.float32)

    centre = dr.arange(jit.UInt32, H * W) * kk + ((k // 2) * k + k // 2)

    def at_centre(x, kind):
        return dr.gather(kind, x, centre)

    out = {"ambient": rgb_mean(terms.ambient), "diffuse": rgb_mean(terms.diffuse),
           "specular": rgb_mean(terms.specular), "n_dot_s": mean(terms.n_dot_s).astype(np.float32),
           "shadow": mean(terms.shadow).astype(np.float32)}
    obj = np.asarray(dr.select(surf.valid, jit.Int32(surf.obj), -1)).reshape(H, W, kk)
    valid = np.asarray(at_centre(surf.valid, jit.Bool)).reshape(H, W)
    out["object"] = obj[:, :, (k // 2) * k + k // 2].copy()
    triangle = np.asarray(at_centre(surf.tri, jit.UInt32)).reshape(H, W).astype(np.int64)
    out["triangle"] = np.where(valid, triangle, -1).astype(np.int32)
    depth = dr.reinterpret_array(jit.Float, jit.UInt32(at_centre(vis.keys, jit.UInt64) >> 32))
    out["depth"] = np.where(valid, np.asarray(depth).reshape(H, W), np.inf).astype(np.float32)
    n = at_centre(surf.n, jit.Array3f)
    normal = np.stack([np.asarray(n.x), np.asarray(n.y), np.asarray(n.z)], -1)
    out["normal"] = normal.reshape(H, W, 3).astype(np.float32)
    out["silhouette"] = silhouette(obj, H, W, k)
    return out


def silhouette(obj, H, W, k):
    """A pixel whose footprint holds more than one object or the background: some sample of it
    differs from a 4-neighbour sample (within the pixel or across its border)."""
    fine = obj.reshape(H, W, k, k).transpose(0, 2, 1, 3).reshape(H * k, W * k)
    edge = np.zeros_like(fine, dtype=bool)
    dx = fine[:, 1:] != fine[:, :-1]
    dy = fine[1:, :] != fine[:-1, :]
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    return edge.reshape(H, k, W, k).any(axis=(1, 3))


def render(scene: Scene, shading: str | None = None, model: str | None = None, supersample: int | None = None,
           backend: str = "llvm", width: int | None = None, height: int | None = None,
           buffers: bool = False, frame: bool = False, phong_parameters: str | None = None):
    """Render ``scene`` natively: float32 (H, W, 3) linear radiance, or the whole Frame."""
    f = Renderer(scene, backend, phong_parameters=phong_parameters).render(shading, model, supersample, width,
                                                                            height, buffers)
    return f if (frame or buffers) else f.image
