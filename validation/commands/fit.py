"""``phong-validate fit SCENE_OR_DIR... -o DIR [--metric log|l2] [--samples N]``: the best Phong
(and Blinn-Phong) each non-phong material of the scenes allows, against Mitsuba's own BSDF.

Writes DIR/fit.json, DIR/fit.html and DIR/fit/*.png (validation.fit.document), atomically (a
staging folder moved into DIR at the end), and records the fitted parameters in the table the
native renderer reads (``phong render --phong-parameters fitted``); a table of the fits goes to
stdout (validation.fit.console). A scene set without a
material to fit says so and exits 0, writing nothing.

Exit status: 0 done (a fit that did not converge is reported with its error, and warned about);
2 bad input or environment.
"""
from __future__ import annotations

from pathlib import Path

from validation.commands.args import add_figure_style, add_scene_inputs, defines, non_negative_int, positive_int
from validation.commands.common import warnings_to_stderr


def add_arguments(parser) -> None:
    from validation.fit.directions import DEFAULT_SAMPLES
    from validation.fit.objective import DEFAULT_METRIC, METRICS
    parser.add_argument("scenes", nargs="+", metavar="SCENE_OR_DIR",
                        help="scene .toml or Mitsuba .xml files, or folders of .toml files")
    add_scene_inputs(parser)
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="where fit.json and fit.html go")
    parser.add_argument("--metric", choices=METRICS, default=DEFAULT_METRIC,
                        help=f"the error minimized (default {DEFAULT_METRIC}: cosine-weighted log error; "
                             "l2: Ngan et al.'s cosine-weighted L2)")
    parser.add_argument("--samples", type=positive_int, default=DEFAULT_SAMPLES, metavar="N",
                        help=f"direction pairs (rounded up to a power of two; default {DEFAULT_SAMPLES})")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="the direction set's scrambling seed")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write $PHONG_CACHE/fits")
    add_figure_style(parser)


def command_line(args) -> list[str]:
    return (["phong-validate", "fit", *map(str, args.scenes), "-o", str(args.output), "--metric", args.metric,
             "--samples", str(args.samples), "--seed", str(args.seed), "--figure-style", args.figure_style]
            + (["--no-cache"] if args.no_cache else []))


def command(args) -> int:
    from phong.materials import material_digest
    from validation.fit import console, document, table
    from validation.progress import rich_progress
    from validation.publish import figures
    from validation.store import Staging, check_writable, write_json
    from validation.suite import collect, load_all
    outdir = Path(args.output)
    check_writable(outdir, folder=True)
    scenes = load_all(collect(args.scenes), None, defines(args), args.skip_unsupported)
    pairs = document.foreign_materials(scenes)
    if not pairs:
        files = ", ".join(str(s.file) for s in scenes)
        print(f"nothing to fit: no diffuse, roughplastic or roughconductor material in {files} "
              f"(phong materials and dielectrics' stand-ins are their own fit)")
        return 0
    with warnings_to_stderr():
        with rich_progress() as bar:
            fits = document.fit_all(pairs, args.metric, args.samples, args.seed, not args.no_cache, bar)
        materials = {material_digest(m): m for _, m in pairs}
        path = table.record([(materials[d], f) for d, by in fits.items() for f in by.values()])
        doc = document.document(pairs, fits, args.metric, args.samples, args.seed, command_line(args), str(path))
        with Staging(outdir, last=("fit.json", "fit.html")) as staging, figures.style(args.figure_style):
            write_json(staging.root / "fit.json", doc)
            document.write_outputs(staging.root, doc, fits, materials)
            staging.commit()
        console.print_summary(doc, path, outdir)
    return 0
