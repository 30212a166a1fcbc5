"""Writing a scene as standard assets: OBJ + MTL, or glTF 2.0 (``.glb``), for other renderers.

Both write the scene's triangles in world space (phong.geometry.scene_geometry: the very
tessellation both renderers draw), one group / mesh per object, and its materials as the
Phong model's mapped coefficients (phong.materials.phong_params):

- **OBJ + MTL** (``NAME.obj``, ``NAME.mtl``): positions, normals and uv (v as OBJ's, up) at 17
  significant digits; per material ``Kd Ks Ns Ka`` and ``illum 2``, a texture as ``map_Kd`` /
  ``map_Ks`` (the image copied beside the MTL), an exponent map of range [0, hi] as ``map_Ns`` with
  ``Ns`` = hi (MTL's convention; another range has no MTL form and is written as its mean).
  A rectangle area light is a quad of a material with ``Ke`` = its radiance (read back as that
  light: phong.objmtl); the other lights and the camera, which OBJ cannot hold, go to the
  side-car ``NAME.lights.json`` (the scene-file tables).
- **glTF** (``NAME.glb``, through trimesh, the JSON completed here): each material as
  metallic-roughness, ``baseColorFactor`` = kd, ``metallicFactor`` = 0, ``roughnessFactor`` =
  (2 / (alpha + 2))^(1/4) (the inverse of phong.materials.principled_params' exponent), and
  ``KHR_materials_specular`` with ``specularColorFactor`` = ks; ``KHR_lights_punctual`` point, spot
  and directional lights (W/sr and W/m^2 times 683 lm/W: candela and lux, phong.gltf); the camera.
  Area and sphere lights have no glTF form and are left out (their names listed in the scene's
  ``extras``).

Every file goes inside ``out`` (created if needed); nothing is written elsewhere.
"""
from __future__ import annotations

import dataclasses
import json
import math
import shutil
import struct
from pathlib import Path

import numpy as np

from . import geometry, gltf
from .materials import phong_params
from .names import folder_name
from .scene import AreaLight, DirectionalLight, PointLight, Scene, SpotLight

_G = ".17g"


def _f(*xs) -> str:
    return " ".join(format(float(x), _G) for x in xs)


def _copy_texture(t, out: Path, taken: dict) -> str:
    """The texture copied into ``out`` under a name of its own (by content)."""
    if t.digest not in taken:
        name = f"{t.digest[:12]}-{folder_name(t.path.name)}"
        shutil.copyfile(t.path, out / name)
        taken[t.digest] = name
    return taken[t.digest]


def _light_table(light) -> dict:
    """A light (or the camera) as its scene-file table; a nested record (the camera's pixel filter)
    as a table of its own."""
    def value(v):
        return list(v) if isinstance(v, tuple) else _light_table(v) if dataclasses.is_dataclass(v) else v
    return {k: value(v) for k, v in vars(light).items()}


def write_obj(scene: Scene, out) -> list[Path]:
    """``NAME.obj``, ``NAME.mtl`` (and textures) and ``NAME.lights.json`` in ``out``; the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = folder_name(scene.name)
    geo = geometry.scene_geometry(scene)
    obj, mtl, copied = [f"# {scene.name}: written by phong", f"mtllib {stem}.mtl"], [], {}
    written = set()
    base = {"v": 0}
    for i, (o, mesh) in enumerate(zip(scene.objects, geo.meshes, strict=True)):
        m = scene.material(o.material)
        mname = folder_name(m.name)
        if mname not in written:
            written.add(mname)
            mtl += _mtl_material(mname, m, out, copied)
        obj += [f"o {folder_name(o.name or f'object{i}')}"] + [f"v {_f(*p)}" for p in mesh.positions]
        obj += [f"vn {_f(*n)}" for n in mesh.normals]
        if mesh.uv is not None:
            obj += [f"vt {_f(u, 1.0 - v)}" for u, v in mesh.uv]
        obj.append(f"usemtl {mname}")
        for face in mesh.faces + base["v"] + 1:
            if mesh.uv is not None:
                obj.append("f " + " ".join(f"{k}/{k}/{k}" for k in face))
            else:
                obj.append("f " + " ".join(f"{k}//{k}" for k in face))
        base["v"] += len(mesh.positions)
    others = []
    for j, light in enumerate(scene.lights):
        if isinstance(light, AreaLight) and light.shape == "rectangle":
            name = f"light{j}"
            mtl += [f"newmtl {name}", "Kd 0 0 0", "Ks 0 0 0", f"Ke {_f(*light.radiance)}", "illum 2", ""]
            t, b, n = geometry.frame(light.normal)
            c, (w, h) = np.asarray(light.center, dtype=np.float64), light.size
            corners = [c + t * sx * w / 2 + b * sy * h / 2 for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            obj += [f"o {name}"] + [f"v {_f(*p)}" for p in corners] + [f"usemtl {name}"]
            k = base["v"] + 1
            obj.append(f"f {k} {k + 1} {k + 2} {k + 3}")       # counter-clockwise about n: t x b = n
            base["v"] += 4
        else:
            others.append(_light_table(light))
    paths = [out / f"{stem}.obj", out / f"{stem}.mtl", out / f"{stem}.lights.json"]
    paths[0].write_text("\n".join(obj) + "\n")
    paths[1].write_text("\n".join(mtl) + "\n")
    side = {"note": "lights and camera of the scene that OBJ + MTL cannot hold (scene-file tables; W/sr, W/m^2)",
            "lights": others, "camera": _light_table(scene.camera)}
    paths[2].write_text(json.dumps(side, indent=1) + "\n")
    return paths + [out / n for n in copied.values()]


def _mtl_material(name: str, m, out: Path, copied: dict) -> list[str]:
    p = phong_params(m)
    # an exponent map of range [0, hi] is MTL's map_Ns times Ns = hi; another range has no MTL form (its mean)
    by_map = m.exponent_map is not None and m.exponent_range[0] == 0
    ns = m.exponent_range[1] if by_map else p.alpha
    lines = [f"newmtl {name}", f"Kd {_f(*p.kd)}", f"Ks {_f(*p.ks)}", f"Ns {_f(ns)}", f"Ka {_f(*p.ka)}",
             "illum 2"]
    maps = (("map_Kd", m.diffuse_map), ("map_Ks", m.specular_map), ("map_Ns", m.exponent_map if by_map else None))
    for key, t in maps:
        if t is not None:
            lines.append(f"{key} {_copy_texture(t, out, copied)}")
    return lines + [""]


# --------------------------------------------------------------------------- glTF

def roughness_of_exponent(alpha: float) -> float:
    """The roughness r whose exponent 2 / r^4 - 2 is alpha: r = (2 / (alpha + 2))^(1/4)."""
    return (2.0 / (max(alpha, 0.0) + 2.0)) ** 0.25


def write_gltf(scene: Scene, out) -> list[Path]:
    """``NAME.glb`` in ``out`` (module docstring); the paths written."""
    import trimesh
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    geo = geometry.scene_geometry(scene)
    ts = trimesh.Scene()
    names = []
    for i, (o, mesh) in enumerate(zip(scene.objects, geo.meshes, strict=True)):
        m = scene.material(o.material)
        tm = trimesh.Trimesh(mesh.positions, mesh.faces, vertex_normals=mesh.normals, process=False)
        material = trimesh.visual.material.PBRMaterial(name=folder_name(m.name))
        tm.visual = trimesh.visual.TextureVisuals(material=material)
        names.append(folder_name(m.name))
        ts.add_geometry(tm, node_name=folder_name(o.name or f"object{i}"), geom_name=f"mesh{i}")
    data = ts.export(file_type="glb")
    doc, binary = _split_glb(data)
    _complete(doc, scene)
    path = out / f"{folder_name(scene.name)}.glb"
    path.write_bytes(_join_glb(doc, binary))
    return [path]


def _split_glb(data: bytes) -> tuple[dict, bytes]:
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + length].decode("utf-8")), data[20 + length:]


def _join_glb(doc: dict, rest: bytes) -> bytes:
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + rest
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def _complete(doc: dict, scene: Scene) -> None:
    """Exact material factors, the lights and the camera in the glTF JSON."""
    by_name = {m.name: m for m in scene.materials}
    exts = set(doc.get("extensionsUsed", []))
    for dm in doc.get("materials", []):
        m = next((x for n, x in by_name.items() if folder_name(n) == dm.get("name")), None)
        if m is None:
            continue
        p = phong_params(m)
        dm["pbrMetallicRoughness"] = {"baseColorFactor": [*map(float, p.kd), 1.0], "metallicFactor": 0.0,
                                      "roughnessFactor": roughness_of_exponent(p.alpha)}
        dm.setdefault("extensions", {})["KHR_materials_specular"] = {"specularColorFactor": list(map(float, p.ks))}
        dm.pop("emissiveFactor", None)
        exts.add("KHR_materials_specular")
    lights, skipped = [], []
    nodes = doc.setdefault("nodes", [])
    roots = doc.setdefault("scenes", [{"nodes": []}])[doc.get("scene", 0)].setdefault("nodes", [])
    for j, light in enumerate(scene.lights):
        node = _light_node(light, len(lights))
        if node is None:
            skipped.append(f"light{j} ({light.type})")
            continue
        lights.append(node.pop("light"))
        nodes.append(node)
        roots.append(len(nodes) - 1)
    if lights:
        doc.setdefault("extensions", {})["KHR_lights_punctual"] = {"lights": lights}
        exts.add("KHR_lights_punctual")
    if skipped:
        doc.setdefault("extras", {})["lights not in glTF"] = skipped
    c = scene.camera
    doc["cameras"] = [{"type": "perspective", "perspective": {"yfov": math.radians(c.fov),
                                                              "aspectRatio": c.width / c.height, "znear": 1e-3}}]
    nodes.append({"name": "camera", "camera": 0, "matrix": _look_at(c.eye, c.target, c.up)})
    roots.append(len(nodes) - 1)
    doc["extensionsUsed"] = sorted(exts)


def _look_at(eye, target, up) -> list[float]:
    """Column-major 4x4 whose -z looks from eye to target and whose +y is up (orthogonalized)."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, dtype=np.float64))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, eye
    return m.T.ravel().tolist()


def _light_node(light, index: int) -> dict | None:
    k = gltf.LUMENS_PER_WATT

    def colour(c):
        top = max(max(c), 1e-30)
        return [float(x) / top for x in c], float(top) * k
    if isinstance(light, PointLight):
        col, intensity = colour(light.intensity)
        return {"name": f"light{index}", "translation": list(map(float, light.position)), "extensions": {
            "KHR_lights_punctual": {"light": index}}, "light": {"type": "point", "color": col, "intensity": intensity}}
    if isinstance(light, SpotLight):
        col, intensity = colour(light.intensity)
        return {"name": f"light{index}", "matrix": _look_at(light.position, light.target, _any_up(
            np.subtract(light.target, light.position))), "extensions": {"KHR_lights_punctual": {"light": index}},
            "light": {"type": "spot", "color": col, "intensity": intensity,
                      "spot": {"innerConeAngle": math.radians(light.beam),
                               "outerConeAngle": math.radians(light.cutoff)}}}
    if isinstance(light, DirectionalLight):
        col, intensity = colour(light.irradiance)
        d = np.asarray(light.direction, dtype=np.float64)
        return {"name": f"light{index}", "matrix": _look_at((0.0, 0.0, 0.0), d, _any_up(d)),
                "extensions": {"KHR_lights_punctual": {"light": index}},
                "light": {"type": "directional", "color": col, "intensity": intensity}}
    return None


def _any_up(d) -> tuple:
    d = np.asarray(d, dtype=np.float64)
    return (1.0, 0.0, 0.0) if abs(d[1]) > 0.9 * np.linalg.norm(d) else (0.0, 1.0, 0.0)


FORMATS = {"obj": write_obj, "gltf": write_gltf}
