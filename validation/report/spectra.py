"""The report's "Spectra against RGB" section: the ColorChecker chart across illuminants and the
metamer pairs, made from the metrics.json document (each scene's ``colours``,
validation.measure.patches).

A chart scene is one whose every object is a ColorChecker patch (a diffuse reflectance named
``"CHART: patch"``) with a spectrum for its light. Per chart and patch, the CIEDE2000 of the patch's
mean colour against the spectral truth's, of rung 1r (``rgb_transport``: Mitsuba RGB, the
per-channel product) and of step 4 (``native_phong``):

    OUTDIR/spectra_chart.{png,pdf,svg}  the patch grids coloured by that CIEDE2000, one panel per
                                        illuminant, a row per rung
    OUTDIR/spectra_chart.{csv,tex}      the numbers: scene, light, patch, dE rgb_transport, dE native
    OUTDIR/spectra_pairs.{csv,tex}      a scene of two objects with a spectrum (a metamer pair): the
                                        CIEDE2000 between its two objects in the truth, rung 1r and
                                        step 4
    OUTDIR/spectra_pairs.{png,pdf,svg}  the pairs as swatches of their mean colours, a row per render
                                        (the section's headline)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from phong.spectra import CHARTS
from validation.publish import figures, tables
from validation.publish import style as styles

__all__ = ["section", "chart_scenes", "pair_scenes", "RUNGS"]

#: the rungs the section compares with the truth: (render id, label)
RUNGS = (("rgb_transport", "1r · Mitsuba RGB (per-channel product)"), ("native_phong", "4 · native Phong"))
COLUMNS = 6          # the ColorChecker's 6 x 4 layout, patches in reading order
DE_TOP = 10.0        # the colour map's top: CIEDE2000 of 10 and more look alike
#: the panels' order: daylight (where RGB is exact) first, then the further from it; other lights after
LIGHT_ORDER = ("D65", "A", "FL2", "FL11", "LED-B1")


def _light(entry: dict) -> str:
    return ", ".join(entry["colours"].get("lights") or []) or entry["name"]


def chart_scenes(doc: dict) -> list[dict]:
    """The scenes whose every object is a ColorChecker patch (module docstring), with rung 1r, in
    LIGHT_ORDER of their light."""
    out = []
    for s in doc["scenes"]:
        c = s.get("colours")
        if not c or not c["objects"] or not c.get("lights"):
            continue
        if all((o.get("spectrum") or "").startswith(tuple(f"{ch}: " for ch in CHARTS)) for o in c["objects"]):
            if all("rgb_transport" in o["ciede2000"] for o in c["objects"]):
                out.append(s)
    rank = {name: i for i, name in enumerate(LIGHT_ORDER)}
    return sorted(out, key=lambda s: (rank.get(_light(s), len(rank)), s["name"]))


def pair_scenes(doc: dict) -> list[dict]:
    """The scenes of two objects with a pair entry and a spectral truth (rung 1r)."""
    return [s for s in doc["scenes"] if s.get("colours", {}).get("pair") and "rgb_transport" in s["colours"]["pair"]]


def _chart_table(charts: list[dict]) -> tables.Table:
    rows = []
    for s in charts:
        for o in s["colours"]["objects"]:
            rows.append({"scene": s["name"], "light": _light(s), "patch": o["spectrum"].split(": ", 1)[1],
                         **{f"de_{rid}": o["ciede2000"].get(rid) for rid, _ in RUNGS}})
    cols = [tables.Column("scene", "Scene", text=True, latex=False), tables.Column("light", "Light", text=True),
            tables.Column("patch", "Patch", text=True)]
    cols += [tables.Column(f"de_{rid}", f"ΔE2000 {label.split(' · ')[0]}", digits=2) for rid, label in RUNGS]
    return tables.Table(cols, rows, caption="Per ColorChecker patch and light: CIEDE2000 of the patch's mean colour "
                                            "against the spectral truth's, of rung 1r (Mitsuba RGB, the per-channel "
                                            "product) and of step 4 (native Phong).")


def _pairs_table(pairs: list[dict]) -> tables.Table:
    ids = ["truth"] + [rid for rid, _ in RUNGS]
    rows = [{"scene": s["name"], "light": _light(s), **{f"de_{rid}": s["colours"]["pair"].get(rid) for rid in ids}}
            for s in pairs]
    cols = [tables.Column("scene", "Scene", text=True), tables.Column("light", "Light", text=True)]
    cols += [tables.Column(f"de_{rid}", f"ΔE2000 {rid.replace('_', ' ')}", digits=2) for rid in ids]
    return tables.Table(cols, rows, caption="Metamer pairs: CIEDE2000 between the two objects' mean colours in the "
                                            "spectral truth, in rung 1r (Mitsuba RGB) and in step 4 (native Phong).")


def _grid(entry: dict, rid: str) -> np.ndarray:
    objs = entry["colours"]["objects"]
    rows = -(-len(objs) // COLUMNS)
    g = np.full((rows, COLUMNS), np.nan)
    for j, o in enumerate(objs):
        g[divmod(j, COLUMNS)] = o["ciede2000"].get(rid, np.nan)
    return g


def chart_figure(path: Path, charts: list[dict]) -> dict[str, Path]:
    """The patch grids (module docstring); returns figures.save()'s files."""
    with styles.use(None):
        n = len(charts)
        fig, axes = figures.subplots(len(RUNGS), n, height=0.95 * len(RUNGS) + 0.5, squeeze=False,
                                     layout="constrained")
        image = None
        for col, s in enumerate(charts):
            for row, (rid, label) in enumerate(RUNGS):
                ax = axes[row][col]
                g = _grid(s, rid)
                image = ax.imshow(np.minimum(g, DE_TOP), cmap="magma", vmin=0.0, vmax=DE_TOP)
                for (y, x), v in np.ndenumerate(g):
                    if np.isfinite(v):
                        ax.text(x, y, f"{v:.1f}", ha="center", va="center", fontsize=5,
                                color="black" if v > 0.6 * DE_TOP else "white")
                ax.set_xticks([]), ax.set_yticks([])
                if row == 0:
                    ax.set_title(_light(s), fontsize="small")
                if col == 0:
                    ax.set_ylabel(label.split(" (")[0], fontsize="x-small")
        fig.colorbar(image, ax=axes, shrink=0.8, label=f"ΔE2000 vs the spectral truth\n(≥ {DE_TOP:g}: one colour)")
        return figures.save(fig, path)


def _swatch(rgb, exposure: float) -> list[float]:
    """A mean colour as display sRGB: times ``exposure``, clipped to [0, 1], sRGB-encoded."""
    import colour
    return [float(x) for x in colour.cctf_encoding(np.clip(np.asarray(rgb) * exposure, 0.0, 1.0), "sRGB")]


def pairs_figure(path: Path, pairs: list[dict]) -> dict[str, Path]:
    """The metamer pairs side by side, as swatches of their mean colours: a panel per scene, a row per
    render (the truth, rung 1r, step 4), each pair exposed so that its truth's mean luminance is 0.2
    (a middle grey), with the CIEDE2000 between the two; returns figures.save()'s files."""
    ids = [("truth", "1 · spectral truth")] + list(RUNGS)
    with styles.use(None):
        fig, axes = figures.subplots(1, len(pairs), height=0.5 * len(ids) + 0.7, squeeze=False, layout="constrained")
        for ax, s in zip(axes[0], pairs, strict=True):
            objs = s["colours"]["objects"]
            y = np.mean([0.2126 * o["rgb"]["truth"][0] + 0.7152 * o["rgb"]["truth"][1] + 0.0722 * o["rgb"]["truth"][2]
                         for o in objs])
            exposure = 0.2 / y if y > 0 else 1.0
            for row, (rid, label) in enumerate(ids):
                for col, o in enumerate(objs):
                    ax.add_patch(figures.pyplot().Rectangle((col * 1.1, -row * 1.2), 1.0, 1.0,
                                                            color=_swatch(o["rgb"][rid], exposure)))
                ax.text(2.3, -row * 1.2 + 0.5, f"{label}\nΔE2000 {s['colours']['pair'][rid]:.2g}", va="center",
                        fontsize="x-small")
            ax.set_xlim(-0.1, 5.2), ax.set_ylim(-(len(ids) - 1) * 1.2 - 0.1, 1.1)
            ax.set_aspect("equal"), ax.axis("off")
            ax.set_title(f"{' / '.join(o['name'] for o in objs)} under {_light(s)}", fontsize="small")
        return figures.save(fig, path)


def section(doc: dict, root: Path) -> dict | None:
    """Write the section's figure and tables into ``root``; returns the document's ``spectra`` entry
    (file names, the charts' and pairs' scene names and their summary numbers), or None when the run
    has neither a chart nor a pair."""
    charts, pairs = chart_scenes(doc), pair_scenes(doc)
    if not charts and not pairs:
        return None
    out: dict = {"charts": [], "pairs": []}
    if charts:
        out["figure"] = {fmt: p.name for fmt, p in chart_figure(root / "spectra_chart.png", charts).items()}
        out["chart_table"] = {k: p.name for k, p in tables.write(_chart_table(charts), root / "spectra_chart").items()}
        for s in charts:
            de = {rid: [o["ciede2000"][rid] for o in s["colours"]["objects"]] for rid, _ in RUNGS}
            out["charts"].append({"scene": s["name"], "slug": s["slug"], "light": _light(s),
                                  **{f"{rid}_mean": float(np.mean(v)) for rid, v in de.items()},
                                  **{f"{rid}_max": float(np.max(v)) for rid, v in de.items()}})
    if pairs:
        out["pairs_table"] = {k: p.name for k, p in tables.write(_pairs_table(pairs), root / "spectra_pairs").items()}
        out["pairs_figure"] = {fmt: p.name for fmt, p in pairs_figure(root / "spectra_pairs.png", pairs).items()}
        for s in pairs:
            out["pairs"].append({"scene": s["name"], "slug": s["slug"], "light": _light(s),
                                 "pair": dict(s["colours"]["pair"]),
                                 "truth_png": s["files"]["renders"]["truth"]["png"],
                                 "rgb_png": s["files"]["renders"]["rgb_transport"]["png"]})
    return out
