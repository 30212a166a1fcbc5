"""What ``phong-validate fit`` writes: DIR/fit.json, DIR/fit.html and the figures under DIR/fit/.

fit.json (schema ``phong-validation/fit``, version 1; numbers finite):

    {"schema", "schema_version", "created", "command", "metric", "metric_text", "samples", "seed",
     "versions", "table": the fitted-parameters table written,
     "fits": [{"scene", "material", "bsdf", "digest", "metric",
               "mapped": {"kd", "ks", "alpha", "error"}, "fitted": {"kd", "ks", "alpha", "error"},
               "converged", "message",
               "blinn-phong": {"mapped": {...}, "fitted": {...}, "converged", "message"},
               "figures": {"lobes", "residuals"}}, ...]}

one entry per scene and material (a material that several scenes share is fitted once); "mapped"
and "fitted" are the Phong lobe's, both errors in the same metric on the same direction set.
"""
from __future__ import annotations

from phong.materials import material_digest
from validation.clock import utc_now
from validation.fit import fit as fitting
from validation.fit import page
from validation.fit.fit import FITTED_BSDFS
from validation.machine import environment
from validation.names import folder_name
from validation.publish import tables
from validation.publish.tables import Column, Table
from validation.store import finite

__all__ = ["foreign_materials", "fit_all", "document", "write_outputs", "SCHEMA", "LOBES", "METRIC_TEXT"]

SCHEMA = "phong-validation/fit"
LOBES = ("phong", "blinn-phong")
METRIC_TEXT = {
    "log": "sqrt(sum_j w_j mean_c [ln(1 + y_model) - ln(1 + y_true)]^2), y = f cos(theta_s), w_j = cos(theta_b) "
           "over the direction set's density (summing to 1)",
    "l2": "sqrt(sum_j w_j mean_c (y_model - y_true)^2 / sum_j w_j mean_c y_true^2), y = f cos(theta_s), "
          "w_j = cos(theta_b) over the direction set's density",
}


def foreign_materials(scenes) -> list[tuple[object, object]]:
    """(SuiteScene, Material) for every material an object uses that is not ``phong``, in scene order."""
    out = []
    for item in scenes:
        used = dict.fromkeys(o.material for o in item.scene.objects)
        out += [(item, item.scene.material(n)) for n in used if item.scene.material(n).bsdf in FITTED_BSDFS]
    return out


def fit_all(pairs, metric: str, samples: int, seed: int, cache: bool, progress=None) -> dict:
    """digest -> {lobe: Fit} for the unique materials of ``pairs`` (a progress bar over the fits)."""
    unique = {}
    for _, m in pairs:
        unique.setdefault(material_digest(m), m)
    out = {}
    task = progress.add_task("fitting", total=len(unique) * len(LOBES)) if progress is not None else None
    for d, m in unique.items():
        out[d] = {}
        for lobe in LOBES:
            if progress is not None:
                progress.update(task, description=f"fitting {m.name} ({lobe})")
            out[d][lobe] = fitting.fit_material(m, lobe, metric, samples, seed, cache=cache)
            if progress is not None:
                progress.advance(task)
    return out


def document(pairs, fits: dict, metric: str, samples: int, seed: int, argv: list[str], table: str) -> dict:
    """The fit.json document (module docstring)."""
    entries, names = [], {}
    for item, m in pairs:
        d = material_digest(m)
        f = fits[d]
        stem = names.setdefault(d, f"{folder_name(m.name, 'material')}-{d[:8]}")
        p, bl = f["phong"], f["blinn-phong"]
        entries.append({"scene": item.scene.name, "file": str(item.file), "material": m.name, "bsdf": m.bsdf,
                        "digest": d, "metric": metric, "mapped": p.mapped.as_dict(), "fitted": p.fitted.as_dict(),
                        "improvement": p.improvement, "converged": p.converged, "message": p.message,
                        "blinn-phong": {"mapped": bl.mapped.as_dict(), "fitted": bl.fitted.as_dict(),
                                        "improvement": bl.improvement, "converged": bl.converged,
                                        "message": bl.message},
                        "parameters": _parameters(m), "cached": p.cached and bl.cached,
                        "figures": {"lobes": f"fit/{stem}_lobes.png", "residuals": f"fit/{stem}_residuals.png"}})
    env = environment()
    return finite({"schema": SCHEMA, "schema_version": 1,
                    "created": utc_now(),
                    "command": list(argv), "metric": metric, "metric_text": METRIC_TEXT[metric],
                    "samples": next((f["phong"].samples for f in fits.values()), samples), "seed": seed,
                    "versions": env["versions"], "table": table, "fits": entries})


def _parameters(m) -> dict:
    keys = {"diffuse": ("diffuse",), "roughplastic": ("diffuse", "alpha", "distribution", "ior"),
            "roughconductor": ("alpha", "distribution", "conductor", "eta", "k")}.get(m.bsdf, ())
    return {k: getattr(m, k) for k in keys if getattr(m, k) is not None}


def write_outputs(root, doc: dict, fits: dict, materials: dict) -> None:
    """The figures of every fitted material (``fits``: digest -> {lobe: Fit}, ``materials``: digest ->
    Material) and fit.html, into ``root``."""
    done = set()
    for e in doc["fits"]:
        d = e["digest"]
        if d in done:
            continue
        done.add(d)
        m = materials[d]

        def truth(b, s, m=m):
            return fitting.truth_values(m, (b, s))
        title = f"{m.name} ({m.bsdf})"
        page.lobe_figure(root / e["figures"]["lobes"], title, fits[d], truth)
        page.residual_figure(root / e["figures"]["residuals"], title, fits[d], truth)
    write_table(root / "fit", doc)
    page.write_fit_page(root, doc)


def write_table(stem, doc: dict) -> dict:
    """STEM.csv and STEM.tex: per scene and material, the error of the mapped and the fitted
    parameters (Phong and Blinn-Phong) in the fit's metric, and the exponents."""
    cols = [Column("scene", text=True, latex=False), Column("material", text=True), Column("bsdf", text=True),
            Column("phong_mapped", "Phong, mapped"), Column("phong_fitted", "Phong, fitted"),
            Column("alpha_mapped", "α mapped"), Column("alpha_fitted", "α fitted"),
            Column("blinn_mapped", "Blinn-Phong, mapped"), Column("blinn_fitted", "Blinn-Phong, fitted")]
    rows = [{"scene": e["scene"], "material": e["material"], "bsdf": e["bsdf"],
             "phong_mapped": e["mapped"]["error"], "phong_fitted": e["fitted"]["error"],
             "alpha_mapped": e["mapped"]["alpha"], "alpha_fitted": e["fitted"]["alpha"],
             "blinn_mapped": e["blinn-phong"]["mapped"]["error"], "blinn_fitted": e["blinn-phong"]["fitted"]["error"]}
            for e in doc["fits"]]
    return tables.write(Table(cols, rows, caption=f"fit errors in the {doc['metric']} metric"), stem)
