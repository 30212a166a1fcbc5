"""``phong-validate phases [OUTDIR] [--steps FILE]``: the table of a report's phases and their times.

The steps the Makefile timed (``make report``: sweeps, atlas, run, dashboard; OUTDIR/phases.txt,
a line ``STEP START END STATUS`` each) and, under the run's step, the run's own phases from
OUTDIR/metrics.json (validation.phases): one table on stdout (validation.report.phase_table).

Exit status: 0 printed; 2 bad input (a malformed steps file or metrics.json, neither there: one
line naming the file).
"""
from __future__ import annotations

from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("outdir", nargs="?", default="reports/latest", metavar="OUTDIR",
                        help="the report's folder (default reports/latest)")
    parser.add_argument("--steps", metavar="FILE",
                        help="the Makefile's steps, a line 'STEP START END STATUS' each (default OUTDIR/phases.txt)")


def command(args) -> int:
    from validation.errors import CliError
    from validation.report import phase_table
    outdir = Path(args.outdir)
    steps_file = Path(args.steps) if args.steps else outdir / phase_table.STEPS_FILE
    if args.steps and not steps_file.is_file():
        raise CliError(f"{steps_file}: no such file")
    steps = phase_table.read_steps(steps_file)
    doc = phase_table.read_run(outdir)
    if not steps and doc is None:
        raise CliError(f"{outdir}: neither {phase_table.STEPS_FILE} nor metrics.json (no report's phases here)")
    rows = phase_table.table_rows(steps, doc)
    title = "make report: its phases" if steps else f"phong-validate run: its phases ({outdir})"
    phase_table.print_table(rows, title)
    return 0
