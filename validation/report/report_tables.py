"""The report's tables as CSV and LaTeX (validation.publish.tables), made from metrics.json alone.

    OUTDIR/scenes.{csv,tex}             one row per scene: verdict, step-4 agreement, the scene's own
                                        [render] setting against the truth, times
    OUTDIR/<scene>/ladder.{csv,tex}     every rung (and other renderers' images): its own gap, the gap
                                        so far, within noise, time
    OUTDIR/<scene>/regions.{csv,tex}    relMSE against the truth per region and rung
    OUTDIR/<scene>/effects.{csv,tex}    what each effect costs in time and in accuracy

relMSE, CIEDE2000 and FLIP are pure numbers; "within noise" is the share of the tested pixels that
pass the agreement test (CSV: a fraction, LaTeX: %); times are milliseconds (references: seconds).
"""
from __future__ import annotations

from pathlib import Path

from validation.publish import tables
from validation.publish.tables import Column, Table

__all__ = ["scene_tables", "index_table", "write_scene_tables", "write_index_table"]


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


def _ms(seconds):
    return None if seconds is None else 1e3 * seconds


def _rows_of(entry: dict) -> list[dict]:
    """The ladder's rungs, the ambient row and the other renderers' rungs, in the page's order."""
    ambient = [entry["ambient"]] if entry.get("ambient") else []
    return list(entry["ladder"]) + ambient + list(entry.get("external", []))


def ladder_table(entry: dict) -> Table:
    renders = {r["id"]: r for r in entry["renders"]}
    rows = []
    for r in _rows_of(entry):
        render = renders.get(r["base"] if r["step"] == "ambient" else r["render"], {})
        rows.append({
            "step": r["step"], "rung": r.get("label") or r["id"], "title": r["title"], "base": r["base"],
            "rel_mse_vs_base": _get(r, "vs_base", "rel_mse"), "ciede2000_vs_base": _get(r, "vs_base", "ciede2000_mean"),
            "within_noise": _get(r, "noise_test", "fraction_passed"), "noise_verdict": _get(r, "noise_test", "verdict"),
            "rel_mse_vs_truth": _get(r, "vs_truth", "rel_mse"),
            "ciede2000_vs_truth": _get(r, "vs_truth", "ciede2000_mean"),
            "flip_vs_truth": _get(r, "vs_truth", "flip_mean"),
            "time_ms": (_ms(r.get("seconds")) if r["step"] == "external" else
                        None if render.get("same_as") else _ms(render.get("seconds"))),
        })
    cols = [Column("step", "Step", text=True), Column("rung", "Render", text=True),
            Column("rel_mse_vs_base", "relMSE vs base"), Column("ciede2000_vs_base", "CIEDE2000 vs base"),
            Column("within_noise", "Within noise", "%", digits=4, scale=100.0),
            Column("rel_mse_vs_truth", "relMSE vs truth"), Column("ciede2000_vs_truth", "CIEDE2000 vs truth"),
            Column("flip_vs_truth", "FLIP vs truth"), Column("time_ms", "Time", "ms")]
    csv_only = [Column(k, text=True, latex=False) for k in ("title", "base", "noise_verdict")]
    return Table(cols + csv_only, rows, caption=f"{entry['name']}: the divergence ladder. Base: the rung a step is "
                 f"measured against; within noise: the agreement test against a Mitsuba base (other renderers': "
                 f"against step 3).")


def regions_table(entry: dict) -> Table:
    rungs = [r for r in _rows_of(entry) if r.get("vs_truth") and r["step"] != "ambient"]
    rows = []
    for name, n in entry["regions"]["pixels"].items():
        row = {"region": name, "pixels": n}
        for r in rungs:
            row[r["id"]] = _get(r, "vs_truth", "regions", name, "rel_mse")
        rows.append(row)
    cols = [Column("region", "Region", text=True), Column("pixels", "Pixels")]
    cols += [Column(r["id"], f"{r['step']} {r.get('label') or r['id'].replace('native_', '')}") for r in rungs]
    return Table(cols, rows, caption=f"{entry['name']}: relMSE against the truth per region (native step-4 buffers).")


def effects_table(entry: dict) -> Table:
    rows = []
    for name, e in entry["effects"].items():
        c = e.get("cost") or {}
        rows.append({"effect": name, "on": e.get("on"), "with_ms": _ms(c.get("with_s")),
                     "without_ms": _ms(c.get("without_s")),
                     "cost_ms": _ms(c.get("cost_s")), "noise_ms": _ms(c.get("noise_s")),
                     "rel_mse_with": c.get("rel_mse_with"), "rel_mse_without": c.get("rel_mse_without"),
                     "without": c.get("without"), "why": e.get("why")})
    cols = [Column("effect", "Effect", text=True), Column("on", "Simulated"), Column("with_ms", "With", "ms"),
            Column("without_ms", "Without", "ms"), Column("cost_ms", "Cost", "ms"), Column("noise_ms", "±", "ms"),
            Column("rel_mse_with", "relMSE with"), Column("rel_mse_without", "relMSE without")]
    return Table(cols + [Column("without", text=True, latex=False), Column("why", text=True, latex=False)], rows,
                 caption=f"{entry['name']}: what each effect costs (median warm step-4 frames) and its accuracy.")


def index_table(doc: dict) -> Table:
    rows = []
    for s in doc["scenes"]:
        own = next((r for r in s["native"] if r["id"] == s["default_render"]), None) or {}
        r4 = next((r for r in s["renders"] if r["id"] == "native_phong"), {})
        ag = s["agreement"]["agreement"]
        rows.append({"scene": s["name"], "verdict": s["verdict"], "within_noise": ag.get("fraction_passed"),
                     "required": s["agreement"]["must_pass"], "rel_mse": _get(own, "metrics", "rel_mse"),
                     "ciede2000": _get(own, "metrics", "ciede2000_mean"), "flip": _get(own, "metrics", "flip_mean"),
                     "native_ms": _ms(r4.get("seconds")), "reference_s": s["reference"].get("seconds"),
                     "width": s["width"], "height": s["height"], "spp": s["spp"]})
    cols = [Column("scene", "Scene", text=True), Column("verdict", "Verdict", text=True),
            Column("within_noise", "Step 4 within noise", "%", digits=4, scale=100.0), Column("required", "Required"),
            Column("rel_mse", "relMSE"), Column("ciede2000", "CIEDE2000"), Column("flip", "FLIP"),
            Column("native_ms", "Native", "ms"), Column("reference_s", "Reference", "s")]
    return Table(cols + [Column(k, latex=False) for k in ("width", "height", "spp")], rows,
                 caption="Every scene: the step-4 agreement test; relMSE, CIEDE2000, FLIP of the scene's own [render] "
                         "setting against the truth; a warm step-4 frame; the truth's render time.")


def _write(table: Table, path: Path) -> dict:
    return {k: v.name for k, v in tables.write(table, path).items()}


def colours_table(entry: dict) -> Table:
    objects = entry["colours"]["objects"]
    ids = [rid for rid in objects[0]["ciede2000"] if rid != "truth"]
    rows = [{"object": o["name"], "spectrum": o["spectrum"], "pixels": o["pixels"],
             **{rid: o["ciede2000"][rid] for rid in ids}} for o in objects]
    cols = [Column("object", "Object", text=True), Column("spectrum", text=True, latex=False),
            Column("pixels", "Pixels")] + [Column(rid, rid.replace("_", " "), digits=2) for rid in ids]
    return Table(cols, rows, caption=f"{entry['name']}: CIEDE2000 of each object's mean colour against the truth's.")


def scene_tables(entry: dict) -> dict[str, Table]:
    """{name: table} of one scene."""
    out = {"ladder": ladder_table(entry), "regions": regions_table(entry), "effects": effects_table(entry)}
    if entry.get("colours") and "spectral" in (entry["reference"].get("variant") or ""):   # where colour is the point
        out["colours"] = colours_table(entry)
    return out


def write_scene_tables(entry: dict, folder: Path) -> dict:
    """The scene's tables into ``folder``; returns {name: {"csv": file, "tex": file}}."""
    return {name: _write(t, Path(folder) / name) for name, t in scene_tables(entry).items()}


def write_index_table(doc: dict, root: Path) -> dict:
    return _write(index_table(doc), Path(root) / "scenes")
