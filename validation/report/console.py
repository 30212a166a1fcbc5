"""What ``phong-validate run`` prints when it is done: one row per scene, the scenes whose cluster task
raised, then the verdicts."""
from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

__all__ = ["print_summary"]


def print_summary(doc: dict, outdir: Path) -> None:
    """The summary table on stdout."""
    console = Console(width=None if sys.stdout.isatty() else 150, markup=False, highlight=False)
    t = Table(title=f"phong-validate run: {doc['summary']['scenes']} scenes in {doc['summary']['seconds']:.1f} s",
              title_justify="left")
    for col in ("scene", "verdict", "step 4 agreement", "required", "relMSE", "ΔE2000", "native ms",
                "reference s", "total s"):
        t.add_column(col, justify="left" if col in ("scene", "verdict", "required") else "right",
                     no_wrap=col == "scene")
    for s in doc["scenes"]:
        own = next((r for r in s["native"] if r["id"] == s["default_render"]), None)
        m = own["metrics"] if own else None
        r4 = next(r for r in s["renders"] if r["id"] == "native_phong")
        ag = s["agreement"]["agreement"]
        t.add_row(s["name"], s["verdict"].upper(), f"{100 * ag['fraction_passed']:.2f}% {ag['verdict']}",
                  "yes" if s["agreement"]["must_pass"] else "no", _g(m and m["rel_mse"]),
                  _g(m and m["ciede2000_mean"]), f"{1e3 * r4['seconds']:.1f}",
                  f"{s['reference']['seconds']:.2f}{' (cached)' if s['reference']['cached'] else ''}",
                  f"{s['seconds']:.1f}")
    console.print(t)
    console.print("relMSE, ΔE2000 (mean): the scene's own [render] setting against the truth; native ms: a warm "
                  "step-4 frame; reference s: the truth's render (the original render's when cached)")
    for s in doc["scenes"]:
        for e in s.get("external", []):
            ag = e["agreement"] or {}
            console.print(f"{s['name']}: other renderer {e['label']} ({e['source']}): agreement "
                          f"{100 * (ag.get('fraction_passed') or 0):.2f}% {ag.get('verdict', '-')}"
                          f"{' (must pass)' if e['must_pass'] else ''}; relMSE vs truth "
                          f"{_g(e['vs_truth']['rel_mse'])}, vs native Phong {_g(e['vs_native']['rel_mse'])}")
    for e in doc.get("errors", []):
        where = (e.get("machine") or {}).get("worker") or (e.get("machine") or {}).get("host") or "-"
        console.print(f"{e['name']}: ERROR on {where}: {e['error']}")
    for c in doc["summary"].get("references_capped", []):
        console.print(f"{c['scene']}: {c['label']}: {c['message']}")
    v = doc["summary"]["verdicts"]
    errors = f", {len(doc['errors'])} error{'s' if len(doc['errors']) != 1 else ''}" if doc.get("errors") else ""
    console.print(f"{v['pass']} pass, {v['fail']} fail, {v['diverges']} diverge (expected), "
                  f"{v.get('untested', 0)} untested{errors}; report: {outdir / 'index.html'}")
    keys = doc.get("machine", {}).get("timed_on", {})
    if len(keys) > 1:
        console.print(f"the scenes were timed on {len(keys)} machine keys ({', '.join(keys)}): compare times only "
                      f"within one key")


def _g(x) -> str:
    return "-" if x is None else f"{x:.3g}"
