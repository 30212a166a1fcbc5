"""``phong-validate``: the harness's command line, a small dispatcher of subcommands.

    phong-validate run SCENE_OR_DIR... [-o OUTDIR] [--spp N]    # the comparison report
    phong-validate reference SCENE -o OUT.exr [--spp N]       # one Mitsuba reference
    phong-validate study SCENE --vary KEY=START:STOP:N [--vary ...] -o DIR   # a parameter study
    phong-validate compare BASE NEW [--history DB] [--junit F] [--markdown F] [--json F]
    phong-validate dashboard --history DB -o SITE             # the regression dashboard
    phong-validate accept SCENE... --run ID|REF --note TEXT   # a change marked as intended
    phong-validate history A..B --history DB [RUN OPTIONS]    # backfill: every commit of a range
    phong-validate bench | sweep ...
    phong-validate fit SCENE_OR_DIR... -o DIR                 # the best Phong each material allows
    phong-validate atlas -o DIR                               # errors against roughness, per family
    phong-validate phases [OUTDIR]                            # where make report's time went
    phong-validate export SCENE -o OUT.xml [--format mitsuba]  # the truth as Mitsuba 3 XML
    phong-validate export SCENE --format gltf|obj -o DIR      # the scene as standard assets

Each subcommand is a module of this package, listed in :data:`SUBCOMMANDS` as
``name: one-line help``; the module provides ``add_arguments(parser)`` and ``command(args) -> int``.
It is argparse and glue only, and imports the harness inside ``command``: a module is imported
only when its subcommand runs (or its ``--help`` is asked for), so ``phong-validate --help`` does
not load Mitsuba.

Exit status: 0 done; 1 a comparison or regression failed (the subcommand returns it); 2 bad input
or environment: one line on stderr naming the file and key, no traceback (``PHONG_DEBUG=1``
shows it), and nothing half-written. An unexpected error (a bug) exits 2 as well, with one line
that names the scene and the step that failed (as the pipeline marked it with phong.failures.step)
and the file holding its traceback, a new temporary file: the ``-o`` folder is left as it was
(outputs are staged and replace it whole only when done).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from phong import cli as phong_cli
from phong import failures
from phong.backend import BackendError
from phong.image import ImageError
from phong.scene import SceneError, one_line
from validation.commands.common import catch_interrupts, interrupted
from validation.errors import HarnessError
from validation.masking import masked

__all__ = ["main", "SUBCOMMANDS", "KNOWN_ERRORS"]

SUBCOMMANDS: dict[str, str] = {
    "run": "render scenes natively and in Mitsuba and write the comparison report",
    "reference": "render a scene's Mitsuba reference: mean and standard-error EXRs",
    "bench": "time the native renderer against Mesa's llvmpipe on the same frame",
    "sweep": "what accuracy costs in time: a grid of settings, its Pareto front",
    "study": "one scene's ladder across a grid of its parameters: every measure plotted and tabled, resumable",
    "fit": "the best Phong (and Blinn-Phong) each material allows against its Mitsuba BSDF",
    "atlas": "where Phong diverges: errors against roughness for plastics and conductors",
    "compare": "compare two runs (report folders, history run ids or git refs); exit 1 on a regression",
    "dashboard": "the regression dashboard of a history: every series over commits, its change points, a static site",
    "accept": "mark a change as intended: the run becomes the new baseline of the scene's series",
    "history": "backfill a history: run the suite at each first-parent commit of A..B, each in its own worktree",
    "phases": "the table of a report's phases (make report's steps, the run's own) and their times",
    "export": "write what the harness renders as another format: the Mitsuba 3 XML of the truth (meshes as PLY), "
              "glTF 2.0 or OBJ + MTL for other renderers",
}

#: bad input or environment: one line and exit status 2
KNOWN_ERRORS = (HarnessError, phong_cli.CliError, SceneError, ImageError, BackendError, OSError)


def _subcommand_name(argv) -> str | None:
    """The first argument that names a subcommand (only that module needs importing)."""
    return next((a for a in argv if a in SUBCOMMANDS), None)


def _module(name: str):
    return importlib.import_module(f"{__name__}.{name}")


def _parser(load: str | None) -> argparse.ArgumentParser:
    p = phong_cli.Parser(prog="phong-validate", description="Validate the native Phong renderer against Mitsuba 3.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=phong_cli.Parser, metavar="COMMAND")
    for name, help_text in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if name == load:
            _module(name).add_arguments(sp)
    return p


def _message(e: BaseException) -> str:
    """The line for bad input or environment (one of KNOWN_ERRORS)."""
    if isinstance(e, OSError) and not isinstance(e, HarnessError) and e.filename:
        return f"{e.filename}: {e.strerror or e}"
    return str(e)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    name = _subcommand_name(argv)
    try:
        parser = _parser(name)
    except ImportError as e:
        print(one_line(f"phong-validate: error: cannot load the {name} command ({e})"), file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    catch_interrupts()
    try:
        return int(_module(args.command).command(args) or 0)
    except KeyboardInterrupt:
        print("phong-validate: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - every failure becomes one line and exit status 2
        if interrupted():         # Ctrl-C, come back as another library's error
            print("phong-validate: interrupted", file=sys.stderr)
            return 130
        if os.environ.get("PHONG_DEBUG"):
            raise
        if not isinstance(e, KNOWN_ERRORS):
            # a bug: where it happened, its traceback in a temporary file (a failed run leaves -o as it was)
            print(failures.report(e, "phong-validate", None, redact=masked), file=sys.stderr)
            return 2
        print(one_line(f"phong-validate: error: {_message(e)}"), file=sys.stderr)
        return 2
