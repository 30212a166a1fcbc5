"""A scene as the Mitsuba 3 XML of exactly what the harness renders as its truth.

The scene's Mitsuba description (validation.mitsuba.scene.scene_spec, the truth's: the scene's BSDFs,
its integrator with ``hide_emitters``, the sensor with ``fov_axis = "y"``, the near and far clip, the
box-filtered float32 ``hdrfilm``, the ``independent`` sampler with the scene's spp) written element by
element: every object is a ``ply`` shape whose file Mitsuba itself writes (``mi.Mesh.write_ply``: the
very triangles and vertex normals of phong.geometry; ``face_normals`` where the object has none) in
the folder ``<stem>_meshes`` beside the XML, named in the XML relative to it; ``phong`` and
``blinnphong`` materials name the harness's plugins (validation/mitsuba/bsdf.py, which Mitsuba must
have registered to load the file: ``validation.mitsuba.bsdf.register()``). A scene read from
Mitsuba XML is written as its translation (what the native side draws), not as the original file.

Nothing is half-written: the meshes and the XML go to temporary names beside their targets and are
renamed when all are complete.
"""
from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import mitsuba as mi
import numpy as np

from phong.scene import Scene
from validation.mitsuba import scene as mitsuba_scene
from validation.mitsuba import variant as mitsuba_variant

__all__ = ["export_mitsuba", "mesh_folder"]

#: keys of a spec whose 3-vectors are points or vectors, not colours
POINTS = {"position": "point", "center": "point", "direction": "vector"}
#: the XML tag of a nested plugin, by its key in the spec
TAGS = {"bsdf": "bsdf", "emitter": "emitter", "interior": "medium", "phase": "phase", "rfilter": "rfilter",
        "film": "film", "sampler": "sampler", "integrator": "integrator", "sensor": "sensor"}
EMITTERS = ("point", "spot", "directional", "constant")
TEXTURES = ("bitmap", "checkerboard")


def mesh_folder(out: Path) -> Path:
    """The folder of the meshes beside ``out``: ``scene.xml`` -> ``scene_meshes/``."""
    return out.with_name(f"{out.stem}_meshes")


def _number(x) -> str:
    return repr(float(x))


def _transform(parent, name: str, t: dict):
    el = ET.SubElement(parent, "transform", name=name)
    if "look_at" in t:
        la = t["look_at"]
        ET.SubElement(el, "lookat", origin=", ".join(map(_number, la["origin"])),
                      target=", ".join(map(_number, la["target"])), up=", ".join(map(_number, la["up"])))
    else:
        m = np.asarray(t["matrix"], dtype=np.float64).reshape(4, 4)
        ET.SubElement(el, "matrix", value=" ".join(map(_number, m.ravel())))


def _value(parent, key: str, v):
    if key == "to_world":
        _transform(parent, key, v)
    elif isinstance(v, dict) and v.get("type") == "rgb":
        ET.SubElement(parent, "rgb", name=key, value=", ".join(map(_number, v["value"])))
    elif isinstance(v, dict) and v.get("type") in TEXTURES:    # <texture type="bitmap" name="diffuse">
        el = ET.SubElement(parent, "texture", type=v["type"], name=key)
        _fill(el, {k: x for k, x in v.items() if k != "digest"})     # the digest keys the cache, not Mitsuba
    elif isinstance(v, dict):
        tag = TAGS.get(key, key)
        el = ET.SubElement(parent, tag, type=v["type"])
        if tag == "medium":
            el.set("name", key)
        _fill(el, v)
    elif isinstance(v, bool):
        ET.SubElement(parent, "boolean", name=key, value="true" if v else "false")
    elif isinstance(v, (int, np.integer)):
        ET.SubElement(parent, "integer", name=key, value=str(int(v)))
    elif isinstance(v, (float, np.floating)):
        ET.SubElement(parent, "float", name=key, value=_number(v))
    elif isinstance(v, str):
        ET.SubElement(parent, "string", name=key, value=v)
    elif key in POINTS:
        x, y, z = map(_number, v)
        ET.SubElement(parent, POINTS[key], name=key, x=x, y=y, z=z)
    else:                   # a colour given as a list (the phong plugins' diffuse / specular)
        ET.SubElement(parent, "rgb", name=key, value=", ".join(map(_number, v)))


def _fill(el, d: dict):
    for key, v in d.items():
        if key != "type" and v is not None:
            _value(el, key, v)


def _mesh(spec: dict, name: str, folder: Path, tmp: Path) -> dict:
    """The ``ply`` shape of an ``arrays`` entry; Mitsuba writes the file into ``tmp``."""
    mesh = mitsuba_scene._mesh(name, spec, mi.load_dict({"type": "diffuse"}))
    mesh.write_ply(str(tmp / f"{name}.ply"))
    out = {"type": "ply", "filename": f"{folder.name}/{name}.ply"}
    if spec["normals"] is None:
        out["face_normals"] = True
    out["bsdf"] = spec["bsdf"]
    if "interior" in spec:
        out["interior"] = spec["interior"]
    return out


def export_mitsuba(scene: Scene, out, spp: int | None = None) -> tuple[Path, Path]:
    """Write ``out`` (.xml) and its meshes (module docstring); returns (the XML, the mesh folder)."""
    out = Path(out)
    if mi.variant() is None:
        mitsuba_variant.use_variant(None)
    spec = mitsuba_scene.scene_spec(scene, spp=int(spp or scene.reference.spp_or(scene.reference.max_spp)))
    folder = mesh_folder(out)
    tmp = out.with_name(f".{folder.name}.{os.getpid()}.tmp")
    tmp_xml = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        root = ET.Element("scene", version="3.0.0")
        root.append(ET.Comment(f" {scene.name}: the truth of phong-validation, exported from "
                               f"{scene.path.name if scene.path else 'a scene'}; meshes in {folder.name}/ "))
        for key, v in spec.items():
            if key == "type":
                continue
            if isinstance(v, dict) and v.get("type") == "arrays":
                v = _mesh(v, key, folder, tmp)
            tag = TAGS.get(key) or ("emitter" if v["type"] in EMITTERS else "shape")
            el = ET.SubElement(root, tag, type=v["type"], id=key)
            _fill(el, v)
        ET.indent(root)
        ET.ElementTree(root).write(tmp_xml, encoding="utf-8", xml_declaration=True)
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
        os.replace(tmp_xml, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if tmp_xml.exists():
            tmp_xml.unlink()
    return out, folder
