"""A study: one scene's divergence ladder across a grid of its parameters, resumable.

    phong-validate study SCENE --vary KEY=START:STOP:N [--vary KEY=V1,V2,...] [--log] -o DIR

Each variant (validation.research.variation) runs on the ladder (validation.ladder.divergence:
every step (1-8), the ambient row where the scene has ambient light, and the ``--renderer`` images of
validation.ladder.external), at the study's settings: ``spp`` small by default (64, or the scene's
own if fewer; the scene's own where ``reference.spp`` is what varies), the ladder's supersampling
(the variant's own where ``render.supersample`` varies), one timing run, one seed for every
variant (common random numbers: the variants' Monte Carlo noise is correlated, so their
differences are clearer than their values). References come from the reference cache.

Resuming: every finished variant is written at once, atomically (validation.store), to
``DIR/variants/<key>.json``, ``key`` a digest of everything its result depends on (the variant's
TOML document, its mesh files' bytes, the settings, the other renderers, the versions). A study
run again with the same DIR keeps the variants it finds and renders only the others, so an
interrupted study (Ctrl-C, a killed process) loses at most the variant it was rendering; a study
with other settings or values shares the variants that are the same. On a Dask cluster
(``--workers`` / ``--cluster``: validation.cluster) each variant is a task, written by the client
as it comes back; one that fails leaves the others to finish, and the study exits 2 naming it
(run again, and only the missing variants render).

:func:`measures` turns the variants' results into rows, one per variant and rung, of the measures
the plots and tables show (validation.research.outputs).
"""
from __future__ import annotations

import contextlib
import dataclasses
import importlib.metadata
import json
import time
import warnings
from pathlib import Path

import phong
from validation import __version__ as validation_version
from validation.clock import utc_now
from validation.errors import HarnessError
from validation.ladder import divergence, external
from validation.ladder.settings import LadderSettings
from validation.progress import NoProgress
from validation.research.variation import Variant
from validation.store import digest, file_digest, finite, write_json
from validation.suite import absolute, check_files, file_digests

__all__ = ["StudySettings", "document", "variant_key", "run_variant", "variant_task", "run", "measures", "MEASURES",
           "DEFAULT_SPP", "FORMAT"]

FORMAT = 1
DEFAULT_SPP = 64


@dataclasses.dataclass(frozen=True)
class StudySettings:
    """How each variant renders: spp None means the default (module docstring), 0 the scene's own."""
    spp: int | None = None
    supersample: int | None = None
    seed: int = 0
    backend: str = "llvm"
    cache: bool = True
    timing_runs: int = 1

    def ladder_settings(self, v: Variant, keys) -> LadderSettings:
        scene = v.scene
        if "reference.spp" in keys or self.spp == 0:
            spp = None
        else:
            spp = self.spp if self.spp is not None else max(2, min(DEFAULT_SPP, scene.reference.spp_or(DEFAULT_SPP)))
        k = scene.render.supersample if "render.supersample" in keys else self.supersample
        return LadderSettings(spp=spp, supersample=k, seed=self.seed, backend=self.backend, cache=self.cache,
                              must_pass="auto", timing_runs=self.timing_runs)


def document(scene: str, file, argv: list[str], axes, settings: StudySettings, renderers: list[str],
             region: str | None) -> dict:
    """study.json's head (validation.research.outputs adds the variants and crossings): the scene and
    its file, the command, the axes, the settings (spp 0 as "scene": the scene's own) and the other
    renderers given, finite for JSON."""
    return finite({"format": FORMAT, "scene": scene, "file": str(file), "created": utc_now(), "command": list(argv),
                   "vary": [{"key": a.key, "values": list(a.values), "spacing": a.spacing} for a in axes],
                   "settings": {**dataclasses.asdict(settings), "spp": "scene" if settings.spp == 0 else settings.spp},
                   "renderers": list(renderers), "region": region})


def _versions() -> dict:
    out = {"phong": phong.__version__, "validation": validation_version}
    for dist in ("mitsuba", "drjit"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = None
    return out


def variant_key(v: Variant, ladder_settings: LadderSettings, sources) -> str:
    """The digest a finished variant is kept under (module docstring)."""
    meshes = [file_digest(o.file) for o in v.scene.objects if o.file is not None]
    return digest([FORMAT, v.document, meshes, dataclasses.asdict(ladder_settings),
                   [s.option for s in sources], _versions()])


def run_variant(v: Variant, ls: LadderSettings, sources, renderers, progress) -> dict:
    """One variant's ladder (and the other renderers' images on it): the JSON kept for it."""
    t0 = time.perf_counter()
    lad = divergence.ladder(v.scene, ls, progress)
    for s in sources:
        with progress.render(f"external · {s.label}", 1) as advance:
            image, seconds = external.call_renderer(s, renderers[s.label], v.scene)
            advance(1)
        external.measure(lad, s, image, seconds=seconds, must_pass=False)
    d = finite(lad.as_dict())
    return {"format": FORMAT, "index": v.index, "values": v.values, "label": v.label, "scene": v.scene.name,
            "settings": dataclasses.asdict(ls), "verdict": d["verdict"], "effects": finite(lad.costs),
            **{k: d[k] for k in ("renders", "ladder", "ambient", "checks", "external", "region_pixels")},
            "seconds": time.perf_counter() - t0, "finished": time.strftime("%Y-%m-%d %H:%M:%S")}


def _load(path: Path, key: str) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        warnings.warn(f"{path}: cannot read a finished variant ({e}); rendering it again", RuntimeWarning,
                      stacklevel=2)
        return None
    return data if isinstance(data, dict) and data.get("key") == key and data.get("format") == FORMAT else None


def variant_task(v: Variant, ls: LadderSettings, sources, digests: dict) -> dict:
    """One variant on a cluster worker (validation.cluster): its scene's files checked to be the
    client's (``digests``: validation.suite.file_digests), the other renderers imported here."""
    check_files(digests)
    renderers = {s.label: external.resolve(s) for s in sources}
    return run_variant(v, ls, sources, renderers, NoProgress())


def _run_on(pool, todo, results: dict, sources) -> None:
    """The variants to render as tasks of a validation.cluster pool, each written as it comes back;
    every other variant still finishes when one fails, then HarnessError names the failures."""
    futures = []
    for i, (v, ls, _key, _path, _) in enumerate(todo):
        there = dataclasses.replace(v, scene=absolute(v.scene))
        futures.append(pool.submit(variant_task, there, ls, tuple(sources), file_digests(v.scene),
                                   label=f"#{v.index} {v.label}", tag=i))
    failed = []
    for o in pool.results(futures, "variants", note=lambda data: data["verdict"]):
        v, _, key, path, _ = todo[o.tag]
        if o.error is not None:
            failed.append(f"#{v.index} {v.label}: {o.error}")
            continue
        data = dict(o.value, key=key)
        write_json(path, data)
        results[key] = data
    if failed:
        raise HarnessError(f"{len(failed)} of {len(todo)} variants failed (the others are kept: run the same command "
                           f"again to render the missing ones): {failed[0]}"
                           + (f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""))


def run(variants: list[Variant], keys, settings: StudySettings, folder: Path, sources=(), renderers=None,
        progress_factory=None, log=print, pool=None) -> list[dict]:
    """Every variant's result, in grid order: the ones in ``folder/variants`` kept, the others
    rendered (a progress bar over them) and each written as soon as it is done; with ``pool`` (a
    validation.cluster pool) each a task on Dask (:func:`variant_task`)."""
    folder = Path(folder) / "variants"
    folder.mkdir(parents=True, exist_ok=True)
    for tmp in folder.glob(".*.json"):          # the temporary file of a write that was killed
        tmp.unlink(missing_ok=True)
    plan = []
    for v in variants:
        ls = settings.ladder_settings(v, keys)
        key = variant_key(v, ls, sources)
        path = folder / f"{key[:24]}.json"
        plan.append((v, ls, key, path, _load(path, key) if path.is_file() else None))
    todo = [p for p in plan if p[4] is None]
    kept = len(plan) - len(todo)
    log(f"{len(plan)} variants: {kept} finished before (kept), {len(todo)} to render"
        + (f" -> {folder}" if todo else ""))
    results = {key: data for _, _, key, _, data in plan if data is not None}
    if pool is not None and todo:
        _run_on(pool, todo, results, sources)
        todo = []
    progress = progress_factory(len(todo)) if progress_factory else NoProgress()
    with progress if hasattr(progress, "__enter__") else contextlib.nullcontext(progress):
        for v, ls, key, path, _ in todo:
            with progress.scene(f"#{v.index} {v.label}"):
                data = run_variant(v, ls, sources, renderers or {}, progress)
                data["key"] = key
                write_json(path, data)
                results[key] = data
                progress.scene_done(data["verdict"], data["seconds"])
    return [dict(results[key], index=v.index, values=v.values, label=v.label, file=f"variants/{path.name}")
            for v, _, key, path, _ in plan]


# --------------------------------------------------------------------------- measures

#: (measure, axis label, what it is, unit, log axis): what the plots and tables show, one value per
#: variant and rung
MEASURES = (
    ("rel_mse", "relMSE vs truth", "relMSE against the truth", "", True),
    ("ciede2000", "CIEDE2000 vs truth", "mean CIEDE2000 against the truth", "", False),
    ("flip", "FLIP vs truth", "HDR-FLIP against the truth", "", False),
    ("agreement", "within noise", "pixels within Monte Carlo noise (the agreement test)", "%", False),
    ("gap", "relMSE vs base", "each rung's own gap: relMSE against its base", "", True),
    ("time", "time", "render time (native: a warm frame; other renderers: their call)", "ms", True),
    ("fps", "frames per second", "frames per second at the scene's own size (1 / the render time)", "1/s", True),
)


def _rungs(result: dict) -> list[dict]:
    rows = [r for r in result["ladder"] if r["step"] != "1"]
    return rows + ([result["ambient"]] if result.get("ambient") else []) + list(result.get("external", []))


def rung_name(r: dict) -> str:
    """A rung's name in plots and tables: "4 native_phong", "ambient", "ext llvmpipe"."""
    if r["step"] == "external":
        return f"ext {r['label']}"
    return "ambient" if r["step"] == "ambient" else f"{r['step']} {r['id']}"


def measures(results: list[dict], region: str | None = None) -> list[dict]:
    """One row per variant and rung: the variant's values, the rung, and every measure of MEASURES
    (None where a rung has none: no noise test, a Mitsuba render's time). With ``region``
    (validation.measure.regions: "shadow", "highlight", "grazing", ...) relMSE, CIEDE2000, FLIP and
    the gap are those over that region's pixels (the agreement and the time stay the image's)."""
    rows = []
    for res in results:
        renders = {r["id"]: r for r in res["renders"]}
        for r in _rungs(res):
            render = renders.get(r["render"], {})
            if r["step"] == "external":
                t = r.get("seconds")
            else:
                t = render.get("seconds") if render.get("side") == "native" and not render.get("same_as") else None
            vt, vb, nt = r.get("vs_truth") or {}, r.get("vs_base") or {}, r.get("noise_test") or {}
            if region is not None:
                vt, vb = ((v.get("regions") or {}).get(region) or {} for v in (vt, vb))
            rows.append({"variant": res["index"], **res["values"], "rung": rung_name(r), "step": r["step"],
                         "rel_mse": vt.get("rel_mse"), "ciede2000": vt.get("ciede2000_mean"),
                         "flip": vt.get("flip_mean"),
                         "agreement": nt.get("fraction_passed"), "verdict": nt.get("verdict"),
                         "gap": vb.get("rel_mse"), "time": None if t is None else 1e3 * t,
                         "fps": 1.0 / t if t else None})
    return rows
