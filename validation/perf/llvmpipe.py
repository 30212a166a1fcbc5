"""The llvmpipe side of the bench: the same frame through Mesa's CPU rasterizer (OpenGL 4.3 core,
headless EGL, moderngl), with GLSL shaders of the classic Phong model that mirror phong/shading.py:
flat draws unshared vertices whose ``flat`` varying carries the centroid colour, Gouraud computes
the model in the vertex shader, Phong in the fragment shader with the face normal fetched by
``gl_PrimitiveID``. The framebuffer is RGBA32F (linear radiance) with a 24-bit depth buffer, back
faces culled; rows are flipped on read-back so that row 0 is the top, as phong's.

:func:`render` is a second, independent rasterizer for the ladder (``phong-validate run SCENE
--renderer llvmpipe=validation.perf.llvmpipe:render``, validation.ladder.external): any scene,
Phong shading with the *physical* model (the normalized modified Phong BRDF, the counterpart of
the ladder's step 4, so that its image is comparable to Mitsuba with the phong BRDF with no fitted
scale), written in GLSL from the formulas alone:

    L = ka La + sum_i [kd / pi + ks (alpha + 2) / (2 pi) max(0, r . b)^alpha] E_i max(0, n . s_i)

with E_i of a point light I / d^2, of a spot light I f(theta) / d^2 (f linear in the angle between
beam and cutoff), of a directional light its irradiance, and of each of an area light's N samples
L (A / N) max(0, cos theta_e) / d^2 (the scene's own N sample points, phong.lights.area_samples:
the scene format defines them). Surfaces are one-sided (nothing where n . b <= 0), a light below a
triangle's plane does not reach it, the interpolated normal falls back to the face normal where it
vanishes. The triangles are the scene's (phong.geometry.scene_geometry, the ones Mitsuba gets).
Each pixel is the box filter over k x k samples (the frame is drawn at k W x k H and averaged;
k = the ladder's default, 8, or the scene's [render] supersample if more), the pixel average that
Mitsuba's box-filtered film records. No shadows: a scene that calls for them gets a warning, and
its report shows where the unshadowed image diverges.
"""
from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from phong import camera as camera_mod
from phong import effects as phong_effects
from phong import geometry, textures
from phong import lights as phong_lights
from phong.materials import phong_params
from phong.scene import AreaLight, DirectionalLight, SpotLight, one_line
from validation.errors import BenchError
from validation.ladder.settings import DEFAULT_SUPERSAMPLE

MODERNGL_HINT = ("the llvmpipe side needs moderngl: install the bench extra, "
                 "pip install 'phong-validation[bench]' (or pip install moderngl)")
EGL_HINT = ("install Mesa's EGL and llvmpipe: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri")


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


# A diffuse texture (the bench's textured cases): kd x the texel at the sample, bilinear or
# nearest through a sampler2D (GL_LINEAR / GL_NEAREST, no mipmaps, the texture's wrap), the texels
# the native renderer looks up (float32 linear RGB, row 0 the image's top at t = 0, so uv is (s, t)
# as it is). The model is split as phong.shading.textured splits it: the diffuse term carries the
# texel; ambient and specular do not. Gouraud interpolates the two parts and applies the texel per
# fragment; flat takes the centroid's parts and the texel at the fragment.
_TERMS_GLSL = """
uniform vec3 light_x;
uniform vec3 light_I;
uniform vec3 ambient;
uniform vec3 kd;        // per texel: the material's kd over the texture's mean (phong.textures.per_texel)
uniform vec3 ks;
uniform float alpha;

// the classic model's terms at p: rest = ambient + specular, diffuse = kd Ii max(0, n . s)
void classic_terms(vec3 p, vec3 n, vec3 ng, vec3 b, out vec3 rest, out vec3 diffuse) {
    rest = vec3(0.0);
    diffuse = vec3(0.0);
    if (dot(n, b) <= 0.0) return;                    // one-sided
    vec3 v = light_x - p;
    float d = max(length(v), 1e-7);
    vec3 s = v / d;
    float nds = dot(n, s);
    rest = ambient;
    if (nds > 0.0 && dot(ng, s) > 0.0) {
        vec3 r = 2.0 * nds * n - s;
        float rb = clamp(dot(r, b), 0.0, 1.0);
        float lobe = rb > 0.0 ? pow(max(rb, 1e-30), alpha) : 0.0;
        diffuse = kd * light_I * nds;
        rest += ks * light_I * lobe;
    }
}

vec3 unit(vec3 v, vec3 fallback) {
    float l = length(v);
    return l > 1e-12 ? v / l : fallback;
}
"""

_TEXEL_GLSL = """
uniform sampler2D kd_map;
smooth in vec2 v_uv;
out vec4 f_color;
vec4 textured(vec3 rest, vec3 diffuse) {
    return vec4(max(rest + diffuse * texture(kd_map, v_uv).rgb, vec3(0.0)), 1.0);
}
"""

GLSL_TEXTURED = {
    "flat": (
        _HEAD + _CAMERA_GLSL + _TERMS_GLSL + """
in vec3 in_p;
in vec3 in_c;
in vec3 in_ng;
in vec2 in_uv;
flat out vec3 v_rest;
flat out vec3 v_diffuse;
smooth out vec2 v_uv;
void main() {
    gl_Position = to_clip(in_p);
    classic_terms(in_c, in_ng, in_ng, unit(-in_c, in_ng), v_rest, v_diffuse);
    v_uv = in_uv;
}
""",
        _HEAD + _TEXEL_GLSL + """
flat in vec3 v_rest;
flat in vec3 v_diffuse;
void main() { f_color = textured(v_rest, v_diffuse); }
"""),
    "gouraud": (
        _HEAD + _CAMERA_GLSL + _TERMS_GLSL + """
in vec3 in_p;
in vec3 in_n;
in vec2 in_uv;
smooth out vec3 v_rest;
smooth out vec3 v_diffuse;
smooth out vec2 v_uv;
void main() {
    gl_Position = to_clip(in_p);
    classic_terms(in_p, in_n, in_n, unit(-in_p, in_n), v_rest, v_diffuse);
    v_uv = in_uv;
}
""",
        _HEAD + _TEXEL_GLSL + """
smooth in vec3 v_rest;
smooth in vec3 v_diffuse;
void main() { f_color = textured(v_rest, v_diffuse); }
"""),
    "phong": (
        _HEAD + _CAMERA_GLSL + """
in vec3 in_p;
in vec3 in_n;
in vec2 in_uv;
smooth out vec3 v_p;
smooth out vec3 v_n;
smooth out vec2 v_uv;
void main() {
    gl_Position = to_clip(in_p);
    v_p = in_p;
    v_n = in_n;
    v_uv = in_uv;
}
""",
        _HEAD + _TERMS_GLSL + _TEXEL_GLSL + """
layout(std430, binding = 0) readonly buffer FaceNormals { vec4 face_ng[]; };
smooth in vec3 v_p;
smooth in vec3 v_n;
void main() {
    vec3 ng = face_ng[gl_PrimitiveID].xyz;
    vec3 rest, diffuse;
    classic_terms(v_p, unit(v_n, ng), ng, normalize(-v_p), rest, diffuse);
    f_color = textured(rest, diffuse);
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
    uv: np.ndarray | None = None   # (V, 2) float32, where the material's diffuse colour is a texture
    texture: object = None         # its phong.textures.TextureMap

    @property
    def triangles(self) -> int:
        return int(self.faces.shape[0])


def _diffuse_texture(material):
    """The material's diffuse texture (phong.textures.TextureMap) or None; a ValueError where
    another slot is textured (the bench's GL side draws diffuse textures only)."""
    slot = textures.slots(material)
    others = [name for name in ("specular", "ambient") if slot[name] is not None
              and not (name == "ambient" and material.ambient is None)]
    if others or (material.ambient is None and slot["diffuse"] is not None):
        raise ValueError("the llvmpipe side draws a diffuse texture only, with the material's ambient given")
    return slot["diffuse"]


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
            raise BenchError(f"cannot create a headless EGL OpenGL 4.3 context ({one_line(str(e))}); "
                             f"{EGL_HINT}") from None
        info = self.ctx.info
        self.renderer = str(info.get("GL_RENDERER", "?"))
        self.version = str(info.get("GL_VERSION", "?"))
        if "llvmpipe" not in self.renderer.lower():
            self.ctx.release()
            raise BenchError(f"the EGL context renders on {self.renderer!r}, not Mesa's llvmpipe; {EGL_HINT}; "
                             "with GLVND pick Mesa: __EGL_VENDOR_LIBRARY_FILENAMES="
                             "/usr/share/glvnd/egl_vendor.d/50_mesa.json")
        self.programs = {s: self.ctx.program(vertex_shader=vs, fragment_shader=fs) for s, (vs, fs) in GLSL.items()}
        self.textured_programs = {s: self.ctx.program(vertex_shader=vs, fragment_shader=fs)
                                  for s, (vs, fs) in GLSL_TEXTURED.items()}
        self.ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.ctx.front_face = "ccw"
        self.ctx.cull_face = "back"
        self.fbos: dict[tuple[int, int], object] = {}

    @property
    def threads(self) -> str:
        return os.environ.get("LP_NUM_THREADS", f"default ({os.cpu_count()} CPUs)")

    def upload(self, scene) -> GLMesh:
        """The scene's exact triangles (phong.geometry.scene_geometry), eye-relative float32."""
        from phong import camera as camera_mod
        from phong import geometry
        from phong.materials import phong_params
        from phong.scene import PointLight
        geo = geometry.scene_geometry(scene)
        if len(scene.materials) != 1 or len(scene.lights) != 1 or not isinstance(scene.lights[0], PointLight):
            raise ValueError("the llvmpipe side draws one material under one point light")
        if scene.camera.ortho:
            raise ValueError("the llvmpipe side draws a pinhole camera, not an orthographic one")
        eye = np.asarray(scene.camera.eye, dtype=np.float64)
        rel = np.ascontiguousarray(geo.positions - eye, dtype=np.float32)
        material = scene.materials[0]
        texture = _diffuse_texture(material)
        m = textures.per_texel(phong_params(material), material)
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
        uv = np.ascontiguousarray(geo.uv, dtype=np.float32) if texture is not None else None
        return GLMesh(scene, rel, np.ascontiguousarray(geo.normals, dtype=np.float32),
                      np.ascontiguousarray(geo.faces, dtype=np.uint32), uniforms, uv=uv, texture=texture)

    def _vao(self, mesh: GLMesh, shading: str):
        if shading in mesh.vaos:
            return mesh.vaos[shading]
        ctx, prog = self.ctx, self._program(mesh, shading)
        p = mesh.positions[mesh.faces]                      # (F, 3, 3) float32, as phong.shading
        ng = _unit_rows(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
        uv = mesh.uv is not None
        if uv and "texture" not in mesh.objects:
            mesh.objects["texture"] = [self._texture(mesh.texture)]
        if shading == "flat":
            # unshared vertices: every corner carries its triangle's centroid and face normal
            c = ((p[:, 0] + p[:, 1] + p[:, 2]) * np.float32(1.0 / 3.0)).astype(np.float32)
            parts = [p, np.repeat(c[:, None], 3, 1), np.repeat(ng[:, None], 3, 1)]
            parts += [mesh.uv[mesh.faces]] if uv else []
            data = np.concatenate(parts, axis=2)
            vbo = ctx.buffer(np.ascontiguousarray(data, dtype=np.float32).tobytes())
            layout = ("3f 3f 3f 2f", "in_p", "in_c", "in_ng", "in_uv") if uv else ("3f 3f 3f", "in_p", "in_c", "in_ng")
            vao = ctx.vertex_array(prog, [(vbo, *layout)])
            mesh.objects[shading] = [vbo]
        else:
            key = "shared"
            if key not in mesh.objects:
                parts = [mesh.positions, mesh.normals] + ([mesh.uv] if uv else [])
                vbo = ctx.buffer(np.ascontiguousarray(np.concatenate(parts, 1), dtype=np.float32).tobytes())
                ibo = ctx.buffer(mesh.faces.tobytes())
                mesh.objects[key] = [vbo, ibo]
            vbo, ibo = mesh.objects[key]
            layout = ("3f 3f 2f", "in_p", "in_n", "in_uv") if uv else ("3f 3f", "in_p", "in_n")
            vao = ctx.vertex_array(prog, [(vbo, *layout)], index_buffer=ibo, index_element_size=4)
            if shading == "phong":
                ng4 = np.concatenate([ng, np.zeros((ng.shape[0], 1), np.float32)], 1)   # std430 vec4
                mesh.objects["phong"] = [ctx.buffer(np.ascontiguousarray(ng4).tobytes())]
        mesh.vaos[shading] = vao
        return vao

    def _program(self, mesh: GLMesh, shading: str):
        return (self.textured_programs if mesh.uv is not None else self.programs)[shading]

    def _texture(self, tex):
        """The texture's texels (phong.textures.texels: float32 linear RGB, row 0 the image's top)
        as an RGB32F texture with its filter and wrap, no mipmaps."""
        texels = textures.texels(tex)
        h, w = texels.shape[:2]
        t = self.ctx.texture((w, h), 3, np.ascontiguousarray(texels, dtype=np.float32).tobytes(), dtype="f4")
        f = self.mgl.LINEAR if tex.filter == "bilinear" else self.mgl.NEAREST
        t.filter = (f, f)
        if tex.wrap not in ("repeat", "clamp"):
            raise ValueError(f"the llvmpipe side wraps textures by repeat or clamp, not {tex.wrap!r}")
        t.repeat_x = t.repeat_y = tex.wrap == "repeat"        # GL_REPEAT, else GL_CLAMP_TO_EDGE
        return t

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
        prog = self._program(mesh, shading)
        for name, value in mesh.uniforms.items():
            if name in prog:
                prog[name].value = value
        if mesh.uv is not None:
            mesh.objects["texture"][0].use(location=0)
            prog["kd_map"].value = 0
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
        for p in (*self.programs.values(), *self.textured_programs.values()):
            p.release()
        self.ctx.release()


# --------------------------------------------------------------------------- any scene, physical model

_PHYSICAL_FS = _HEAD + """
layout(std430, binding = 0) readonly buffer Faces { vec4 face[]; };        // xyz unit face normal, w object
layout(std430, binding = 1) readonly buffer Materials { vec4 mat[]; };     // per object: (ka, alpha), kd, ks
layout(std430, binding = 2) readonly buffer Lights { vec4 light[]; };      // per light: 4 rows, _light_rows
uniform int n_lights;
uniform vec3 La;
uniform int use_ambient;
uniform int use_specular;
smooth in vec3 v_p;
smooth in vec3 v_n;
out vec4 f_color;
const float INV_PI = 0.31830988618379067;

vec3 unit(vec3 v, vec3 fallback) {
    float l = length(v);
    return l > 1e-12 ? v / l : fallback;
}

// max(0, r . b)^alpha, the base clamped to [0, 1], 0 where r . b <= 0 (also for alpha = 0)
float lobe(vec3 r, vec3 b, float alpha) {
    float rb = clamp(dot(r, b), 0.0, 1.0);
    return rb > 0.0 ? pow(max(rb, 1e-30), alpha) : 0.0;
}

void main() {
    vec4 f = face[gl_PrimitiveID];
    vec3 ng = f.xyz;
    int o = int(f.w + 0.5);
    vec3 ka = mat[3 * o].xyz, kd = mat[3 * o + 1].xyz, ks = mat[3 * o + 2].xyz;
    float alpha = mat[3 * o].w;
    vec3 n = unit(v_n, ng);
    vec3 b = normalize(-v_p);                      // the eye is the origin
    if (dot(n, b) <= 0.0) { f_color = vec4(0.0, 0.0, 0.0, 1.0); return; }   // one-sided
    vec3 L = use_ambient != 0 ? ka * La : vec3(0.0);
    for (int i = 0; i < n_lights; ++i) {
        vec4 x = light[4 * i], e = light[4 * i + 1], a = light[4 * i + 2], c = light[4 * i + 3];
        int type = int(x.w + 0.5);                 // 0 point, 1 spot, 2 directional, 3 area sample
        vec3 s, E;
        if (type == 2) {
            s = x.xyz;                             // -direction
            E = e.xyz;
        } else {
            vec3 v = x.xyz - v_p;
            float d = max(length(v), 1e-7);
            s = v / d;
            E = e.xyz / (d * d);
            if (type == 1) {                       // a.xyz unit axis; c.x cutoff, c.y beam (radians)
                float theta = atan(length(cross(a.xyz, -s)), dot(a.xyz, -s));
                E *= c.x - c.y <= 1e-9 ? (theta <= c.x ? 1.0 : 0.0) : clamp((c.x - theta) / (c.x - c.y), 0.0, 1.0);
            } else if (type == 3) {                // e = L A / N; a.xyz the emitting side's normal
                E *= max(dot(a.xyz, -s), 0.0);
            }
        }
        float nds = dot(n, s);
        if (!(nds > 0.0 && dot(ng, s) > 0.0)) continue;
        L += kd * (INV_PI * nds) * E;
        if (use_specular != 0) {
            vec3 r = 2.0 * nds * n - s;
            L += ks * ((alpha + 2.0) * (0.5 * INV_PI) * lobe(r, b, alpha) * nds) * E;
        }
    }
    f_color = vec4(max(L, vec3(0.0)), 1.0);
}
"""


def _rows(*vectors) -> np.ndarray:
    """std430 rows: each value padded to a vec4."""
    out = np.zeros((len(vectors), 4), np.float32)
    for i, v in enumerate(vectors):
        v = np.atleast_1d(np.asarray(v, np.float64))
        out[i, :v.size] = v
    return out


def _light_rows(scene, eye) -> np.ndarray:
    """Four vec4 rows per light (per sample of an area light): (x, type), (E, 0), (axis, 0), (cutoff, beam)."""
    rows = []
    for h in scene.lights:
        if isinstance(h, DirectionalLight):
            rows.append(_rows((*np.negative(h.direction), 2), h.irradiance, 0, 0))
        elif isinstance(h, SpotLight):
            axis = np.subtract(h.target, h.position)
            rows.append(_rows((*np.subtract(h.position, eye), 1), h.intensity, axis / np.linalg.norm(axis),
                              (math.radians(h.cutoff), math.radians(h.beam))))
        elif isinstance(h, AreaLight):
            q = phong_lights.area_samples(h, eye)
            e = np.asarray(h.radiance, np.float64) * (h.area / q.shape[0])
            for qj in q:
                rows.append(_rows((*qj, 3), e, h.normal, 0))
        else:
            rows.append(_rows((*np.subtract(h.position, eye), 0), h.intensity, 0, 0))
    return np.concatenate(rows) if rows else np.zeros((4, 4), np.float32)


_CONTEXT: list = []


def _context() -> "Llvmpipe":
    """One headless context per process, made on first use (BenchError when EGL / llvmpipe is missing)."""
    if not _CONTEXT:
        gl = Llvmpipe()
        gl.physical = gl.ctx.program(vertex_shader=GLSL["phong"][0], fragment_shader=_PHYSICAL_FS)
        _CONTEXT.append(gl)
    return _CONTEXT[0]


def default_supersample(scene) -> int:
    """k of the box filter: the ladder's default (8) or the scene's own if more."""
    return max(DEFAULT_SUPERSAMPLE, scene.render.supersample)


def _draw(gl, scene, width: int, height: int, supersample):
    """Draw the scene at k W x k H into a float framebuffer; (its bytes, the view, k)."""
    ctx, prog = gl.ctx, gl.physical
    enabled = phong_effects.infer(scene)
    if enabled.shadows:
        warnings.warn(f"{scene.name}: validation.perf.llvmpipe.render draws no shadows, which the scene calls for",
                      RuntimeWarning, stacklevel=2)
    limit = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE", 16384))
    k = max(1, min(supersample or default_supersample(scene), limit // max(width, height)))
    geo = geometry.scene_geometry(scene)
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    rel = np.ascontiguousarray(geo.positions - eye, dtype=np.float32)
    faces = np.ascontiguousarray(geo.faces, dtype=np.uint32)
    p = rel[faces]
    ng = _unit_rows(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    face = np.concatenate([ng, geo.face_object[:, None].astype(np.float32)], 1)
    params = [phong_params(scene.material(o.material)) for o in scene.objects]
    mats = np.concatenate([_rows((*m.ka, m.alpha), m.kd, m.ks) for m in params])
    lights = _light_rows(scene, eye)
    v = camera_mod.view(scene.camera, k, width, height)
    z = (geo.positions - eye) @ v.forward
    near = max(v.near, 0.5 * float(z.min())) if z.min() > 0 else v.near
    far = max(2.0 * float(z.max()), 2.0 * near)
    uniforms = dict(cam_right=tuple(map(float, v.right)), cam_up=tuple(map(float, v.up)),
                    cam_forward=tuple(map(float, v.forward)), proj=(1.0 / v.tan_x, 1.0 / v.tan_y),
                    depth=((far + near) / (far - near), -2.0 * far * near / (far - near)),
                    n_lights=int(lights.shape[0] // 4) if scene.lights else 0,
                    La=tuple(map(float, scene.ambient.radiance)) if scene.ambient else (0.0, 0.0, 0.0),
                    use_ambient=int(enabled.ambient), use_specular=int(enabled.specular))
    for name, value in uniforms.items():
        if name in prog:
            prog[name].value = value
    objects = [ctx.buffer(np.ascontiguousarray(np.concatenate([rel, geo.normals.astype(np.float32)], 1)).tobytes()),
               ctx.buffer(faces.tobytes())]
    objects += [ctx.buffer(np.ascontiguousarray(a, dtype=np.float32).tobytes()) for a in (face, mats, lights)]
    vao = ctx.vertex_array(prog, [(objects[0], "3f 3f", "in_p", "in_n")], index_buffer=objects[1],
                           index_element_size=4)
    color = ctx.renderbuffer((v.width, v.height), components=4, dtype="f4")
    depth = ctx.depth_renderbuffer((v.width, v.height))
    fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
    try:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.disable(gl.mgl.CULL_FACE)            # one-sided shading, not culling: back faces still occlude
        for binding, buf in enumerate(objects[2:]):
            buf.bind_to_storage_buffer(binding)
        vao.render(gl.mgl.TRIANGLES)
        ctx.finish()
        data = fbo.read(components=3, dtype="f4")
    finally:
        ctx.enable(gl.mgl.CULL_FACE)
        for o in (vao, fbo, color, depth, *objects):
            o.release()
    return data, v, k


def render(scene, width: int, height: int, supersample: int | None = None) -> np.ndarray:
    """The scene through Mesa's llvmpipe: Phong shading, physical model, k x k box filter (module
    docstring); float32 (height, width, 3) linear radiance, row 0 at the top."""
    gl = _context()
    with gl.ctx:          # current on this thread: another context (the bench's) may have been made since
        data, v, k = _draw(gl, scene, width, height, supersample)
    samples = np.frombuffer(data, dtype=np.float32).reshape(v.height, v.width, 3)[::-1]
    image = samples.reshape(height, k, width, k, 3).mean(axis=(1, 3), dtype=np.float64)
    return np.ascontiguousarray(image, dtype=np.float32)
