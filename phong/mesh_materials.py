"""A mesh object with ``materials = "file"``: one object per material group of its OBJ + MTL or glTF.

The object (its file, normals and transform) becomes one mesh object per material the file uses
(``Object.part``), each with a ``phong`` material of the MTL's coefficients
(:mod:`phong.objmtl`) or a ``principled`` one of the glTF's (:mod:`phong.gltf`), named
``"<file stem>:<material>"``; faces without a material, or of a material the file does not
define, take the object's ``material`` when it names one, else the grey default. A material with
Ke > 0 (a glTF material with emission) becomes a rectangular area light instead of an object (the
object's transform applied). Every note on what was read but not used goes to ``warn``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from . import geometry, gltf, objmtl, textures
from .scene import AreaLight, Material, Object, SceneError


def _unique(name: str, taken) -> str:
    out, i = name, 2
    while out in taken:
        out, i = f"{name}#{i}", i + 1
    return out


def _phong(name: str, m: objmtl.MtlMaterial, scene_file, key: str) -> Material:
    maps = {}
    if m.map_kd is not None:
        maps["diffuse_map"] = textures.load(m.map_kd, file=scene_file, key=key)
    if m.map_ks is not None:
        maps["specular_map"] = textures.load(m.map_ks, file=scene_file, key=key)
    exponent = m.ns
    if m.map_ns is not None:     # a grey map of the exponent, times Ns (the MTL convention): the range [0, Ns]
        maps["exponent_map"] = textures.load(m.map_ns, raw=True, file=scene_file, key=key)
        maps["exponent_range"] = (0.0, m.ns)
        exponent = m.ns * textures.mean_grey(maps["exponent_map"])
    return Material(name, "phong", diffuse=maps["diffuse_map"].mean if "diffuse_map" in maps else m.kd,
                    specular=maps["specular_map"].mean if "specular_map" in maps else m.ks,
                    exponent=exponent, ambient=m.ka, **maps)


def expand(obj: Object, scene_file, key: str, materials: dict, warn) -> tuple[list[Object], list[AreaLight]]:
    """(objects, area lights) of ``obj``'s file's material groups; new materials are added to
    ``materials`` (name -> Material)."""
    path = obj.file
    lights: list = []
    try:
        parts = objmtl.scene_parts(path)
        if gltf.is_gltf(path):
            doc = gltf.document(path)
            pbr = gltf.materials(doc, path, warn)
            lights = [_moved(t, obj) for t in gltf.lights(doc, path, warn)]
        else:
            mtl = objmtl.read_materials(path, warn)
    except Exception as e:  # noqa: BLE001 - trimesh raises many types for unreadable files
        raise SceneError(scene_file, f"{key}.file", f"cannot read mesh {path}: {e}") from None
    if not parts:
        raise SceneError(scene_file, f"{key}.file", f"mesh {path} holds no triangles")
    objects = []
    m4 = geometry.matrix(obj.transform)
    if gltf.is_gltf(path):
        for name, tm in parts:
            if name not in pbr:
                objects.append(dataclasses.replace(obj, part=name, material=_default(obj, materials)))
                continue
            emitted = _gltf_emission(pbr[name], scene_file, f"{key}.file")
            if max(emitted) > 0:
                light = _emitter(tm, m4, name, emitted, path, warn)
                if light is not None:
                    lights.append(light)
                    continue
            material = _unique(f"{path.stem}:{name}", materials)
            materials[material] = _principled(material, pbr[name], scene_file, f"{key}.file")
            objects.append(dataclasses.replace(obj, part=name, material=material))
        return objects, lights
    for name, tm in parts:
        source = mtl.get(name)
        if source is None:
            if name and mtl:
                warn(f"{path}: material {name!r} (usemtl) is not in its MTL; grey")
            if obj.material is not None:
                objects.append(dataclasses.replace(obj, part=name))
                continue
            source = objmtl.MtlMaterial(name or "default")
        if max(source.ke) > 0:
            light = _emitter(tm, m4, source.name, source.ke, path, warn)
            if light is not None:
                lights.append(light)
                continue
        material = _unique(f"{path.stem}:{source.name}", materials)
        materials[material] = _phong(material, source, scene_file, f"{key}.file")
        objects.append(dataclasses.replace(obj, part=name, material=material))
    return objects, lights


def _default(obj: Object, materials: dict) -> str:
    """The object's own material, else a grey default added to ``materials``."""
    if obj.material is not None:
        return obj.material
    if "default" not in materials:
        materials["default"] = Material("default", "phong", diffuse=objmtl.GREY)
    return "default"


def _moved(light: dict, obj: Object) -> dict:
    """A light table of the file moved by the object's transform."""
    if obj.transform.is_identity:
        return light
    m = geometry.matrix(obj.transform)
    out = dict(light)
    for k in ("position", "target"):
        if k in out:
            out[k] = geometry.transform_points(np.asarray([out[k]], dtype=np.float64), m)[0].tolist()
    if "direction" in out:
        out["direction"] = (m[:3, :3] @ np.asarray(out["direction"], dtype=np.float64)).tolist()
    return out


def _emitter(tm, m4, name: str, radiance, path, warn) -> AreaLight | None:
    p = geometry.transform_points(np.asarray(tm.vertices, dtype=np.float64), m4)
    f = np.asarray(tm.faces)
    center, normal, size, planar, exact = geometry.bounding_rectangle(p, f)
    if not planar or min(size) <= 0:
        warn(f"{path}: material {name!r}: emission on faces that are not one plane: not a light, drawn as a "
             "surface")
        return None
    if not exact:
        warn(f"{path}: material {name!r}: its emitting faces are approximated by the rectangle bounding them "
             f"({size[0]:g} x {size[1]:g} m)")
    return AreaLight("rectangle", tuple(map(float, center)), tuple(map(float, normal)), tuple(map(float, radiance)),
                     size=(float(size[0]), float(size[1])))


def _gltf_texture(t: dict | None, scene_file, key: str, raw: bool = False):
    """A glTF material's texture ({"file", "filter", "wrap"}, phong.gltf) loaded, or None."""
    if t is None:
        return None
    return textures.load(t["file"], t["filter"], t["wrap"], raw, file=scene_file, key=key)


def _gltf_emission(t: dict, scene_file, key: str) -> tuple:
    """The radiance of a glTF material's emission: factor (x strength) x its texture's mean (phong.gltf)."""
    tex = _gltf_texture(t["emissive_texture"], scene_file, key) if max(t["emissive"]) > 0 else None
    mean = tex.mean if tex is not None else (1.0, 1.0, 1.0)
    return tuple(e * c for e, c in zip(t["emissive"], mean, strict=True))


def _principled(name: str, t: dict, scene_file, key: str) -> Material:
    """The principled Material of a glTF material's table (phong.gltf.materials): the base-colour
    texture with its sampler, tinted by the base colour factor (phong.textures.tinted); a
    metallic-roughness texture's mean blue (metallic) and green (roughness) times the factors."""
    tex = _gltf_texture(t["texture"], scene_file, key)
    if tex is not None:         # glTF's base colour: baseColorFactor x the texel
        tex = textures.tinted(tex, t["diffuse"], gltf.cache_root() / "textures", file=scene_file, key=key)
    metallic, roughness = t["metallic"], t["roughness"]
    mr = _gltf_texture(t["metallic_roughness"], scene_file, key, raw=True)
    if mr is not None:
        metallic, roughness = metallic * mr.mean[2], roughness * mr.mean[1]
    return Material(name, "principled", diffuse=tex.mean if tex else tuple(t["diffuse"]),
                    metallic=min(max(metallic, 0.0), 1.0), roughness=min(max(roughness, 0.0), 1.0), diffuse_map=tex)
