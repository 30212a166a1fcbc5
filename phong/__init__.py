"""phong: a native Phong / Gouraud / flat renderer on Dr.Jit.

    scene = phong.load_scene("scenes/sphere-point.toml")
    image = phong.render(scene, shading="phong", model="physical", supersample=2)
    phong.write_image("out.exr", image)
"""
from . import backend as _backend  # noqa: F401 - sets DRJIT_LIBLLVM_PATH before drjit is imported
from .image import read_exr, write_image
from .loader import load_scene, parse_scene, scene_of_mesh
from .render import Frame, Renderer, render
from .scene import Scene, SceneError

__version__ = "0.1.0"
__all__ = ["Frame", "Renderer", "Scene", "SceneError", "load_scene", "parse_scene", "read_exr", "render",
           "scene_of_mesh", "write_image", "__version__"]
