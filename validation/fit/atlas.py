"""The materials atlas: for which roughness is Phong good enough, and by what measure.

For each family -- plastics (``roughplastic``, ior 1.5, diffuse 0.5, Beckmann and GGX) and
conductors (``roughconductor``, Beckmann, Mitsuba's Au, Cu and Al) -- and each roughness a of
ROUGHNESS (0.02 to 1):

- in BRDF space, the error of the mapped and of the fitted Phong and Blinn-Phong lobes in the fit's
  metric (validation.fit.fit: the irreducible error is the fitted one, the mapping's the other);
- in images, a sphere under a point light (SIZE x SIZE pixels, no occlusion, no ambient): native
  Phong shading (physical model, k x k supersampled) with each of the four parameter sets against
  Mitsuba with the true BSDF (``direct``, SPP samples per pixel), over the sphere's pixels: relMSE
  with the reference's own noise taken out, mean((a - b)^2 - sigma_b^2) / (b^2 + 0.01) (the
  noise floor mean(sigma_b^2 / (b^2 + 0.01)) is reported beside it), CIEDE2000 mean and HDR-FLIP
  mean (validation.measure.metrics).

"Good enough" is a threshold per measure (GOOD): the atlas names, per family and parameter set,
the roughness values within it, as ranges of the grid ("0.02-0.35": every grid value from 0.02 to
0.35; plastics get better with roughness, conductors worse). Fits and references are cached
($PHONG_CACHE/fits, $PHONG_CACHE/references), so a second run only renders natively.
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

import phong
from phong.materials import FittedTable
from phong.scene import Material
from validation.clock import utc_now
from validation.fit import document as fit_document
from validation.fit import fit as fitting
from validation.fit import page
from validation.fit.atlas_settings import FAMILIES, GOOD, PARAMETER_SETS, ROUGHNESS, AtlasSettings
from validation.machine import environment
from validation.measure import metrics
from validation.mitsuba.reference import render_reference
from validation.publish import tables
from validation.publish.tables import Column, Table
from validation.store import finite, write_json

__all__ = ["FAMILIES", "ROUGHNESS", "GOOD", "AtlasSettings", "material", "sphere_scene", "atlas", "good_at",
           "ranges"]

MODEL = {"phong": "physical", "blinn-phong": "blinn-phong"}





def material(family: str, a: float) -> Material:
    """The atlas's material of ``family`` at roughness a."""
    _, bsdf, dist, conductor = FAMILIES[family]
    name = f"{family}-a{a:g}"
    if bsdf == "roughplastic":
        return Material(name, bsdf, diffuse=(0.5, 0.5, 0.5), alpha=float(a), distribution=dist, ior=1.5)
    return Material(name, bsdf, diffuse=(0.0, 0.0, 0.0), alpha=float(a), distribution=dist, conductor=conductor)


def sphere_scene(m: Material, size: int, spp: int):
    """A unit sphere 4 m from the eye under a point light of 10 W/sr at (2, 2, 3): no occlusion."""
    d = {"name": f"atlas-{m.name}", "camera": {"eye": [0, 0, 4], "target": [0, 0, 0], "fov": 40, "width": size,
                                                 "height": size},
         "reference": {"spp": spp, "integrator": "direct"},
         "material": [{"name": "m", "bsdf": "phong"}],
         "object": [{"shape": "sphere", "radius": 1, "subdivisions": 5, "material": "m"}],
         "light": [{"type": "point", "position": [2, 2, 3], "intensity": 10}]}
    scene = phong.parse_scene(d)
    return dataclasses.replace(scene, materials=(dataclasses.replace(m, name="m"),))


def _image_measures(native, ref, fg) -> dict:
    """relMSE (noise taken out) and its noise floor, CIEDE2000 and FLIP means, over fg."""
    rel = metrics.noise_free(native, ref.mean, ref.stderr, mask=fg)["rel_mse"]
    floor = metrics.relative_noise_floor(ref.mean, ref.stderr, mask=fg)
    de_mean, _, de_map = metrics.ciede2000(native, ref.mean)
    f_mean, f_map = metrics.flip(native, ref.mean)
    return {"rel_mse": max(rel, 0.0), "rel_mse_raw": rel, "noise_floor": floor,
            "ciede2000_mean": float(np.mean(de_map[fg])), "flip_mean": float(np.mean(f_map[fg]))}


def good_at(rows: list[dict], lobe: str, which: str, measure: str, limit: float) -> list[float]:
    """The roughness values whose measure is within ``limit``, ascending."""
    return sorted(r["roughness"] for r in rows if r[lobe][which].get(measure) is not None
                  and r[lobe][which][measure] <= limit)


def ranges(values, grid) -> str:
    """``values`` (a subset of ``grid``) as runs of consecutive grid values: "0.02-0.2, 1"; "none"."""
    grid = sorted(grid)
    runs, run = [], []
    for a in grid:
        if a in values:
            run.append(a)
        elif run:
            runs.append(run)
            run = []
    if run:
        runs.append(run)
    if not runs:
        return "none"
    return ", ".join(f"{r[0]:g}" if len(r) == 1 else f"{r[0]:g}-{r[-1]:g}" for r in runs)


def atlas(settings: AtlasSettings | None = None, progress=None, images: dict | None = None) -> dict:
    """The atlas's rows (one per family and roughness) and its answers; ``images`` (if a dict) gets
    (family, a) -> {"truth": image, "phong mapped": image, ...} for the contact sheet."""
    st = settings or AtlasSettings()
    t0 = time.perf_counter()
    rows = []
    task = progress.add_task("atlas", total=len(st.families) * len(st.roughness)) if progress is not None else None
    for family in st.families:
        for a in st.roughness:
            if progress is not None:
                progress.update(task, description=f"atlas: {family}, a = {a:g}")
            m = material(family, a)
            fits = {lobe: fitting.fit_material(m, lobe, st.metric, st.samples, cache=st.cache, backend=st.backend)
                    for lobe in ("phong", "blinn-phong")}
            scene = sphere_scene(m, st.size, st.spp)
            ref = render_reference(scene, st.spp, 0, integrator="direct", backend=st.backend, cache=st.cache)
            table = FittedTable()
            for lobe, f in fits.items():
                table.put(scene.materials[0], lobe, f.fitted.kd, f.fitted.ks, f.fitted.alpha)
            row = {"family": family, "roughness": float(a), "material": m.name, "reference_cached": ref.cached}
            shots = {"truth": ref.mean}
            for lobe, which in PARAMETER_SETS:
                r = phong.Renderer(scene, st.backend, phong_parameters=which, fitted=table)
                frame = r.render("phong", MODEL[lobe], st.supersample, buffers=True)
                fg = np.asarray(frame.buffers["object"]) >= 0
                p = getattr(fits[lobe], which)
                row.setdefault(lobe, {})[which] = {"kd": list(p.kd), "ks": list(p.ks), "alpha": p.alpha,
                                                   "error": p.error, **_image_measures(frame.image, ref, fg)}
                shots[f"{lobe} {which}"] = frame.image
            row["converged"] = all(f.converged for f in fits.values())
            rows.append(row)
            if images is not None:
                images[(family, a)] = shots
            if progress is not None:
                progress.advance(task)
    answers = []
    for family in st.families:
        fam = [r for r in rows if r["family"] == family]
        for measure, limit in GOOD.items():
            for lobe, which in PARAMETER_SETS:
                good = good_at(fam, lobe, which, measure, limit)
                answers.append({"family": family, "measure": measure, "limit": limit, "lobe": lobe, "which": which,
                                "good_at": good, "ranges": ranges(good, [r["roughness"] for r in fam])})
    return {"rows": rows, "answers": answers, "settings": {k: (list(v) if isinstance(v, tuple) else v)
                                                           for k, v in st.__dict__.items()},
            "families": {f: FAMILIES[f][0] for f in st.families}, "good": GOOD, "seconds": time.perf_counter() - t0}


def _ranges(answers, family, measure, lobe, which) -> str:
    return next(x["ranges"] for x in answers if (x["family"], x["measure"], x["lobe"], x["which"]) ==
                (family, measure, lobe, which))


def sentences(result: dict) -> list[str]:
    """The atlas's answers in words, one per family: the roughness ranges within each threshold."""
    out = []
    for f, title in result["families"].items():
        def says(measure, lobe, f=f):
            return (f"{_ranges(result['answers'], f, measure, lobe, 'fitted')} fitted, "
                    f"{_ranges(result['answers'], f, measure, lobe, 'mapped')} mapped")
        out.append(f"{title}: image relMSE <= {GOOD['rel_mse']:g} at a = {says('rel_mse', 'phong')} (Phong), "
                   f"{says('rel_mse', 'blinn-phong')} (Blinn-Phong); BRDF error <= {GOOD['error']:g} at a = "
                   f"{says('error', 'phong')} (Phong), {says('error', 'blinn-phong')} (Blinn-Phong).")
    return out


def write_table(stem, result: dict) -> dict:
    """STEM.csv and STEM.tex: per family, roughness and parameter set, the BRDF error and the image
    measures (relMSE, CIEDE2000, FLIP) of native Phong / Blinn-Phong against Mitsuba."""
    cols = [Column("family", text=True), Column("roughness", "a"), Column("model", text=True),
            Column("parameters", text=True), Column("alpha", "α"), Column("error", "BRDF error"),
            Column("rel_mse", "relMSE"), Column("ciede2000_mean", "ΔE2000"), Column("flip_mean", "FLIP")]
    rows = [{"family": r["family"], "roughness": r["roughness"], "model": lobe, "parameters": which,
             **{k: r[lobe][which].get(k) for k in ("alpha", "error", "rel_mse", "ciede2000_mean", "flip_mean")}}
            for r in result["rows"] for lobe, which in PARAMETER_SETS]
    return tables.write(Table(cols, rows, caption="the materials atlas: Phong's error against roughness"), stem)


def write(root, result: dict, images: dict, argv: list[str]) -> dict:
    """ROOT/atlas.json, ROOT/index.html and the figures; returns the atlas.json document."""
    root = Path(root)
    families = list(result["families"])
    figures = [
        {"title": f"BRDF space: error in the {result['settings']['metric']} metric", "png": "atlas_brdf.png",
         "measure": "error", "ylabel": f"{result['settings']['metric']} error"},
        {"title": "images: relMSE of native Phong against Mitsuba (noise taken out)", "png": "atlas_rel_mse.png",
         "measure": "rel_mse", "ylabel": "relMSE"},
        {"title": "images: CIEDE2000 mean", "png": "atlas_ciede2000.png", "measure": "ciede2000_mean",
         "ylabel": "ΔE2000 mean"},
        {"title": "images: HDR-FLIP mean", "png": "atlas_flip.png", "measure": "flip_mean", "ylabel": "FLIP mean"},
    ]
    for fig in figures:
        page.atlas_figure(root / fig["png"], result["rows"], fig["measure"], fig["ylabel"], families,
                          result["families"])
    page.contact_sheet(root / "atlas_spheres.png", images, families, list(result["settings"]["roughness"]),
                       result["families"])
    write_table(root / "atlas", result)
    samples = len(fitting.directions.direction_set(result["settings"]["samples"]))
    doc = dict(result, schema="phong-validation/atlas", schema_version=1,
               created=utc_now(), command=list(argv),
               versions=environment()["versions"], figures=figures, sheet="atlas_spheres.png",
               sentences=sentences(result), samples=samples,
               metric_text=fit_document.METRIC_TEXT[result["settings"]["metric"]])
    if (root.parent / "metrics.json").is_file() or (root.parent / "index.html").is_file():
        doc["back"] = "../index.html"
    doc = finite(doc)
    write_json(root / "atlas.json", doc)
    page.write_atlas_page(root, doc)
    return doc
