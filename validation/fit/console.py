"""What ``phong-validate fit`` prints when it is done: one row per fitted material (the mapped and
the fitted Phong and Blinn-Phong errors and exponents, whether both fits converged), and a warning
for each material whose fit stopped before converging."""
from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

__all__ = ["summary_table", "not_converged", "print_summary"]

_COLUMNS = ("scene", "material", "bsdf", "Phong mapped", "Phong fitted", "alpha mapped", "alpha fitted",
            "Blinn mapped", "Blinn fitted", "converged")
_LEFT = ("scene", "material", "bsdf", "converged")


def summary_table(doc: dict) -> Table:
    """fit.json's fits as a table, errors and exponents to 4 significant digits."""
    t = Table(title=f"phong-validate fit: {len(doc['fits'])} materials, metric {doc['metric']}, "
                    f"{doc['samples']} direction pairs", title_justify="left")
    for col in _COLUMNS:
        t.add_column(col, justify="left" if col in _LEFT else "right")
    for e in doc["fits"]:
        b = e["blinn-phong"]
        t.add_row(e["scene"], e["material"], e["bsdf"], f"{e['mapped']['error']:.4g}",
                  f"{e['fitted']['error']:.4g}", f"{e['mapped']['alpha']:.4g}", f"{e['fitted']['alpha']:.4g}",
                  f"{b['mapped']['error']:.4g}", f"{b['fitted']['error']:.4g}",
                  "yes" if e["converged"] and b["converged"] else "NO")
    return t


def not_converged(doc: dict) -> list[str]:
    """One warning per material whose Phong or Blinn-Phong fit stopped before converging."""
    out = []
    for e in doc["fits"]:
        b = e["blinn-phong"]
        if not (e["converged"] and b["converged"]):
            why = e["message"] if not e["converged"] else b["message"]
            out.append(f"phong-validate: warning: {e['material']}: a fit stopped before converging ({why}); "
                       f"its error is reported")
    return out


def print_summary(doc: dict, table_path: Path, outdir: Path) -> None:
    """The warnings on stderr, the table and where the fitted parameters and the report went on stdout."""
    for line in not_converged(doc):
        print(line, file=sys.stderr)
    console = Console(width=None if sys.stdout.isatty() else 150, markup=False, highlight=False)
    console.print(summary_table(doc))
    console.print(f"fitted parameters -> {table_path}; report: {outdir / 'fit.html'}")
