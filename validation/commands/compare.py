"""``phong-validate compare BASE NEW [--history DB] [--factor 1.1] [--junit F] [--markdown F] [--json F]``.

BASE and NEW are report folders, run ids of the history or git refs (validation.history.refs);
every measure of every scene both ran is judged (validation.history.compare), a summary goes to
stdout, and the comparison is written as JUnit XML, Markdown and / or JSON where asked.

Exit status: 0 no regression; 1 a regression (a scene turned to fail, a rung's noise-free error
grew beyond its noise, a reference changed while its scene did not, a pass got slower); 2 bad
input or environment (a name that is no run, an unusable database: one line on stderr).

A change accepted since BASE (``phong-validate accept``: validation.history.accept) is judged against
its accepted run instead: the intended change is no regression.

``--remeasure [SCENE_OR_DIR...] [--frames N] [--seed S] [--repo DIR]``: BASE and NEW are git refs or source folders,
measured now, interleaved frame by frame (validation.remeasure); the scenes default to
validation.remeasure.DEFAULT_SCENES. The outputs and the exit status are the same; ``--history DB``
(given on the command line: the variable alone does not record) keeps the result as an A/B pair
(validation.history.pairs), which the dashboard shows.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from validation.commands.args import non_negative_int, positive_int
from validation.history.settings import FACTOR


def _factor(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {text!r}") from None
    if not v >= 1 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 1, got {text}")
    return v


def add_arguments(parser) -> None:
    parser.add_argument("base", metavar="BASE", help="a report folder, a run id of --history, or a git ref")
    parser.add_argument("new", metavar="NEW", help="the same, for the run to judge")
    parser.add_argument("--history", metavar="DB", help="the run history: an SQLite path or an SQLAlchemy URL "
                                                        "(needed for run ids and git refs; default: "
                                                        "$PHONG_VALIDATE_HISTORY)")
    parser.add_argument("--factor", type=_factor, default=FACTOR,
                        help=f"a timing regresses when its median grows beyond this factor (default {FACTOR})")
    parser.add_argument("--junit", metavar="FILE", help="write the comparison as JUnit XML")
    parser.add_argument("--markdown", metavar="FILE", help="write the comparison as Markdown")
    parser.add_argument("--json", metavar="FILE", help="write the comparison as JSON")
    parser.add_argument("--remeasure", nargs="*", metavar="SCENE_OR_DIR",
                        help="BASE and NEW are git refs or source folders: render these scenes (default: a fast "
                             "subset of scenes/) with both, interleaved frame by frame, and judge the paired times")
    parser.add_argument("--frames", type=positive_int, default=30,
                        help="--remeasure: timed frames a side per scene (default 30; 10 at least to be judged)")
    parser.add_argument("--repo", metavar="DIR", default=None,
                        help="--remeasure: the git repository of BASE and NEW (default: this harness's own)")
    parser.add_argument("--threads", type=non_negative_int, default=1,
                        help="--remeasure: Dr.Jit threads per build (default 1: steadier on a shared machine; "
                             "0: Dr.Jit's own count)")
    parser.add_argument("--processes", type=positive_int, default=3,
                        help="--remeasure: worker processes per build, the fastest judged (default 3)")
    parser.add_argument("--seed", type=int, default=None,
                        help="--remeasure: the seed of the A / B order of every pair (default: a fresh one)")


def _remeasure(args):
    from validation.builds.git import code_repository
    from validation.remeasure import default_scenes, remeasure
    from validation.suite import collect
    files = collect(args.remeasure) if args.remeasure else default_scenes(code_repository())
    return remeasure(args.base, args.new, files, frames=args.frames, seed=args.seed, factor=args.factor,
                     threads=args.threads, processes=args.processes,
                     repo=Path(args.repo) if args.repo else None, echo=print)


def command(args) -> int:
    from validation.history.accept import rebase
    from validation.history.compare import compare
    from validation.history.database import history_target, open_history
    from validation.history.refs import resolve
    from validation.store import check_writable
    outputs = [(Path(p), kind) for p, kind in ((args.junit, "junit"), (args.markdown, "markdown"),
                                                (args.json, "json")) if p]
    for path, _ in outputs:
        check_writable(path)
    target = history_target(args.history)
    if args.remeasure is not None:
        history = open_history(target) if args.history else None    # opened first: a bad URL costs no builds
        try:
            result = _remeasure(args)
            if history is not None:
                from validation.history.pairs import record_pair
                pid = record_pair(history, result, args.base, args.new)
                print(f"recorded as A/B pair {pid} of {history.where}")
        finally:
            if history is not None:
                history.close()
        return _write(result, outputs)
    history = open_history(target) if target else None
    try:
        new = resolve(args.new, history)
        base = resolve(args.base, history, prefer_machine=new.machine_key)
        result = compare(base, new, factor=args.factor)
        if history is not None:                  # a change accepted since BASE: judged against its run
            result = rebase(result, history, factor=args.factor)
    finally:
        if history is not None:
            history.close()
    return _write(result, outputs)


def _write(result, outputs) -> int:
    """The comparison written where asked and summarised on stdout; its exit status."""
    from validation.history import reporters
    from validation.store import write_json, write_text
    for path, kind in outputs:
        if kind == "json":
            write_json(path, reporters.as_json(result))
        else:
            write_text(path, reporters.as_junit(result) if kind == "junit" else reporters.as_markdown(result))
    reporters.print_comparison(result)
    return result.exit_status
