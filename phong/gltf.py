"""glTF 2.0 (``.gltf`` / ``.glb``): materials, lights and the camera of a file whose meshes trimesh reads.

trimesh reads the meshes with their node transforms (phong.objmtl.scene_parts groups their
triangles by material name). This module reads the rest from the file's JSON (a ``.glb``'s JSON
chunk), at full float precision:

- a material's ``pbrMetallicRoughness`` becomes ``bsdf = "principled"`` (Mitsuba's ``principled``
  is the truth; the native side maps it to Phong, phong.materials.principled_params):
  ``baseColorFactor`` -> diffuse (base colour, alpha ignored), ``metallicFactor`` -> metallic,
  ``roughnessFactor`` -> roughness (defaults 1, 1, 1 as glTF says), ``baseColorTexture`` -> a
  texture of the base colour (sRGB; an image inside a ``.glb`` is copied once to
  ``$PHONG_CACHE/textures/<its SHA-256>``, a file the ``.gltf`` names is read where it is); the
  base colour is ``baseColorFactor`` x the texel (the factor's rgb linear, the texel
  sRGB-decoded: a tinted texture, phong.textures.tinted, read by both renderers), whose mean
  stands for the base colour wherever texels are not seen. A texture's sampler gives its
  filter (``magFilter`` NEAREST: nearest, else bilinear; a mipmapped ``minFilter`` is drawn
  without mip-maps, named) and wrap mode (``wrapS``: CLAMP_TO_EDGE clamp, MIRRORED_REPEAT
  mirror, REPEAT repeat; one mode serves both axes, a different ``wrapT`` is named); no
  sampler: bilinear, repeat.
  ``metallicRoughnessTexture`` (linear; blue: metallic, green: roughness, times the factors):
  its mean metallic and roughness are drawn (per-texel values are not; named);
- emission: ``emissiveFactor`` (times ``KHR_materials_emissive_strength``, times the mean of
  ``emissiveTexture``, sRGB, where there is one) is taken as radiance in W/m^2/sr, as MTL's Ke
  (glTF gives it no unit): the material's faces become a rectangular area light of that
  radiance, as an MTL material with Ke > 0 (phong.mesh_materials); per glTF an
  ``emissiveTexture`` without an ``emissiveFactor`` emits nothing;
- named in a warning and ignored: ``normalTexture``, ``occlusionTexture``, ``alphaMode`` other
  than OPAQUE, a ``texCoord`` other than 0, and other extensions;
- ``KHR_lights_punctual`` lights at their nodes' world transforms (a light shines along its node's
  -z). glTF's units are photometric: point and spot ``intensity`` in candela (lm/sr), directional
  in lux (lm/m^2); they become W/sr and W/m^2 through the luminous efficacy of 683 lm/W (that of
  555 nm light: exact for a green-yellow light, a convention for any other colour):
  I = colour x intensity / 683. A spot's ``outerConeAngle`` is the cutoff and ``innerConeAngle``
  the beam (radians to degrees; glTF's smooth falloff between them becomes Mitsuba's linear one);
  ``range`` is ignored (a physical light has none);
- the first camera used by a node: ``yfov`` (radians) the vertical field of view, ``aspectRatio``
  the width over 128 pixels of height, the node's position the eye, its -z the view, its +y up.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import struct
from pathlib import Path

import numpy as np

LUMENS_PER_WATT = 683.0
SUFFIXES = (".gltf", ".glb")
CAMERA_HEIGHT = 128


def is_gltf(path) -> bool:
    return Path(path).suffix.lower() in SUFFIXES


def document(path) -> dict:
    """The glTF JSON of a ``.gltf`` file or of a ``.glb``'s first (JSON) chunk."""
    return _chunks(path)[0]


def _chunks(path) -> tuple[dict, bytes]:
    """(JSON, the binary chunk or b"") of a ``.gltf`` / ``.glb``."""
    data = Path(path).read_bytes()
    binary = b""
    if data[:4] == b"glTF":
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            raise ValueError("a .glb whose first chunk is not JSON")
        rest = data[20 + length:]
        if len(rest) >= 8 and rest[4:8] == b"BIN\x00":
            binary = rest[8:8 + struct.unpack_from("<I", rest, 0)[0]]
        data = data[20:20 + length]
    return json.loads(data.decode("utf-8")), binary


def cache_root() -> Path:
    env = os.environ.get("PHONG_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "phong-validation"


def _image_file(doc: dict, path: Path, index: int) -> Path | None:
    """The file of texture ``index``'s image: a ``.gltf``'s uri beside it, or a ``.glb``'s
    embedded bytes copied once to the cache (named by their SHA-256)."""
    texture = doc.get("textures", [])[index]
    image = doc.get("images", [])[texture["source"]]
    if "uri" in image and not image["uri"].startswith("data:"):
        return path.parent / image["uri"]
    if "bufferView" not in image:
        return None
    view = doc["bufferViews"][image["bufferView"]]
    data = _chunks(path)[1][view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
    suffix = {"image/png": ".png", "image/jpeg": ".jpg"}.get(image.get("mimeType"), ".png")
    out = cache_root() / "textures" / f"{hashlib.sha256(data).hexdigest()}{suffix}"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, out)
    return out


def _matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T     # column-major
    t = np.asarray(node.get("translation", (0, 0, 0)), dtype=np.float64)
    x, y, z, w = node.get("rotation", (0, 0, 0, 1))
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r @ np.diag(node.get("scale", (1, 1, 1)))
    m[:3, 3] = t
    return m


def world_nodes(doc: dict):
    """(node index, world matrix) of every node of the default scene, parents first."""
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes", [{"nodes": list(range(len(nodes)))}])
    roots = scenes[doc.get("scene", 0)].get("nodes", []) if scenes else []
    stack = [(i, np.eye(4)) for i in reversed(roots)]
    while stack:
        i, parent = stack.pop()
        m = parent @ _matrix(nodes[i])
        yield i, m
        stack.extend((c, m) for c in reversed(nodes[i].get("children", [])))


#: glTF sampler enums: magFilter, minFilter (mipmapped), wrapS / wrapT
MAG_FILTERS = {9728: "nearest", 9729: "bilinear"}
MIPMAP_FILTERS = (9984, 9985, 9986, 9987)
WRAPS = {33071: "clamp", 33648: "mirror", 10497: "repeat"}


def sampler(doc: dict, index: int) -> tuple[dict, list[str]]:
    """({"filter", "wrap"} of texture ``index``'s sampler, [what of it is not drawn]): magFilter
    NEAREST is nearest, anything else bilinear (glTF's default: repeat, an implementation's
    filter); a mipmapped minFilter is drawn as the magFilter (neither renderer has mip-maps);
    one wrap mode serves both axes, wrapS's (a different wrapT is named)."""
    texture = doc.get("textures", [])[index]
    if "sampler" not in texture:
        return {"filter": "bilinear", "wrap": "repeat"}, []
    s = doc.get("samplers", [])[texture["sampler"]]
    wrap_s = WRAPS.get(s.get("wrapS", 10497), "repeat")
    wrap_t = WRAPS.get(s.get("wrapT", 10497), "repeat")
    notes = []
    if s.get("minFilter") in MIPMAP_FILTERS:
        notes.append("a mipmapped minFilter (drawn without mip-maps)")
    if wrap_t != wrap_s:
        notes.append(f"wrapT {wrap_t} (one wrap mode for both axes: wrapS's {wrap_s})")
    return {"filter": MAG_FILTERS.get(s.get("magFilter"), "bilinear"), "wrap": wrap_s}, notes


def _texture(doc: dict, path: Path, ref: dict, what: str, name: str, warn, ignored: list) -> dict | None:
    """{"file", "filter", "wrap"} of a material's texture reference (``what`` names it), or None
    (a warning) when its image is not there."""
    file = _image_file(doc, path, ref["index"])
    if file is None or not file.is_file():
        warn(f"{file or path}: texture file not found ({what} of material {name!r}); no texture")
        return None
    s, notes = sampler(doc, ref["index"])
    ignored += [f"{what}: {n}" for n in notes]
    if ref.get("texCoord", 0) != 0:
        ignored.append(f"{what}: texCoord {ref['texCoord']} (the mesh's first uv set is drawn)")
    return {"file": file, **s}


def _unit(x, default: float, notes: list, what: str) -> float:
    """A factor glTF keeps in [0, 1], clamped there; a non-finite one is the default (noted)."""
    x = float(x)
    if not math.isfinite(x):
        notes.append(f"a non-finite {what} (taken as {default:g})")
        return default
    return min(max(x, 0.0), 1.0)


def materials(doc: dict, path, warn) -> dict[str, dict]:
    """Material name -> the scene-file table of its principled material (module docstring), with
    ``texture`` (base colour), ``metallic_roughness`` ({"file", "filter", "wrap"} or None) and
    ``emissive`` (RGB radiance, W/m^2/sr: factor x strength, times the emissive texture's mean,
    which the caller reads)."""
    out = {}
    path = Path(path)
    for i, m in enumerate(doc.get("materials", [])):
        name = m.get("name") or f"material{i}"
        pbr = m.get("pbrMetallicRoughness", {})
        base = pbr.get("baseColorFactor", [1, 1, 1, 1])
        ignored: list[str] = []
        texture = None
        if "baseColorTexture" in pbr:
            texture = _texture(doc, path, pbr["baseColorTexture"], "baseColorTexture", name, warn, ignored)
        mr = None
        if "metallicRoughnessTexture" in pbr:
            mr = _texture(doc, path, pbr["metallicRoughnessTexture"], "metallicRoughnessTexture", name, warn, ignored)
            if mr is not None:
                ignored.append("metallicRoughnessTexture's texels (its mean metallic, blue, and roughness, green, "
                               "times the factors are drawn)")
        ignored += [k for k in ("normalTexture", "occlusionTexture") if k in m]
        emissive = [float(x) for x in m.get("emissiveFactor", (0.0, 0.0, 0.0))]
        strength = m.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
        # a negative or non-finite factor or strength emits nothing (glTF requires them >= 0)
        emitted = [x * float(strength) for x in emissive]
        emissive = [x if math.isfinite(x) and x >= 0 else 0.0 for x in emitted]
        if emissive != emitted:
            ignored.append("a negative or non-finite emissiveFactor or emissiveStrength (glTF requires a finite "
                           "value >= 0): 0")
        emissive_texture = None
        if "emissiveTexture" in m:
            emissive_texture = _texture(doc, path, m["emissiveTexture"], "emissiveTexture", name, warn, ignored)
            if emissive_texture is not None and max(emissive) > 0:
                ignored.append("emissiveTexture's texels (its mean times emissiveFactor: a uniform light)")
            elif emissive_texture is not None:
                ignored.append("emissiveTexture (emissiveFactor is 0: glTF emits nothing)")
        if m.get("alphaMode", "OPAQUE") != "OPAQUE":
            ignored.append(f"alphaMode {m['alphaMode']}")
        ignored += [f"extension {k}" for k in m.get("extensions", {}) if k != "KHR_materials_emissive_strength"]
        factors = ([_unit(x, 1.0, ignored, "baseColorFactor") for x in base[:3]],
                   _unit(pbr.get("metallicFactor", 1.0), 1.0, ignored, "metallicFactor"),
                   _unit(pbr.get("roughnessFactor", 1.0), 1.0, ignored, "roughnessFactor"))
        if ignored:
            warn(f"{path}: material {name!r}: ignored {', '.join(ignored)} (read: base colour, metallic, roughness, "
                 "emission)")
        out[name] = {"bsdf": "principled", "diffuse": factors[0], "metallic": factors[1], "roughness": factors[2],
                     "texture": texture, "metallic_roughness": mr, "emissive": emissive,
                     "emissive_texture": emissive_texture}
    return out


def lights(doc: dict, path, warn) -> list[dict]:
    """The KHR_lights_punctual lights as scene-file light tables (module docstring)."""
    defined = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    out = []
    for i, m in world_nodes(doc):
        ref = doc["nodes"][i].get("extensions", {}).get("KHR_lights_punctual")
        if ref is None:
            continue
        light = defined[ref["light"]]
        power = [float(c) * float(light.get("intensity", 1.0)) / LUMENS_PER_WATT for c in light.get("color", (1, 1, 1))]
        position = m[:3, 3].tolist()
        forward = -m[:3, 2] / max(np.linalg.norm(m[:3, 2]), 1e-30)
        if "range" in light:
            warn(f"{path}: light {light.get('name', ref['light'])!r}: range ignored (a physical light has none)")
        kind = light.get("type")
        if kind == "directional":
            out.append({"type": "directional", "direction": forward.tolist(), "irradiance": power})
        elif kind == "point":
            out.append({"type": "point", "position": position, "intensity": power})
        elif kind == "spot":
            spot = light.get("spot", {})
            outer = math.degrees(float(spot.get("outerConeAngle", math.pi / 4)))
            inner = min(math.degrees(float(spot.get("innerConeAngle", 0.0))), outer)
            out.append({"type": "spot", "position": position, "target": (m[:3, 3] + forward).tolist(),
                        "intensity": power, "cutoff": outer, "beam": inner})
        else:
            warn(f"{path}: light of type {kind!r} ignored")
    return out


def camera(doc: dict, path, warn) -> dict | None:
    """The first camera used by a node, as a scene-file [camera] table (None when there is none)."""
    for i, m in world_nodes(doc):
        c = doc["nodes"][i].get("camera")
        if c is None:
            continue
        cam = doc["cameras"][c]
        if cam.get("type") != "perspective":
            warn(f"{path}: camera {c} is {cam.get('type')!r}, not perspective: the default camera instead")
            return None
        p = cam["perspective"]
        aspect = float(p.get("aspectRatio", 1.0))
        eye = m[:3, 3]
        forward = -m[:3, 2] / max(np.linalg.norm(m[:3, 2]), 1e-30)
        up = m[:3, 1] / max(np.linalg.norm(m[:3, 1]), 1e-30)
        return {"eye": eye.tolist(), "target": (eye + forward).tolist(), "up": up.tolist(),
                "fov": math.degrees(float(p["yfov"])), "height": CAMERA_HEIGHT,
                "width": max(1, round(CAMERA_HEIGHT * aspect))}
    return None
