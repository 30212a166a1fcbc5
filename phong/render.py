"""The native renderer: a scene, a shading and a model in; linear radiance out.

``Renderer(scene)`` uploads the scene once (eye-relative positions, normals, per-object Phong
coefficients, lights) and renders frames: vertex pass, clipping and setup, fragments and depth
test (raster.py), one deferred shading pass (shading.py), then the box filter over the k x k
samples of a pixel. ``phong.render`` is the one-call form.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import drjit as dr
import numpy as np

from . import backend, camera, effects as fx, geometry, lights as L, raster, shadows
from . import shading as shade
from .materials import phong_params
from .scene import AreaLight, Scene, SpotLight

FLOAT32_MAX = 3.4028234e38

BUFFER_NAMES = ("ambient", "diffuse", "specular", "n_dot_s", "shadow", "silhouette", "object",
                "triangle", "depth", "normal")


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
    effects: fx.Effects
    cull: object
    uniform: object = None       # the one PhongParams every object shares, or None
    bounds: tuple = ()           # (lo, hi): the eye-relative bounding box, numpy (shadow maps)


@dataclass
class Frame:
    """A rendered image and what the harness may want beside it."""
    image: np.ndarray                       # (H, W, 3) float32 linear radiance
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    buffers: dict = field(default_factory=dict)


def _upload(t, scene: Scene, geo: geometry.SceneGeometry, effects: fx.Effects, area_samples=None) -> DeviceScene:
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    rel = geo.positions - eye  # float64 on the host, float32 only once small

    def a3(x):
        x = np.ascontiguousarray(x, dtype=np.float32)
        return t.Array3f(t.Float(x[:, 0]), t.Float(x[:, 1]), t.Float(x[:, 2]))

    params = [phong_params(scene.material(o.material)) for o in scene.objects]
    counts = [m.positions.shape[0] for m in geo.meshes]
    lights = []
    for h in scene.lights:
        if isinstance(h, AreaLight):
            q = L.area_samples(h, eye, area_samples)
            lights.append(DeviceLight(h, q=a3(q), q_host=q, n=q.shape[0]))
        elif isinstance(h, SpotLight):
            axis = np.subtract(h.target, h.position)
            lights.append(DeviceLight(h, x=tuple(np.subtract(h.position, eye)), axis=tuple(axis / np.linalg.norm(axis))))
        elif hasattr(h, "position"):
            lights.append(DeviceLight(h, x=tuple(np.subtract(h.position, eye))))
        else:
            lights.append(DeviceLight(h))
    closed = np.array([m.closed for m in geo.meshes])
    return DeviceScene(
        positions=a3(rel), normals=a3(geo.normals),
        faces=[t.UInt32(np.ascontiguousarray(geo.faces[:, c], dtype=np.uint32)) for c in range(3)],
        face_object=t.UInt32(geo.face_object.astype(np.uint32)),
        vertex_object=t.UInt32(np.repeat(np.arange(len(counts), dtype=np.uint32), counts)),
        ka=a3([p.ka for p in params]), kd=a3([p.kd for p in params]), ks=a3([p.ks for p in params]),
        alpha=t.Float(np.array([p.alpha for p in params], dtype=np.float32)),
        lights=lights, ambient=tuple(scene.ambient.radiance) if scene.ambient else (0.0, 0.0, 0.0),
        effects=effects, cull=t.Bool(closed[geo.face_object]) if closed.any() else None,
        uniform=params[0] if all(p == params[0] for p in params) else None,
        bounds=(rel.min(0), rel.max(0)),
    )


class Renderer:
    """A scene uploaded to a Dr.Jit backend, ready to render frames."""

    def __init__(self, scene: Scene, backend_name: str = "llvm", area_samples: int | None = None,
                 shadow_settings=None):
        self.scene = scene
        self.shadow_settings = shadow_settings or scene.shadows
        self.t = backend.types_for(backend_name)
        self.geometry = geometry.scene_geometry(scene)
        self.effects = fx.infer(scene)
        t0 = time.perf_counter()
        self.dev = _upload(self.t, scene, self.geometry, self.effects, area_samples)
        self.upload_seconds = time.perf_counter() - t0
        self._cull_cache = {}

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
        return self.t.Bool(ok[self.geometry.face_object])

    def render(self, shading: str | None = None, model: str | None = None, supersample: int | None = None,
               width: int | None = None, height: int | None = None, buffers: bool = False) -> Frame:
        s = self.scene
        shading = shading or s.render.shading
        model = model or s.render.model
        k = supersample or s.render.supersample
        t, dev = self.t, self.dev
        view = camera.view(s.camera, k, width, height)
        W, H = view.width // k, view.height // k
        timer = Timer()
        t_start = time.perf_counter()
        for light in dev.lights:
            light.shadow = None
        if self.effects.shadows and dev.lights:
            with timer("shadows"):
                maps = shadows.build_all(t, dev, self.shadow_settings)
                for light, sm in zip(dev.lights, maps):
                    light.shadow = sm
        vis = raster.rasterize(t, view, k, dev.positions, dev.faces, self._cull_mask(view), timer)
        with timer("shade"):
            d = shade.sample_rays(t, view, k)
            surf = shade.Surface(t, dev, vis.keys, d)
            if shading == "phong":
                terms = shade.phong(t, dev, surf, model)
            elif shading == "gouraud":
                vt = shade.gouraud_vertices(t, dev, model)
                dr.eval(vt)
                terms = shade.gouraud(t, dev, surf, vt)
            elif shading == "flat":
                tt = shade.flat_triangles(t, dev, model)
                dr.eval(tt)
                terms = shade.flat(t, dev, surf, tt)
            else:
                raise ValueError(f"unknown shading {shading!r}; expected flat, gouraud or phong")
            color = terms[0] + terms[1] + terms[2]
            # never NaN or Inf in an image: NaN (a bug upstream) is 0, an overflow saturates
            color = dr.select(dr.isnan(color), 0.0, dr.clip(color, 0.0, FLOAT32_MAX))
            if k > 1:
                inv = 1.0 / (k * k)
                color = t.Array3f(*(dr.block_sum(c, k * k) * inv for c in (color.x, color.y, color.z)))
            if buffers:
                dr.eval(color, terms, surf.obj, surf.tri, surf.n, surf.valid)
            else:
                dr.eval(color)
            rgb = dr.ravel(color)  # r, g, b triples: numpy sees an (H, W, 3) image without a copy
            dr.eval(rgb)
        with timer("resolve"):
            image = np.asarray(rgb).reshape(H, W, 3)
        total = time.perf_counter() - t_start
        frame = Frame(image, dict(timer.times, total=total),
                      dict(triangles=self.geometry.triangle_count, screen_triangles=vis.triangles,
                           fragments=vis.fragments, clipped=vis.clipped, samples=vis.samples,
                           shading=shading, model=model, supersample=k, width=W, height=H,
                           backend=t.name, effects=self.effects.as_dict()))
        if buffers:
            frame.buffers = _buffers(t, terms, surf, vis, H, W, k)
        return frame


def _buffers(t, terms, surf, vis, H, W, k):
    """The harness's per-pixel buffers: box-filtered terms (reduced on the device), the centre
    sample's object, triangle, depth and normal, and the silhouette mask."""
    kk = k * k

    def mean(x):  # a Float per sample -> (H, W) numpy of the pixel means
        return np.asarray(dr.block_sum(x, kk) * (1.0 / kk) if kk > 1 else x).reshape(H, W)

    out = {name: np.stack([mean(term.x), mean(term.y), mean(term.z)], -1).astype(np.float32)
           for name, term in zip(("ambient", "diffuse", "specular"), terms)}
    out["n_dot_s"] = mean(terms[3]).astype(np.float32)
    out["shadow"] = mean(terms[4]).astype(np.float32)
    obj = np.asarray(dr.select(surf.valid, t.Int32(surf.obj), -1)).reshape(H, W, kk)
    centre = dr.arange(t.UInt32, H * W) * kk + ((k // 2) * k + k // 2)
    c = lambda x, T: dr.gather(T, x, centre)  # noqa: E731
    valid = np.asarray(c(surf.valid, t.Bool)).reshape(H, W)
    out["object"] = obj[:, :, (k // 2) * k + k // 2].copy()
    out["triangle"] = np.where(valid, np.asarray(c(surf.tri, t.UInt32)).reshape(H, W).astype(np.int64), -1).astype(np.int32)
    depth = dr.reinterpret_array(t.Float, t.UInt32(c(vis.keys, t.UInt64) >> 32))
    out["depth"] = np.where(valid, np.asarray(depth).reshape(H, W), np.inf).astype(np.float32)
    n = c(surf.n, t.Array3f)
    out["normal"] = np.stack([np.asarray(n.x), np.asarray(n.y), np.asarray(n.z)], -1).reshape(H, W, 3).astype(np.float32)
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
           buffers: bool = False, frame: bool = False):
    """Render ``scene`` natively: float32 (H, W, 3) linear radiance, or the whole Frame."""
    f = Renderer(scene, backend).render(shading, model, supersample, width, height, buffers)
    return f if (frame or buffers) else f.image
