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

Beside the two renderers, in the same run:

- the memory floor: the machine's bandwidth as a large numpy copy sees it (``copy_bandwidth``,
  bytes copied per second, each read once and written once), and per case the time moving the
  frame's bytes once would take, ``floor = W H (12 + 8) bytes / bandwidth`` (the float RGB image
  and one 8-byte visibility key per pixel; llvmpipe's RGBA32F colour and 32-bit depth are 20
  bytes a pixel too), with native's ratio to it, and the floor target: that ratio at or below
  FLOOR_TARGET (5) in every case of 1024 x 1024 pixels or more (``floor_min_pixels``; below, the
  fixed cost rules), with each case above it and the passes its time goes to;
- textured cases: ``quad-tex2048`` (the quad with a 2048 x 2048 RGB texture as its diffuse colour,
  bilinear, repeat) and ``icosphere-6-tex1024`` (the 81,920-triangle icosphere, UV-mapped by
  longitude / latitude, a 1024 x 1024 texture): native's Dr.Jit ``Texture2f`` against a GLSL
  ``sampler2D`` with GL_LINEAR over the same float32 texels, the diffuse term times the texel on
  both sides (phong.shading.textured), images compared as the other cases';
- sizes: the cases at 96 x 96, 256 x 256, 1024 x 1024 and 3840 x 2160 (``sizes``), each with its
  ratio; the scaling tables and the memory case at ``size`` (1024);
- the fixed cost of a frame, per size and shading: both sides drawing the EMPTY frame (the quad
  behind the camera: nothing on screen), beside every case of that size, with what native's
  frame launches (``kernel_launches``: Dr.Jit's kernel history, by kind);
- frozen against traced: at every size, the EMPTY frame and the quad in each shading, a Renderer
  with frozen pixel passes (phong.frozen, the default) and one with ``freeze=False``, alternated;
- the user's path (``user_path``): the bench's icosphere from a shuffled PLY file, as a user loads
  a mesh, against the primitive, alternated (``ply_over_bench``: 1 is the bench measuring what
  users get);
- the target: every case at or below TARGET_RATIO (0.5) times llvmpipe, said case by case, with the
  time native is over it (native - 0.5 x llvmpipe) and that size's fixed cost where it is missed;
- first frames of the suite's scenes (``suite_first_frames``): with Dr.Jit's kernel cache warm
  (each scene rendered once before), ``phong.Renderer(scene)`` with its geometry built from the
  scene file again, its first frame (shadow maps built) and its next frames (maps kept), at the
  scene's own size and settings; the limit is FIRST_FRAME_LIMIT_S (0.5 s) for setup + first frame;
- the memory case (``memory_case``): a 1,310,720-triangle icosphere (subdivisions 8, the first
  above a million) at the bench's size, from scene to second frame, its process peak RSS against
  MEMORY_LIMIT_MIB (2 GiB).

Without moderngl, EGL or llvmpipe the command says what to install and exits 2.
"""
from __future__ import annotations

import dataclasses
import functools
import gc
import os
import platform
import resource
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import colour
import drjit as dr
import numpy as np
import trimesh
from PIL import Image
from rich.console import Console
from rich.table import Table
from scipy.optimize import least_squares

import phong
from phong import geometry, textures
from phong.scene import Ambient, Camera, Material, Object, PointLight, RenderSettings, Scene
from validation.machine import cpu_name
from validation.perf.llvmpipe import Llvmpipe
from validation.timings import median, quartiles

SHADINGS = ("flat", "gouraud", "phong")
PASSES = ("vertex", "setup", "fragments", "shade", "resolve", "total")
SUITE = Path(__file__).resolve().parents[2] / "scenes"   # the standard suite
TARGET_RATIO = 0.5             # native / llvmpipe, every case
FIRST_FRAME_LIMIT_S = 0.5      # Renderer(scene) + first frame, warm kernel cache, every suite scene
MEMORY_LIMIT_MIB = 2048        # process peak RSS of the memory case
FRAME_BYTES_PER_PIXEL = 12 + 8  # float RGB + one 8-byte visibility key
FLOOR_TARGET = 5.0             # native / memory floor, every case


@dataclass(frozen=True)
class BenchSettings:
    """What one benchmark run measures."""
    size: int = 1024                  # the scaling tables' and the memory case's size
    sizes: tuple = ((96, 96), (256, 256), (1024, 1024), (3840, 2160))   # (width, height) of the cases
    frames: int = 20
    warmup: int = 3
    pause: float = 0.02      # seconds of idle before every frame (see Bench.case)
    meshes: tuple = ("icosphere-5", "icosphere-6", "icosphere-7", "quad", "quad-tex2048", "icosphere-6-tex1024")
    scaling_sizes: tuple = (256, 362, 512, 724, 1024, 1448, 2048)       # at scaling_fixed_mesh
    scaling_fixed_mesh: str = "icosphere-6"
    scaling_meshes: tuple = ("icosphere-4", "icosphere-5", "icosphere-6", "icosphere-7", "icosphere-8")
    scaling: bool = True
    quick: bool = False
    backend: str = "llvm"
    libegl: str | None = None
    suite: tuple | None = None        # scene files whose first frames are timed; None: every scene of SUITE
    memory_mesh: str | None = "icosphere-8"   # the memory case's mesh (None: skipped)
    bandwidth_mib: int = 512          # the numpy copy that measures the memory bandwidth
    freeze_meshes: tuple = ("empty", "quad")   # frozen against traced pixel passes, at every size
    user_mesh: str | None = "icosphere-7"      # the user's path: this icosphere from a shuffled PLY file
    floor_min_pixels: int = 1024 * 1024        # the floor target judges the cases of at least these pixels


FULL = BenchSettings()
QUICK = BenchSettings(size=96, sizes=((96, 96),), frames=3, warmup=1, pause=0.002,
                 meshes=("icosphere-2", "icosphere-3", "quad", "quad-tex256", "icosphere-3-tex64"),
                 scaling_sizes=(32, 48, 64, 96, 128), scaling_fixed_mesh="icosphere-3",
                 scaling_meshes=("icosphere-0", "icosphere-1", "icosphere-2", "icosphere-3", "icosphere-4"),
                 quick=True, suite=("sphere-point.toml", "mesh-knot.toml"), memory_mesh="icosphere-4",
                 user_mesh="icosphere-3", floor_min_pixels=0,
                 bandwidth_mib=64)



# --------------------------------------------------------------------------- the scenes

EMPTY = "empty"   # the fixed cost's frame: the quad behind the camera, nothing on screen
TEXTURED = "-tex"   # "quad-tex2048": the mesh with its diffuse colour a 2048 x 2048 RGB texture, bilinear


def texture_of(mesh: str) -> tuple[str, int | None]:
    """(the mesh, the side of its texture in texels or None): "icosphere-6-tex1024" ->
    ("icosphere-6", 1024)."""
    base, sep, side = mesh.rpartition(TEXTURED)
    if sep and side.isdigit() and int(side) > 0:
        return base, int(side)
    return mesh, None


def mesh_triangles(mesh: str) -> int:
    mesh = texture_of(mesh)[0]
    if mesh in ("quad", EMPTY):
        return 2
    return 20 * 4 ** subdivisions_of(mesh)


def subdivisions_of(mesh: str) -> int:
    name, _, s = texture_of(mesh)[0].partition("-")
    if name != "icosphere" or not s.isdigit():
        raise ValueError(f"unknown bench mesh {mesh!r}; expected icosphere-<subdivisions> or quad, "
                         f"either with -tex<texels> for a texture")
    return int(s)


def texture_image(side: int) -> np.ndarray:
    """The bench's texture, (side, side, 3) uint8 sRGB: smooth colour waves across the image and a
    checker of 2 x 2-texel cells of 0.1 contrast on top, so that bilinear weights show at every
    texel; linear values about 0.05 to 0.65 (the frame stays below 1)."""
    t = (np.arange(side) + 0.5) / side
    u, v = np.meshgrid(t, t)                       # u along a row, v down the columns
    i = np.arange(side) // 2
    checker = 0.05 * (2.0 * ((i[None, :] + i[:, None]) % 2) - 1.0)
    rgb = np.stack([0.55 + 0.25 * np.sin(2 * np.pi * (3 * u + v)), 0.55 + 0.25 * np.cos(2 * np.pi * 5 * v),
                    0.55 + 0.25 * np.sin(2 * np.pi * (2 * u - 4 * v))], axis=-1) + checker[..., None]
    return np.round(255.0 * np.clip(rgb, 0.0, 1.0)).astype(np.uint8)


@functools.lru_cache(maxsize=4)
def bench_texture(side: int):
    """:func:`texture_image` as a loaded phong.textures.TextureMap (bilinear, repeat, sRGB): written
    to a PNG file and read back as a scene's texture is (its texels stay in phong.textures' cache;
    the file is removed)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"bench-texture-{side}.png"
        Image.fromarray(texture_image(side)).save(path, compress_level=1)
        return textures.load(path, filter="bilinear", wrap="repeat")


def bench_scene(mesh: str, size: int, height: int | None = None):
    """The benchmark frame, ``size`` x ``height`` (default square): an icosphere of radius 1 (about
    half the image's height), a 2-triangle quad that covers the whole image, or (EMPTY) that quad
    behind the camera: a frame with nothing on screen, the fixed cost of a frame. One point light
    and a little ambient light, classic model. A mesh named ``...-tex<N>`` (:func:`texture_of`) has
    its diffuse colour an N x N RGB texture (:func:`bench_texture`, bilinear, repeat): the quad's
    uv spans the texture once, the icosphere's is its longitude / latitude (phong.uv).

    Values stay below 1, so the display transform of the image comparison does not clip."""
    height = height or size
    aspect = max(size / height, 1.0)
    mesh, side = texture_of(mesh)
    cam = Camera(eye=(0.0, 0.0, 3.5), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0,
                 width=size, height=height)
    mat = Material(name="plastic", bsdf="phong", diffuse=(0.6, 0.35, 0.2), specular=(0.35, 0.35, 0.35),
                   exponent=40.0, ambient=(0.6, 0.35, 0.2))
    if side:   # kd is the texel: the material's colour is the texture's mean (as the loader makes it)
        tex = bench_texture(side)
        mat = dataclasses.replace(mat, diffuse=tex.mean, diffuse_map=tex)
    if mesh in ("quad", EMPTY):
        # the image spans +-3.5 tan(20 deg) = +-1.27 vertically at z = 0 (aspect times that across):
        # a 2.6 m square, as wide as the image, covers it; EMPTY puts it 6.5 m behind the eye
        centre = (0.0, 0.0, 10.0) if mesh == EMPTY else (0.0, 0.0, 0.0)
        obj = Object(shape="plane", material="plastic", normal=(0.0, 0.0, 1.0), size=(2.6 * aspect, 2.6),
                     subdivisions=0, center=centre)
    else:
        obj = Object(shape="sphere", material="plastic", radius=1.0, subdivisions=subdivisions_of(mesh))
    name = f"bench-{mesh}" + (f"{TEXTURED}{side}" if side else "")
    return Scene(name=name, camera=cam, materials=(mat,), objects=(obj,),
                 lights=(PointLight(position=(2.0, 2.5, 3.0), intensity=(0.9, 0.9, 0.9)),),
                 ambient=Ambient(radiance=(0.05, 0.05, 0.05)),
                 render=RenderSettings(shading="phong", model="classic", supersample=1),
                 description="phong-validate bench")


# --------------------------------------------------------------------------- measurements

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
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def memory_probe(frame_fn, backend: str = "llvm") -> dict:
    """Peak memory of one call of ``frame_fn``: the process RSS high-water mark (reset before the
    frame where Linux allows it, else the lifetime peak) and, for the native side, Dr.Jit's
    allocator watermark (arrays alive at the peak, the scene's included; its cache excluded)."""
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


def kernel_launches(frame_fn) -> dict:
    """What one call of ``frame_fn`` launches, by Dr.Jit's kernel history: the count of each kind
    (JIT kernels, compactions, prefix sums, reductions, memsets, copies back to the host), and
    their total; the launches of a small frame are most of its fixed cost."""
    dr.eval()
    dr.sync_thread()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()                  # drops what came before
        frame_fn()
        history = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    kinds: dict[str, int] = {}
    for entry in history:
        kind = str(entry.get("type", "?")).rsplit(".", 1)[-1]
        kinds[kind] = kinds.get(kind, 0) + 1
    return {"total": sum(kinds.values()), "by_kind": dict(sorted(kinds.items()))}


def copy_bandwidth(mib: int = 512, repeats: int = 5) -> dict:
    """Bytes a large numpy copy moves per second (each byte read once and written once, one core):
    the memory bandwidth the floor is measured against. The median of ``repeats`` copies."""
    src = np.ones(mib * 2 ** 20 // 4, dtype=np.float32)
    dst = np.empty_like(src)
    np.copyto(dst, src)          # the pages touched once before timing
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        times.append(time.perf_counter() - t0)
    t = median(times)
    return {"bytes": int(src.nbytes), "seconds": t, "bytes_per_s": src.nbytes / t, "repeats": repeats,
            "statistic": "median", "what": "np.copyto of a float32 array, bytes copied per second"}


def floor_of(size: int, bandwidth: dict, native_s: float, height: int | None = None) -> dict:
    """The time moving a size x height (default square) frame's bytes once takes at ``bandwidth``,
    and native's ratio."""
    nbytes = size * (height or size) * FRAME_BYTES_PER_PIXEL
    floor_s = nbytes / bandwidth["bytes_per_s"]
    return {"bytes": nbytes, "seconds": floor_s, "native_over_floor": native_s / floor_s,
            "meets_target": native_s / floor_s <= FLOOR_TARGET}


def floor_target(cases: list, min_pixels: int = 0) -> dict:
    """Native / memory floor at or below FLOOR_TARGET in every case of at least ``min_pixels``
    pixels (below, a frame's fixed cost, not its bytes, is the bound: 96 x 96's floor is 15 us);
    for each case above it, where its time goes (native's per-pass medians, the largest first)
    and its time over FLOOR_TARGET floors."""
    timed = [c for c in cases if c.get("floor") and c["pixels"] >= min_pixels]
    missed = []
    for c in timed:
        if c["floor"]["meets_target"]:
            continue
        passes = {k: v for k, v in c["native"]["breakdown_s"].items() if k != "total"}
        missed.append({"mesh": c["mesh"], "shading": c["shading"], "width": c["width"], "height": c["height"],
                       "triangles": c["triangles"], "native_over_floor": c["floor"]["native_over_floor"],
                       "over_s": c["native"]["median_s"] - FLOOR_TARGET * c["floor"]["seconds"],
                       "passes_s": dict(sorted(passes.items(), key=lambda kv: -kv[1]))})
    return {"ratio": FLOOR_TARGET, "min_pixels": min_pixels, "met": bool(timed) and not missed, "cases": len(timed),
            "missed": missed}


def suite_files(names) -> list[Path]:
    """The suite's scene files: every one of SUITE, or those named (relative to SUITE or paths)."""
    if names is None:
        return sorted(SUITE.glob("*.toml"))
    return [Path(n) if Path(n).is_file() else SUITE / n for n in names]


def suite_first_frames(paths, backend: str = "llvm", progress=None, nexts: int = 3) -> list[dict]:
    """Per scene, with Dr.Jit's kernel cache warm (the scene rendered once first): the seconds of
    ``phong.Renderer(scene)`` with the geometry built from the file again, of its first frame (its
    shadow maps built) and the median of ``nexts`` next frames (maps kept), at the scene's own
    size, shading, model and supersampling."""
    rows = []
    for path in paths:
        scene = phong.load_scene(path)
        if progress:
            progress(f"first frame: {scene.name}")
        phong.Renderer(scene, backend).render()          # tracing and kernels: the cache is warm now
        geometry.clear_cache()
        gc.collect()
        t0 = time.perf_counter()
        r = phong.Renderer(scene, backend)
        t1 = time.perf_counter()
        first = r.render()
        t2 = time.perf_counter()
        times = []
        for _ in range(nexts):
            t = time.perf_counter()
            r.render()
            times.append(time.perf_counter() - t)
        st = first.stats
        rows.append({"scene": scene.name, "file": str(path), "triangles": int(st["triangles"]),
                     "width": int(st["width"]), "height": int(st["height"]), "shading": st["shading"],
                     "model": st["model"], "supersample": int(st["supersample"]), "shadow_maps": st["shadow_maps"],
                     "setup_s": t1 - t0, "first_frame_s": t2 - t1, "shadow_build_s": first.timings.get("shadows"),
                     "first_total_s": t2 - t0, "next_frame_s": median(times),
                     "under_limit": (t2 - t0) < FIRST_FRAME_LIMIT_S})
    return rows


def memory_case(mesh: str, size: int, backend: str = "llvm") -> dict:
    """A scene of ``mesh`` at ``size``^2 from nothing to its second frame (Phong shading): the
    process's peak RSS over it (its high-water mark reset first where Linux allows) and Dr.Jit's
    allocator watermark, with the seconds of each step."""
    scene = bench_scene(mesh, size)
    geometry.clear_cache()
    gc.collect()
    dr.flush_malloc_cache()
    reset = _reset_peak_rss()
    before = _status_kib("VmRSS") or 0
    jb = dr.JitBackend.LLVM if backend == "llvm" else dr.JitBackend.CUDA
    dr.detail.malloc_clear_statistics()
    t0 = time.perf_counter()
    r = phong.Renderer(scene, backend)
    t1 = time.perf_counter()
    first = r.render("phong", "classic")
    t2 = time.perf_counter()
    r.render("phong", "classic")
    t3 = time.perf_counter()
    peak = (_status_kib("VmHWM") if reset else None) or _maxrss_kib()
    out = {"mesh": mesh, "triangles": int(first.stats["triangles"]), "size": size, "shading": "phong",
           "setup_s": t1 - t0, "first_frame_s": t2 - t1, "next_frame_s": t3 - t2,
           "peak_rss_mib": peak / 1024.0, "rss_before_mib": before / 1024.0,
           "peak_rss_scope": "scene to second frame" if reset else "process lifetime",
           "drjit_watermark_mib": dr.detail.malloc_watermark(jb) / 2 ** 20, "limit_mib": MEMORY_LIMIT_MIB}
    out["under_limit"] = out["peak_rss_mib"] < MEMORY_LIMIT_MIB
    del r, first
    geometry.clear_cache()
    gc.collect()
    return out


def compare_images(native: np.ndarray, gl: np.ndarray) -> dict:
    """Mean / max absolute difference (linear radiance, over pixels and channels) and the share of
    pixels whose display values (sRGB OETF of clip(L, 0, 1), phong.image's transform without the
    8-bit rounding) differ by more than 1/255 in some channel."""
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


def _min_and_quartiles(xs) -> dict:
    """Minimum and quartiles of frame times (the spread shows how noisy the machine was)."""
    q25, q75 = quartiles(xs)
    return {"min_s": float(min(xs)), "p25_s": q25, "p75_s": q75}


class Bench:
    """Runs the cases; keeps one native Renderer and one GL mesh per (mesh, size) at a time."""

    def __init__(self, settings: BenchSettings, gl: Llvmpipe, progress=None, bandwidth: dict | None = None):
        self.s, self.gl = settings, gl
        self.bandwidth = bandwidth
        self.progress = progress or (lambda msg: None)
        self.results: dict[tuple[str, int, str], dict] = {}
        self._loaded = None

    def _load(self, mesh: str, size: int, height: int):
        key = (mesh, size, height)
        if self._loaded and self._loaded[0] == key:
            return self._loaded[1:]
        self.close()
        scene = bench_scene(mesh, size, height)
        t0 = time.perf_counter()
        renderer = phong.Renderer(scene, backend_name=self.s.backend)
        t1 = time.perf_counter()
        glmesh = self.gl.upload(scene)
        self._loaded = (key, renderer, glmesh, t1 - t0)
        return self._loaded[1:]

    def case(self, mesh: str, size: int, shading: str, memory: bool = True, height: int | None = None) -> dict:
        """One mesh at ``size`` x ``height`` (default square) in one shading: both sides' frames."""
        height = height or size
        key = (mesh, size, shading) if height == size else (mesh, size, height, shading)
        if key in self.results:
            return self.results[key]
        self.progress(f"{mesh} ({mesh_triangles(mesh):,} triangles), {size} x {height}, {shading}")
        renderer, glmesh, setup_s = self._load(mesh, size, height)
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
            "mesh": mesh, "triangles": glmesh.triangles, "size": size, "width": size, "height": height,
            "pixels": size * height,
            "shading": shading, "frames": self.s.frames, "warmup": self.s.warmup,
            "native": {"median_s": median(frames["native"]), **_min_and_quartiles(frames["native"]),
                       "first_frame_s": first["native"], "frames_s": frames["native"],
                       "breakdown_s": {k: median(v) for k, v in passes.items()},
                       "scene_setup_s": setup_s,   # phong.Renderer(scene): geometry + upload, once
                       "fragments": int(stats.get("fragments", 0)),
                       "screen_triangles": int(stats.get("screen_triangles", 0))},
            "llvmpipe": {"median_s": median(frames["llvmpipe"]), **_min_and_quartiles(frames["llvmpipe"]),
                         "median_no_readback_s": median(frames["llvmpipe_no_readback"]),
                         "first_frame_s": first["llvmpipe"], "frames_s": frames["llvmpipe"],
                         "frames_no_readback_s": frames["llvmpipe_no_readback"]},
        }
        out["ratio"] = out["native"]["median_s"] / out["llvmpipe"]["median_s"]
        out["ratio_no_readback"] = out["native"]["median_s"] / out["llvmpipe"]["median_no_readback_s"]
        out["meets_target"] = out["ratio"] <= TARGET_RATIO
        if self.bandwidth:
            out["floor"] = floor_of(size, self.bandwidth, out["native"]["median_s"], height)
        out["image"] = compare_images(last["native"], last["llvmpipe"])
        if mesh == EMPTY:
            out["native"]["launches"] = kernel_launches(lambda: renderer.render(shading, "classic"))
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
            gc.collect()


def size_name(width: int, height: int) -> str:
    return f"{width}x{height}"


def fixed_cost(case: dict) -> dict:
    """The EMPTY case as a fixed cost: each side's median frame with nothing on screen."""
    return {"width": case["width"], "height": case["height"], "shading": case["shading"],
            "native_s": case["native"]["median_s"], "llvmpipe_s": case["llvmpipe"]["median_s"],
            "native_breakdown_s": case["native"]["breakdown_s"], "ratio": case["ratio"],
            "native_launches": case["native"].get("launches")}


def with_fixed_cost(case: dict, fixed: list) -> dict:
    """``case`` with its size's and shading's fixed cost (``fixed``: fixed_cost rows) and, against
    the target, the time native is over TARGET_RATIO x llvmpipe (negative: under it)."""
    row = next(f for f in fixed if (f["width"], f["height"], f["shading"]) ==
               (case["width"], case["height"], case["shading"]))
    case["fixed_cost_s"] = row["native_s"]
    case["over_fixed_s"] = case["native"]["median_s"] - row["native_s"]
    case["over_target_s"] = case["native"]["median_s"] - TARGET_RATIO * case["llvmpipe"]["median_s"]
    return case


def freeze_ab(mesh: str, width: int, height: int, frames: int, warmup: int, backend: str = "llvm") -> list[dict]:
    """Per shading: the median frame of a Renderer with frozen pixel passes (phong.frozen) and of
    one that traces them every frame, the two alternated frame by frame (the order flipping)."""
    scene = bench_scene(mesh, width, height)
    on, off = phong.Renderer(scene, backend, freeze=True), phong.Renderer(scene, backend, freeze=False)
    rows = []
    for shading in SHADINGS:
        times = {True: [], False: []}
        for i in range(warmup + frames):
            for r in (on, off) if i % 2 == 0 else (off, on):
                t0 = time.perf_counter()
                r.render(shading, "classic")
                if i >= warmup:
                    times[r.freeze].append(time.perf_counter() - t0)
        frozen, traced = median(times[True]), median(times[False])
        rows.append({"mesh": mesh, "width": width, "height": height, "shading": shading, "frames": frames,
                     "frozen_s": frozen, "traced_s": traced, "saved_s": traced - frozen})
    return rows


def user_path(mesh: str, size: int, frames: int, warmup: int, pause: float, backend: str = "llvm") -> dict:
    """The user's path against the bench's: ``mesh`` (an icosphere) written to a PLY file with its
    vertices and triangles shuffled (a file's order owes nothing to the image), loaded as a
    ``shape = "mesh"`` object, against the bench's primitive, both ``phong.Renderer(scene).render(
    "phong", "classic")`` at ``size``^2, alternated frame by frame after ``pause`` seconds of idle."""
    p, f, _ = geometry.sphere(1.0, subdivisions_of(mesh))
    rng = np.random.default_rng(1)
    vp = rng.permutation(len(p))
    faces = np.argsort(vp)[f[rng.permutation(len(f))]]
    bench = bench_scene(mesh, size)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{mesh}.ply"
        trimesh.Trimesh(p[vp], faces, process=False).export(path)
        user = dataclasses.replace(bench, objects=(Object(shape="mesh", material="plastic", file=path),))
        renderers = {"bench": phong.Renderer(bench, backend), "ply": phong.Renderer(user, backend)}
    times = {k: [] for k in renderers}
    for i in range(warmup + frames):
        for k in ("bench", "ply") if i % 2 == 0 else ("ply", "bench"):
            if pause:
                time.sleep(pause)
            t0 = time.perf_counter()
            renderers[k].render("phong", "classic")
            if i >= warmup:
                times[k].append(time.perf_counter() - t0)
    b, u = median(times["bench"]), median(times["ply"])
    return {"mesh": mesh, "triangles": mesh_triangles(mesh), "size": size, "frames": frames,
            "bench_s": b, "ply_s": u, "ply_over_bench": u / b}


def fit_exponent(x, y) -> float:
    """The slope of log y against log x (least squares)."""
    lx, ly = np.log(np.asarray(x, dtype=np.float64)), np.log(np.asarray(y, dtype=np.float64))
    return float(np.polyfit(lx, ly, 1)[0])


def fit_scaling(x, y) -> dict:
    """t = t0 + c x^k, fitted in relative error (least squares on log t), t0 >= 0, k in [0.05, 4].

    t0 is the cost that does not grow with x (per-triangle work when x is pixels, per-pixel work
    when x is triangles); k is how the rest grows: 1 is linear. The raw log-log slope of t is
    given beside it (below 1 whenever the fixed part matters)."""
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


def run_bench(settings: BenchSettings, progress=None) -> dict:
    """All measurements as one JSON-ready dict (raises BenchError when llvmpipe cannot run)."""
    gl = Llvmpipe(settings.libegl)
    try:
        phong.backend.types_for(settings.backend)
        bandwidth = copy_bandwidth(settings.bandwidth_mib)
        bench = Bench(settings, gl, progress, bandwidth)
        cases, fixed, freeze = [], [], []
        for width, height in settings.sizes:
            for mesh in settings.freeze_meshes:
                if progress:
                    progress(f"frozen and traced passes: {mesh}, {width} x {height}")
                freeze += freeze_ab(mesh, width, height, settings.frames, settings.warmup, settings.backend)
            for shading in SHADINGS:
                fixed.append(fixed_cost(bench.case(EMPTY, width, shading, memory=False, height=height)))
            for mesh in settings.meshes:
                for shading in SHADINGS:
                    cases.append(with_fixed_cost(bench.case(mesh, width, shading, height=height), fixed))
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
        user = (user_path(settings.user_mesh, settings.size, settings.frames, settings.warmup, settings.pause,
                          settings.backend) if settings.user_mesh else None)
        suite = suite_first_frames(suite_files(settings.suite), settings.backend, progress)
        memory_big = (memory_case(settings.memory_mesh, settings.size, settings.backend)
                      if settings.memory_mesh else None)
    finally:
        gl_info = {"renderer": gl.renderer, "version": gl.version, "threads": gl.threads}
        gl.close()
    by_size = {size_name(w, h): {s: {c["mesh"]: c["ratio"] for c in cases if c["shading"] == s
                                     and (c["width"], c["height"]) == (w, h)} for s in SHADINGS}
               for w, h in settings.sizes}
    main = (settings.size, settings.size) if (settings.size, settings.size) in settings.sizes else settings.sizes[-1]
    ratios = by_size[size_name(*main)]
    worst = max(cases, key=lambda c: c["ratio"])
    heaviest = max((c for c in bench.results.values() if "memory" in c["native"]),
                   key=lambda c: c["native"]["memory"]["peak_rss_mib"])
    first = max(bench.results.values(), key=lambda c: c["native"]["first_frame_s"])
    return {
        "settings": {"size": settings.size, "sizes": [list(wh) for wh in settings.sizes],
                     "frames": settings.frames, "warmup": settings.warmup,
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
                        "machine": platform.machine(), "cpus": os.cpu_count(), "processor": cpu_name() or "?"},
        "ratios": ratios,
        "ratios_size": size_name(*main),
        "ratios_by_size": by_size,
        "fixed_cost": fixed,
        "freeze": freeze,
        "user_path": user,
        "target": {"ratio": TARGET_RATIO, "met": all(c["meets_target"] for c in cases),
                   "worst": {"mesh": worst["mesh"], "shading": worst["shading"], "ratio": worst["ratio"],
                             "width": worst["width"], "height": worst["height"],
                             "over_target_s": worst.get("over_target_s"), "fixed_cost_s": worst.get("fixed_cost_s")},
                   "missed": [{"mesh": c["mesh"], "shading": c["shading"], "width": c["width"], "height": c["height"],
                               "ratio": c["ratio"], "over_target_s": c.get("over_target_s"),
                               "fixed_cost_s": c.get("fixed_cost_s")} for c in cases if not c["meets_target"]]},
        "bandwidth": bandwidth,
        "floor_target": floor_target(cases, settings.floor_min_pixels),
        "cases": cases,
        "scaling": scaling,
        "suite_first_frames": {"limit_s": FIRST_FRAME_LIMIT_S, "scenes": suite,
                               "max_first_total_s": max((r["first_total_s"] for r in suite), default=None),
                               "all_under_limit": all(r["under_limit"] for r in suite)},
        "memory_case": memory_big,
        "memory": {"native_peak_rss_mib": heaviest["native"]["memory"]["peak_rss_mib"],
                   "native_drjit_watermark_mib": heaviest["native"]["memory"]["drjit_watermark_mib"],
                   "case": {"mesh": heaviest["mesh"], "triangles": heaviest["triangles"], "size": heaviest["size"],
                            "shading": heaviest["shading"]}},
        "first_frame": {"native_max_s": first["native"]["first_frame_s"], "mesh": first["mesh"],
                        "size": first["size"], "shading": first["shading"],
                        "note": "the first frame of a shading after phong.Renderer(scene): tracing plus kernel "
                                "compilation, or the load from Dr.Jit's kernel cache when it is warm"},
    }


# --------------------------------------------------------------------------- output

def _size(c: dict) -> str:
    return f"{c.get('width', c.get('size'))}x{c.get('height', c.get('size'))}"


def _ms(x):
    return f"{1e3 * x:.2f}" if x is not None else "-"


def print_report(res: dict, console=None):
    console = console or Console(width=None if sys.stdout.isatty() else 160, markup=False, highlight=False)
    st, env = res["settings"], res["environment"]
    console.print(f"phong-validate bench: native (Dr.Jit {env['drjit']}, {st['backend']}, "
                  f"{env['drjit_threads']} threads) against {env['llvmpipe']['renderer']} "
                  f"({env['llvmpipe']['version']}, threads {env['llvmpipe']['threads']}) on {env['processor']}")
    sizes = ", ".join(f"{w} x {h}" for w, h in st.get("sizes", [(st["size"], st["size"])]))
    console.print(f"{sizes}, classic Phong model, back faces culled; medians of "
                  f"{st['frames']} frames after {st['warmup']} warm-up frames, the two sides alternated "
                  f"frame by frame, {1e3 * st['pause']:.0f} ms idle before each frame")
    t = Table(title="time per frame (ms) and native / llvmpipe", title_justify="left")
    for col in ("size", "mesh", "triangles", "shading", "native", "(p25-p75)", "llvmpipe", "(p25-p75) ",
                "llvmpipe draw", "ratio", "ratio (draw)", "mean |d|", "max |d|", "> 1/255"):
        t.add_column(col, justify="left" if col in ("mesh", "shading") else "right")
    for c in res["cases"]:
        im = c["image"]
        n, g = c["native"], c["llvmpipe"]
        t.add_row(_size(c), c["mesh"], f"{c['triangles']:,}", c["shading"], _ms(n["median_s"]),
                  f"{_ms(n['p25_s'])}-{_ms(n['p75_s'])}", _ms(g["median_s"]), f"{_ms(g['p25_s'])}-{_ms(g['p75_s'])}",
                  _ms(g["median_no_readback_s"]),
                  f"{c['ratio']:.2f}", f"{c['ratio_no_readback']:.2f}", f"{im['mean_abs']:.2e}",
                  f"{im['max_abs']:.3f}", f"{100 * im['share_over_1_255']:.3f}%")
    console.print(t)
    console.print("llvmpipe: clear + draw + finish + read-back into numpy; 'draw': without the read-back. "
                  "|d|: absolute difference of the two images in linear radiance; > 1/255: share of pixels "
                  "whose sRGB display values differ by more than 1/255.")
    _print_targets(res, console)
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
    _print_first_frames(res, console)
    console.print(summary(res))


def _print_targets(res: dict, console):
    bw = res.get("bandwidth")
    t = Table(title=f"against the target (native <= {TARGET_RATIO} x llvmpipe) and the memory floor",
              title_justify="left")
    for col in ("size", "mesh", "shading", "native ms", "llvmpipe ms", "ratio", f"<= {TARGET_RATIO}",
                "over target ms", "fixed ms", "floor ms", "native / floor"):
        t.add_column(col, justify="left" if col in ("mesh", "shading") else "right")
    for c in res["cases"]:
        fl = c.get("floor") or {}
        t.add_row(_size(c), c["mesh"], c["shading"], _ms(c["native"]["median_s"]), _ms(c["llvmpipe"]["median_s"]),
                  f"{c['ratio']:.2f}", "yes" if c["meets_target"] else "NO", _ms(c.get("over_target_s")),
                  _ms(c.get("fixed_cost_s")), _ms(fl.get("seconds")), f"{fl['native_over_floor']:.1f}" if fl else "-")
    console.print(t)
    console.print(f"over target: native - {TARGET_RATIO} x llvmpipe, the time left to cut (negative: under the "
                  f"target); fixed: native's frame of the same size and shading with nothing on screen")
    if res.get("freeze"):
        z = Table(title="native, frozen pixel passes against traced ones (alternated frame by frame), ms",
                  title_justify="left")
        for col in ("size", "mesh", "shading", "frozen", "traced", "saved"):
            z.add_column(col, justify="left" if col in ("mesh", "shading") else "right")
        for r in res["freeze"]:
            z.add_row(_size(r), r["mesh"], r["shading"], _ms(r["frozen_s"]), _ms(r["traced_s"]), _ms(r["saved_s"]))
        console.print(z)
    u = res.get("user_path")
    if u:
        console.print(f"the user's path: {u['triangles']:,} triangles from a shuffled PLY file against the bench's "
                      f"icosphere, {u['size']}^2, Phong: {_ms(u['ply_s'])} ms against {_ms(u['bench_s'])} ms "
                      f"(x {u['ply_over_bench']:.2f})")
    if res.get("fixed_cost"):
        f = Table(title="the fixed cost of a frame: nothing on screen (the quad behind the camera), ms",
                  title_justify="left")
        for col in ("size", "shading", "native", "llvmpipe", "ratio", "native vertex", "native setup", "native shade",
                    "native launches"):
            f.add_column(col, justify="left" if col in ("shading", "native launches") else "right")
        for r in res["fixed_cost"]:
            bd, la = r["native_breakdown_s"], r.get("native_launches") or {}
            f.add_row(_size(r), r["shading"], _ms(r["native_s"]), _ms(r["llvmpipe_s"]), f"{r['ratio']:.2f}",
                      _ms(bd.get("vertex")), _ms(bd.get("setup")), _ms(bd.get("shade")),
                      f"{la.get('total', '-')}: " + ", ".join(f"{k} {v}" for k, v in la.get("by_kind", {}).items()))
        console.print(f)
        console.print("native launches: what one such frame launches (Dr.Jit's kernel history): JIT kernels, "
                      "compactions, prefix sums (BlockPrefixReduce), reductions, copies to the host (Memcpy)")
    if bw:
        console.print(f"memory bandwidth: {bw['bytes_per_s'] / 1e9:.1f} GB/s copied ({bw['what']}, "
                      f"{bw['bytes'] / 2 ** 20:.0f} MiB, median of {bw['repeats']}); floor: the frame's "
                      f"{FRAME_BYTES_PER_PIXEL} bytes a pixel (float RGB + an 8-byte visibility key) moved once "
                      f"at that rate")


def _print_first_frames(res: dict, console):
    ff = res.get("suite_first_frames")
    if ff and ff["scenes"]:
        t = Table(title=f"suite first frames, kernel cache warm (limit {1e3 * ff['limit_s']:.0f} ms for "
                        f"setup + first frame)", title_justify="left")
        for col in ("scene", "triangles", "size", "shading", "k", "setup", "first frame", "shadow build",
                    "setup + first", "next frame", "maps"):
            t.add_column(col, justify="left" if col in ("scene", "shading", "maps") else "right")
        for r in ff["scenes"]:
            t.add_row(r["scene"], f"{r['triangles']:,}", f"{r['width']}x{r['height']}",
                      f"{r['shading']}/{r['model']}", str(r["supersample"]), _ms(r["setup_s"]),
                      _ms(r["first_frame_s"]), _ms(r["shadow_build_s"]), _ms(r["first_total_s"]),
                      _ms(r["next_frame_s"]), r["shadow_maps"])
        console.print(t)
        console.print("ms; setup: phong.Renderer(scene) with its geometry built from the file again; first "
                      "frame: tracing, kernels from the warm cache, shadow maps built; next frame: maps kept "
                      "(median of 3)")
    m = res.get("memory_case")
    if m:
        console.print(f"memory case: {m['triangles']:,} triangles at {m['size']}^2 ({m['mesh']}, Phong): "
                      f"process peak RSS {m['peak_rss_mib']:.0f} MiB ({m['peak_rss_scope']}; "
                      f"{m['rss_before_mib']:.0f} MiB before), Dr.Jit arrays {m['drjit_watermark_mib']:.0f} MiB; "
                      f"setup {1e3 * m['setup_s']:.0f} ms, first frame {1e3 * m['first_frame_s']:.0f} ms, next "
                      f"{1e3 * m['next_frame_s']:.0f} ms")


def summary(res: dict) -> str:
    """The answers in words."""
    lines = []
    for size, ratios in res.get("ratios_by_size", {"": res["ratios"]}).items():
        for s in SHADINGS:
            lines.append(f"native / llvmpipe{', ' + size if size else ''}, {s}: "
                         + ", ".join(f"{m} {v:.2f}" for m, v in ratios[s].items()))
    for r in res.get("fixed_cost", []):
        if r["shading"] == "phong":
            lines.append(f"fixed cost of a frame (nothing on screen), {_size(r)}, phong: native "
                         f"{_ms(r['native_s'])} ms, llvmpipe {_ms(r['llvmpipe_s'])} ms")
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
    tg = res.get("target")
    if tg:
        w = tg["worst"]
        lines.append(f"target native <= {tg['ratio']} x llvmpipe in every case: {'met' if tg['met'] else 'NOT met'} "
                     f"(highest ratio {w['ratio']:.2f}: {w['mesh']}, {w['shading']}"
                     f"{', ' + _size(w) if 'width' in w else ''})")
        for m in tg.get("missed", []):
            if m.get("over_target_s") is not None:
                lines.append(f"  missed: {m['mesh']}, {m['shading']}, {_size(m)}: {_ms(m['over_target_s'])} ms over "
                             f"the target; the frame's fixed cost (nothing on screen) is {_ms(m['fixed_cost_s'])} ms")
    floors = [c["floor"]["native_over_floor"] for c in res["cases"] if c.get("floor")]
    if floors:
        lines.append(f"native / memory floor: {min(floors):.1f} to {max(floors):.1f} "
                     f"(1 = moving the frame's bytes once)")
    ft = res.get("floor_target")
    if ft and ft["cases"]:
        lines.append(f"native / memory floor <= {ft['ratio']:g} in every case"
                     f"{' of ' + format(ft['min_pixels'], ',') + ' pixels or more' if ft['min_pixels'] else ''}: "
                     f"{'met' if ft['met'] else 'NOT met'} ({ft['cases'] - len(ft['missed'])} of {ft['cases']})")
        for m in ft["missed"]:
            spent = ", ".join(f"{k} {_ms(v)}" for k, v in list(m["passes_s"].items())[:3])
            lines.append(f"  above: {m['mesh']}, {m['shading']}, {_size(m)}: x {m['native_over_floor']:.1f}, "
                         f"{_ms(m['over_s'])} ms over; the time goes to {spent} ms")
    sf = res.get("suite_first_frames")
    if sf and sf["scenes"]:
        slow = max(sf["scenes"], key=lambda r: r["first_total_s"])
        lines.append(f"suite first frames (kernel cache warm, setup + first frame): at most "
                     f"{1e3 * slow['first_total_s']:.0f} ms ({slow['scene']}); under {1e3 * sf['limit_s']:.0f} ms "
                     f"for every scene: {'yes' if sf['all_under_limit'] else 'NO'}")
    m = res.get("memory_case")
    if m:
        lines.append(f"{m['triangles']:,} triangles at {m['size']}^2: process peak RSS {m['peak_rss_mib']:.0f} MiB, "
                     f"under {m['limit_mib']} MiB: {'yes' if m['under_limit'] else 'NO'}")
    return "\n".join(lines)
