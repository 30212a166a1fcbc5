"""``phong-validate bench``: the native renderer's speed against Mesa's llvmpipe, on the same frame.

Both sides draw the same triangles (``phong.geometry.scene_geometry`` of one ``phong.Scene``), from
the same camera, with the classic Phong model

    L = ra Ia + sum_i [ rd Ii max(0, n . s_i) + rs Ii max(0, r_i . b)^alpha ],   r = 2 (n . s) n - s

(specular zero where n . s <= 0, lobe zero where r . b <= 0; one-sided: nothing where n . b <= 0;
a light below the triangle's own plane, n_g . s <= 0, does not reach it), in flat shading (the
model once per triangle, at the centroid, with the face normal), Gouraud shading (at the vertices,
b = normalize(eye - p_v), colours interpolated perspective-correctly) and Phong shading (position
and normal interpolated, the model per pixel). The llvmpipe side is OpenGL 4.3 core through a
headless EGL context (moderngl); its GLSL is in this module and mirrors phong/shading.py line by
line: flat draws unshared vertices whose ``flat`` varying carries the centroid colour, Gouraud
computes the model in the vertex shader, Phong in the fragment shader with the face normal
fetched by ``gl_PrimitiveID``. The framebuffer is RGBA32F (linear radiance, no clamping) with a
24-bit depth buffer; both sides cull back faces (the native renderer decides itself: it culls
closed meshes seen from outside, and a quad facing the camera has none).

Timing is what a user gets, in one process, the two sides alternated frame by frame after a
warm-up (the order flips every frame):

- native: wall time of ``phong.Renderer(scene).render(shading, "classic")``, the image as numpy;
- llvmpipe: clear + draw + ``ctx.finish()`` + reading the float framebuffer into numpy (rows
  flipped to row 0 at the top); the same without the read-back is reported beside it.

Reported: medians (with quartiles) of ``--frames`` timed frames (default 20, after 3 warm-up
frames; every frame preceded by 20 ms of idle, so that neither side pays for the other's spinning
thread pool), the ratio native / llvmpipe, the native per-pass breakdown (``Frame.timings``),
peak memory of one native frame (process RSS high-water mark, reset through /proc/self/clear_refs,
and Dr.Jit's allocator watermark), the first frame of each shading (tracing + kernel compilation
or kernel-cache load), a scaling table (Phong shading: time against pixels at fixed triangles and
against triangles at fixed pixels, fitted as t = t0 + c x^k: k = 1 is linear growth; the raw
log-log slope beside it), and the difference of the two images: mean and maximum absolute
difference in linear radiance and the share of pixels whose display values (phong.image's
transform: sRGB OETF of clip(L, 0, 1), not quantized) differ by more than 1/255 in some channel.
An independent rasterizer drawing the same frame is a free cross-check: inside triangles the two
agree to float precision; pixels within a snapping step of an edge may go to the neighbour
(phong snaps vertices to 1/16 pixel, llvmpipe to 1/256, and their tie rules differ).

Without moderngl, EGL or llvmpipe the command says what to install and exits 2.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

SHADINGS = ("flat", "gouraud", "phong")
PASSES = ("vertex", "setup", "fragments", "shade", "resolve", "total")


@dataclass(frozen=True)
class Settings:
    """What one benchmark run measures."""
    size: int = 1024
    frames: int = 20
    warmup: int = 3
    pause: float = 0.02      # seconds of idle before every frame (see Bench.case)
    meshes: tuple = ("icosphere-5", "icosphere-6", "icosphere-7", "quad")
    scaling_sizes: tuple = (256, 362, 512, 724, 1024, 1448, 2048)       # at scaling_fixed_mesh
    scaling_fixed_mesh: str = "icosphere-6"
    scaling_meshes: tuple = ("icosphere-4", "icosphere-5", "icosphere-6", "icosphere-7", "icosphere-8")
    scaling: bool = True
    quick: bool = False
    backend: str = "llvm"
    libegl: str | None = None


FULL = Settings()
QUICK = Settings(size=96, frames=3, warmup=1, pause=0.002, meshes=("icosphere-2", "icosphere-3", "quad"),
                 scaling_sizes=(32, 48, 64, 96, 128), scaling_fixed_mesh="icosphere-3",
                 scaling_meshes=("icosphere-0", "icosphere-1", "icosphere-2", "icosphere-3", "icosphere-4"),
                 quick=True)

MODERNGL_HINT = ("the llvmpipe side needs moderngl: install the bench extra, "
                 "pip install 'phong-validation[bench]' (or pip install moderngl)")
EGL_HINT = ("install Mesa's EGL and llvmpipe: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri")


class BenchError(RuntimeError):
    """The environment cannot run the benchmark (exit status 2, this one-line message)."""


# --------------------------------------------------------------------------- the scenes

def mesh_triangles(mesh: str) -> int:
    if mesh == "quad":
        return 2
    return 20 * 4 ** subdivisions_of(mesh)


def subdivisions_of(mesh: str) -> int:
    name, _, s = mesh.partition("-")
    if name != "icosphere" or not s.isdigit():
        raise ValueError(f"unknown bench mesh {mesh!r}; expected icosphere-<subdivisions> or quad")
    return int(s)


def bench_scene(mesh: str, size: int):
    """The benchmark frame: an icosphere of radius 1 (about half the image), or a 2-triangle quad
    that covers the whole image, under one point light and a little ambient light, classic model.

    Values stay below 1, so the display transform of the image comparison does not clip."""
    from phong.scene import Ambient, Camera, Material, Object, PointLight, RenderSettings, Scene
    cam = Camera(eye=(0.0, 0.0, 3.5), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0,
                 width=size, height=size)
    mat = Material(name="plastic", bsdf="phong", diffuse=(0.6, 0.35, 0.2), specular=(0.35, 0.35, 0.35),
                   exponent=40.0, ambient=(0.6, 0.35, 0.2))
    if mesh == "quad":
        # the image spans +-3.5 tan(20 deg) = +-1.27 at z = 0: a 2.6 m square covers it
        obj = Object(shape="plane", material="plastic", normal=(0.0, 0.0, 1.0), size=(2.6, 2.6), subdivisions=0)
    else:
        obj = Object(shape="sphere", material="plastic", radius=1.0, subdivisions=subdivisions_of(mesh))
    return Scene(name=f"bench-{mesh}", camera=cam, materials=(mat,), objects=(obj,),
                 lights=(PointLight(position=(2.0, 2.5, 3.0), intensity=(0.9, 0.9, 0.9)),),
                 ambient=Ambient(radiance=(0.05, 0.05, 0.05)),
                 render=RenderSettings(shading="phong", model="classic", supersample=1),
                 description="phong-validate bench")


# --------------------------------------------------------------------------- the llvmpipe side

_MODEL_GLSL = """
uniform vec3 light_x;   // point light, eye-relative position
uniform vec3 light_I;   // Ii, taken as is (classic model)
uniform vec3 ambient;   // ra Ia
uniform vec3 kd;
uniform vec3 ks;
uniform float alpha;

// the classic model at p with shading normal n, geometric normal ng, unit b towards the eye
vec3 classic(vec3 p, vec3 n, vec3 ng, vec3 b) {
    if (dot(n, b) <= 0.0) return vec3(0.0);          // one-sided
    vec3 v = light_x - p;
    float d = max(length(v), 1e-7);
    vec3 s = v / d;
    float nds = dot(n, s);
    vec3 L = ambient;
    if (nds > 0.0 && dot(ng, s) > 0.0) {
        vec3 r = 2.0 * nds * n - s;
        float rb = clamp(dot(r, b), 0.0, 1.0);
        float lobe = rb > 0.0 ? pow(max(rb, 1e-30), alpha) : 0.0;
        L += kd * light_I * nds + ks * light_I * lobe;
    }
    return max(L, vec3(0.0));
}

vec3 unit(vec3 v, vec3 fallback) {
    float l = length(v);
    return l > 1e-12 ? v / l : fallback;
}
"""

_CAMERA_GLSL = """
uniform vec3 cam_right;
uniform vec3 cam_up;
uniform vec3 cam_forward;
uniform vec2 proj;      // 1 / tan_x, 1 / tan_y
uniform vec2 depth;     // clip z = depth.x * z + depth.y, w = z (the view depth)

vec4 to_clip(vec3 p) {
    float z = dot(p, cam_forward);
    return vec4(dot(p, cam_right) * proj.x, dot(p, cam_up) * proj.y, depth.x * z + depth.y, z);
}
"""

_HEAD = "#version 430\n"

GLSL = {
    "flat": (
        _HEAD + _CAMERA_GLSL + _MODEL_GLSL + """
in vec3 in_p;
in vec3 in_c;           // the triangle's centroid
in vec3 in_ng;          // its unit face normal
flat out vec3 v_color;
void main() {
    gl_Position = to_clip(in_p);
    v_color = classic(in_c, in_ng, in_ng, unit(-in_c, in_ng));
}
""",
        _HEAD + """
flat in vec3 v_color;
out vec4 f_color;
void main() { f_color = vec4(v_color, 1.0); }
"""),
    "gouraud": (
        _HEAD + _CAMERA_GLSL + _MODEL_GLSL + """
in vec3 in_p;
in vec3 in_n;
smooth out vec3 v_color;
void main() {
    gl_Position = to_clip(in_p);
    v_color = classic(in_p, in_n, in_n, unit(-in_p, in_n));
}
""",
        _HEAD + """
smooth in vec3 v_color;
out vec4 f_color;
void main() { f_color = vec4(v_color, 1.0); }
"""),
    "phong": (
        _HEAD + _CAMERA_GLSL + """
in vec3 in_p;
in vec3 in_n;
smooth out vec3 v_p;
smooth out vec3 v_n;
void main() {
    gl_Position = to_clip(in_p);
    v_p = in_p;
    v_n = in_n;
}
""",
        _HEAD + _MODEL_GLSL + """
layout(std430, binding = 0) readonly buffer FaceNormals { vec4 face_ng[]; };
smooth in vec3 v_p;
smooth in vec3 v_n;
out vec4 f_color;
void main() {
    vec3 ng = face_ng[gl_PrimitiveID].xyz;
    f_color = vec4(classic(v_p, unit(v_n, ng), ng, normalize(-v_p)), 1.0);
}
"""),
}


def _unit_rows(v):
    length = np.linalg.norm(v, axis=1, keepdims=True)
    ok = length > 1e-12
    return np.where(ok, v / np.where(ok, length, 1), np.float32([0, 0, 1])).astype(np.float32)


@dataclass
class GLMesh:
    """One scene's triangles on the GL side (buffers made on first use of a shading)."""
    scene: object
    positions: np.ndarray     # (V, 3) float32, eye-relative, as the native renderer uploads them
    normals: np.ndarray       # (V, 3) float32
    faces: np.ndarray         # (F, 3) uint32
    uniforms: dict
    objects: dict = field(default_factory=dict)
    vaos: dict = field(default_factory=dict)

    @property
    def triangles(self) -> int:
        return int(self.faces.shape[0])


class Llvmpipe:
    """A headless OpenGL context on Mesa's llvmpipe (EGL), with the three shading programs."""

    def __init__(self, libegl: str | None = None):
        try:
            import moderngl
        except ImportError:
            raise BenchError(MODERNGL_HINT) from None
        self.mgl = moderngl
        # Mesa picks llvmpipe when asked for software rendering; a user's setting wins
        os.environ.setdefault("LIBGL_ALWAYS_SOFTWARE", "1")
        settings = {"libegl": libegl} if libegl else {}
        try:
            self.ctx = moderngl.create_standalone_context(backend="egl", require=430, **settings)
        except Exception as e:  # noqa: BLE001 - glcontext raises bare Exception for a missing library
            raise BenchError(f"cannot create a headless EGL OpenGL 4.3 context ({_one_line(e)}); {EGL_HINT}") from None
        info = self.ctx.info
        self.renderer = str(info.get("GL_RENDERER", "?"))
        self.version = str(info.get("GL_VERSION", "?"))
        if "llvmpipe" not in self.renderer.lower():
            self.ctx.release()
            raise BenchError(f"the EGL context renders on {self.renderer!r}, not Mesa's llvmpipe; {EGL_HINT}; "
                             "with GLVND pick Mesa: __EGL_VENDOR_LIBRARY_FILENAMES="
                             "/usr/share/glvnd/egl_vendor.d/50_mesa.json")
        self.programs = {s: self.ctx.program(vertex_shader=vs, fragment_shader=fs) for s, (vs, fs) in GLSL.items()}
        self.ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.ctx.front_face = "ccw"
        self.ctx.cull_face = "back"
        self.fbos: dict[tuple[int, int], object] = {}

    @property
    def threads(self) -> str:
        return os.environ.get("LP_NUM_THREADS", f"default ({os.cpu_count()} CPUs)")

    def upload(self, scene) -> GLMesh:
        """The scene's exact triangles (phong.geometry.scene_geometry), eye-relative float32."""
        from phong import camera as camera_mod, geometry
        from phong.materials import phong_params
        from phong.scene import PointLight
        geo = geometry.scene_geometry(scene)
        if len(scene.materials) != 1 or len(scene.lights) != 1 or not isinstance(scene.lights[0], PointLight):
            raise ValueError("the llvmpipe side draws one material under one point light")
        eye = np.asarray(scene.camera.eye, dtype=np.float64)
        rel = np.ascontiguousarray(geo.positions - eye, dtype=np.float32)
        m = phong_params(scene.materials[0])
        la = np.asarray(scene.ambient.radiance if scene.ambient else (0.0, 0.0, 0.0))
        light = scene.lights[0]
        v = camera_mod.view(scene.camera)
        z = (geo.positions - eye) @ v.forward
        near = max(v.near, 0.5 * float(z.min())) if z.min() > 0 else v.near
        far = max(2.0 * float(z.max()), 2.0 * near)
        uniforms = dict(
            cam_right=tuple(map(float, v.right)), cam_up=tuple(map(float, v.up)),
            cam_forward=tuple(map(float, v.forward)), proj=(1.0 / v.tan_x, 1.0 / v.tan_y),
            depth=((far + near) / (far - near), -2.0 * far * near / (far - near)),
            light_x=tuple(map(float, np.subtract(light.position, eye))), light_I=tuple(map(float, light.intensity)),
            ambient=tuple(map(float, np.asarray(m.ka) * la)), kd=m.kd, ks=m.ks, alpha=float(m.alpha))
        return GLMesh(scene, rel, np.ascontiguousarray(geo.normals, dtype=np.float32),
                      np.ascontiguousarray(geo.faces, dtype=np.uint32), uniforms)

    def _vao(self, mesh: GLMesh, shading: str):
        if shading in mesh.vaos:
            return mesh.vaos[shading]
        ctx, prog = self.ctx, self.programs[shading]
        p = mesh.positions[mesh.faces]                      # (F, 3, 3) float32, as phong.shading
        ng = _unit_rows(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
        if shading == "flat":
            # unshared vertices: every corner carries its triangle's centroid and face normal
            c = ((p[:, 0] + p[:, 1] + p[:, 2]) * np.float32(1.0 / 3.0)).astype(np.float32)
            data = np.concatenate([p, np.repeat(c[:, None], 3, 1), np.repeat(ng[:, None], 3, 1)], axis=2)
            vbo = ctx.buffer(np.ascontiguousarray(data, dtype=np.float32).tobytes())
            vao = ctx.vertex_array(prog, [(vbo, "3f 3f 3f", "in_p", "in_c", "in_ng")])
            mesh.objects[shading] = [vbo]
        else:
            key = "shared"
            if key not in mesh.objects:
                vbo = ctx.buffer(np.ascontiguousarray(np.concatenate([mesh.positions, mesh.normals], 1)).tobytes())
                ibo = ctx.buffer(mesh.faces.tobytes())
                mesh.objects[key] = [vbo, ibo]
            vbo, ibo = mesh.objects[key]
            vao = ctx.vertex_array(prog, [(vbo, "3f 3f", "in_p", "in_n")], index_buffer=ibo, index_element_size=4)
            if shading == "phong":
                ng4 = np.concatenate([ng, np.zeros((ng.shape[0], 1), np.float32)], 1)   # std430 vec4
                mesh.objects["phong"] = [ctx.buffer(np.ascontiguousarray(ng4).tobytes())]
        mesh.vaos[shading] = vao
        return vao

    def _fbo(self, width: int, height: int):
        key = (width, height)
        if key not in self.fbos:
            color = self.ctx.renderbuffer((width, height), components=4, dtype="f4")   # RGBA32F
            depth = self.ctx.depth_renderbuffer((width, height))
            self.fbos[key] = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        return self.fbos[key]

    def render(self, mesh: GLMesh, shading: str):
        """One frame: (image (H, W, 3) float32 with row 0 at the top, seconds to draw + finish,
        seconds including the read-back)."""
        cam = mesh.scene.camera
        vao = self._vao(mesh, shading)
        prog = self.programs[shading]
        for name, value in mesh.uniforms.items():
            if name in prog:
                prog[name].value = value
        fbo = self._fbo(cam.width, cam.height)
        t0 = time.perf_counter()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        if shading == "phong":
            mesh.objects["phong"][0].bind_to_storage_buffer(0)
        vao.render(self.mgl.TRIANGLES)
        self.ctx.finish()
        t1 = time.perf_counter()
        data = fbo.read(components=3, dtype="f4")
        image = np.frombuffer(data, dtype=np.float32).reshape(cam.height, cam.width, 3)[::-1]
        t2 = time.perf_counter()
        return image, t1 - t0, t2 - t0

    def release(self, mesh: GLMesh):
        for vao in mesh.vaos.values():
            vao.release()
        for objs in mesh.objects.values():
            for o in objs:
                o.release()
        mesh.vaos.clear()
        mesh.objects.clear()

    def close(self):
        for fbo in self.fbos.values():
            for a in (*fbo.color_attachments, fbo.depth_attachment):
                a.release()
            fbo.release()
        self.fbos.clear()
        for p in self.programs.values():
            p.release()
        self.ctx.release()


# --------------------------------------------------------------------------- measurements

def _one_line(e) -> str:
    return " ".join(str(e).split())


def _status_kib(field_name: str) -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field_name + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak_rss() -> bool:
    """Reset the process's RSS high-water mark (Linux >= 4.0); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _maxrss_kib() -> int:
    import resource
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def memory_probe(frame_fn, backend: str = "llvm") -> dict:
    """Peak memory of one call of ``frame_fn``: the process RSS high-water mark (reset before the
    frame where Linux allows it, else the lifetime peak) and, for the native side, Dr.Jit's
    allocator watermark (arrays alive at the peak, the scene's included; its cache excluded)."""
    import gc
    import drjit as dr
    gc.collect()
    dr.flush_malloc_cache()   # hand Dr.Jit's cached blocks back, so the frame's own allocations show
    reset = _reset_peak_rss()
    before = _status_kib("VmRSS")
    jb = dr.JitBackend.LLVM if backend == "llvm" else dr.JitBackend.CUDA
    dr.detail.malloc_clear_statistics()
    frame_fn()
    peak = _status_kib("VmHWM") if reset else None
    if peak is None:
        peak = _maxrss_kib()
    out = {"peak_rss_mib": peak / 1024.0, "rss_before_mib": (before or 0) / 1024.0,
           "peak_rss_over_before_mib": max(peak - (before or 0), 0) / 1024.0,
           "peak_rss_scope": "this frame" if reset else "process lifetime",
           "drjit_watermark_mib": dr.detail.malloc_watermark(jb) / 2 ** 20}
    return out


def compare_images(native: np.ndarray, gl: np.ndarray) -> dict:
    """Mean / max absolute difference (linear radiance, over pixels and channels) and the share of
    pixels whose display values (sRGB OETF of clip(L, 0, 1), phong.image's transform without the
    8-bit rounding) differ by more than 1/255 in some channel."""
    import colour
    a = np.asarray(native, dtype=np.float64)
    b = np.asarray(gl, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"image shapes differ: native {a.shape}, llvmpipe {b.shape}")
    d = np.abs(a - b)
    enc = lambda x: colour.cctf_encoding(np.clip(x, 0.0, 1.0), function="sRGB")  # noqa: E731
    dd = np.abs(enc(a) - enc(b)).max(axis=-1)
    over = dd > 1.0 / 255.0
    covered = (a.max(-1) > 0) | (b.max(-1) > 0)
    return {"mean_abs": float(d.mean()), "max_abs": float(d.max()),
            "mean_abs_display": float(np.abs(enc(a) - enc(b)).mean()),
            "max_abs_display": float(dd.max()),
            "share_over_1_255": float(over.mean()), "pixels_over_1_255": int(over.sum()),
            "pixels": int(over.size), "covered_pixels": int(covered.sum()),
            "coverage_mismatch": int(((a.max(-1) > 0) != (b.max(-1) > 0)).sum())}


def _median(xs):
    return float(statistics.median(xs))


def _spread(xs) -> dict:
    """Minimum and quartiles of frame times (the spread shows how noisy the machine was)."""
    q = np.percentile(np.asarray(xs, dtype=np.float64), [25, 75])
    return {"min_s": float(min(xs)), "p25_s": float(q[0]), "p75_s": float(q[1])}


class Bench:
    """Runs the cases; keeps one native Renderer and one GL mesh per (mesh, size) at a time."""

    def __init__(self, settings: Settings, gl: Llvmpipe, progress=None):
        self.s, self.gl = settings, gl
        self.progress = progress or (lambda msg: None)
        self.results: dict[tuple[str, int, str], dict] = {}
        self._loaded = None

    def _load(self, mesh: str, size: int):
        import phong
        key = (mesh, size)
        if self._loaded and self._loaded[0] == key:
            return self._loaded[1:]
        self.close()
        scene = bench_scene(mesh, size)
        t0 = time.perf_counter()
        renderer = phong.Renderer(scene, backend_name=self.s.backend)
        t1 = time.perf_counter()
        glmesh = self.gl.upload(scene)
        self._loaded = (key, renderer, glmesh, t1 - t0)
        return self._loaded[1:]

    def case(self, mesh: str, size: int, shading: str, memory: bool = True) -> dict:
        key = (mesh, size, shading)
        if key in self.results:
            return self.results[key]
        self.progress(f"{mesh} ({mesh_triangles(mesh):,} triangles), {size} x {size}, {shading}")
        renderer, glmesh, setup_s = self._load(mesh, size)
        frames = {"native": [], "llvmpipe": [], "llvmpipe_no_readback": []}
        passes: dict[str, list] = {}
        first = {}
        last = {}

        def native_frame():
            t0 = time.perf_counter()
            f = renderer.render(shading, "classic")
            img = f.image
            return img, time.perf_counter() - t0, f

        # The sides alternate, the order flipping every frame (N L L N N L ...). Each frame starts
        # after a short pause: a thread pool that has just finished spins for a few milliseconds
        # (Dr.Jit's and llvmpipe's alike) and, on few cores, slows whichever side runs next.
        for i in range(self.s.warmup + self.s.frames):
            sides = ("native", "llvmpipe") if i % 2 == 0 else ("llvmpipe", "native")
            for side in sides:
                if self.s.pause:
                    time.sleep(self.s.pause)
                if side == "native":
                    img, dt, f = native_frame()
                    first.setdefault("native", dt)
                    if i >= self.s.warmup:
                        frames["native"].append(dt)
                        for name, v in f.timings.items():
                            passes.setdefault(name, []).append(float(v))
                        stats = f.stats
                else:
                    img, dt_draw, dt = self.gl.render(glmesh, shading)
                    first.setdefault("llvmpipe", dt)
                    if i >= self.s.warmup:
                        frames["llvmpipe"].append(dt)
                        frames["llvmpipe_no_readback"].append(dt_draw)
                last[side] = img
        out = {
            "mesh": mesh, "triangles": glmesh.triangles, "size": size, "pixels": size * size,
            "shading": shading, "frames": self.s.frames, "warmup": self.s.warmup,
            "native": {"median_s": _median(frames["native"]), **_spread(frames["native"]),
                       "first_frame_s": first["native"], "frames_s": frames["native"],
                       "breakdown_s": {k: _median(v) for k, v in passes.items()},
                       "scene_setup_s": setup_s,   # phong.Renderer(scene): geometry + upload, once
                       "fragments": int(stats.get("fragments", 0)),
                       "screen_triangles": int(stats.get("screen_triangles", 0))},
            "llvmpipe": {"median_s": _median(frames["llvmpipe"]), **_spread(frames["llvmpipe"]),
                         "median_no_readback_s": _median(frames["llvmpipe_no_readback"]),
                         "first_frame_s": first["llvmpipe"], "frames_s": frames["llvmpipe"],
                         "frames_no_readback_s": frames["llvmpipe_no_readback"]},
        }
        out["ratio"] = out["native"]["median_s"] / out["llvmpipe"]["median_s"]
        out["ratio_no_readback"] = out["native"]["median_s"] / out["llvmpipe"]["median_no_readback_s"]
        out["image"] = compare_images(last["native"], last["llvmpipe"])
        if memory:
            out["native"]["memory"] = memory_probe(lambda: renderer.render(shading, "classic"), self.s.backend)
            out["llvmpipe"]["memory"] = {k: v for k, v in memory_probe(lambda: self.gl.render(glmesh, shading),
                                                                       self.s.backend).items()
                                         if not k.startswith("drjit")}
        self.results[key] = out
        return out

    def close(self):
        if self._loaded:
            self.gl.release(self._loaded[2])
            self._loaded = None
            import gc
            gc.collect()


def fit_exponent(x, y) -> float:
    """The slope of log y against log x (least squares)."""
    lx, ly = np.log(np.asarray(x, dtype=np.float64)), np.log(np.asarray(y, dtype=np.float64))
    return float(np.polyfit(lx, ly, 1)[0])


def fit_scaling(x, y) -> dict:
    """t = t0 + c x^k, fitted in relative error (least squares on log t), t0 >= 0, k in [0.05, 4].

    t0 is the cost that does not grow with x (per-triangle work when x is pixels, per-pixel work
    when x is triangles); k is how the rest grows: 1 is linear. The raw log-log slope of t is
    given beside it (below 1 whenever the fixed part matters)."""
    from scipy.optimize import least_squares
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    xs = x / x.max()                      # keep c of order y

    def resid(q):
        t0, c, k = q
        return np.log(t0 + c * xs ** k) - np.log(y)

    best = None
    for t0 in (0.0, 0.5 * y.min()):
        q0 = [t0, max(y.max() - t0, 1e-9), 1.0]
        r = least_squares(resid, q0, bounds=([0.0, 1e-12, 0.05], [y.max(), 10 * y.max(), 4.0]))
        if best is None or r.cost < best.cost:
            best = r
    t0, c, k = map(float, best.x)
    pred = t0 + c * xs ** k
    return {"exponent": k, "fixed_s": t0, "variable_s_at_max": c,
            "rms_relative_error": float(np.sqrt(np.mean((pred / y - 1) ** 2))),
            "exponent_loglog": fit_exponent(x, y), "exponent_loglog_upper": fit_exponent(x[-2:], y[-2:])}


def _scaling_entry(points, x_key):
    xs = [p[x_key] for p in points]
    entry = {"points": points}
    for side in ("native", "llvmpipe"):
        entry[f"fit_{side}"] = fit_scaling(xs, [p[f"{side}_s"] for p in points])
        entry[f"exponent_{side}"] = entry[f"fit_{side}"]["exponent"]
    return entry


def _point(c):
    return {"mesh": c["mesh"], "triangles": c["triangles"], "size": c["size"], "pixels": c["pixels"],
            "fragments": c["native"]["fragments"],
            "native_s": c["native"]["median_s"], "llvmpipe_s": c["llvmpipe"]["median_s"], "ratio": c["ratio"],
            "native_breakdown_s": c["native"]["breakdown_s"],
            "native_peak_rss_mib": c["native"].get("memory", {}).get("peak_rss_mib"),
            "native_drjit_watermark_mib": c["native"].get("memory", {}).get("drjit_watermark_mib")}


def run_bench(settings: Settings, progress=None) -> dict:
    """All measurements as one JSON-ready dict (raises BenchError when llvmpipe cannot run)."""
    import drjit as dr
    import phong
    gl = Llvmpipe(settings.libegl)
    try:
        phong.backend.types_for(settings.backend)
        bench = Bench(settings, gl, progress)
        cases = []
        for mesh in settings.meshes:
            for shading in SHADINGS:
                cases.append(bench.case(mesh, settings.size, shading))
        scaling = None
        if settings.scaling:
            px = [bench.case(settings.scaling_fixed_mesh, size, "phong") for size in settings.scaling_sizes]
            tri = [bench.case(mesh, settings.size, "phong") for mesh in settings.scaling_meshes]
            scaling = {"shading": "phong",
                       "pixels": dict(_scaling_entry([_point(c) for c in px], "pixels"),
                                      fixed_mesh=settings.scaling_fixed_mesh,
                                      fixed_triangles=mesh_triangles(settings.scaling_fixed_mesh)),
                       "triangles": dict(_scaling_entry([_point(c) for c in tri], "triangles"),
                                         fixed_size=settings.size)}
        bench.close()
    finally:
        gl_info = {"renderer": gl.renderer, "version": gl.version, "threads": gl.threads}
        gl.close()
    ratios = {s: {c["mesh"]: c["ratio"] for c in cases if c["shading"] == s} for s in SHADINGS}
    heaviest = max(bench.results.values(), key=lambda c: c["native"]["memory"]["peak_rss_mib"])
    first = max(bench.results.values(), key=lambda c: c["native"]["first_frame_s"])
    return {
        "settings": {"size": settings.size, "frames": settings.frames, "warmup": settings.warmup,
                     "pause": settings.pause,
                     "meshes": list(settings.meshes), "quick": settings.quick, "backend": settings.backend,
                     "model": "classic", "statistic": "median",
                     "timing": {"native": "wall time of phong.Renderer(scene).render(shading, 'classic') "
                                          "returning the image as numpy",
                                "llvmpipe": "clear + draw + ctx.finish() + read of the RGBA32F framebuffer "
                                            "into numpy (rows flipped); no_readback: without the read",
                                "order": "native and llvmpipe alternated frame by frame, order flipped every "
                                         "frame, `pause` seconds idle before each frame"}},
        "environment": {"llvmpipe": gl_info, "drjit": dr.__version__, "drjit_threads": int(dr.thread_count()),
                        "phong": phong.__version__, "python": platform.python_version(),
                        "machine": platform.machine(), "cpus": os.cpu_count(), "processor": _cpu_name()},
        "ratios": ratios,
        "cases": cases,
        "scaling": scaling,
        "memory": {"native_peak_rss_mib": heaviest["native"]["memory"]["peak_rss_mib"],
                   "native_drjit_watermark_mib": heaviest["native"]["memory"]["drjit_watermark_mib"],
                   "case": {"mesh": heaviest["mesh"], "triangles": heaviest["triangles"], "size": heaviest["size"],
                            "shading": heaviest["shading"]}},
        "first_frame": {"native_max_s": first["native"]["first_frame_s"], "mesh": first["mesh"],
                        "size": first["size"], "shading": first["shading"],
                        "note": "the first frame of a shading after phong.Renderer(scene): tracing plus kernel "
                                "compilation, or the load from Dr.Jit's kernel cache when it is warm"},
    }


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


# --------------------------------------------------------------------------- output

def _ms(x):
    return f"{1e3 * x:.2f}" if x is not None else "-"


def print_report(res: dict, console=None):
    from rich.console import Console
    from rich.table import Table
    console = console or Console(width=None if sys.stdout.isatty() else 160, markup=False, highlight=False)
    st, env = res["settings"], res["environment"]
    console.print(f"phong-validate bench: native (Dr.Jit {env['drjit']}, {st['backend']}, "
                  f"{env['drjit_threads']} threads) against {env['llvmpipe']['renderer']} "
                  f"({env['llvmpipe']['version']}, threads {env['llvmpipe']['threads']}) on {env['processor']}")
    console.print(f"{st['size']} x {st['size']}, classic Phong model, back faces culled; medians of "
                  f"{st['frames']} frames after {st['warmup']} warm-up frames, the two sides alternated "
                  f"frame by frame, {1e3 * st['pause']:.0f} ms idle before each frame")
    t = Table(title="time per frame (ms) and native / llvmpipe", title_justify="left")
    for col in ("mesh", "triangles", "shading", "native", "(p25-p75)", "llvmpipe", "(p25-p75) ", "llvmpipe draw",
                "ratio", "ratio (draw)", "mean |d|", "max |d|", "> 1/255"):
        t.add_column(col, justify="left" if col in ("mesh", "shading") else "right")
    for c in res["cases"]:
        im = c["image"]
        n, g = c["native"], c["llvmpipe"]
        t.add_row(c["mesh"], f"{c['triangles']:,}", c["shading"], _ms(n["median_s"]),
                  f"{_ms(n['p25_s'])}-{_ms(n['p75_s'])}", _ms(g["median_s"]), f"{_ms(g['p25_s'])}-{_ms(g['p75_s'])}",
                  _ms(g["median_no_readback_s"]),
                  f"{c['ratio']:.2f}", f"{c['ratio_no_readback']:.2f}", f"{im['mean_abs']:.2e}",
                  f"{im['max_abs']:.3f}", f"{100 * im['share_over_1_255']:.3f}%")
    console.print(t)
    console.print("llvmpipe: clear + draw + finish + read-back into numpy; 'draw': without the read-back. "
                  "|d|: absolute difference of the two images in linear radiance; > 1/255: share of pixels "
                  "whose sRGB display values differ by more than 1/255.")
    b = Table(title="native per-pass breakdown (ms, medians), first frame and peak memory of one frame",
              title_justify="left")
    keys = [k for k in PASSES if any(k in c["native"]["breakdown_s"] for c in res["cases"])]
    for col in ("mesh", "shading", *keys, "wall", "first frame", "fragments", "peak RSS MiB",
                "RSS over before", "Dr.Jit peak MiB"):
        b.add_column(col, justify="left" if col in ("mesh", "shading") else "right")
    for c in res["cases"]:
        n = c["native"]
        m = n.get("memory", {})
        b.add_row(c["mesh"], c["shading"], *(_ms(n["breakdown_s"].get(k)) for k in keys), _ms(n["median_s"]),
                  _ms(n["first_frame_s"]), f"{n['fragments']:,}", f"{m.get('peak_rss_mib', 0):.0f}",
                  f"{m.get('peak_rss_over_before_mib', 0):.0f}", f"{m.get('drjit_watermark_mib', 0):.0f}")
    console.print(b)
    sc = res.get("scaling")
    if sc:
        for axis, label in (("pixels", f"time against pixels ({sc['pixels']['fixed_triangles']:,} triangles, "
                                       f"Phong shading)"),
                            ("triangles", f"time against triangles ({sc['triangles']['fixed_size']}^2 pixels, "
                                          f"Phong shading)")):
            e = sc[axis]
            s = Table(title=label, title_justify="left")
            for col in ("size", "triangles", "fragments", "native ms", "vertex+setup", "fragments+shade",
                        "llvmpipe ms", "ratio", "peak RSS MiB", "Dr.Jit peak MiB"):
                s.add_column(col, justify="right")
            for p in e["points"]:
                bd = p["native_breakdown_s"]
                s.add_row(f"{p['size']}^2", f"{p['triangles']:,}", f"{p['fragments']:,}", _ms(p["native_s"]),
                          _ms(bd.get("vertex", 0) + bd.get("setup", 0)),
                          _ms(bd.get("fragments", 0) + bd.get("shade", 0)),
                          _ms(p["llvmpipe_s"]), f"{p['ratio']:.2f}",
                          f"{p['native_peak_rss_mib']:.0f}" if p["native_peak_rss_mib"] else "-",
                          f"{p['native_drjit_watermark_mib']:.0f}" if p["native_drjit_watermark_mib"] else "-")
            console.print(s)
            for side in ("native", "llvmpipe"):
                f = e[f"fit_{side}"]
                console.print(f"  {side}: t = {_ms(f['fixed_s'])} ms + {_ms(f['variable_s_at_max'])} ms x "
                              f"({axis} / {max(p[axis] for p in e['points']):,})^{f['exponent']:.2f}  "
                              f"(fitted exponent {f['exponent']:.2f}, 1 = linear; rms error "
                              f"{100 * f['rms_relative_error']:.1f}%; raw log-log slope "
                              f"{f['exponent_loglog']:.2f}, {f['exponent_loglog_upper']:.2f} over the last two points)",
                              markup=False, highlight=False)
    console.print(summary(res))


def summary(res: dict) -> str:
    """The answers in words."""
    lines = []
    for s in SHADINGS:
        r = res["ratios"][s]
        lines.append(f"native / llvmpipe, {s}: " + ", ".join(f"{m} {v:.2f}" for m, v in r.items()))
    worst = max(res["cases"], key=lambda c: c["image"]["share_over_1_255"])
    mean = max(c["image"]["mean_abs"] for c in res["cases"])
    mx = max(c["image"]["max_abs"] for c in res["cases"])
    lines.append(f"images: largest mean |difference| {mean:.2e}, largest max |difference| {mx:.3f} (linear); "
                 f"at most {100 * worst['image']['share_over_1_255']:.3f}% of pixels differ by more than 1/255 "
                 f"on display ({worst['mesh']}, {worst['shading']}): "
                 + ("the two rasterizers agree" if worst["image"]["share_over_1_255"] < 0.01
                    else "the two rasterizers DISAGREE"))
    m = res["memory"]
    lines.append(f"native peak memory of one frame: {m['native_peak_rss_mib']:.0f} MiB process RSS (the whole "
                 f"process, llvmpipe's buffers included), {m['native_drjit_watermark_mib']:.0f} MiB of Dr.Jit arrays "
                 f"({m['case']['mesh']}, {m['case']['triangles']:,} triangles, {m['case']['size']}^2, "
                 f"{m['case']['shading']})")
    ff = res["first_frame"]
    lines.append(f"slowest first frame of a shading: {1e3 * ff['native_max_s']:.0f} ms ({ff['mesh']}, "
                 f"{ff['size']}^2, {ff['shading']}; tracing + kernel compilation or kernel-cache load)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- command line

def _int_at_least(lo: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected {what}, got {v}")
        return v
    return parse


_positive_int = _int_at_least(1, "a positive integer")
_count = _int_at_least(0, "a non-negative integer")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``phong-validate bench``."""
    parser.add_argument("--quick", action="store_true",
                        help="small sizes for tests and CI (96 px, icospheres of 320 and 1,280 triangles, "
                             "3 frames)")
    parser.add_argument("--frames", type=_positive_int, metavar="N",
                        help=f"timed frames per case, medians reported (default {FULL.frames}; quick {QUICK.frames})")
    parser.add_argument("--warmup", type=_count, metavar="N",
                        help=f"untimed frames first (default {FULL.warmup}; quick {QUICK.warmup})")
    parser.add_argument("--size", type=_positive_int, metavar="PX",
                        help=f"image width = height (default {FULL.size}; quick {QUICK.size})")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON")
    parser.add_argument("--no-scaling", action="store_true", help="skip the scaling tables")
    parser.add_argument("--backend", choices=("llvm", "cuda"), default="llvm", help="the native Dr.Jit backend")
    parser.add_argument("--libegl", metavar="LIB",
                        help="the EGL library to load (default: the system's libEGL; "
                             "GLCONTEXT_LINUX_LIBEGL overrides)")


def settings_from(args) -> Settings:
    s = QUICK if args.quick else FULL
    if getattr(args, "frames", None):
        s = replace(s, frames=args.frames)
    if getattr(args, "warmup", None) is not None:
        s = replace(s, warmup=args.warmup)
    if getattr(args, "size", None):
        s = replace(s, size=args.size)
    return replace(s, scaling=not getattr(args, "no_scaling", False), backend=getattr(args, "backend", "llvm"),
                   libegl=getattr(args, "libegl", None))


def _write_json(path: Path, data: dict):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1, allow_nan=False)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def run(args) -> int:
    """``phong-validate bench``: 0 when done, 2 when llvmpipe (or the native backend) cannot run."""
    prog = "phong-validate bench"
    try:
        settings = settings_from(args)
        from phong.backend import BackendError
        progress = (lambda msg: print(f"  {msg}", file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
        try:
            res = run_bench(settings, progress)
        except BackendError as e:
            raise BenchError(str(e)) from None
        if args.json:
            _write_json(Path(args.json), res)
        print_report(res)
        if args.json:
            print(f"results written to {args.json}")
        return 0
    except BenchError as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="phong-validate bench",
                                     description="The native renderer's speed against Mesa's llvmpipe.")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
