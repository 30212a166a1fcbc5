"""A comparison (validation.history.compare) written for people and for CI.

    as_json(comparison)            the whole comparison: both runs, the settings, notes, every finding
    as_markdown(comparison)        regressions first, then the other changes, then counts (a PR comment)
    as_junit(comparison)           JUnit XML (junit-xml): one test suite per scene, one test case per
                                   finding; a regression is a failure, an untested measure is skipped
    print_comparison(comparison)   the console's summary: the regressions and changes, then counts

Every writer is atomic (validation.store).
"""
from __future__ import annotations

import sys

from junit_xml import TestCase, TestSuite, to_xml_report_string
from rich.console import Console
from rich.table import Table

from validation.clock import utc_now
from validation.history.compare import Comparison, Finding
from validation.store import finite

__all__ = ["as_json", "as_markdown", "as_junit", "print_comparison", "SCHEMA"]

SCHEMA = "phong-validation/compare"
QUIET = ("identical", "unchanged", "consistent", "not judged", "untested")   # counted, not listed one by one


def _run(r) -> dict:
    return {"where": r.where, "run": r.id, "report": r.report, "created": r.created, "commit": r.commit,
            "branch": r.branch, "dirty": r.dirty, "machine_key": r.machine_key, "exit_status": r.exit_status}


def as_json(c: Comparison) -> dict:
    return finite({"schema": SCHEMA, "schema_version": 1,
                   "created": utc_now(),
                   "base": _run(c.base), "new": _run(c.new), "settings": c.settings, "notes": c.notes,
                   "regression": bool(c.regressions), "exit_status": c.exit_status, "counts": c.counts(),
                   "regressions": [f.name for f in c.regressions], "findings": [f.as_dict() for f in c.findings]})


def _changes(c: Comparison) -> list[Finding]:
    """What the summaries list one by one: the regressions, then every other change."""
    return c.regressions + [f for f in c.findings if not f.regression and f.verdict not in QUIET]


def _value(x) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return "" if x is None else str(x)


def _row(f: Finding) -> str:
    cells = [f.scene, f.measure, f.subject, f"**{f.verdict}**" if f.regression else f.verdict,
             _value(f.base), _value(f.new), f.note]
    return "| " + " | ".join(str(x).replace("|", "\\|") for x in cells) + " |"


def _side(r) -> str:
    at = f" at {r.commit[:12]}" if r.commit else ""
    return f"{r.where}{at}" + (f" ({r.branch})" if r.branch else "")


def as_markdown(c: Comparison) -> str:
    head = "| scene | measure | subject | verdict | base | new | note |\n|---|---|---|---|---|---|---|"
    lines = [f"## phong-validate compare: {'regression' if c.regressions else 'no regression'}", "",
             f"BASE: {_side(c.base)}  ", f"NEW: {_side(c.new)}", ""]
    lines += [f"- {n}" for n in c.notes] + ([""] if c.notes else [])
    if c.regressions:
        lines += [f"### Regressions ({len(c.regressions)})", "", head, *map(_row, c.regressions), ""]
    other = _changes(c)[len(c.regressions):]
    if other:
        lines += [f"### Other changes ({len(other)})", "", head, *map(_row, other), ""]
    counts = ", ".join(f"{k} {v}" for k, v in sorted(c.counts().items()))
    lines += [f"{len(c.findings)} measures: {counts}.", ""]
    lines += [f"- untested, {why}: {n}" for why, n in sorted(c.untested().items())] + ([""] if c.untested() else [])
    lines.append(_method(c.settings))
    return "\n".join(lines) + "\n"


def _method(s: dict) -> str:
    """How the comparison judged: a remeasurement's paired test, or compare's tests of two runs."""
    if s.get("method") == "remeasure":          # validation.remeasure.judge
        return (f"Timings: A and B interleaved, {s['frames']} frames a side; Wilcoxon signed-rank on log(B / A), "
                f"p < {s['timing_significance']:g} and a ratio beyond {s['factor']:g} "
                f"({s['timing_samples_needed']} pairs at least).")
    return (f"Timings: Mann-Whitney U, p < {s['timing_significance']:g} and a ratio beyond "
            f"{s['factor']:g} ({s['timing_samples_needed']} samples a side at least); "
            f"noise-free errors: |z| beyond {_value(s['noise_free_z_critical'])} "
            f"(Sidak over {s['noise_free_tests']} tests at {s['noise_free_significance']:g}).")


def as_junit(c: Comparison) -> str:
    suites: dict[str, list[TestCase]] = {}
    for f in c.findings:
        case = TestCase(f"{f.measure} {f.subject}".strip(), classname=f"phong-validate.compare.{f.scene}",
                        stdout=f"{f.verdict}: base {_value(f.base)}, new {_value(f.new)}. {f.note}".strip())
        if f.regression:
            case.add_failure_info(message=f"{f.verdict}: {f.note}", failure_type="regression")
        elif f.verdict in ("untested", "not judged"):
            case.add_skipped_info(message=f.note or f.verdict)
        suites.setdefault(f.scene, []).append(case)
    return to_xml_report_string([TestSuite(scene, cases) for scene, cases in suites.items()])


def print_comparison(c: Comparison) -> None:
    """The regressions and the other changes as a table on stdout, then the counts and the verdict."""
    console = Console(width=None if sys.stdout.isatty() else 150, markup=False, highlight=False)
    console.print(f"BASE: {_side(c.base)}\nNEW:  {_side(c.new)}")
    for n in c.notes:
        console.print(f"note: {n}")
    shown = _changes(c)
    if shown:
        t = Table(title="phong-validate compare: what changed", title_justify="left")
        for col in ("scene", "measure", "subject", "verdict", "base", "new", "note"):
            t.add_column(col, justify="right" if col in ("base", "new") else "left", no_wrap=col != "note")
        for f in shown:
            t.add_row(f.scene, f.measure, f.subject, f.verdict.upper() if f.regression else f.verdict,
                      _value(f.base), _value(f.new), f.note)
        console.print(t)
    for why, n in sorted(c.untested().items()):
        console.print(f"untested, {why}: {n}")
    counts = ", ".join(f"{k} {v}" for k, v in sorted(c.counts().items()))
    verdict = f"{len(c.regressions)} regression(s)" if c.regressions else "no regression"
    console.print(f"{len(c.findings)} measures ({counts}): {verdict}")
