"""``phong-validate run SCENE_OR_DIR... [-o OUTDIR] [--spp N] [--supersample K] ...``: the main job.

Every scene is loaded and checked first (validation.suite: bad input exits 2 before anything
renders), and so is every other renderer's image (``--image LABEL=PATH``) and callable
(``--renderer LABEL=module:function``, validation.ladder.external); then each scene's divergence
ladder renders (validation.ladder), the other renderers' images are measured on it, its stability
table is checked (validation.stability), and its files and entry are written into a staging folder that
moves into OUTDIR only when the whole run has succeeded (validation.store.Staging): OUTDIR/index.html,
OUTDIR/metrics.json, OUTDIR/<scene>/... (validation.report). A summary table goes to stdout.

With ``--workers N`` or ``--cluster ADDRESS`` each scene's ladder is a task on Dask
(validation.cluster): the scenes are still loaded and checked here first, the tasks' files come
back and are written into the same staging folder, and a scene whose task raises is reported as an
error (its message in metrics.json and on the page) while the others finish, and the run exits 1.

With ``--history DB`` the run is then recorded in the run history (validation.history): after
the report is committed, so a history that cannot be written (a corrupt or foreign file, a server
that cannot be reached) exits 2 with one line and leaves the report written; the record is one
transaction, all or nothing. ``--commit`` / ``--branch`` name the code's version (default: git's).

Exit status: 0 every test that must pass passed; 1 one failed (an agreement test that must pass,
a scene's stability table, a scene of FOLDER/refused/ that the loader accepted, a scene whose
cluster task raised: validation.report.outcome, which also assembles metrics.json); 2 bad input or
environment (one line on stderr naming the file and key; nothing written), or a lost scheduler
(nothing written); 130 interrupted (nothing written).
"""
from __future__ import annotations

from pathlib import Path

from validation.commands.args import (
    add_cluster,
    add_figure_style,
    add_scene_inputs,
    commit_sha,
    defines,
    non_negative_int,
    positive_int,
    spp_or_auto,
    supersample,
)
from validation.commands.common import warnings_to_stderr
from validation.ladder.settings import DEFAULT_SUPERSAMPLE, MUST_PASS_MODES, LadderSettings


def add_arguments(parser) -> None:
    parser.add_argument("scenes", nargs="+", metavar="SCENE_OR_DIR",
                        help="scene .toml or Mitsuba .xml files, or folders of .toml files")
    add_scene_inputs(parser)
    parser.add_argument("-o", "--output", default="reports/latest", metavar="OUTDIR",
                        help="the report's folder (default reports/latest)")
    parser.add_argument("--spp", type=spp_or_auto, help="reference samples per pixel, at least 2, or \"auto\" (until "
                                                        "precise enough; default: each scene's [reference] spp)")
    parser.add_argument("--supersample", type=supersample, metavar="K",
                        help=f"native K x K samples per pixel (default {DEFAULT_SUPERSAMPLE}, or the scene's if more)")
    parser.add_argument("--must-pass", choices=MUST_PASS_MODES, default="auto",
                        help="which agreement tests must pass: auto (where the physics says so), all, none")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="the references' base seed (default 0)")
    parser.add_argument("--backend", choices=("llvm", "cuda"), default="llvm", help="Dr.Jit backend of both sides")
    parser.add_argument("--timing-runs", type=positive_int, default=3, metavar="R",
                        help="warm frames per native render and per effect variant (default 3; every sample "
                             "is kept, medians shown; compare judges timings from 7)")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write the reference cache")
    parser.add_argument("--image", action="append", default=[], metavar="LABEL=PATH.exr",
                        help="another renderer's image of the scene (its resolution, linear radiance, RGB(A) EXR), "
                             "measured as the native rungs are; {scene} in PATH stands for each scene's name "
                             "(needed with several scenes); repeatable")
    parser.add_argument("--renderer", action="append", default=[], metavar="LABEL=module:function",
                        help="a Python callable function(scene, width, height) -> float32 (H, W, 3) radiance, "
                             "called per scene and measured likewise, e.g. "
                             "llvmpipe=validation.perf.llvmpipe:render; repeatable")
    parser.add_argument("--history", metavar="DB", help="record the run in this history: an SQLite path or an "
                                                        "SQLAlchemy URL (postgresql://...); default: "
                                                        "$PHONG_VALIDATE_HISTORY where it is set")
    parser.add_argument("--commit", type=commit_sha, metavar="SHA", help="the code's commit (default: git's HEAD)")
    parser.add_argument("--branch", metavar="NAME", help="the code's branch (default: git's)")
    add_figure_style(parser)
    add_cluster(parser, "scene's ladder")


def sources(args) -> list:
    """The --image and --renderer options, parsed (CliError on a malformed one)."""
    from validation.ladder import external
    return [external.parse_image(t) for t in args.image] + [external.parse_renderer(t) for t in args.renderer]


def command_line(args) -> list[str]:
    """The command as given (its options in canonical form), for metrics.json: a password in it
    masked (validation.masking)."""
    from validation.masking import masked
    out = ["phong-validate", "run", *map(str, args.scenes), "-o", str(args.output)]
    for k, v in defines(args).items():
        out += ["-D", f"{k}={v}"]
    out += ["--skip-unsupported"] if getattr(args, "skip_unsupported", False) else []
    for opt in ("spp", "supersample", "must_pass", "seed", "backend", "timing_runs", "figure_style"):
        out += [f"--{opt.replace('_', '-')}", str(getattr(args, opt))] if getattr(args, opt) is not None else []
    for opt in ("image", "renderer"):
        for v in getattr(args, opt):
            out += [f"--{opt}", v]
    out += ["--no-cache"] if args.no_cache else []
    for opt in ("history", "commit", "branch", "workers", "cluster", "cache"):
        out += [f"--{opt}", str(getattr(args, opt))] if getattr(args, opt, None) is not None else []
    return masked(out)


def record(args, doc: dict, outdir: Path) -> None:
    """The run into ``--history`` (validation.history), once its report is written; says where."""
    from validation.history.backfill import hand_back_run_id
    from validation.history.database import open_history
    from validation.history.record import record_run
    history = open_history(args.history)
    try:
        run_id = record_run(history, doc, outdir)
    finally:
        history.close()
    hand_back_run_id(run_id)                   # a backfilled run: the backfill reads it there, not from stdout
    print(f"history: recorded run {run_id} in {history.where}")


def command(args) -> int:
    from validation.store import using_cache
    with using_cache(args.cache):
        return _command(args)


def _command(args) -> int:
    import contextlib
    import dataclasses
    import time

    import phong
    from validation.cluster.client import connect
    from validation.cluster.report import run_scenes
    from validation.history.database import database_url, history_target
    from validation.history.refs import code_source
    from validation.ladder import external
    from validation.phases import Phases
    from validation.progress import SceneProgress
    from validation.publish import figures
    from validation.report import outcome, pages
    from validation.report.console import print_summary
    from validation.report.scene import scene_report
    from validation.store import Staging, check_writable
    from validation.suite import collect, load_all
    outdir = Path(args.output)
    check_writable(outdir, folder=True)
    args.history = history_target(args.history)    # --history, else $PHONG_VALIDATE_HISTORY
    if args.history:                               # a malformed URL or an unwritable path exits 2 now; the
        url = database_url(args.history)           # database itself is opened once the report is written
        if url.get_backend_name() == "sqlite" and url.database:
            check_writable(url.database)
    code = code_source(args.commit, args.branch)
    phases = Phases()
    with phases.timed("load"):
        srcs = sources(args)
        scenes = load_all(collect(args.scenes), args.spp, defines(args), args.skip_unsupported)
        checked = external.check_sources(srcs, scenes)   # every image read and checked, every callable imported
    phong.backend.types_for(args.backend)        # BackendError (exit 2) before anything renders
    settings = LadderSettings(spp=args.spp, supersample=args.supersample, seed=args.seed, backend=args.backend,
                              cache=not args.no_cache, must_pass=args.must_pass, timing_runs=args.timing_runs)
    t0 = time.perf_counter()
    with warnings_to_stderr(), Staging(outdir) as staging, figures.style(args.figure_style):
        pool = connect(args.workers, args.cluster, args.cache, args.figure_style, tls=args.tls)
        with pool or contextlib.nullcontext():
            if pool is None:
                with SceneProgress(len(scenes)) as progress:
                    entries = [scene_report(item, settings, progress, staging.root, srcs, checked) for item in scenes]
                errors = []
            else:
                entries, errors = run_scenes(pool, scenes, settings, srcs, checked, staging.root)
            where = pool.describe() if pool is not None else {"mode": "in-process"}
        refusals = outcome.refused(args.scenes)
        status = outcome.exit_status(entries, refusals, errors)
        recorded = dataclasses.asdict(settings) | {"figure_style": args.figure_style,
                                                    "external": [s.option for s in srcs], "cluster": where}
        doc = outcome.run_document(entries, errors, refusals, recorded, command_line(args), t0, status, code, outdir)
        pages.write_report(doc, staging.root, phases)
        staging.commit()
    print_summary(doc, outdir)
    if args.history:
        record(args, doc, outdir)
    return status
