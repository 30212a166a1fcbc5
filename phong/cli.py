"""``phong render``: scene files in, images out.

    phong render SCENE.toml [-o OUT.exr|OUT.png] [--shading flat|gouraud|phong]
                 [--model physical|classic|blinn-phong|blinn-classic] [--width W] [--height H]
                 [--supersample K] [--backend llvm|cuda] [--exposure EV] [--phong-parameters mapped|fitted]
    phong render scenes/ -o out/          # every *.toml of a folder, EXR + PNG per scene
    phong render scene.xml -D res=64      # a format another package registers (phong.inputs), its defines

``--phong-parameters fitted`` takes the materials' coefficients from the fitted-parameters table
that ``phong-validate fit`` writes (phong.materials); a material without a fit is refused before
anything is written.

Exit status 0 when done, 2 on bad input or environment: one line on stderr naming the file and
key, and no output file is written. An unexpected error (a bug) exits 2 too, with one line naming
the scene and the step that failed and where its traceback went (phong.failures: OUT/error.log in
the output folder when it exists, else a temporary file); ``PHONG_DEBUG=1`` shows the traceback.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from . import mesh_scene
from .failures import output_folder, report, step
from .scene import MAX_IMAGE_SIZE, MAX_SUPERSAMPLE, MODELS, PHONG_PARAMETERS, SHADINGS, one_line


class CliError(Exception):
    """Bad input or environment: exit status 2 with this one-line message."""


class Parser(argparse.ArgumentParser):
    """argparse, with its usage errors as one line on stderr and exit status 2."""

    def error(self, message):
        print(one_line(f"{self.prog}: error: {message}"), file=sys.stderr)
        sys.exit(2)


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def stops(text: str) -> float:
    """An exposure in stops EV, finite and |EV| <= 100 (the PNG is scaled by 2^EV)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and abs(v) <= 100):
        raise argparse.ArgumentTypeError(f"expected a finite number of stops in [-100, 100], got {text!r}")
    return v


def scene_files(paths) -> list[Path]:
    """The scene files named, folders expanded to their *.toml files and mesh files (a mesh alone
    is a scene: phong.mesh_scene), sorted."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.is_file() and (q.suffix == ".toml" or mesh_scene.is_mesh(q)))
            if not found:
                raise CliError(f"{p}: no *.toml scene files in this folder (nor mesh files)")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise CliError(f"{p}: file not found")
    return out


def _define(text: str) -> tuple[str, str]:
    from .inputs import parse_define
    try:
        return parse_define(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="phong", description="Native Phong / Gouraud / flat renderer on Dr.Jit.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    r = sub.add_parser("render", help="render scene files to EXR / PNG")
    r.add_argument("scenes", nargs="+", metavar="SCENE",
                   help="scene .toml files or folders of them; other formats through registered loaders (.xml)")
    r.add_argument("-D", "--define", action="append", type=_define, default=[], metavar="KEY=VALUE", dest="defines",
                   help="a parameter of the scene file (Mitsuba XML <default>), repeatable")
    r.add_argument("--skip-unsupported", action="store_true",
                   help="leave out the parts of a translated scene the renderer cannot draw, instead of exit 2")
    r.add_argument("-o", "--output", help="OUT.exr or OUT.png for one scene; a folder otherwise (default: out/)")
    r.add_argument("--shading", choices=SHADINGS, help="default: the scene's [render] shading, else phong")
    r.add_argument("--model", choices=MODELS, help="default: the scene's [render] model, else physical")
    r.add_argument("--width", type=positive_int)
    r.add_argument("--height", type=positive_int)
    r.add_argument("--supersample", type=positive_int, help="k: k x k samples per pixel, box filter")
    r.add_argument("--backend", choices=("llvm", "cuda"), default="llvm")
    r.add_argument("--exposure", type=stops, default=0.0, help="PNG exposure in stops (default 0)")
    r.add_argument("--phong-parameters", choices=PHONG_PARAMETERS,
                   help="the materials' Phong coefficients: mapped (the heuristic) or fitted (phong-validate fit's "
                        "table); default: the scene's [render] phong_parameters, else mapped")
    return p


def _targets(files, output) -> list[tuple[Path, list[Path]]]:
    """(scene file, output files) pairs: ``output`` is one .exr / .png file, or a folder."""
    suffix = Path(output).suffix.lower() if output else ""
    if suffix and suffix not in (".exr", ".png") and not Path(output).is_dir():
        raise CliError(f"{output}: unknown image type {suffix!r}; expected OUT.exr, OUT.png or a folder")
    if suffix in (".exr", ".png"):
        if len(files) != 1:
            raise CliError(f"{output}: one output file for {len(files)} scenes; give a folder instead")
        return [(files[0], [Path(output)])]
    folder = Path(output or "out")
    return [(f, [folder / f"{f.stem}.exr", folder / f"{f.stem}.png"]) for f in files]


def _check_limits(args):
    if args.supersample and args.supersample > MAX_SUPERSAMPLE:
        raise CliError(f"--supersample: expected at most {MAX_SUPERSAMPLE}, got {args.supersample}")
    for flag in ("width", "height"):
        v = getattr(args, flag)
        if v and v > MAX_IMAGE_SIZE:
            raise CliError(f"--{flag}: expected at most {MAX_IMAGE_SIZE}, got {v}")


def _write(out: Path, img, exposure: float):
    from . import image
    try:
        image.write_image(out, img, exposure)
    except OSError as e:
        raise CliError(f"{out}: cannot write ({e.strerror or e})") from None


def render_command(args) -> int:
    from . import backend, geometry, inputs, materials
    from .render import Renderer
    files = scene_files(args.scenes)
    _check_limits(args)
    plans = []
    table = None
    for f, outs in _targets(files, args.output):   # validate every scene before writing anything
        with step("loading", f):
            s = inputs.load_scene_file(f, dict(args.defines), args.skip_unsupported)
        for w in s.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if any(o.shape == "mesh" for o in s.objects):
            with step("reading the meshes", f):
                geometry.scene_geometry(s)   # reads the mesh files (cached for the render)
        parameters = args.phong_parameters or s.render.phong_parameters
        if parameters == "fitted":
            with step("reading the fitted parameters", f):
                table = table or materials.FittedTable.read()
                materials.material_params(s, parameters, args.model or s.render.model, table)   # every fit exists
        plans.append((s, outs, parameters))
    for s, outs, parameters in plans:
        try:
            with step("rendering", s.path):
                frame = Renderer(s, args.backend, phong_parameters=parameters, fitted=table).render(
                    args.shading, args.model, args.supersample, args.width, args.height)
        except backend.BackendError as e:
            raise CliError(str(e)) from None
        for out in outs:
            with step(f"writing {out}", s.path):
                _write(out, frame.image, args.exposure)
        st, tm = frame.stats, frame.timings
        passes = ", ".join(f"{k} {1000 * v:.1f} ms" for k, v in tm.items() if k != "total")
        with step("reporting", s.path):
            print(f"{s.name}: {st['width']}x{st['height']} {st['shading']}/{st['model']} k={st['supersample']} "
                  f"{'(fitted parameters) ' if parameters == 'fitted' else ''}"
                  f"{st['triangles']} triangles -> {', '.join(map(str, outs))} in {1000 * tm['total']:.1f} ms "
                  f"({passes})")
    return 0


def main(argv=None) -> int:
    from .image import ImageError
    from .scene import SceneError
    args = _parser().parse_args(argv)
    try:
        if args.command == "render":
            return render_command(args)
    except (CliError, SceneError, ImageError) as e:
        print(one_line(f"phong: error: {e}"), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("phong: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - a bug: one line naming the scene and the step, the traceback in a log
        if os.environ.get("PHONG_DEBUG"):
            raise
        print(report(e, "phong", output_folder(args.output or "out")), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
