"""``phong-validate export SCENE -o OUT [--format mitsuba]``: what the harness renders, in another
format. ``mitsuba`` (the default): the Mitsuba 3 XML of the truth, meshes beside it as PLY
(validation.mitsuba.xml_export). :data:`FORMATS` is the table of formats: name -> (suffix, writer),
a writer ``(scene, out, args) -> [written paths]``."""
from __future__ import annotations

from pathlib import Path

from validation.commands.args import add_scene_inputs, defines, spp
from validation.commands.common import warnings_to_stderr
from validation.errors import CliError


def _mitsuba(scene, out: Path, args) -> list[Path]:
    from validation.mitsuba.xml_export import export_mitsuba
    return list(export_mitsuba(scene, out, spp=args.spp))


#: name -> (the output's suffix, the writer)
FORMATS = {"mitsuba": (".xml", _mitsuba)}


def add_arguments(parser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="a scene file (.toml, or Mitsuba .xml: its translation)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="the file to write (mitsuba: OUT.xml)")
    parser.add_argument("--format", choices=tuple(FORMATS), default="mitsuba", help="default: mitsuba")
    parser.add_argument("--spp", type=spp, help="the sampler's sample count (default: the scene's [reference] spp)")
    add_scene_inputs(parser)


def command(args) -> int:
    from validation.store import check_writable
    from validation.suite import check_scene, load_scene_file
    suffix, writer = FORMATS[args.format]
    out = Path(args.output)
    if out.suffix.lower() != suffix:
        raise CliError(f"{out}: the {args.format} format writes a {suffix} file")
    if not out.parent.is_dir():
        raise CliError(f"{out}: the folder {out.parent} does not exist")
    scene = load_scene_file(args.scene, defines(args), args.skip_unsupported)
    check_scene(scene, args.scene, args.spp)
    check_writable(out)
    with warnings_to_stderr():
        written = writer(scene, out, args)
    print(f"{scene.name}: {' and '.join(map(str, written))}")
    return 0
