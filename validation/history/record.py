"""A run as the history keeps it, from a report folder or from the database, and its recording.

    run = read_report("reports/latest")             # metrics.json and the EXR files beside it
    run_id = record_run(history, doc, "reports/latest")   # the doc's "source": commit, branch, dirty
    run = load_run(history, run_id)                 # the same Run, from the rows

Both sources give the same :class:`Run`: its source (commit, branch, dirty), machine key (the
client's; each native render also names the key of the process that timed it, ``Render.timed_on``),
settings and versions, and per scene its verdict, every render (seconds, whether it was cached,
the digests of its image and standard error, every timing sample per pass), every rung (its
metrics against the truth, or against its base for the ambient row, and the noise-free error) and
every agreement check. Recording writes the images into the history's image store first, then
every row in one transaction: a run that fails or is killed part way leaves no row behind.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from operator import attrgetter
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import sqlalchemy as sa

from phong.image import ImageError, read_exr
from validation.clock import utc_now
from validation.errors import HistoryError
from validation.history import schema
from validation.history.images import image_digest
from validation.machine import machine_key
from validation.masking import masked
from validation.names import is_folder_name

__all__ = ["Render", "resolve_same_as", "Rung", "Check", "SceneRun", "Run", "read_report", "record_run", "load_run",
           "from_document", "read_document", "report_files"]


@dataclass
class Render:
    """One image of a scene's ladder."""
    id: str
    side: str                           # mitsuba | native
    label: str
    seconds: float | None               # native: the median warm frame; Mitsuba: the render (original's if cached)
    cached: bool | None = None
    same_as: str | None = None
    image: str | None = None            # digests in the image store
    stderr: str | None = None
    shading: str | None = None
    model: str | None = None
    supersample: int | None = None
    samples: dict[str, list[float]] = field(default_factory=dict)   # native: pass -> every warm frame's seconds
    meta: dict = field(default_factory=dict)

    def timed_on(self, run_key: str) -> str:
        """The machine key of the process that timed this render's frames (the worker's, in a
        distributed run), or the run's for a render that records none (a run before they did)."""
        return self.meta.get("machine_key") or run_key


def resolve_same_as(renders: Mapping, rid: str | None, same_as: Callable = attrgetter("same_as")):
    """The render whose image ``rid``'s is: ``renders[rid]``, followed along ``same_as`` (the id of the
    render it is the same image as, a Render's attribute or, with ``same_as=itemgetter("same_as")``,
    a row's column) to one with an image of its own. None where ``rid`` names no render, the chain
    leads to one that is not there, or it comes round to a render it passed (a corrupt history)."""
    r = renders.get(rid) if rid else None
    seen = set()
    while r is not None and same_as(r):
        if same_as(r) in seen:
            return None
        seen.add(same_as(r))
        r = renders.get(same_as(r))
    return r


@dataclass
class Rung:
    """A step of the ladder (or a native render outside it) measured against the truth."""
    id: str
    step: str
    render: str
    base: str | None
    expected: str
    verdict: str | None                 # its noise test's verdict, where it has one
    against: str                        # "truth" | "base" (the ambient row)
    metrics: dict | None                # metrics.compare's summary, noise_free included
    vs_base: dict | None = None
    scale: float | None = None          # the exposure scale its image was measured with (classic model)

    @property
    def noise_free(self) -> dict | None:
        return (self.metrics or {}).get("noise_free")

    @property
    def reference(self) -> str | None:
        """The render ``metrics`` measured this rung's image against: the truth, or its base."""
        return "truth" if self.against == "truth" else self.base


@dataclass
class Check:
    id: str
    must_pass: bool
    verdict: str
    agreement: dict


@dataclass
class SceneRun:
    name: str
    file: str | None
    source_digest: str | None
    verdict: str
    width: int
    height: int
    spp: int
    supersample: int
    seconds: float | None
    renders: dict[str, Render] = field(default_factory=dict)
    rungs: dict[str, Rung] = field(default_factory=dict)
    checks: dict[str, Check] = field(default_factory=dict)


@dataclass
class Run:
    """A whole run; ``images.get(digest)`` gives its images back (None when missing)."""
    where: str                          # "run 12 of reports/history.sqlite" or a report folder
    id: int | None
    created: str
    commit: str | None
    branch: str | None
    dirty: bool | None
    machine_key: str
    machine: dict
    versions: dict
    settings: dict
    command: list
    report: str | None
    exit_status: int
    seconds: float | None
    scenes: dict[str, SceneRun]
    images: object = None
    failure: str | None = None          # the commit did not install or run (a backfill's gap): no scenes

    def image(self, digest: str | None) -> np.ndarray | None:
        return None if digest is None or self.images is None else self.images.get(digest)


# --------------------------------------------------------------------------- from metrics.json

def _doc_machine_key(doc: dict) -> str:
    key = (doc.get("machine") or {}).get("key")
    return key or machine_key({"machine": doc.get("machine", {}), "versions": doc.get("versions", {})},
                              (doc.get("settings") or {}).get("backend", "llvm"))


def _render(r: dict, digests: dict) -> Render:
    image, stderr = digests.get((r["id"], "image")), digests.get((r["id"], "stderr"))
    return Render(id=r["id"], side=r["side"], label=r.get("label", r["id"]), seconds=r.get("seconds"),
                  cached=r.get("cached") if r["side"] == "mitsuba" else None, same_as=r.get("same_as"),
                  image=image, stderr=stderr, shading=r.get("shading"), model=r.get("model"),
                  supersample=r.get("supersample"),
                  samples={k: [float(x) for x in v] for k, v in (r.get("timing_samples") or {}).items()},
                  meta={k: v for k, v in r.items() if k not in ("timing_samples",)})


def _rungs(s: dict) -> dict[str, Rung]:
    out = {}
    for r in s["ladder"] + ([s["ambient"]] if s.get("ambient") else []):
        against = "base" if r["step"] == "ambient" else "truth"
        out[r["id"]] = Rung(id=r["id"], step=r["step"], render=r["render"], base=r.get("base"),
                            expected=r["expected"], verdict=(r.get("noise_test") or {}).get("verdict"),
                            against=against, metrics=r["vs_truth"] if against == "truth" else r["vs_base"],
                            vs_base=r.get("vs_base"), scale=r.get("scale"))
    for n in s.get("native", []):        # a native render outside the ladder (the scene's own [render])
        if n["id"] not in out:
            out[n["id"]] = Rung(id=n["id"], step="own", render=n["id"], base="truth", expected="gap",
                                verdict=n.get("verdict"), against="truth", metrics=n.get("metrics"),
                                scale=n.get("scale"))
    return out


def from_document(doc: dict, digests: dict, where: str, images=None) -> Run:
    """The Run of a metrics.json document; ``digests`` {(scene, render, "image" | "stderr"): digest}."""
    src = doc.get("source") or {}
    scenes = {}
    for s in doc["scenes"]:
        own = {(rid, kind): d for (name, rid, kind), d in digests.items() if name == s["name"]}
        scenes[s["name"]] = SceneRun(
            name=s["name"], file=s.get("file"), source_digest=s.get("source_digest"), verdict=s["verdict"],
            width=int(s["width"]), height=int(s["height"]), spp=int(s["spp"]), supersample=int(s["supersample"]),
            seconds=s.get("seconds"), renders={r["id"]: _render(r, own) for r in s["renders"]}, rungs=_rungs(s),
            checks={c["id"]: Check(c["id"], bool(c["must_pass"]), c["verdict"], c["agreement"]) for c in s["checks"]})
    return Run(where=where, id=None, created=doc.get("created", ""), commit=src.get("commit"),
               branch=src.get("branch"), dirty=src.get("dirty"), machine_key=_doc_machine_key(doc),
               machine=doc.get("machine", {}), versions=doc.get("versions", {}), settings=doc.get("settings", {}),
               command=masked(doc.get("command", [])), report=None, exit_status=int(doc["summary"]["exit_status"]),
               seconds=doc["summary"].get("seconds"), scenes=scenes, images=images)


# --------------------------------------------------------------------------- a report folder

def _component(where: Path, key: str, value) -> str:
    """``value`` when it is one plain path component (validation.names.is_folder_name), else
    HistoryError naming the file and the key: a report folder's names are never followed out of it."""
    if not is_folder_name(value):
        raise HistoryError(f"{where}: {key}: {value!r} is not a file or folder name this harness writes (one "
                           f"path component of letters, digits, '.', '_' and '-'); not following it")
    return value


def report_files(doc: dict, folder: Path) -> dict:
    """{(scene, render, "image" | "stderr"): EXR path} of every render with an image of its own,
    every one inside ``folder`` (HistoryError naming the key of a name that would leave it)."""
    where, out = Path(folder) / "metrics.json", {}
    for i, s in enumerate(doc["scenes"]):
        scene = Path(folder) / _component(where, f"scenes[{i}].slug", s["slug"])
        for rid, f in s["files"]["renders"].items():
            if f.get("same_as"):
                continue
            key = f"scenes[{i}].files.renders[{rid!r}]"
            out[(s["name"], rid, "image")] = scene / _component(where, f"{key}.exr", f["exr"])
            if f.get("stderr_exr"):
                out[(s["name"], rid, "stderr")] = scene / _component(where, f"{key}.stderr_exr", f["stderr_exr"])
    return out


def read_document(folder) -> dict:
    """OUTDIR/metrics.json, or HistoryError naming the file."""
    path = Path(folder) / "metrics.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise HistoryError(f"{path}: cannot read the run ({e})") from None
    if not isinstance(doc, dict) or doc.get("schema") != "phong-validation/metrics" or "scenes" not in doc:
        raise HistoryError(f"{path}: not the metrics.json of phong-validate run")
    return doc


def _read_images(doc: dict, folder: Path) -> dict:
    """{key: image} of the report's EXR files (HistoryError naming a missing or broken one)."""
    out = {}
    for key, path in report_files(doc, folder).items():
        try:
            out[key] = read_exr(path)
        except (ImageError, OSError) as e:
            raise HistoryError(f"{path}: cannot read the run's image ({e})") from None
    return out


def read_report(folder, doc: dict | None = None) -> Run:
    """The Run of a report folder (metrics.json and its EXR files)."""
    folder = Path(folder)
    doc = doc if doc is not None else read_document(folder)
    try:
        images = _read_images(doc, folder)
        digests = {k: image_digest(a) for k, a in images.items()}
        store = {digests[k]: a for k, a in images.items()}     # digest -> image, in memory
        run = from_document(doc, digests, str(folder), images=store)
    except (KeyError, TypeError, ValueError) as e:
        raise HistoryError(f"{folder / 'metrics.json'}: a metrics.json this version cannot read "
                           f"({type(e).__name__}: {e})") from None
    run.report = str(folder)
    return run


# --------------------------------------------------------------------------- the database

def _insert(conn, table, **values) -> int:
    return conn.execute(sa.insert(table).values(**values)).inserted_primary_key[0]


def _insert_many(conn, table, rows: list[dict]) -> list[int]:
    """The ids of ``rows`` inserted in one executemany (SQLAlchemy's insertmanyvalues: a few
    multi-row INSERT ... RETURNING statements), in the order given."""
    if not rows:
        return []
    result = conn.execute(sa.insert(table).returning(table.c.id, sort_by_parameter_order=True), rows)
    return [int(r[0]) for r in result]


def _insert_scene(conn, run_id: int, s: SceneRun) -> None:
    """A scene's row and every row below it, one statement per table (executemany): a scene of the
    ladder is five statements, not the hundreds of single INSERTs of its renders, samples, rungs and
    checks (what keeps ``record`` of a run of 40 scenes within a second)."""
    sid = _insert(conn, schema.scenes, run_id=run_id, name=s.name, file=s.file, source_digest=s.source_digest,
                  verdict=s.verdict, width=s.width, height=s.height, spp=s.spp, supersample=s.supersample,
                  seconds=s.seconds)
    renders = list(s.renders.values())
    rids = _insert_many(conn, schema.renders, [
        {"scene_id": sid, "render": r.id, "side": r.side, "label": r.label, "seconds": r.seconds, "cached": r.cached,
         "same_as": r.same_as, "image_digest": r.image, "stderr_digest": r.stderr, "shading": r.shading,
         "model": r.model, "supersample": r.supersample, "meta": r.meta} for r in renders])
    samples = [{"render_id": rid, "pass": p, "i": i, "seconds": v}
               for rid, r in zip(rids, renders, strict=True) for p, vs in r.samples.items() for i, v in enumerate(vs)]
    rungs = [{"scene_id": sid, "rung": g.id, "step": g.step, "render": g.render, "base": g.base,
              "expected": g.expected, "verdict": g.verdict, "against": g.against,
              "rel_mse": (g.metrics or {}).get("rel_mse"), "noise_free_mse": (g.noise_free or {}).get("mse"),
              "noise_free_mse_stderr": (g.noise_free or {}).get("mse_stderr"),
              "noise_free_rel_mse": (g.noise_free or {}).get("rel_mse"),
              "noise_free_rel_mse_stderr": (g.noise_free or {}).get("rel_mse_stderr"), "scale": g.scale,
              "metrics": g.metrics, "vs_base": g.vs_base} for g in s.rungs.values()]
    checks = [{"scene_id": sid, "name": c.id, "must_pass": c.must_pass, "verdict": c.verdict,
               "agreement": c.agreement} for c in s.checks.values()]
    for table, rows in ((schema.timing_samples, samples), (schema.rungs, rungs), (schema.checks, checks)):
        if rows:
            conn.execute(sa.insert(table), rows)


def record_run(history, doc: dict, folder) -> int:
    """Record the run of ``doc`` (its report folder ``folder``, already written) into ``history``:
    its images into the image store, then every row in one transaction. Returns the run's id."""
    folder = Path(folder)
    images = _read_images(doc, folder)
    try:
        digests = {k: history.images.put(a) for k, a in images.items()}
    except OSError as e:
        raise HistoryError(f"{history.images.folder}: cannot store the run's images ({e})") from None
    run = from_document(doc, digests, history.where)
    with history.transaction() as conn:
        run_id = _insert(conn, schema.runs, created=run.created or utc_now(), recorded=utc_now(), commit_sha=run.commit,
                         branch=run.branch, dirty=run.dirty, machine_key=run.machine_key, machine=run.machine,
                         versions=run.versions, settings=run.settings, command=run.command,
                         report=str(folder), exit_status=run.exit_status, seconds=run.seconds)
        for s in run.scenes.values():
            _insert_scene(conn, run_id, s)
    return int(run_id)


def _rows(conn, table, column, ids) -> dict[int, list]:
    out: dict[int, list] = {}
    if ids:
        for row in conn.execute(sa.select(table).where(column.in_(ids)).order_by(table.c.id)).mappings():
            out.setdefault(row[column.name], []).append(row)
    return out


def load_run(history, run_id: int) -> Run:
    """The Run recorded as ``run_id`` (HistoryError when there is none)."""
    with history.transaction() as conn:
        run = conn.execute(sa.select(schema.runs).where(schema.runs.c.id == run_id)).mappings().first()
        if run is None:
            raise HistoryError(f"{history.where}: no run {run_id}")
        scenes = _rows(conn, schema.scenes, schema.scenes.c.run_id, [run_id]).get(run_id, [])
        sids = [s["id"] for s in scenes]
        renders = _rows(conn, schema.renders, schema.renders.c.scene_id, sids)
        rungs = _rows(conn, schema.rungs, schema.rungs.c.scene_id, sids)
        checks = _rows(conn, schema.checks, schema.checks.c.scene_id, sids)
        rids = [r["id"] for rs in renders.values() for r in rs]
        samples = _rows(conn, schema.timing_samples, schema.timing_samples.c.render_id, rids)
    out = {}
    for s in scenes:
        sr = SceneRun(name=s["name"], file=s["file"], source_digest=s["source_digest"], verdict=s["verdict"],
                      width=s["width"], height=s["height"], spp=s["spp"], supersample=s["supersample"],
                      seconds=s["seconds"])
        for r in renders.get(s["id"], []):
            per_pass: dict[str, list[float]] = {}
            for x in sorted(samples.get(r["id"], []), key=lambda x: x["i"]):
                per_pass.setdefault(x["pass"], []).append(float(x["seconds"]))
            sr.renders[r["render"]] = Render(
                id=r["render"], side=r["side"], label=r["label"], seconds=r["seconds"], cached=r["cached"],
                same_as=r["same_as"], image=r["image_digest"], stderr=r["stderr_digest"], shading=r["shading"],
                model=r["model"], supersample=r["supersample"], samples=per_pass, meta=r["meta"])
        for g in rungs.get(s["id"], []):
            sr.rungs[g["rung"]] = Rung(id=g["rung"], step=g["step"], render=g["render"], base=g["base"],
                                       expected=g["expected"], verdict=g["verdict"], against=g["against"],
                                       metrics=g["metrics"], vs_base=g["vs_base"], scale=g["scale"])
        for c in checks.get(s["id"], []):
            sr.checks[c["name"]] = Check(c["name"], bool(c["must_pass"]), c["verdict"], c["agreement"])
        out[sr.name] = sr
    return Run(where=f"run {run_id} of {history.where}", id=int(run_id), created=run["created"],
               commit=run["commit_sha"], branch=run["branch"], dirty=run["dirty"], machine_key=run["machine_key"],
               machine=run["machine"], versions=run["versions"], settings=run["settings"], command=run["command"],
               report=run["report"], exit_status=run["exit_status"], seconds=run["seconds"], scenes=out,
               images=history.images, failure=run["failure"])
