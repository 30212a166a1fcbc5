"""``phong-validate``: the harness's command line, a small dispatcher of subcommands.

    phong-validate run SCENE_OR_DIR... [-o OUTDIR] [--spp N]  # validation/run.py: the report
    phong-validate reference SCENE -o OUT.exr [--spp N]     # validation/reference.py

Each subcommand lives in its own module, listed in :data:`SUBCOMMANDS` as
``name: (module, one-line help)``; the module provides ``add_arguments(parser)`` and
``command(args) -> int`` (or ``run(args) -> int``). A module is imported only when its subcommand runs (or ``--help``
asks for it), so ``phong-validate --help`` does not load Mitsuba. To add one (``run``, ``sweep``,
``bench``, ``regress``, ``dashboard``), add a line to SUBCOMMANDS.

Exit status: 0 done; 1 a comparison or regression failed (the subcommand returns it); 2 bad input
or environment: one line on stderr naming the file and key, no traceback (``PHONG_DEBUG=1``
shows it), and nothing half-written.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

__all__ = ["main", "SUBCOMMANDS", "CliError", "positive_int"]

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("validation.run", "render scenes natively and in Mitsuba and write the comparison report"),
    "reference": ("validation.reference", "render a scene's Mitsuba reference: mean and standard-error EXRs"),
    "bench": ("validation.bench", "time the native renderer against Mesa's llvmpipe on the same frame"),
    "sweep": ("validation.sweep", "what accuracy costs in time: a grid of settings, its Pareto front"),
}


# one set of command-line conventions for both console scripts
from phong.cli import CliError, _Parser, positive_int  # noqa: E402,F401 - re-exported
from phong.scene import one_line  # noqa: E402,F401


def _subcommand_name(argv) -> str | None:
    """The first argument that names a subcommand (only that module needs importing)."""
    for a in argv:
        if a in SUBCOMMANDS:
            return a
    return None


def _parser(load: set[str]) -> argparse.ArgumentParser:
    p = _Parser(prog="phong-validate",
                description="Validate the native Phong renderer against Mitsuba 3.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if name in load:
            importlib.import_module(module).add_arguments(sp)
    return p


def _known_errors() -> tuple[type, ...]:
    from phong.image import ImageError
    from phong.scene import SceneError
    from validation import cli as this  # the importable module's class (this file may run as __main__)
    errors: list[type] = [CliError, this.CliError, SceneError, ImageError, OSError]
    try:
        from phong.backend import BackendError
        errors.append(BackendError)
    except ImportError:  # pragma: no cover
        pass
    try:
        from validation.mitsuba_scene import MitsubaSceneError
        from validation.reference import ReferenceError
        errors += [MitsubaSceneError, ReferenceError]
    except ImportError:  # pragma: no cover - mitsuba missing: reported where it is imported
        pass
    return tuple(errors)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    name = _subcommand_name(argv)
    try:
        parser = _parser({name} if name else set())
    except ImportError as e:
        print(one_line(f"phong-validate: error: cannot load the {name} command ({e})"), file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    module = importlib.import_module(SUBCOMMANDS[args.command][0])
    run = getattr(module, "command", None) or getattr(module, "run")
    try:
        return int(run(args) or 0)
    except KeyboardInterrupt:
        print("phong-validate: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - every failure becomes one line and exit status 2
        if os.environ.get("PHONG_DEBUG"):
            raise
        known = isinstance(e, _known_errors())
        if isinstance(e, OSError) and e.filename:
            msg = f"{e.filename}: {e.strerror or e}"
        else:
            msg = str(e) if known else f"{type(e).__name__}: {e}"
        print(one_line(f"phong-validate: error: {msg}"), file=sys.stderr)
        return 2


if __name__ == "__main__":
    from validation.cli import main as _main  # one CliError class, whichever way this file was started
    sys.exit(_main())
