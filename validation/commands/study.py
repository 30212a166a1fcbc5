"""``phong-validate study SCENE --vary KEY=START:STOP:N [--vary KEY=V1,V2,...] [--log] -o DIR``: one
scene's divergence ladder across a grid of its parameters (validation.research).

A Mitsuba 3 XML scene varies its ``<default>`` parameters (``-D`` sets the others;
validation.research.variation): ``study scene.xml --vary r=0.2:0.8:4 -D spp=32``.

Every variant is made and checked by the loader first (a bad key or value: exit status 2 and one
line naming the file and the key, before anything renders); then the variants that DIR does not
hold yet render on the ladder, a progress bar over them, each kept in DIR/variants/ as soon as it
is done, so an interrupted study resumes where it stopped when run again. Then the plots (PNG,
PDF, SVG) and tables (CSV, LaTeX) of every measure against the first key, the page and
study.json are written (validation.research.outputs). With ``--workers N`` / ``--cluster ADDRESS``
each variant is a task on Dask (validation.cluster); ``--cache DIR`` is the reference cache.

Exit status: 0 done (a study reports, it does not judge); 2 bad input or environment; 130
interrupted (the finished variants are kept).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from validation.commands.args import (
    add_cluster,
    add_figure_style,
    add_scene_inputs,
    defines,
    non_negative_int,
    positive_int,
    supersample,
)


def study_spp(text: str) -> int:
    """``--spp N`` (at least 2) or ``--spp scene`` (the scene's own [reference] spp: 0 here)."""
    if text == "scene":
        return 0
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 2 or 'scene', got {text!r}") from None
    if v < 2:
        raise argparse.ArgumentTypeError(f"expected at least 2 (a standard error needs two samples), got {v}")
    return v


def add_arguments(parser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="the scene .toml or Mitsuba .xml file")
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=START:STOP:N|KEY=V1,V2,...",
                        help="a scene key path (material[0].exponent, light[0].size, object[0].subdivisions, "
                             "camera.fov, ...), or a Mitsuba XML scene's <default> name (its -D keys), and its "
                             "values; repeat for a grid")
    add_scene_inputs(parser)
    parser.add_argument("--log", action="store_true",
                        help="START:STOP:N ranges are geometric (and plotted on a log axis)")
    parser.add_argument("-o", "--output", required=True, metavar="DIR",
                        help="the study's folder (finished variants in DIR/variants are kept and reused)")
    parser.add_argument("--spp", type=study_spp, metavar="N|scene",
                        help="reference samples per pixel (default: 64, or the scene's own if fewer; 'scene': the "
                             "scene's own [reference] spp)")
    parser.add_argument("--supersample", type=supersample, metavar="K",
                        help="native K x K samples per pixel (default: the ladder's, 8, or the scene's if more)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="the references' base seed (default 0)")
    parser.add_argument("--backend", choices=("llvm", "cuda"), default="llvm", help="Dr.Jit backend of both sides")
    parser.add_argument("--timing-runs", type=positive_int, default=1, metavar="R",
                        help="warm runs per variant when timing the effects (default 1)")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write the reference cache")
    parser.add_argument("--region", metavar="NAME",
                        help="measure relMSE, CIEDE2000, FLIP and the gaps over one region of step 4's buffers "
                             "(shadow, highlight, grazing, unlit, rest, silhouette) instead of the whole image")
    parser.add_argument("--renderer", action="append", default=[], metavar="LABEL=module:function",
                        help="another renderer on every variant's ladder, as in phong-validate run; repeatable")
    add_figure_style(parser)
    add_cluster(parser, "variant")


def command_line(args) -> list[str]:
    """The command as given (its options in canonical form), for study.json."""
    out = ["phong-validate", "study", str(args.scene)]
    for v in args.vary:
        out += ["--vary", v]
    out += ["--log"] if args.log else []
    for k, v in defines(args).items():
        out += ["-D", f"{k}={v}"]
    out += ["--skip-unsupported"] if args.skip_unsupported else []
    out += ["-o", str(args.output)]
    for opt in ("spp", "supersample", "seed", "backend", "timing_runs", "figure_style"):
        v = getattr(args, opt)
        if v is not None:
            out += [f"--{opt.replace('_', '-')}", "scene" if opt == "spp" and v == 0 else str(v)]
    for v in args.renderer:
        out += ["--renderer", v]
    out += ["--region", args.region] if args.region else []
    for opt in ("workers", "cluster", "cache"):
        out += [f"--{opt}", str(getattr(args, opt))] if getattr(args, opt) is not None else []
    return out + (["--no-cache"] if args.no_cache else [])


def command(args) -> int:
    from validation.store import using_cache
    with using_cache(args.cache):
        return _command(args)


def _command(args) -> int:
    import contextlib

    import phong
    from validation.cluster.client import connect
    from validation.commands.common import interrupted, warnings_to_stderr
    from validation.errors import CliError
    from validation.ladder import external
    from validation.measure.regions import REGIONS
    from validation.progress import SceneProgress
    from validation.publish import figures
    from validation.research import outputs, study, variation
    from validation.store import check_writable
    from validation.suite import check_scene
    out = Path(args.output)
    check_writable(out, folder=True)
    axes = [variation.parse_vary(t, args.log) for t in args.vary]
    keys = [a.key for a in axes]
    variants = variation.variants(args.scene, axes, defines(args), args.skip_unsupported)
    own_spp = args.spp == 0 or "reference.spp" in keys
    for v in variants:
        check_scene(v.scene, args.scene, None if own_spp else (args.spp or 2))
    if args.region is not None and args.region not in (*REGIONS, "shadow"):
        raise CliError(f"--region {args.region}: expected one of {', '.join((*REGIONS, 'shadow'))}")
    sources = [external.parse_renderer(t) for t in args.renderer]
    renderers = external.check_sources(sources, [])["renderers"]
    phong.backend.types_for(args.backend)        # BackendError (exit 2) before anything renders
    settings = study.StudySettings(spp=args.spp, supersample=args.supersample, seed=args.seed, backend=args.backend,
                                   cache=not args.no_cache, timing_runs=args.timing_runs)
    with warnings_to_stderr(), figures.style(args.figure_style):
        try:
            pool = connect(args.workers, args.cluster, args.cache, args.figure_style, tls=args.tls)
            with pool or contextlib.nullcontext():
                results = study.run(variants, keys, settings, out, sources, renderers, progress_factory=SceneProgress,
                                    pool=pool)
        except BaseException as e:
            if not (isinstance(e, KeyboardInterrupt) or interrupted()):
                raise
            print(f"phong-validate study: interrupted; the finished variants are kept in {out / 'variants'}: "
                  f"run the same command again to render the others", file=sys.stderr)
            raise
        rows = study.measures(results, args.region)
        doc = study.document(variants[0].scene.name, args.scene, command_line(args), axes, settings,
                             [s.option for s in sources], args.region)
        doc = outputs.write(out, doc, results, rows, axes)
    print(f"{doc['scene']}: {len(results)} variants -> {out / 'index.html'}")
    for line in doc["crossings"]:
        print(f"  {line}")
    return 0
