"""``phong-validate sweep SCENE_OR_DIR... [-o OUTDIR] [--quick] [--runs N] [--no-cache]
[--figure-style screen|paper] [--workers N | --cluster ADDRESS] [--cache DIR]``: what accuracy costs
in time (validation/perf/sweep.py), a page per scene in OUTDIR/<scene>/ (its plot as PNG, PDF and
SVG, its table as CSV and LaTeX; <scene> is the scene's report folder as ``run`` names it,
validation.names.folder_name, and two scenes that would share one are refused with exit status 2).
With ``--workers`` / ``--cluster`` every point of every scene is a task on Dask (validation.cluster);
the pages say which machines timed them."""
from __future__ import annotations

from pathlib import Path

from validation.commands.args import add_cluster, add_figure_style, add_scene_inputs, defines, positive_int


def add_arguments(parser) -> None:
    parser.add_argument("scenes", nargs="+", metavar="SCENE", help="scene .toml or Mitsuba .xml files, or folders of "
                                                                     ".toml files")
    add_scene_inputs(parser)
    parser.add_argument("-o", "--output", default="reports/sweeps", metavar="OUTDIR",
                        help="writes OUTDIR/<scene>/sweep.{json,png,html} (default: reports/sweeps)")
    parser.add_argument("--quick", action="store_true", help="a smaller grid and spp ladder (tests, CI)")
    parser.add_argument("--runs", type=positive_int, default=5,
                        help="warm renders per point, the median is kept (default 5)")
    parser.add_argument("--no-cache", action="store_true", help="measure again even if a cached sweep exists")
    add_figure_style(parser)
    add_cluster(parser, "sweep point")


def command(args) -> int:
    from validation.store import using_cache
    with using_cache(args.cache):
        return _command(args)


def _command(args) -> int:
    import phong
    from validation.cluster.client import connect
    from validation.commands.common import warnings_to_stderr
    from validation.perf import sweep, sweep_page
    from validation.progress import rich_progress
    from validation.publish import figures
    from validation.suite import collect, load_scene_file, report_folders
    files = collect(args.scenes)                  # each file once, as run takes them
    scenes = [load_scene_file(f, defines(args), args.skip_unsupported) for f in files]
    for s in scenes:
        phong.geometry.scene_geometry(s)          # a bad mesh fails here, before anything is written
    folders = report_folders(zip(files, scenes, strict=True))   # run's folders: its report shows the sweep
    out = Path(args.output)
    with warnings_to_stderr(), figures.style(args.figure_style):
        pool = connect(args.workers, args.cluster, args.cache, args.figure_style, tls=args.tls)
        if pool is not None:
            with pool:
                results = sweep.sweeps_on(pool, scenes, quick=args.quick, runs=args.runs, cache=not args.no_cache)
            for s, res, folder in zip(scenes, results, folders, strict=True):
                _write(sweep_page, s, res, out / folder)
            return 0
        with rich_progress(transient=True) as bar:
            for s, folder in zip(scenes, folders, strict=True):
                task = bar.add_task(s.name, total=1)

                def step(done, total, what, task=task, name=s.name):
                    bar.update(task, total=total, completed=done, description=f"{name}: {what}")

                res = sweep.sweep(s, quick=args.quick, runs=args.runs, progress=step, cache=not args.no_cache)
                _write(sweep_page, s, res, out / folder)
    return 0


def _write(sweep_page, scene, res: dict, folder: Path) -> None:
    """A scene's sweep page into ``folder``, and its answers on stdout."""
    paths = sweep_page.write(res, folder)
    cached = " (cached timings)" if res.get("cached") else ""
    print(f"{scene.name}: {len(res['native'])} native settings, {len(res['mitsuba'])} Mitsuba spp "
          f"-> {paths['html']}{cached}")
    for line in res["sentences"]:
        print(f"  {line}")
