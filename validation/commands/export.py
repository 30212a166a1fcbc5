"""``phong-validate export SCENE --format gltf|obj -o DIR``: a scene as standard assets, so that
another renderer can be fed the suite (the writers are phong.writers'; this is argparse and glue)."""
from __future__ import annotations

from pathlib import Path

#: format -> the writer's module and function, imported when used
FORMATS = {"gltf": ("phong.writers", "write_gltf"), "obj": ("phong.writers", "write_obj")}


def add_arguments(parser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="a scene .toml file (or a mesh file alone)")
    parser.add_argument("--format", required=True, choices=tuple(FORMATS), help="the asset format to write")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="the folder to write into")


def command(args) -> int:
    import importlib

    import phong
    scene = phong.load_scene(args.scene)
    module, name = FORMATS[args.format]
    written = getattr(importlib.import_module(module), name)(scene, Path(args.output))
    for p in written:
        print(p)
    return 0
