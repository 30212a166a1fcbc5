"""A study's outputs: a plot and a table per measure, the long table, the page and study.json.

    DIR/<measure>.{png,pdf,svg}   the measure against the first --vary key, one line per rung (other
                                  keys: one panel per combination of their values)
    DIR/<measure>.{csv,tex}       the same numbers: one row per variant, one column per rung
    DIR/study.{csv,tex}           every measure: one row per variant and rung
    DIR/study.json                the study: scene, axes, settings, variants (and their files), crossings
    DIR/index.html                the figures, the crossings in words, the tables
    DIR/variants/<key>.json       every finished variant (validation.research.study)

Measures (validation.research.study.MEASURES): rel_mse, ciede2000, flip (against the truth),
agreement (the share of pixels within Monte Carlo noise, for the rungs with a noise test), gap
(each rung's own gap: relMSE against its base), time (a native warm frame, another renderer's
call; ms), fps (frames per second at the scene's own size: 1 / that time). A rung whose value is
0 (the same image as its base: below 1e-12) is left out of a log-scale plot.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

from matplotlib.ticker import MaxNLocator, NullFormatter

from validation.publish import figures, tables
from validation.publish.tables import Column, Table
from validation.report import pages
from validation.research.study import MEASURES
from validation.research.variation import describe
from validation.store import write_json, write_text

__all__ = ["write", "crossings", "plot", "measure_table", "long_table"]

#: a rung's colour and line style, the same in every figure of every study
STYLE = {"2 direct": ("#9e9e9e", "--"), "3 phong_brdf": ("#6a3d9a", "--"), "4 native_phong": ("#1b9e77", "-"),
         "5 native_gouraud": ("#7570b3", "-"), "6 native_flat": ("#d95f02", "-"), "7 native_classic": ("#e7298a", "-"),
         "2a fitted_brdf": ("#cab2d6", "--"), "8 native_blinn": ("#66a61e", "-"), "ambient": ("#666666", ":")}
EXTERNAL = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#8c564b", "#17becf")
MARKERS = "osD^v<>p"
ZERO = 1e-12        # a log-scale plot leaves out values at or below this: a rung equal to its base


def _rung_order(rows) -> list[str]:
    return list(dict.fromkeys(r["rung"] for r in rows))


def _style(rung: str, externals: list[str]) -> tuple[str, str]:
    if rung in STYLE:
        return STYLE[rung]
    return EXTERNAL[externals.index(rung) % len(EXTERNAL)], "-."


def _x(axis, v):
    return v if axis.numeric else axis.values.index(v)


def plot(rows: list[dict], axes, measure: str, path: Path, region: str | None = None) -> dict[str, Path]:
    """One measure against the first axis: a line per rung, a panel per combination of the others."""
    with figures.style(None):
        return _plot(rows, axes, measure, path, region)


def _what(measure: str, region: str | None) -> tuple[str, str, str, bool]:
    """(axis label, description, unit, log axis) of a measure, over ``region`` where it applies."""
    name, label, what, unit, log = next(m for m in MEASURES if m[0] == measure)
    if region is not None and measure in ("rel_mse", "ciede2000", "flip", "gap"):
        label, what = f"{label} ({region})", f"{what}, {region} region"
    return label, what, unit, log


def _plot(rows, axes, measure, path, region):
    label, what, unit, log = _what(measure, region)
    xa, others = axes[0], axes[1:]
    panels = list(itertools.product(*(a.values for a in others))) or [()]
    ncols = min(3, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    fig, axs = figures.subplots(nrows, ncols, height=2.6 * nrows + 1.0, squeeze=False, sharex=True, sharey=True,
                                layout="constrained")
    rungs = [r for r in _rung_order(rows) if any(x["rung"] == r and x[measure] is not None for x in rows)]
    externals = [r for r in rungs if r.startswith("ext ")]
    scale = 100.0 if unit == "%" else 1.0
    for i, combo in enumerate(panels):
        ax = axs[i // ncols][i % ncols]
        fixed = dict(zip((a.key for a in others), combo, strict=True))
        for j, rung in enumerate(rungs):
            pts = [r for r in rows if r["rung"] == rung and all(r[k] == v for k, v in fixed.items())]
            pts = [(_x(xa, r[xa.key]), r[measure] * scale) for r in pts if r[measure] is not None]
            if log:
                pts = [p for p in pts if p[1] > ZERO]
            if not pts:
                continue
            pts.sort()
            colour, ls = _style(rung, externals)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], ls, color=colour, marker=MARKERS[j % len(MARKERS)],
                    label=rung)
        if fixed:
            ax.set_title(describe(fixed), fontsize="small")
        if log:
            ax.set_yscale("log")
        if xa.log_scale:
            ax.set_xscale("log")
        if not xa.numeric:
            ax.set_xticks(range(len(xa.values)), [str(v) for v in xa.values])
        elif len(xa.values) <= 8:              # few variants: a tick at each, labelled with its value
            ax.set_xticks(list(xa.values), [f"{v:.3g}" for v in xa.values])
            ax.xaxis.set_minor_formatter(NullFormatter())
        elif all(isinstance(v, int) for v in xa.values) and not xa.log_scale:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, which="major", alpha=0.3)
        ax.spines[["top", "right"]].set_visible(False)
    for k in range(len(panels), nrows * ncols):
        axs[k // ncols][k % ncols].set_visible(False)
    for c in range(ncols):                     # the lowest panel of each column carries the axis
        ax = axs[max(r for r in range(nrows) if r * ncols + c < len(panels))][c]
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlabel(xa.key)
    for row in axs:
        row[0].set_ylabel(label + (f" [{unit}]" if unit else ""))
    handles, labels = axs[0][0].get_legend_handles_labels()
    if handles:
        wide = fig.get_figwidth() > 5
        fig.legend(handles, labels, loc="outside lower center", ncol=min(4 if wide else 2, len(labels)),
                   frameon=False, fontsize="small")
    return figures.save(fig, path)


# --------------------------------------------------------------------------- tables

def _axis_columns(axes) -> list[Column]:
    return [Column(a.key, a.key, text=not a.numeric) for a in axes]


def measure_table(rows, axes, measure: str, region: str | None = None) -> Table:
    """One row per variant, one column per rung, the measure's values."""
    _, what, unit, _ = _what(measure, region)
    rungs = [r for r in _rung_order(rows) if any(x["rung"] == r and x[measure] is not None for x in rows)]
    by_variant: dict[int, dict] = {}
    for r in rows:
        row = by_variant.setdefault(r["variant"], {"variant": r["variant"], **{a.key: r[a.key] for a in axes}})
        row[r["rung"]] = r[measure]
    digits = 4 if unit == "%" else 3
    cols = [Column("variant", "Variant", latex=False)] + _axis_columns(axes)
    cols += [Column(rung, rung, unit, digits=digits, scale=100.0 if unit == "%" else 1.0) for rung in rungs]
    return Table(cols, [by_variant[k] for k in sorted(by_variant)],
                 caption=f"{what}" + (f" [{unit}]" if unit else "") + ": one row per variant, one column per rung.")


def long_table(rows, axes) -> Table:
    cols = [Column("variant", "Variant")] + _axis_columns(axes) + [Column("rung", "Rung", text=True)]
    for name, _, _, unit, _ in MEASURES:
        cols.append(Column(name, name.replace("_", " "), unit, digits=4 if unit == "%" else 3,
                           scale=100.0 if unit == "%" else 1.0))
    cols.append(Column("verdict", "Noise test", text=True))
    return Table(cols, rows, caption="Every measure of every variant and rung (agreement: within Monte Carlo noise).")


# --------------------------------------------------------------------------- findings

def crossings(rows, axes, measure: str = "rel_mse", rungs=None, margin: float = 1.2, meet: float = 0.1) -> list[str]:
    """Where, along the first axis, one rung's measure falls below another's (by more than
    ``margin`` after the crossing, so noise does not cross), and from where on it meets it (within
    ``meet``, relative to the larger, up to the last value); for each combination of the other axes.
    ``rungs``: the rungs to compare (default the native shadings, steps 4-6)."""
    xa, others = axes[0], axes[1:]
    if not xa.numeric:
        return []
    names = rungs or [r for r in _rung_order(rows) if r.split(" ")[0] in ("4", "5", "6")]
    out = []
    for combo in itertools.product(*(a.values for a in others)) or [()]:
        fixed = dict(zip((a.key for a in others), combo, strict=True))
        series = {}
        for rung in names:
            pts = sorted((r[xa.key], r[measure]) for r in rows if r["rung"] == rung and r[measure] is not None
                         and all(r[k] == v for k, v in fixed.items()))
            if len(pts) >= 2:
                series[rung] = dict(pts)
        where = f" ({describe(fixed)})" if fixed else ""
        for a, b in itertools.permutations(series, 2):
            xs = [x for x in xa.values if x in series[a] and x in series[b]]
            ya, yb = series[a], series[b]
            for x0, x1 in zip(xs, xs[1:], strict=False):
                if ya[x0] >= yb[x0] and ya[x1] * margin < yb[x1]:
                    out.append(f"{a}'s {measure} falls below {b}'s between {xa.key} = {x0:g} "
                               f"({ya[x0]:.3g} vs {yb[x0]:.3g}) and {x1:g} ({ya[x1]:.3g} vs {yb[x1]:.3g}){where}.")
            close = [abs(ya[x] - yb[x]) <= meet * max(ya[x], yb[x]) for x in xs]
            if a > b and close and close[-1] and not close[0]:
                first = next(i for i in range(len(xs)) if all(close[i:]))
                x = xs[first]
                out.append(f"{a}'s {measure} meets {b}'s (within {100 * meet:.0f} %) from {xa.key} = {x:g} on "
                           f"({ya[x]:.3g} vs {yb[x]:.3g}){where}.")
    return out


# --------------------------------------------------------------------------- all of it

def write(folder: Path, study: dict, results: list[dict], rows: list[dict], axes) -> dict:
    """Every output of the module docstring into ``folder``; returns study.json's document."""
    folder = Path(folder)
    files = {"figures": {}, "tables": {}}
    for name, *_ in MEASURES:
        if any(r[name] is not None for r in rows):
            region = study.get("region")
            files["figures"][name] = {k: p.name for k, p in plot(rows, axes, name, folder / name, region).items()}
            files["tables"][name] = {k: p.name for k, p in tables.write(measure_table(rows, axes, name, region),
                                                                        folder / name).items()}
    files["tables"]["study"] = {k: p.name for k, p in tables.write(long_table(rows, axes), folder / "study").items()}
    doc = dict(study, files=files, crossings=crossings(rows, axes),
               variants=[{k: r.get(k) for k in ("index", "values", "label", "file", "verdict", "seconds", "key")}
                         for r in results])
    write_json(folder / "study.json", doc)
    shown = [(name, *_what(name, study.get("region"))[1:]) for name, *_ in MEASURES]
    page = pages.environment().get_template("study.html").render(study=doc, measures=shown)
    write_text(folder / "index.html", page)
    return doc
