"""Textures: an image that gives a material colour per point of a surface, looked up by its uv.

A texture is ``{ texture = "wood.png", filter = "bilinear", wrap = "repeat", raw = false }`` in a
material (``diffuse``, ``specular``, ``ambient``), read with Pillow (PNG, JPEG, ..., 8 or 16 bits a
channel; grey, grey + alpha, RGB or RGBA, alpha ignored) or OpenEXR (``.exr``, float, linear).

Parameters:

- ``texture``: the image file, relative to the scene file;
- ``filter``: ``bilinear`` (the four texels around the point, weighted by distance) or ``nearest``;
- ``wrap``: what uv outside [0, 1) reads: ``repeat`` (the fractional part), ``clamp`` (the edge
  texel) or ``mirror`` (every other tile flipped);
- ``raw``: false decodes an 8- or 16-bit image from sRGB to linear Rec. 709,

      c_linear = c / 12.92                          for c <= 0.04045
               = ((c + 0.055) / 1.055)^2.4          otherwise            (c in [0, 1]),

  true takes the numbers as they are (c in [0, 1]); an EXR is linear either way.

Orientation (Mitsuba's ``bitmap``): uv (0, 0) is the image's top-left corner, u runs along a
row (to the right), v down the columns. Meshes store trimesh's uv, whose v = 0 is the image's
bottom (OpenGL's), as (u, 1 - v), as Mitsuba's OBJ loader does. The lookup of a point is
Dr.Jit's ``Texture2f`` at position (u W, v H) in texels, texel centres at half-integers: the
function Mitsuba's ``bitmap`` evaluates, so both renderers filter and wrap alike.

An exponent map (a ``phong`` material's ``exponent = { texture = "gloss.png", range = [lo, hi] }``)
is a grey map of the Phong exponent: at a texel of grey value g (the mean of its channels,
clamped to [0, 1]; ``raw`` is true by default, the map holds numbers, not colours),

    alpha = lo + (hi - lo) g,

looked up per sample in Phong shading, at each vertex in Gouraud shading (the model is evaluated
there) and at the centroid's uv in flat shading (likewise); Mitsuba's ``bitmap`` of the same file
gives the reference's phong plugin its alpha at each hit the same way.

A tinted texture (a glTF base colour: ``baseColorFactor`` times ``baseColorTexture``) is a
texture of its own, made once: the decoded texels times the factor f (linear RGB),

    c_tinted = f c_linear,

kept in linear float32 as an EXR in the cache folder, named by the source's digest, its decoding
and f. Both renderers read that one file, so they draw exactly the same texels (Mitsuba's
``bitmap`` has no scale of its own); a white f is the texture itself, unchanged.

Images are decoded once per content (the SHA-256 of the file's bytes and ``raw``); a
:class:`TextureMap` carries that digest and the image's mean colour, which is what every part of
the harness that cannot see texels (regions, fits, the atlas) takes for the material's colour.
"""
from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .image import write_exr
from .scene import Color, SceneError

FILTERS = ("bilinear", "nearest")
WRAPS = ("repeat", "clamp", "mirror")
MAX_TEXTURE_SIZE = 16384        # texels per side
EXR_SUFFIXES = (".exr",)


@dataclass(frozen=True)
class TextureMap:
    """A material's texture: the file, how it is filtered, wrapped and decoded, and what it holds."""
    path: Path
    filter: str = "bilinear"
    wrap: str = "repeat"
    raw: bool = False
    digest: str = ""               # SHA-256 of the file's bytes
    width: int = 0
    height: int = 0
    mean: Color = (0.0, 0.0, 0.0)  # linear RGB, the mean over the texels

    @property
    def linear(self) -> bool:
        """Whether the texels are taken as they are (raw, or a float EXR)."""
        return self.raw or self.path.suffix.lower() in EXR_SUFFIXES


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB decoding curve (module docstring), c in [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def load(path, filter: str = "bilinear", wrap: str = "repeat", raw: bool = False, *, file=None,
         key: str = "") -> TextureMap:
    """Read and check the texture at ``path``; a SceneError naming ``file`` and ``key`` when it
    cannot be used (missing, unreadable, empty, too large, an unknown channel layout or bit
    depth, non-finite or negative EXR values)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SceneError(file, key, f"texture file not found: {path}") from None
    except OSError as e:
        raise SceneError(file, key, f"cannot read texture {path}: {e.strerror or e}") from None
    digest = hashlib.sha256(data).hexdigest()
    tex = TextureMap(path, filter, wrap, raw, digest)
    try:
        texels = _decoded(digest, path.suffix.lower(), tex.linear, data)
    except ValueError as e:
        raise SceneError(file, key, f"texture {path}: {e}") from None
    h, w = texels.shape[:2]
    mean = tuple(float(x) for x in texels.reshape(-1, 3).mean(0))
    return TextureMap(path, filter, wrap, raw, digest, w, h, mean)


def texels(tex: TextureMap) -> np.ndarray:
    """(H, W, 3) float32 linear RGB of a loaded texture (row 0: the image's top)."""
    return _decoded(tex.digest, tex.path.suffix.lower(), tex.linear, None)


def tinted(tex: TextureMap, factor, folder, *, file=None, key: str = "") -> TextureMap:
    """``tex`` times the linear RGB ``factor`` (module docstring): the texture itself where the
    factor is white, else the EXR ``folder/<SHA-256 of digest, decoding, factor>.exr`` (written
    once) loaded with ``tex``'s filter and wrap mode; a SceneError naming ``file`` and ``key``
    when the folder cannot be written."""
    f = tuple(float(x) for x in factor)
    if f == (1.0, 1.0, 1.0):
        return tex
    name = hashlib.sha256(f"{tex.digest} {tex.path.suffix.lower()} {tex.linear} {f!r}".encode()).hexdigest()
    out = Path(folder) / f"{name}.exr"
    if not out.is_file():
        a = texels(tex).astype(np.float64) * np.asarray(f, dtype=np.float64)
        try:
            write_exr(out, a.astype(np.float32))
        except OSError as e:
            raise SceneError(file, key, f"cannot write the tinted texture {out}: {e.strerror or e}") from None
    return load(out, tex.filter, tex.wrap, tex.raw, file=file, key=key)


_cache: dict[tuple[str, str, bool], np.ndarray] = {}
CACHE_SIZE = 64                 # decoded images kept


def _decoded(digest: str, suffix: str, linear: bool, data: bytes | None) -> np.ndarray:
    """The decoded texels of a file's content, decoded once (``data`` None: already decoded)."""
    k = (digest, suffix, linear)
    if k not in _cache:
        if data is None:
            raise ValueError("texture not loaded")
        a = _read_exr(data) if suffix in EXR_SUFFIXES else _read_image(data, linear)
        a.setflags(write=False)
        if len(_cache) >= CACHE_SIZE:
            _cache.pop(next(iter(_cache)))
        _cache[k] = a
    return _cache[k]


def _check_size(h: int, w: int) -> None:
    if h < 1 or w < 1:
        raise ValueError("the image is empty")
    if h > MAX_TEXTURE_SIZE or w > MAX_TEXTURE_SIZE:
        raise ValueError(f"{w} x {h} texels; expected at most {MAX_TEXTURE_SIZE} a side")


def _read_image(data: bytes, linear: bool) -> np.ndarray:
    """An 8- or 16-bit image through Pillow, as linear float32 RGB."""
    import io

    from PIL import Image, UnidentifiedImageError
    try:
        im = Image.open(io.BytesIO(data))
        im.load()
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise ValueError(f"not an image Pillow can read ({e})") from None
    _check_size(im.height, im.width)
    if im.mode in ("I;16", "I;16B", "I;16L", "I"):      # 16-bit grey (Pillow reads it as I;16 or I)
        a = np.asarray(im, dtype=np.float64) / 65535.0
        a = np.repeat(a[..., None], 3, axis=2)
    elif im.mode in ("L", "LA", "RGB", "RGBA", "P", "PA"):
        rgb = im.convert("RGB") if im.mode in ("P", "PA", "RGBA", "LA") else im
        a = np.asarray(rgb, dtype=np.float64) / 255.0
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
    else:
        raise ValueError(f"image mode {im.mode!r} (channels / bit depth) is not supported; expected 8- or 16-bit "
                         "grey, grey + alpha, RGB or RGBA")
    a = np.clip(a, 0.0, 1.0)
    return (a if linear else srgb_to_linear(a)).astype(np.float32)


def _read_exr(data: bytes) -> np.ndarray:
    """A float EXR (R, G, B or Y channels) through OpenEXR, linear float32 RGB."""
    import os
    import tempfile

    import OpenEXR
    fd, name = tempfile.mkstemp(suffix=".exr")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            with OpenEXR.File(name) as exr:
                channels = exr.channels()
                if "RGB" in channels:
                    a = np.asarray(channels["RGB"].pixels, dtype=np.float64)
                elif "RGBA" in channels:
                    a = np.asarray(channels["RGBA"].pixels, dtype=np.float64)[..., :3]
                elif "Y" in channels:
                    a = np.repeat(np.asarray(channels["Y"].pixels, dtype=np.float64)[..., None], 3, axis=2)
                else:
                    raise ValueError(f"EXR channels {', '.join(sorted(channels))}; expected R, G, B (or Y)")
        except ValueError:
            raise
        except Exception as e:  # noqa: BLE001 - OpenEXR raises RuntimeError and others on a broken file
            raise ValueError(f"not an EXR file OpenEXR can read ({e})") from None
    finally:
        os.unlink(name)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    _check_size(a.shape[0], a.shape[1])
    if not np.isfinite(a).all():
        raise ValueError("holds NaN or Inf texels")
    if (a < 0).any():
        raise ValueError("holds negative texels; expected non-negative linear RGB")
    return a.astype(np.float32)


# --------------------------------------------------------------------------- in a material

SLOTS = ("diffuse", "specular", "ambient")


def slots(m) -> dict:
    """Slot -> the TextureMap that multiplies its coefficient (or None) of a phong.scene.Material.
    The ambient coefficient ka follows kd where the material gives no ``ambient``
    (phong.materials), so then it also follows kd's texture."""
    ambient = m.ambient_map if m.ambient is not None else m.diffuse_map
    return {"diffuse": m.diffuse_map, "specular": m.specular_map, "ambient": ambient}


def per_texel(params, m):
    """phong.materials.PhongParams with each textured coefficient divided by its texture's mean
    (0 where the mean is 0), so that coefficient x texel / mean is the texel itself for mapped
    parameters (and a fitted coefficient scaled by the texel's ratio to the mean)."""
    if not m.textured:
        return params

    def scaled(c, t):
        if t is None:
            return c
        return tuple(float(x) / mu if mu > 0 else 0.0 for x, mu in zip(c, t.mean, strict=True))
    s = slots(m)
    return dataclasses.replace(params, kd=scaled(params.kd, s["diffuse"]), ks=scaled(params.ks, s["specular"]),
                               ka=scaled(params.ka, s["ambient"]))


def exponent_of(m, grey):
    """alpha = lo + (hi - lo) g of an exponent map's grey value(s) g (numpy) in material ``m``."""
    lo, hi = m.exponent_range
    return lo + (hi - lo) * np.clip(np.asarray(grey, dtype=np.float64), 0.0, 1.0)


def mean_grey(tex: TextureMap) -> float:
    """The mean over the texels of their grey value (the mean of the channels)."""
    return float(np.mean(tex.mean))


# --------------------------------------------------------------------------- on the device

def device_texture(jit, tex: TextureMap):
    """The texture as a Dr.Jit ``Texture2f`` with its filter and wrap mode (no hardware
    acceleration, so CPU and GPU interpolate alike, in float32)."""
    import drjit as dr
    filter_mode = dr.FilterMode.Linear if tex.filter == "bilinear" else dr.FilterMode.Nearest
    wrap_mode = {"repeat": dr.WrapMode.Repeat, "clamp": dr.WrapMode.Clamp, "mirror": dr.WrapMode.Mirror}[tex.wrap]
    return jit.module.Texture2f(jit.TensorXf(np.ascontiguousarray(texels(tex))), use_accel=False,
                                filter_mode=filter_mode, wrap_mode=wrap_mode)


def exponent_lookup(jit, dev, obj, uv, active, alpha):
    """alpha at points of objects ``obj`` with texture coordinates ``uv``: lo + (hi - lo) g from
    each object's exponent map (grey value g, the mean of the texel's channels), ``alpha`` (the
    material's) where the object has none."""
    import drjit as dr
    index = dr.gather(jit.UInt32, dev.texture_index["exponent"], obj, active)
    c = lookup(jit, dev.textures, index, uv, active)
    lo = dr.gather(jit.Float, dev.exponent_lo, obj, active)
    span = dr.gather(jit.Float, dev.exponent_span, obj, active)
    grey = dr.clip((c[0] + c[1] + c[2]) * (1.0 / 3.0), 0.0, 1.0)     # an EXR's texels may pass 1
    return dr.select(index != 0xFFFF_FFFF, dr.fma(span, grey, lo), alpha)


def lookup(jit, device_textures: list, index, uv, active):
    """Each point's texel colour (Array3f) from ``device_textures[index]`` at ``uv``; 1 where
    ``index`` names none (0xFFFFFFFF): the material's own coefficient then stands."""
    import drjit as dr
    out = jit.Array3f(1.0)
    for i, t in enumerate(device_textures):
        hit = active & (index == i)
        c = t.eval(uv, hit)
        out = dr.select(hit, jit.Array3f(c[0], c[1], c[2]), out)
    return out
