"""A scene's files in the report: every render as EXR (and its standard error) with a PNG preview,
the false-colour maps of every rung, and the ladder chart.

    OUTDIR/<scene>/<render>.exr    every image: truth, direct, fitted_brdf, phong_brdf, mitsuba_ambient (+ _stderr.exr),
                                   native_phong, native_gouraud, native_flat, native_classic (+ _scaled), native_blinn,
                                   native_ambient, external_<label> (other renderers); <render>.png previews
    OUTDIR/<scene>/step*_{base,truth,z}.png, ambient_*.png, external_<label>_*.png,
    OUTDIR/<scene>/ladder.{png,pdf,svg}

Previews share one exposure per scene (figures.exposure_for of the truth), so that flipping
between them compares like with like.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from phong.image import write_exr
from validation.measure.metrics import fit_scale
from validation.report import figures
from validation.report.document import UNITLESS
from validation.store import finite

__all__ = ["write_scene_files"]


def _render_files(ladder, folder: Path, ev: float, ev_ambient: float) -> dict:
    """EXR (+ stderr EXR) and PNG preview of every render; a render that is another one links to it."""
    out = {}
    for rid, r in ladder.renders.items():
        if r.same_as:
            continue
        e = ev_ambient if rid in ("native_ambient", "mitsuba_ambient") else ev
        entry = {"exr": f"{rid}.exr", "png": f"{rid}.png"}
        write_exr(folder / entry["exr"], r.image)
        if r.stderr is not None:
            entry["stderr_exr"] = f"{rid}_stderr.exr"
            write_exr(folder / entry["stderr_exr"], r.stderr)
        figures.preview(folder / entry["png"], r.image, e)
        out[rid] = entry
    fg = np.asarray(ladder.buffers["object"]) >= 0
    truth = ladder.renders["truth"].image
    for rid, r in ladder.renders.items():       # the unitless models, after their exposure scale too
        if r.side != "native" or r.meta.get("model") not in UNITLESS or r.same_as:
            continue
        rung = next((x for x in ladder.rungs if x.id == rid), None)
        scale = rung.scale if rung is not None and rung.scale else fit_scale(r.image, truth, fg)
        scaled = r.image * np.float32(scale)
        write_exr(folder / f"{rid}_scaled.exr", scaled)
        figures.preview(folder / f"{rid}_scaled.png", scaled, ev)
        out[rid].update(scaled_exr=f"{rid}_scaled.exr", scaled_png=f"{rid}_scaled.png", scale=float(scale))
    for rid, r in ladder.renders.items():
        if r.same_as:
            out[rid] = dict(out[r.same_as], same_as=r.same_as)
    return out


def _map_files(ladder, folder: Path) -> dict:
    """False-colour maps of every rung: its own gap, the gap so far (signed), and z where noisy."""
    bg = (np.asarray(ladder.buffers["object"]) < 0) & ~np.asarray(ladder.buffers["silhouette"], bool)
    fg = ~bg
    out = {}
    for rung in [*ladder.rungs, *ladder.external]:
        tag = {"ambient": "ambient", "external": rung.id}.get(rung.step, f"step{rung.step}")
        entry = {}
        for which in ("base", "truth"):
            m = rung.maps.get(which)
            if m is None:
                continue
            lim = figures.symmetric_limit(m, fg)
            name = f"{tag}_{which}.png"
            figures.false_colour(folder / name, m, -lim, lim, figures.SIGNED_CMAP, bg)
            entry[which] = {"png": name, "lo": -lim, "hi": lim, "cmap": figures.SIGNED_CMAP,
                            "quantity": "(Y(a) - Y(b)) / (Y(b) + 0.01 level): relative luminance difference"}
        z = rung.maps.get("z")
        if z is not None and rung.noise_test is not None:
            hi = rung.noise_test.get("z_critical")
            hi = float(hi) if hi is not None and math.isfinite(hi) else 5.0
            name = f"{tag}_z.png"
            figures.false_colour(folder / name, z, 0.0, hi, figures.Z_CMAP, bg)
            entry["z"] = {"png": name, "lo": 0.0, "hi": hi, "cmap": figures.Z_CMAP,
                          "quantity": "max over channels of |a - b| / sqrt(sigma_a^2 + sigma_b^2); "
                                      "the top of the bar is the test's critical z"}
        out[rung.id] = entry
    return out


def write_scene_files(ladder, folder: Path) -> dict:
    """Write a scene's EXRs, previews, maps and chart into ``folder``; returns the "files" entry."""
    folder.mkdir(parents=True, exist_ok=True)
    fg = np.asarray(ladder.buffers["object"]) >= 0
    ev = figures.exposure_for(ladder.renders["truth"].image, fg)
    amb = ladder.renders.get("mitsuba_ambient")
    ev_ambient = figures.exposure_for(amb.image, fg) if amb is not None else ev
    files = {"renders": _render_files(ladder, folder, ev, ev_ambient), "maps": _map_files(ladder, folder),
             "chart": "ladder.png", "exposure_ev": ev, "ambient_exposure_ev": ev_ambient}
    rungs = [r.as_dict() for r in ladder.rungs if r.step != "ambient"] + [e.as_dict() for e in ladder.external]
    written = figures.ladder_chart(folder / "ladder.png", finite(rungs))
    files["chart_formats"] = {fmt: p.name for fmt, p in written.items()}
    return files
