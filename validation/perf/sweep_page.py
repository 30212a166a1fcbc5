"""The sweep's outputs: the Pareto plot (matplotlib), the page (Jinja2) and the JSON, per scene.

    OUTDIR/<scene>/sweep.json   every point: setting, seconds, compile seconds, errors (NaN as null)
    OUTDIR/<scene>/sweep.png    relative MSE against time, log-log, one marker per setting (and
                                sweep.pdf, sweep.svg for print: validation.publish.figures.save)
    OUTDIR/<scene>/sweep.csv    every point as a table (and sweep.tex, booktabs LaTeX:
                                validation.publish.tables)
    OUTDIR/<scene>/sweep.html   the plot, the answers in words and the table
"""
from __future__ import annotations

from pathlib import Path

from validation.publish import figures, tables
from validation.publish.tables import Column, Table
from validation.report import pages
from validation.store import finite, write_json, write_text

COLOURS = {"flat": "#d95f02", "gouraud": "#7570b3", "phong": "#1b9e77", "mitsuba": "#444444"}
MARKERS = {1: "o", 2: "s", 4: "D"}


def plot(res: dict, path: Path) -> dict[str, Path]:
    """Error against time, log-log; the native Pareto front drawn as a step line (PNG, PDF, SVG)."""
    with figures.style(None):
        return _plot(res, path)


def _plot(res: dict, path: Path) -> dict[str, Path]:
    fig, ax = figures.subplots(height=5.0, width=7.5 / 7.2)
    area = 28 * (fig.get_figwidth() / 7.5) ** 2            # points^2: as large relative to the figure
    for shading in ("flat", "gouraud", "phong"):
        for k, marker in MARKERS.items():
            pts = [p for p in res["native"] if p["shading"] == shading and p["supersample"] == k]
            if pts:
                ax.scatter([1000 * p["seconds"] for p in pts], [p["rel_mse"] for p in pts], s=area, alpha=0.8,
                           marker=marker, color=COLOURS[shading], label=f"{shading}, k={k}")
    front = sorted((res["native"][i] for i in res["pareto"]), key=lambda p: p["seconds"])
    if front:
        ax.step([1000 * p["seconds"] for p in front], [p["rel_mse"] for p in front], where="post",
                color="black", lw=1.2, label="native Pareto front")
    m = sorted(res["mitsuba"], key=lambda p: p["spp"])
    if m:
        ax.plot([1000 * p["seconds"] for p in m], [p["rel_mse"] for p in m], "-^", color=COLOURS["mitsuba"],
                ms=5 * fig.get_figwidth() / 7.5, label="Mitsuba (spp ladder)")
        for p in m:
            ax.annotate(f"{p['spp']}", (1000 * p["seconds"], p["rel_mse"]), fontsize="x-small",
                        xytext=(3, 3), textcoords="offset points", color=COLOURS["mitsuba"])
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per frame (ms, median of warm runs)")
    ax.set_ylabel("relative MSE against the converged reference")
    ax.set_title(f"{res['scene']}: what accuracy costs in time")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize="x-small", ncol=2, loc="best")
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    return figures.save(fig, path)


def table(res: dict) -> Table:
    """Every point of the sweep, native and Mitsuba, as one table."""
    def row(side, setting, p):
        return {"side": side, "setting": setting, "time_ms": 1e3 * p["seconds"],
                "fps": 1.0 / p["seconds"] if p["seconds"] and p["seconds"] > 0 else None,
                "compile_ms": 1e3 * p["compile"],
                "rel_mse": p["rel_mse"], "ciede2000": p["ciede2000_mean"], "flip": p.get("flip_mean"),
                "pareto": p.get("pareto") if side == "native" else None}
    rows = [row("native", p["label"], p) for p in sorted(res["native"], key=lambda p: p["seconds"])]
    rows += [row("mitsuba", f"{p['spp']} spp", p) for p in sorted(res["mitsuba"], key=lambda p: p["spp"])]
    cols = [Column("side", "Side", text=True), Column("setting", "Setting", text=True), Column("time_ms", "Time", "ms"),
            Column("fps", "Frames per second", "1/s"), Column("compile_ms", "First frame extra", "ms"),
            Column("rel_mse", "relMSE"),
            Column("ciede2000", "CIEDE2000"), Column("flip", "FLIP"), Column("pareto", "Pareto front")]
    size = f" at {res['size'][0]} x {res['size'][1]}" if res.get("size") else ""
    return Table(cols, rows, caption=f"{res['scene']}: every setting of the sweep{size}, timed (median of "
                                     f"{res['runs']} warm frames) and scored against a converged reference "
                                     f"({res['reference']['spp']} spp).")


def write(res: dict, folder: Path) -> dict[str, Path]:
    """sweep.json, the plot (sweep.png, .pdf, .svg), the table (sweep.csv, .tex) and sweep.html in
    ``folder``; returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"json": folder / "sweep.json", "png": folder / "sweep.png", "html": folder / "sweep.html"}
    write_json(paths["json"], finite(res))
    for fmt, p in plot(res, paths["png"]).items():
        paths[fmt] = p
    paths.update(tables.write(table(res), folder / "sweep"))
    write_text(paths["html"], pages.environment().get_template("sweep.html").render(res=res, png=paths["png"].name))
    return paths

