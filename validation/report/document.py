"""metrics.json: the document every page of the report is made from.

Schema ``phong-validation/metrics`` (JSON Schema: validation/report/metrics.schema.json; numbers
are finite, NaN / Inf are written as null): the settings, the versions and the machine, a summary,
and per scene its effects, its reference, every render, the ladder, the agreement tests, the
regions, the files beside it, and what other tools add (a sweep, the stability table).
A change that renames or removes a key bumps SCHEMA_VERSION; added keys do not.
"""
from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

from validation.clock import utc_now
from validation.ladder import divergence
from validation.ladder.objects import object_verdicts
from validation.machine import environment, machine_key
from validation.measure import agreement, metrics, patches, power
from validation.measure.regions import REGION_TEXT
from validation.store import file_digest, finite

__all__ = ["SCHEMA", "SCHEMA_VERSION", "scene_entry", "document", "schema", "attach_sweep",
           "attach_atlas", "timed_on", "UNITLESS"]

SCHEMA = "phong-validation/metrics"
SCHEMA_VERSION = 1
SCHEMA_FILE = Path(__file__).parent / "metrics.schema.json"


def schema() -> dict:
    """The JSON Schema of metrics.json (validation/report/metrics.schema.json)."""
    return json.loads(SCHEMA_FILE.read_text())


#: the models without physical units: compared after a fitted exposure scale
UNITLESS = ("classic", "blinn-classic")


def _native_variants(ladder, doc: dict) -> list[dict]:
    """The per-native-variant entries: shading, model, seconds, metrics vs the truth, verdict (the
    agreement test against step 3, or against step 2a for fitted parameters)."""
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
        fitted = r.meta.get("phong_parameters") == "fitted"
        base = ladder.renders["fitted_brdf" if fitted else "phong_brdf"]
        test = (rung["noise_test"] if rung and rung.get("noise_test") else
                agreement.agreement(r.image * np.float32(scale or 1.0), base.image, base.stderr,
                                      buffers=ladder.buffers).as_dict())
        against = ("step 2a (Mitsuba, fitted phong BRDF, direct light)" if fitted
                   else "step 3 (Mitsuba, phong BRDF, direct light)")
        out.append({"id": rid, "shading": r.meta["shading"], "model": r.meta["model"],
                    "phong_parameters": r.meta.get("phong_parameters", "mapped"),
                    "supersample": r.meta["supersample"], "seconds": r.seconds, "scale": scale,
                    "metrics": measured, "verdict": test["verdict"],
                    "verdict_against": f"{against}, within Monte Carlo noise"})
    return out


def _measure_extra(ladder, r) -> tuple[float | None, dict]:
    """(scale, comparison against the truth) of a native render outside the ladder (classic: scaled)."""
    truth = ladder.renders["truth"]
    fg = np.asarray(ladder.buffers["object"]) >= 0
    scale = metrics.fit_scale(r.image, truth.image, fg) if r.meta.get("model") in UNITLESS else None
    summary, _, _ = divergence.measure(r, truth, ladder.buffers, {}, 1.0, scale or 1.0)
    return scale, finite(summary)


def transport_split(ladder) -> dict | None:
    """How step 4's gap to the truth splits between transmission, subsurface scattering and the
    rest of the ladder, each by its own gap: relMSE of rung 1a against the truth (transmission),
    of 1b against its base (subsurface), and of step 4 (native Phong) against the last of them
    (the rest: everything the native side gets wrong about the scene it can draw); each also as a
    share of their sum. A spectral scene's rung 1r comes first (``spectra``: 1r against the truth;
    1a then against 1r). None when the scene has neither 1a nor 1b."""
    renders = ladder.renders
    chain = [rid for rid in ("truth", "rgb_transport", "no_transmission", "no_media") if rid in renders]
    if not {"no_transmission", "no_media"} & set(chain):
        return None
    out = {"step4_rel_mse": metrics.relative_mse(renders["native_phong"].image, renders["truth"].image)}
    names = {"rgb_transport": "spectra", "no_transmission": "transmission", "no_media": "subsurface"}
    for a, b in itertools.pairwise(chain):
        out[names[b]] = metrics.relative_mse(renders[b].image, renders[a].image)
    out["rest"] = metrics.relative_mse(renders["native_phong"].image, renders[chain[-1]].image)
    parts = ("spectra", "transmission", "subsurface", "rest")
    total = sum(out[k] for k in parts if k in out)
    for k in parts:
        if k in out:
            out[f"{k}_share"] = out[k] / total if total > 0 else None
    return out


def object_colours(ladder) -> dict | None:
    """Each object's mean colour in every rung's render (the classic one times its fitted scale) and its
    CIEDE2000 against the truth's (validation.measure.patches), rungs in ladder order, and the
    names of the lights' spectra."""
    order = ["truth"] + list(dict.fromkeys(r.render for r in ladder.rungs if r.step != "ambient" and r.id != "truth"))
    scales = {r.render: r.scale for r in ladder.rungs if r.scale}
    out = patches.object_colours(ladder.scene, ladder.renders, order, ladder.buffers["object"], scales)
    if out is not None:
        named = [getattr(getattr(light, k, None), "spectrum", None) for light in ladder.scene.lights
                 for k in ("intensity", "irradiance", "radiance")]
        out["lights"] = [s.name for s in named if s is not None]
    return out


def scene_entry(ladder, scene_file, slug_: str, files: dict, stability: dict | None = None) -> dict:
    """The metrics.json entry of one scene (metrics.schema.json, $defs/scene). ``stability``, the
    scene's stability table (validation.stability.checks), must pass: a "fail" fails the scene."""
    s = ladder.scene
    d = finite(ladder.as_dict())
    truth = ladder.renders["truth"]
    entry = {
        "name": s.name, "slug": slug_, "file": str(scene_file), "source_digest": file_digest(scene_file),
        "description": s.description,
        "source": {"format": s.source.format, "file": str(s.source.file or scene_file),
                   "defines": dict(s.source.defines)},
        "approximations": [a.as_dict() for a in s.approximations],
        "width": int(truth.image.shape[1]), "height": int(truth.image.shape[0]),
        "spp": ladder.spp, "supersample": ladder.supersample, "verdict": d["verdict"], "seconds": d["seconds"],
        "page": f"{slug_}/index.html", "default_render": divergence.default_render(s),
        "effects": finite(ladder.costs),
        "reference": {k: truth.meta.get(k) for k in ("integrator", "max_depth", "spp", "variant", "cached", "seed",
                                                      "passes", "key", "warning")}
        | {"seconds": truth.seconds, "precision": finite(reference_precision(ladder, truth))},
        "references_capped": capped_references(ladder),
        "renders": d["renders"], "ladder": d["ladder"], "ambient": d["ambient"], "checks": d["checks"],
        "external": d["external"],
        "agreement": next(c for c in d["checks"] if c["id"] == "agreement"),
        "brdf_gap": d["brdf_gap"],
        "regions": {"pixels": d["region_pixels"],
                    "definitions": {k: REGION_TEXT[k] for k in d["region_pixels"] if k in REGION_TEXT}},
        "files": finite(files),
    }
    entry["native"] = finite(_native_variants(ladder, d))
    colours = object_colours(ladder)
    if colours is not None:
        entry["colours"] = finite(colours)
    if s.source.format != "toml":
        entry["objects"] = finite(object_verdicts(ladder))
    split = transport_split(ladder)
    if split is not None:
        entry["transport"] = finite(split)
    if stability is not None:
        entry["stability"] = finite(stability)
        if stability["verdict"] == "fail":
            entry["verdict"] = "fail"
    return entry


def reference_precision(ladder, render) -> dict:
    """How precise a reference is (validation.measure.power.summary): an "auto" one's own record (over
    its coverage foreground); a fixed one's over the agreement test's tested pixels."""
    own = render.meta.get("precision")
    if own:
        return own
    b = ladder.buffers
    tested = (np.asarray(b["object"]) >= 0) & ~np.asarray(b["silhouette"], bool)
    return {"rule": "fixed", "spp": int(render.meta.get("spp")), **power.summary(render.image, render.stderr, tested)}


def capped_references(ladder) -> list[dict]:
    """The scene's "auto" references that stopped at max_spp before they were precise enough."""
    return [{"render": r.id, "label": r.label, "spp": r.meta["precision"]["spp"],
             "message": r.meta["precision"]["message"]}
            for r in ladder.renders.values()
            if r.side == "mitsuba" and not r.same_as and (r.meta.get("precision") or {}).get("capped")]


def _summary(entries: list[dict], seconds: float, exit_status: int, errors: list[dict]) -> dict:
    verdicts = {v: 0 for v in ("pass", "fail", "diverges", "untested")}
    for e in entries:
        verdicts[e["verdict"]] = verdicts.get(e["verdict"], 0) + 1
    out = {"scenes": len(entries), "verdicts": verdicts,
           "failed": [e["name"] for e in entries if e["verdict"] == "fail"],
           "seconds": float(seconds), "exit_status": int(exit_status)}
    if errors:
        out["errors"] = [e["name"] for e in errors]
    capped = [{"scene": e["name"], **c} for e in entries for c in e.get("references_capped", [])]
    if capped:
        out["references_capped"] = capped
    return out


def timed_on(entries: list[dict]) -> dict:
    """The machines the scenes' timings come from (each entry's ``machine``, validation.machine.here):
    {machine key: {"processor", "cpu_count", "drjit_threads", "hosts", "workers", "scenes"}}. One key
    for a run in one process; a distributed run's may have several, whose timings do not compare."""
    out: dict = {}
    for e in entries:
        m = e.get("machine") or {}
        k = out.setdefault(m.get("key"), {"processor": m.get("processor"), "cpu_count": m.get("cpu_count"),
                                          "drjit_threads": m.get("drjit_threads"), "hosts": [], "workers": [],
                                          "scenes": []})
        for field, v in (("hosts", m.get("host")), ("workers", m.get("worker"))):
            if v is not None and v not in k[field]:
                k[field].append(v)
        k["scenes"].append(e["name"])
    return out


def document(entries: list[dict], settings: dict, argv: list[str], seconds: float, exit_status: int,
             errors: list[dict] | None = None) -> dict:
    """The whole metrics.json document; ``errors``: the scenes whose cluster task raised
    ({"name", "slug", "file", "error", "machine"}, validation.cluster.report), listed apart."""
    env = environment()
    machine = dict(env["machine"], key=machine_key(env, settings.get("backend", "llvm")), timed_on=timed_on(entries))
    doc = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION,
           "created": utc_now(),
           "command": list(argv), "settings": settings, "versions": env["versions"],
           "machine": machine, "summary": _summary(entries, seconds, exit_status, errors or []),
           "scenes": entries}
    if errors:
        doc["errors"] = errors
    return finite(doc)


def attach_sweep(entry: dict, outdir: Path) -> None:
    """entry["sweep"] from OUTDIR/<scene>/sweep.json, when `phong-validate sweep` made one.

    A sweep of validation/perf/sweep.py's format is summarised (its sentences, the Pareto front's
    points; every point stays in sweep.json beside the page); any other JSON is shown as it is."""
    folder = Path(outdir) / entry["slug"]
    path = folder / "sweep.json"
    if not path.is_file():
        return
    # the PNGs are shown; their PDF / SVG twins (validation.publish.figures.save) are for print
    images = sorted(p.name for p in folder.iterdir() if p.suffix.lower() == ".png"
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


def attach_atlas(doc: dict, outdir: Path) -> None:
    """doc["atlas"] = {"page": "atlas/index.html"} when `phong-validate atlas -o OUTDIR/atlas` made one
    (the index links it)."""
    if (Path(outdir) / "atlas" / "index.html").is_file():
        doc["atlas"] = {"page": "atlas/index.html"}
