"""``phong-validate export SCENE -o OUT [--format mitsuba|gltf|obj]``: what the harness renders, in
another format. ``mitsuba`` (the default): the Mitsuba 3 XML of the truth, meshes beside it as PLY
(validation.mitsuba.xml_export), OUT a ``.xml`` file; ``gltf`` (glTF 2.0) and ``obj`` (OBJ + MTL):
the scene as standard assets for other renderers (phong.writers), OUT a folder. :data:`FORMATS` is
the table of formats: name -> (the output's suffix, None for a folder; the writer), a writer
``(scene, out, args) -> [written paths]``. Argparse and glue only."""
from __future__ import annotations

from pathlib import Path

from validation.commands.args import add_scene_inputs, defines, spp
from validation.commands.common import warnings_to_stderr
from validation.errors import CliError


def _mitsuba(scene, out: Path, args) -> list[Path]:
    from validation.mitsuba.xml_export import export_mitsuba
    return list(export_mitsuba(scene, out, spp=args.spp))


def _gltf(scene, out: Path, args) -> list[Path]:
    from phong.writers import write_gltf
    return list(write_gltf(scene, out))


def _obj(scene, out: Path, args) -> list[Path]:
    from phong.writers import write_obj
    return list(write_obj(scene, out))


#: name -> (the output's suffix, None for a folder; the writer)
FORMATS = {"mitsuba": (".xml", _mitsuba), "gltf": (None, _gltf), "obj": (None, _obj)}


def add_arguments(parser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="a scene file (.toml, a mesh file alone, or Mitsuba .xml: "
                                                       "its translation)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="mitsuba: the OUT.xml file to write; gltf, obj: the folder to write into")
    parser.add_argument("--format", choices=tuple(FORMATS), default="mitsuba", help="default: mitsuba")
    parser.add_argument("--spp", type=spp, help="mitsuba: the sampler's sample count (default: the scene's "
                                                "[reference] spp; max_spp where that is \"auto\")")
    add_scene_inputs(parser)


def command(args) -> int:
    from validation.store import check_writable
    from validation.suite import check_scene, load_scene_file
    suffix, writer = FORMATS[args.format]
    out = Path(args.output)
    if suffix is not None and out.suffix.lower() != suffix:
        raise CliError(f"{out}: the {args.format} format writes a {suffix} file")
    if suffix is None and out.exists() and not out.is_dir():
        raise CliError(f"{out}: the {args.format} format writes into a folder, and this is a file")
    if not out.parent.is_dir():
        raise CliError(f"{out}: the folder {out.parent} does not exist")
    scene = load_scene_file(args.scene, defines(args), args.skip_unsupported)
    check_scene(scene, args.scene, args.spp)
    if suffix is not None:
        check_writable(out)
    with warnings_to_stderr():
        written = writer(scene, out, args)
    for p in written:
        print(p)
    return 0
