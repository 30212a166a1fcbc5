"""The report of ``phong-validate run``: metrics.json, the HTML pages, and every image beside them.

    OUTDIR/index.html            one row per scene; sortable; a filter for failures
    OUTDIR/metrics.json          everything the pages show (schema: validation/metrics.schema.json)
    OUTDIR/<scene>/index.html    the scene's page
    OUTDIR/<scene>/*.exr         every render (Mitsuba means and standard errors, native images)
    OUTDIR/<scene>/*.png         previews, false-colour maps, the ladder chart

The pages are made from the metrics.json document alone (Jinja2 templates in
validation/templates/, CSS and scripts inline: they open from disk with no server and no network).

Atomic: everything is written into a staging folder beside OUTDIR (:class:`Staging`) and moved
into OUTDIR file by file (``os.replace``, index.html and metrics.json last) only when the whole
run has succeeded; a failed run removes the staging folder and leaves OUTDIR as it was. Files of
OUTDIR that the run does not write (a scene's sweep.json, say) are kept.

Hooks for other tools: a scene whose OUTDIR/<scene>/sweep.json exists gets it on its page and in
metrics.json (``"sweep"``, with the PNGs named sweep*.png / pareto*.png beside it); a scene entry
that carries ``"stability"`` (validation/run.py's result hooks) is shown on its page and in the index.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from phong.image import _atomic, write_exr
from validation import figures

__all__ = ["SCHEMA", "SCHEMA_VERSION", "Staging", "environment", "write_scene_files", "scene_entry", "document",
           "write_report", "slug", "finite", "schema"]

SCHEMA = "phong-validation/metrics"
SCHEMA_VERSION = 1
TEMPLATES = Path(__file__).parent / "templates"
REGION_TEXT = {
    "background": "no object in the pixel's centre sample",
    "silhouette": "the pixel's footprint holds more than one object or the background",
    "unlit": "in shadow (shadow > 0.5) or no direct light",
    "highlight": "the specular term dominates the diffuse term",
    "grazing": "light at a grazing angle, 0 < n . s < 0.2",
    "rest": "everything else",
    "shadow": "either renderer shows the pixel (partly) in shadow (overlaps the regions above)",
}


# --------------------------------------------------------------------------- small helpers

def slug(name: str) -> str:
    """A folder name for a scene: letters, digits, '-', '_' and '.' kept, others '-'."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "scene"
    return s[:80]


def finite(x):
    """``x`` with every NaN / Inf float replaced by None, numpy scalars made Python (for JSON)."""
    if isinstance(x, dict):
        return {str(k): finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, Path):
        return str(x)
    return x


def schema() -> dict:
    """The JSON Schema of metrics.json (validation/metrics.schema.json)."""
    return json.loads((Path(__file__).parent / "metrics.schema.json").read_text())


def _write_text(path: Path, text: str) -> None:
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    _atomic(Path(path), write)


# --------------------------------------------------------------------------- environment

def cpu_name() -> str:
    """The processor's model name (Linux /proc/cpuinfo), else platform.processor()."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or ""


def environment() -> dict:
    """{"versions": phong, validation, mitsuba, drjit, numpy, python; "machine": platform, CPUs}."""
    import drjit as dr
    import mitsuba as mi

    import phong
    import validation
    try:
        threads = int(dr.thread_count())
    except Exception:  # noqa: BLE001 - an older Dr.Jit
        threads = None
    return {"versions": {"phong": phong.__version__, "validation": validation.__version__,
                         "mitsuba": mi.__version__, "drjit": dr.__version__, "numpy": np.__version__,
                         "python": platform.python_version()},
            "machine": {"platform": platform.platform(), "machine": platform.machine(), "processor": cpu_name(),
                        "cpu_count": os.cpu_count() or 0, "drjit_threads": threads}}


# --------------------------------------------------------------------------- staging (atomic output)

class Staging:
    """A temporary folder beside OUTDIR; ``commit()`` moves its files into OUTDIR.

    Use as a context manager: an exception (or leaving without commit) removes the folder."""

    LAST = ("metrics.json", "index.html")

    def __init__(self, outdir: Path):
        self.outdir = Path(outdir)
        parent = self.outdir.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        self.root = Path(tempfile.mkdtemp(prefix=f".{self.outdir.name}.staging-", dir=parent))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        shutil.rmtree(self.root, ignore_errors=True)
        return False

    def commit(self) -> None:
        """Every staged file into OUTDIR (folders made as needed), the index and metrics.json last."""
        files = sorted(p for p in self.root.rglob("*") if p.is_file())
        last = [p for p in files if p.relative_to(self.root).as_posix() in self.LAST]
        for p in [p for p in files if p not in last] + sorted(last, key=lambda p: self.LAST.index(p.name)):
            target = self.outdir / p.relative_to(self.root)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(p, target)


# --------------------------------------------------------------------------- a scene's files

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
    from validation.divergence import fit_scale
    fg = np.asarray(ladder.buffers["object"]) >= 0
    truth = ladder.renders["truth"].image
    for rid, r in ladder.renders.items():       # the classic model, after its exposure scale too
        if r.side != "native" or r.meta.get("model") != "classic" or r.same_as:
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
    for rung in ladder.rungs:
        tag = "ambient" if rung.step == "ambient" else f"step{rung.step}"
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


def write_scene_files(ladder, folder: Path, rungs_dict: list[dict]) -> dict:
    """Write a scene's EXRs, previews, maps and chart into ``folder``; returns the "files" entry."""
    folder.mkdir(parents=True, exist_ok=True)
    fg = np.asarray(ladder.buffers["object"]) >= 0
    ev = figures.exposure_for(ladder.renders["truth"].image, fg)
    amb = ladder.renders.get("mitsuba_ambient")
    ev_ambient = figures.exposure_for(amb.image, fg) if amb is not None else ev
    files = {"renders": _render_files(ladder, folder, ev, ev_ambient), "maps": _map_files(ladder, folder),
             "chart": "ladder.png", "exposure_ev": ev, "ambient_exposure_ev": ev_ambient}
    figures.ladder_chart(folder / "ladder.png", rungs_dict)
    return files


# --------------------------------------------------------------------------- metrics.json

def _native_variants(ladder, doc: dict) -> list[dict]:
    """DESIGN's per-native-variant entries: shading, model, seconds, metrics vs the truth, verdict."""
    from validation import consistency
    p3 = ladder.renders["phong_brdf"]
    by = {r["id"]: r for r in doc["ladder"]}
    out = []
    for rid, r in ladder.renders.items():
        if r.side != "native" or "shading" not in r.meta:
            continue
        rung = by.get(rid)
        if rung is not None:
            scale, measured = rung.get("scale"), rung["vs_truth"]
        else:                           # the scene's own [render] setting, when no rung is it
            scale, measured = _measure_extra(ladder, r)
        test = (rung["noise_test"] if rung and rung.get("noise_test") else
                consistency.agreement(r.image * np.float32(scale or 1.0), p3.image, p3.stderr,
                                      buffers=ladder.buffers).as_dict())
        out.append({"id": rid, "shading": r.meta["shading"], "model": r.meta["model"],
                    "supersample": r.meta["supersample"], "seconds": r.seconds, "scale": scale,
                    "metrics": measured, "verdict": test["verdict"],
                    "verdict_against": "step 3 (Mitsuba, phong BRDF, direct light), within Monte Carlo noise"})
    return out


def _measure_extra(ladder, r) -> tuple[float | None, dict]:
    """(scale, comparison against the truth) of a native render outside the ladder (classic: scaled)."""
    from validation import divergence
    truth = ladder.renders["truth"]
    fg = np.asarray(ladder.buffers["object"]) >= 0
    scale = divergence.fit_scale(r.image, truth.image, fg) if r.meta.get("model") == "classic" else None
    summary, _, _ = divergence.measure(r, truth, ladder.buffers, {}, 1.0, scale or 1.0)
    return scale, finite(summary)


def scene_entry(ladder, scene_file, slug_: str, files: dict) -> dict:
    """The metrics.json entry of one scene (validation/metrics.schema.json, $defs/scene)."""
    from validation.divergence import default_render
    s = ladder.scene
    d = finite(ladder.as_dict())
    truth = ladder.renders["truth"]
    entry = {
        "name": s.name, "slug": slug_, "file": str(scene_file), "description": s.description,
        "width": int(truth.image.shape[1]), "height": int(truth.image.shape[0]),
        "spp": ladder.spp, "supersample": ladder.supersample, "verdict": d["verdict"], "seconds": d["seconds"],
        "page": f"{slug_}/index.html", "default_render": default_render(s),
        "effects": finite(ladder.costs),
        "reference": {k: truth.meta.get(k) for k in ("integrator", "max_depth", "spp", "variant", "cached", "seed",
                                                      "passes", "key", "warning")} | {"seconds": truth.seconds},
        "renders": d["renders"], "ladder": d["ladder"], "ambient": d["ambient"], "checks": d["checks"],
        "agreement": next(c for c in d["checks"] if c["id"] == "agreement"),
        "regions": {"pixels": d["region_pixels"],
                    "definitions": {k: REGION_TEXT[k] for k in d["region_pixels"] if k in REGION_TEXT}},
        "files": finite(files),
    }
    entry["native"] = finite(_native_variants(ladder, d))
    return entry


def _summary(entries: list[dict], seconds: float, exit_status: int) -> dict:
    verdicts = {v: 0 for v in ("pass", "fail", "diverges", "untested")}
    for e in entries:
        verdicts[e["verdict"]] = verdicts.get(e["verdict"], 0) + 1
    return {"scenes": len(entries), "verdicts": verdicts,
            "failed": [e["name"] for e in entries if e["verdict"] == "fail"],
            "seconds": float(seconds), "exit_status": int(exit_status)}


def document(entries: list[dict], settings: dict, argv: list[str], seconds: float, exit_status: int) -> dict:
    """The whole metrics.json document."""
    env = environment()
    return finite({"schema": SCHEMA, "schema_version": SCHEMA_VERSION,
                   "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                   "command": list(argv), "settings": settings, "versions": env["versions"],
                   "machine": env["machine"], "summary": _summary(entries, seconds, exit_status),
                   "scenes": entries})


# --------------------------------------------------------------------------- hooks: sweeps

def attach_sweep(entry: dict, outdir: Path) -> None:
    """entry["sweep"] from OUTDIR/<scene>/sweep.json, when `phong-validate sweep` made one.

    A sweep of validation/sweep.py's format is summarised (its sentences, the Pareto front's
    points; every point stays in sweep.json beside the page); any other JSON is shown as it is."""
    folder = Path(outdir) / entry["slug"]
    path = folder / "sweep.json"
    if not path.is_file():
        return
    images = sorted(p.name for p in folder.iterdir() if p.suffix.lower() in (".png", ".svg")
                    and (p.name.startswith("sweep") or p.name.startswith("pareto")))
    out = {"file": "sweep.json", "page": "sweep.html" if (folder / "sweep.html").is_file() else None,
           "images": images, "note": ""}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        data, out["note"] = None, f"sweep.json could not be read: {e}"
    if isinstance(data, dict) and isinstance(data.get("native"), list):
        pts = data["native"]
        keys = ("label", "seconds", "rel_mse", "ciede2000_mean", "flip_mean")
        out["sentences"] = [str(x) for x in data.get("sentences", [])]
        out["front"] = [{k: pts[i].get(k) for k in keys if k in pts[i]}
                        for i in data.get("pareto", []) if isinstance(i, int) and 0 <= i < len(pts)]
        out["measured"] = data.get("measured")
        out["points"] = len(pts) + len(data.get("mitsuba", []))
    else:
        out["data"] = data
    entry["sweep"] = finite(out)


# --------------------------------------------------------------------------- pages

def _fmt(x, digits: int = 3) -> str:
    """A number in ``digits`` significant digits; None as a dash."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}"
    if x == 0:
        return "0"
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def _ms(x) -> str:
    return "–" if x is None else (f"{1e3 * x:.1f} ms" if abs(x) < 1 else f"{x:.2f} s")


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.2f}%"


def _environment():
    import jinja2
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=True,
                             trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    env.filters.update(fmt=_fmt, ms=_ms, pct=_pct, tojson_compact=lambda x: json.dumps(x, sort_keys=True))
    env.globals.update(gradient=figures.css_gradient, REGION_TEXT=REGION_TEXT)
    return env


def _stability_html(env, entry: dict):
    """The stability section's body in validation/stability.py's own layout (templates/stability.html),
    or None (the page then shows the entry as it is) when there is no such template or it fails."""
    import warnings
    if "stability" not in entry or not (TEMPLATES / "stability.html").is_file():
        return None
    try:
        return _markup(env.get_template("stability.html").render(stability=entry["stability"], s=entry))
    except Exception as e:  # noqa: BLE001 - another tool's template must not sink the report
        warnings.warn(f"{entry['name']}: templates/stability.html failed ({type(e).__name__}: {e}); "
                      f"the stability entry is shown as it is", RuntimeWarning, stacklevel=2)
        return None


def _markup(text: str):
    from markupsafe import Markup
    return Markup(text)


def write_report(doc: dict, root: Path) -> None:
    """index.html, the scene pages and metrics.json into ``root`` (a staging folder)."""
    env = _environment()
    for entry in doc["scenes"]:
        page = env.get_template("scene.html").render(doc=doc, s=entry, stability_html=_stability_html(env, entry))
        _write_text(root / entry["slug"] / "index.html", page)
    _write_text(root / "index.html", env.get_template("index.html").render(doc=doc))
    _write_text(root / "metrics.json", json.dumps(doc, indent=1, allow_nan=False))
