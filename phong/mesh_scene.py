"""A mesh file alone as a scene: ``phong render bunny.obj``, ``phong-validate run bunny.obj``.

The scene is built around the mesh's bounding sphere (centre c: the bounding box's centre;
radius R: the farthest vertex from c), y up:

- camera: fov 40 degrees, 128 x 128, looking at c from the direction (0.55, 0.45, 1) (right,
  above, in front), at the distance 1.15 R / sin(fov / 2) that fits the sphere in the view;
- a three-light rig, each light's strength given as the irradiance E it delivers at c (W/m^2):
  key: a point light at c + R (2, 3, 3) (E = 2.5, I = E d^2); fill: a directional light along
  (1, -0.5, -1) (E = 0.6, from the camera's left); rim: a spot light at c + R (-1.5, 2.5, -3.5)
  aimed at c (E = 2, cutoff 30 degrees, beam 20);
- a grey floor (diffuse, kd = 0.5): a 12 R x 12 R plane at the mesh's lowest point;
- the mesh: an OBJ takes its MTL materials, a glTF its metallic-roughness ones (``materials =
  "file"``, phong.objmtl, phong.gltf); faces without one, and any other format, a grey plastic
  (phong: kd = 0.5, ks = 0.1, alpha = 40);
- a glTF's own camera and ``KHR_lights_punctual`` lights, where it has them, replace the default
  camera and the rig;
- the reference: 256 samples per pixel.

The scene's ``description`` says all this, so the report shows it.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import gltf, objmtl
from .scene import SceneError

#: the files a mesh scene is made of, by suffix (any format trimesh reads as a mesh)
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
FOV = 40.0
SIZE = 128
VIEW = (0.55, 0.45, 1.0)
DESCRIPTION = ("A mesh alone: a default camera framing its bounding sphere, a key point light, a fill directional "
               "light and a rim spot light, a grey floor under it; {materials}.")


def is_mesh(path) -> bool:
    return Path(path).suffix.lower() in MESH_SUFFIXES


def _bounds(path: Path):
    try:
        m = objmtl.load(path, "mesh")
        p = np.asarray(m.vertices, dtype=np.float64)
    except Exception as e:  # noqa: BLE001 - trimesh raises many types for unreadable files
        raise SceneError(path, "", f"cannot read mesh: {e}") from None
    if p.size == 0 or not np.isfinite(p).all():
        raise SceneError(path, "", "the mesh holds no finite vertices")
    c = (p.min(0) + p.max(0)) / 2
    r = float(np.linalg.norm(p - c, axis=1).max())
    if not r > 0:
        raise SceneError(path, "", "the mesh has no extent (every vertex at one point)")
    return c, r, float(p[:, 1].min())


def scene_doc(path) -> dict:
    """The scene document (as a TOML file would hold it) of a mesh file alone (module docstring)."""
    path = Path(path)
    c, r, floor = _bounds(path)
    view = np.asarray(VIEW) / np.linalg.norm(VIEW)
    distance = 1.15 * r / math.sin(math.radians(FOV / 2))

    def at(offset):
        return (c + r * np.asarray(offset, dtype=np.float64)).tolist()

    key, rim = at((2, 3, 3)), at((-1.5, 2.5, -3.5))
    own = path.suffix.lower() == ".obj" or gltf.is_gltf(path)
    materials = ("its own materials (a grey plastic where it has none)" if own else "a grey plastic")
    mesh = {"shape": "mesh", "file": str(path.resolve()), "material": "plastic"}
    if own:
        mesh["materials"] = "file"
    cam, file_lights = None, False
    if gltf.is_gltf(path):
        doc = gltf.document(path)
        cam = gltf.camera(doc, path, lambda _: None)
        file_lights = bool(gltf.lights(doc, path, lambda _: None))
    description = DESCRIPTION.format(materials=materials)
    if cam is not None:
        description = description.replace("a default camera framing its bounding sphere", "the file's camera")
    if file_lights:
        description = description.replace("a key point light, a fill directional light and a rim spot light",
                                          "the file's lights")
    rig = [
        {"type": "point", "position": key, "intensity": 2.5 * _d2(key, c)},
        {"type": "directional", "direction": [1.0, -0.5, -1.0], "irradiance": 0.6},
        {"type": "spot", "position": rim, "target": c.tolist(), "intensity": 2.0 * _d2(rim, c), "cutoff": 30.0,
         "beam": 20.0},
    ]
    return {
        "name": path.stem, "description": description,
        "camera": cam or {"eye": (c + view * distance).tolist(), "target": c.tolist(), "fov": FOV, "width": SIZE,
                          "height": SIZE},
        "reference": {"spp": 256},
        "material": [{"name": "plastic", "bsdf": "phong", "diffuse": 0.5, "specular": 0.1, "exponent": 40},
                     {"name": "floor", "bsdf": "diffuse", "diffuse": 0.5}],
        "object": [mesh, {"shape": "plane", "center": [float(c[0]), floor, float(c[2])], "normal": [0, 1, 0],
                          "size": [12 * r, 12 * r], "material": "floor"}],
        "light": [] if file_lights else rig,
    }


def _d2(a, b) -> float:
    return float(np.sum((np.asarray(a) - np.asarray(b)) ** 2))
