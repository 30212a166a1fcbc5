"""The table of a report's phases: where the time of ``make report`` goes.

Two sources, one table:

- the steps the Makefile times (sweeps, atlas, run, dashboard): ``STEPS_FILE`` in the report's
  folder, a line per step, ``STEP START END STATUS`` (START and END in seconds since the epoch, the
  step's exit status);
- the run's own phases (validation.phases), from its metrics.json: ``phases``, its scenes' phases
  summed and its own (load, pages), shown under the run's step. What the step took beyond them is
  the process's start-up (imports), the history's record and the summary: ``rest``.

    steps = read_steps(OUTDIR / STEPS_FILE)        # [] when the file is not there
    rows = table_rows(steps, read_run(OUTDIR))     # [Row(level, phase, seconds, note)]

A share is a row's seconds over the total of the steps (the run's wall time when there are none).
In a run on several workers the phases add up the workers' time (more than the run's wall time):
their rest is then not shown.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from validation.errors import CliError
from validation.phases import RUN_PHASES

__all__ = ["STEPS_FILE", "STEP_TEXT", "Row", "read_steps", "read_run", "table_rows", "print_table"]

#: the Makefile's record of its steps, in the report's folder
STEPS_FILE = "phases.txt"
#: what each step of `make report` does
STEP_TEXT = {"sweeps": "phong-validate sweep: accuracy against time, three scenes",
             "atlas": "phong-validate atlas: the materials atlas",
             "run": "phong-validate run: the suite and the spectra scenes, recorded in the history",
             "dashboard": "phong-validate dashboard: the history's site"}
_PHASE_TEXT = dict(RUN_PHASES)


@dataclass(frozen=True)
class Row:
    """One line of the table: a step (level 0), a phase of the run (level 1) or the total (level -1)."""
    level: int
    phase: str
    seconds: float | None
    note: str = ""


def _number(text: str, where: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise CliError(f"{where}: expected a number, got {text!r}") from None
    if not math.isfinite(x):
        raise CliError(f"{where}: expected a finite number, got {text!r}")
    return x


def read_steps(path) -> list[dict]:
    """[{step, seconds, status, started}] of the Makefile's steps file (module docstring), in its
    order; [] when there is none. CliError on a line that is not ``STEP START END STATUS``."""
    path = Path(path)
    if not path.is_file():
        return []
    out = []
    for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        where = f"{path} line {i}"
        if len(parts) != 4:
            raise CliError(f"{where}: expected 'STEP START END STATUS', got {line.strip()[:80]!r}")
        start, end = _number(parts[1], where + " START"), _number(parts[2], where + " END")
        status = _number(parts[3], where + " STATUS")
        if end < start:
            raise CliError(f"{where}: END {parts[2]} is before START {parts[1]}")
        out.append({"step": parts[0], "seconds": end - start, "status": int(status), "started": start})
    return out


def read_run(outdir) -> dict | None:
    """A run's metrics.json in ``outdir``, or None where there is none; CliError where it is not a
    run's document."""
    path = Path(outdir) / "metrics.json"
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise CliError(f"{path}: not readable as JSON ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("summary"), dict):
        raise CliError(f"{path}: not a run's metrics.json (no summary)")
    return doc


def _seconds(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


def _references(doc: dict) -> str:
    """How many of the run's Mitsuba renders came from the cache: what makes a run cold or warm."""
    refs = [r for s in doc.get("scenes", []) if isinstance(s, dict) for r in s.get("renders", [])
            if isinstance(r, dict) and r.get("side") == "mitsuba" and not r.get("same_as")]
    cached = sum(1 for r in refs if r.get("cached"))
    return f"{cached} of {len(refs)} from the cache" if refs else ""


def _run_rows(doc: dict, step_seconds: float | None) -> list[Row]:
    """The run's phases (level 1) and, when the run ran in this process, its rest."""
    phases = doc.get("phases")
    if not isinstance(phases, dict):
        return [Row(1, "phases", None, "not recorded (a run older than its phases)")]
    rows = []
    for name, s in phases.items():
        note = _PHASE_TEXT.get(name, "")
        if name == "references":
            note = f"{note}: {_references(doc)}" if _references(doc) else note
        rows.append(Row(1, str(name), _seconds(s), note))
    settings = doc.get("settings") if isinstance(doc.get("settings"), dict) else {}
    cluster = settings.get("cluster") if isinstance(settings.get("cluster"), dict) else {}
    total = sum(r.seconds or 0.0 for r in rows)
    if cluster.get("mode", "in-process") != "in-process":
        rows.append(Row(1, "rest", None, "the phases add up the workers' time (a run on several workers)"))
    elif step_seconds is not None:
        rows.append(Row(1, "rest", max(0.0, step_seconds - total),
                        "start-up (imports), the history's record, the summary"))
    return rows


def _run_wall(doc: dict) -> float | None:
    """The run's wall time from its metrics.json alone: summary.seconds (its scenes, from the end of
    loading to the document) with its load and pages phases around it."""
    wall = _seconds(doc["summary"].get("seconds"))
    phases = doc.get("phases") if isinstance(doc.get("phases"), dict) else {}
    return None if wall is None else wall + sum(_seconds(phases.get(k)) or 0.0 for k in ("load", "pages"))


def table_rows(steps: list[dict], doc: dict | None) -> list[Row]:
    """The table's rows (module docstring): each step, the run's phases under its step (or alone,
    when the Makefile timed no steps), the total."""
    rows = []
    for st in steps:
        note = STEP_TEXT.get(st["step"], "")
        if st["status"] != 0:
            note = f"exit status {st['status']}" + (f"; {note}" if note else "")
        rows.append(Row(0, st["step"], st["seconds"], note))
        if st["step"] == "run" and doc is not None:
            rows += _run_rows(doc, st["seconds"])
    if not any(st["step"] == "run" for st in steps) and doc is not None:
        rows.append(Row(0, "run", _run_wall(doc), "the run from loading its scenes to its pages"))
        rows += _run_rows(doc, None)
    total = sum(st["seconds"] for st in steps) if steps else next((r.seconds for r in rows if r.level == 0), None)
    rows.append(Row(-1, "total", total, f"{len(steps)} steps" if steps else "the run alone"))
    return rows


def print_table(rows: list[Row], title: str, console=None) -> None:
    """The rows as one rich table: phase, seconds, share of the total, what it is."""
    import sys

    from rich.console import Console
    from rich.table import Table
    console = console or Console(width=None if sys.stdout.isatty() else 150, markup=False, highlight=False)
    total = rows[-1].seconds if rows else None
    t = Table(title=title, title_justify="left")
    t.add_column("phase", no_wrap=True)
    t.add_column("s", justify="right")
    t.add_column("share", justify="right")
    t.add_column("what")
    for i, r in enumerate(rows):
        name = ("  " + r.phase) if r.level == 1 else r.phase
        s = "-" if r.seconds is None else f"{r.seconds:.1f}"
        share = (f"{100 * r.seconds / total:.0f} %" if r.seconds is not None and total else "")
        t.add_row(name, s, share, r.note, end_section=i == len(rows) - 2)
    console.print(t)
