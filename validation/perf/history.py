"""A run history at scale, made to order: N runs x S scenes x every rung and measure, recorded
through the history's own recording API (validation.history.record.record_run, one transaction per
run), on SQLite or PostgreSQL, for a git repository of N commits on main.

    made = generate(open_history("big.sqlite"), Plan(runs=5000, scenes=40), workdir)
    made.repo, made.shas, made.planted             # the commits and what was planted where

Each run is a metrics.json document with the report folder's EXR files beside it, as
``phong-validate run`` writes them: per scene the truth and its standard error (Mitsuba, with the
three ladder steps that are the same image), five native renders (Phong, Gouraud, flat, classic
scaled, Blinn-Phong), each native render's warm frames per pass (vertex, setup, fragments, shade,
resolve, total: ``timing_runs`` samples each) and the speed probe beside them, every rung's
noise-free error (validation.measure.metrics.noise_free of the images) and the agreement checks.

What a real history holds between code changes, this one holds too:

* images: the native renders are deterministic and the references come from the cache, so an
  image changes only where the code or the reference changes. The references are rendered again
  (a new seed: mean m + noise of standard error s) every ``reseed`` runs (a cleared cache); the
  noise-free errors move with them.
* timings: each pass's frames are lognormal around the scene's own median (``jitter``, 3 %), times
  the machine's speed in that run (1, or on a loaded machine, about one run in ``busy_every``,
  1.3 to 3 for every pass and for the speed probe beside them: a busy stretch).

Planted, at fixed fractions of the history (``Planted``): the native side's kd 2 % too high in
scene 0 from run ``kd_at`` on (its Phong, Gouraud, flat and Blinn-Phong images and errors, the
agreement failing), Phong shading's pass 30 % slower in scene 1 from run ``slow_at`` on, and one
commit that failed to run (``fail_at``, a gap: the backfill's record of a failure).

Images are ``size`` x ``size`` pixels (default 16): the store keeps one file per distinct image,
so its size is set by the reseeds and the planted changes, not by N.
"""
from __future__ import annotations

import hashlib
import math
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sqlalchemy as sa

from phong.image import write_exr
from validation.clock import utc_now
from validation.history import schema
from validation.history.record import record_run
from validation.measure.metrics import noise_free
from validation.store import write_json

__all__ = ["Plan", "Planted", "Made", "generate", "make_repo", "run_document", "PASSES", "NATIVE", "MITSUBA"]

PASSES = ("vertex", "setup", "fragments", "shade", "resolve")
#: the native renders of a ladder: (id, shading, model, step, base, the relative bias of its image)
NATIVE = (("native_phong", "phong", "physical", "4", "phong_brdf", 0.0),
          ("native_gouraud", "gouraud", "physical", "5", "native_phong", 0.05),
          ("native_flat", "flat", "physical", "6", "native_gouraud", 0.15),
          ("native_classic", "phong", "classic", "7", "native_phong", 0.08),
          ("native_blinn", "phong", "blinn", "8", "native_phong", 0.04))
#: the Mitsuba steps that are the truth's image (same_as), after the truth itself
MITSUBA = (("direct", "2", "truth"), ("fitted_brdf", "2a", "direct"), ("phong_brdf", "3", "direct"))
#: each pass's median frame (seconds) of a typical scene; scenes scale it by 0.5-2
PASS_SECONDS = {"vertex": 5e-5, "setup": 5e-4, "fragments": 2.3e-3, "shade": 1.2e-2, "resolve": 4e-5}
PROBE_SECONDS = 4.5e-4
CLASSIC_SCALE = 0.05
KD_STEP, SLOW_STEP = 1.02, 1.3
MACHINE = {"platform": "Linux-synthetic", "machine": "x86_64", "processor": "Synthetic CPU", "cpu_count": 2,
           "drjit_threads": 1, "key": "5e5e5e5e5e5e5e5e"}
VERSIONS = {"phong": "0.1.0", "validation": "0.1.0", "mitsuba": "3.9.1", "drjit": "1.5.0"}


@dataclass(frozen=True)
class Plan:
    """What to generate: ``runs`` x ``scenes``, each native render's ``timing_runs`` warm frames,
    images of ``size`` x ``size``, references rendered again every ``reseed`` runs, a busy
    machine about one run in ``busy_every``, the frames' spread ``jitter`` (lognormal sigma)."""
    runs: int
    scenes: int
    seed: int = 0
    timing_runs: int = 3
    size: int = 16
    reseed: int = 250
    busy_every: int = 40
    jitter: float = 0.03
    branch: str = "main"


@dataclass(frozen=True)
class Planted:
    """The runs (0-based, in commit order) where the planted changes start: kd 2 % high in scene 0,
    Phong shading 30 % slower in scene 1, and the commit that failed."""
    kd_at: int
    slow_at: int
    fail_at: int

    @classmethod
    def of(cls, plan: Plan) -> Planted:
        n = plan.runs
        return cls(kd_at=max(2, int(0.4 * n)), slow_at=max(3, int(0.7 * n)), fail_at=max(1, int(0.55 * n)))


@dataclass
class Made:
    """The generated history: its repository, the commits (oldest first), the run id recorded for
    each (the failed commit's too: its gap row), what was planted, and the seconds each record took."""
    repo: Path
    shas: list[str]
    run_ids: list[int]
    planted: Planted
    record_seconds: list[float] = field(default_factory=list)


# --------------------------------------------------------------------------- the commits

def make_repo(folder: Path, n: int, branch: str = "main") -> list[str]:
    """A git repository of ``n`` commits on ``branch``, one after the other (``git fast-import``:
    a second for thousands), their SHAs oldest first."""
    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run(["git", "init", "-q", "-b", branch, str(folder)], check=True, capture_output=True)
    lines = []
    for i in range(n):
        msg = f"commit {i} of the generated history".encode()
        when = 1_700_000_000 + 3600 * i
        lines.append(f"commit refs/heads/{branch}\nmark :{i + 1}\n"
                     f"committer Generator <gen@example.org> {when} +0000\ndata {len(msg)}\n")
        lines.append(msg.decode() + "\n")
        if i:
            lines.append(f"from :{i}\n")
        lines.append("\n")
    marks = folder / ".git" / "generated-marks"
    subprocess.run(["git", "-C", str(folder), "fast-import", "--quiet", f"--export-marks={marks}"],
                   input="".join(lines).encode(), check=True, capture_output=True)
    by_mark = dict(line.split() for line in marks.read_text().splitlines())
    return [by_mark[f":{i + 1}"] for i in range(n)]


# --------------------------------------------------------------------------- the images

class _Images:
    """The report folders' scene folders, one per distinct (scene, reference seed, kd) and written
    once: their truth, its standard error and the five native images, and their noise-free errors."""

    def __init__(self, plan: Plan, root: Path):
        self.plan, self.root, self.done = plan, root, {}

    def _base(self, scene: int) -> np.ndarray:
        """The scene's true image: a lit disc on black (the background is no light at all)."""
        n = self.plan.size
        y, x = np.mgrid[0:n, 0:n] / max(n - 1, 1)
        r2 = (x - 0.5) ** 2 + (y - 0.5) ** 2
        tint = np.array([0.6 + 0.3 * math.sin(scene), 0.5, 0.4 + 0.3 * math.cos(scene)])
        shade = np.clip(1.0 - 2.5 * r2, 0.0, None)[:, :, None] * tint
        return np.where(r2[:, :, None] < 0.16, shade + 0.05, 0.0)

    def slug(self, scene: int, reseed: int, kd: bool) -> str:
        """The folder of this scene's images (written on first use); its noise-free errors are in
        ``self.done[slug]``."""
        slug = f"scene-{scene:03d}-ref{reseed}-kd{int(kd)}"
        if slug in self.done:
            return slug
        mu = self._base(scene)
        s = np.where(mu > 0, 0.01 * mu + 2e-3, 0.0)
        rng = np.random.default_rng([self.plan.seed, scene, reseed])
        m = np.where(mu > 0, np.maximum(mu + s * rng.standard_normal(mu.shape), 0.0), 0.0)
        folder = self.root / slug
        folder.mkdir(parents=True, exist_ok=True)
        write_exr(folder / "truth.exr", m.astype(np.float32))
        write_exr(folder / "truth_stderr.exr", s.astype(np.float32))
        errors = {}
        for rid, _shading, model, _step, _base, bias in NATIVE:
            gain = 1.0 + bias + ((KD_STEP - 1.0) if kd and model != "classic" else 0.0)
            x = (mu * gain / (CLASSIC_SCALE if model == "classic" else 1.0)).astype(np.float32)
            write_exr(folder / f"{rid}.exr", x)
            measured = x * np.float32(CLASSIC_SCALE) if model == "classic" else x
            errors[rid] = noise_free(measured, m, s)
        self.done[slug] = errors
        return slug


# --------------------------------------------------------------------------- one run

def _scene_factor(scene: int) -> float:
    return 0.5 + 1.5 * ((scene * 0.618034) % 1.0)


def _frames(rng, median_s: float, n: int, speed: float, jitter: float) -> list[float]:
    return [float(median_s * speed * math.exp(jitter * z)) for z in rng.standard_normal(n)]


def _native_render(rng, plan: Plan, scene: int, rid: str, shading: str, model: str, speed: float,
                   slow: bool) -> dict:
    samples = {}
    for p in PASSES:
        med = PASS_SECONDS[p] * _scene_factor(scene) * (SLOW_STEP if slow and p == "shade" and shading == "phong"
                                                       and model == "physical" else 1.0)
        samples[p] = _frames(rng, med, plan.timing_runs, speed, plan.jitter)
    samples["total"] = [sum(samples[p][i] for p in PASSES) + 1e-4 for i in range(plan.timing_runs)]
    timings = {p: float(np.median(v)) for p, v in samples.items()}
    probe = _frames(rng, PROBE_SECONDS, plan.timing_runs, speed, plan.jitter / 2)
    return {"id": rid, "label": rid.replace("_", " "), "side": "native", "seconds": timings["total"],
            "same_as": None, "kind": "native", "shading": shading, "model": model, "supersample": 4,
            "timings": timings, "timing_samples": samples, "speed_probe": probe, "machine_key": MACHINE["key"],
            "first_frame_s": 4 * timings["total"]}


def _vs_truth(nf: dict) -> dict:
    return {"pixels": nf["pixels"], "rel_mse": nf["rel_mse"] + 1e-4, "noise_free": nf}


def _scene_doc(rng, plan: Plan, scene: int, slug: str, errors: dict, speed: float, slow: bool, kd: bool) -> dict:
    name = f"scene-{scene:03d}"
    renders = [{"id": "truth", "label": "1 · Mitsuba", "side": "mitsuba", "seconds": 2.0 * _scene_factor(scene),
                "cached": True, "same_as": None}]
    renders += [{"id": rid, "label": rid, "side": "mitsuba", "seconds": None, "cached": True, "same_as": "truth"}
                for rid, _, _ in MITSUBA]
    renders += [_native_render(rng, plan, scene, rid, shading, model, speed, slow)
                for rid, shading, model, _, _, _ in NATIVE]
    ladder = [{"step": "1", "id": "truth", "render": "truth", "base": None, "expected": "truth",
               "vs_truth": None, "vs_base": None, "noise_test": None, "scale": None}]
    ladder += [{"step": step, "id": rid, "render": rid, "base": base, "expected": "identical",
                "vs_truth": {"pixels": plan.size ** 2, "rel_mse": 0.0}, "vs_base": None,
                "noise_test": {"verdict": "pass"}, "scale": None} for rid, step, base in MITSUBA]
    agree = "fail" if kd else "pass"
    for rid, _shading, model, step, base, _ in NATIVE:
        ladder.append({"step": step, "id": rid, "render": rid, "base": base,
                       "expected": "noise" if rid == "native_phong" else "gap",
                       "vs_truth": _vs_truth(errors[rid]), "vs_base": None,
                       "noise_test": {"verdict": agree} if rid == "native_phong" else None,
                       "scale": CLASSIC_SCALE if model == "classic" else None})
    files = {"truth": {"exr": "truth.exr", "stderr_exr": "truth_stderr.exr"}}
    files |= {rid: {"exr": "truth.exr", "stderr_exr": "truth_stderr.exr", "same_as": "truth"} for rid, _, _ in MITSUBA}
    files |= {rid: {"exr": f"{rid}.exr"} for rid, *_ in NATIVE}
    checks = [{"id": "brdf", "must_pass": True, "verdict": "pass", "agreement": {"verdict": "pass"}},
              {"id": "agreement", "must_pass": True, "verdict": agree,
               "agreement": {"verdict": agree, "fraction_passed": 0.8 if kd else 1.0}}]
    return {"name": name, "slug": slug, "file": f"scenes/{name}.toml",
            "source_digest": hashlib.sha256(name.encode()).hexdigest(), "verdict": agree,
            "width": plan.size, "height": plan.size, "spp": 64, "supersample": 4,
            "seconds": sum(r["seconds"] or 0.0 for r in renders), "renders": renders, "ladder": ladder,
            "ambient": None, "native": [], "checks": checks, "files": {"renders": files}}


def _speed(rng, plan: Plan) -> float:
    """The machine's speed in a run: 1, or a loaded machine's 1.3-3 about one run in busy_every."""
    return float(rng.uniform(1.3, 3.0)) if plan.busy_every and rng.random() < 1 / plan.busy_every else 1.0


def run_document(plan: Plan, i: int, sha: str, images: _Images, planted: Planted) -> dict:
    """The metrics.json of run ``i`` (0-based, in commit order) for commit ``sha``; its scenes'
    folders (``images``) hold the EXR files."""
    rng = np.random.default_rng([plan.seed, 1, i])
    speed = _speed(rng, plan)
    reseed = i // plan.reseed if plan.reseed else 0
    scenes = []
    for k in range(plan.scenes):
        kd = k == 0 and i >= planted.kd_at
        slow = k == 1 % plan.scenes and i >= planted.slow_at
        slug = images.slug(k, reseed, kd)
        scenes.append(_scene_doc(rng, plan, k, slug, images.done[slug], speed, slow, kd))
    created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(1_700_000_000 + 3600 * i + 600))
    failed = sum(s["verdict"] == "fail" for s in scenes)
    return {"schema": "phong-validation/metrics", "schema_version": 1, "created": created,
            "command": ["phong-validate", "run", "scenes", "--timing-runs", str(plan.timing_runs)],
            "settings": {"backend": "llvm", "seed": plan.seed, "timing_runs": plan.timing_runs, "generated": True},
            "versions": VERSIONS, "machine": MACHINE,
            "summary": {"scenes": plan.scenes, "exit_status": 1 if failed else 0,
                        "seconds": sum(s["seconds"] for s in scenes)},
            "source": {"commit": sha, "branch": plan.branch, "dirty": False}, "scenes": scenes}


def _record_failure(history, plan: Plan, sha: str) -> int:
    """The failed commit's row (what the backfill records: ``failure`` and no scenes)."""
    with history.transaction() as conn:
        return int(conn.execute(sa.insert(schema.runs).values(
            created=utc_now(), recorded=utc_now(), commit_sha=sha, branch=plan.branch, dirty=False,
            machine_key=MACHINE["key"], machine=MACHINE, versions=VERSIONS, settings={"backend": "llvm"},
            command=["phong-validate", "run"], report=None, exit_status=2, seconds=1.0,
            failure="generated: the commit's environment could not be made")).inserted_primary_key[0])


def generate(history, plan: Plan, workdir: Path, progress=None) -> Made:
    """Fill ``history`` with ``plan``'s runs (module docstring), one record_run (one transaction)
    per run, oldest commit first; ``workdir`` holds the repository and the report folders.
    ``progress(i, n)`` is called after each run."""
    workdir = Path(workdir)
    repo = workdir / "repo"
    shas = make_repo(repo, plan.runs, plan.branch)
    planted = Planted.of(plan)
    made = Made(repo, shas, [], planted)
    reports = Path(tempfile.mkdtemp(prefix="report-", dir=workdir))
    images = _Images(plan, reports)
    for i, sha in enumerate(shas):
        t0 = time.perf_counter()
        if i == planted.fail_at:
            made.run_ids.append(_record_failure(history, plan, sha))
        else:
            doc = run_document(plan, i, sha, images, planted)
            made.run_ids.append(record_run(history, doc, reports))
        made.record_seconds.append(time.perf_counter() - t0)
        if progress:
            progress(i + 1, plan.runs)
    write_json(workdir / "generated.json", {
        "plan": plan.__dict__, "planted": planted.__dict__, "repo": str(repo), "shas": shas,
        "run_ids": made.run_ids})
    return made


# --------------------------------------------------------------------------- python -m validation.perf.history

def main(argv=None) -> int:
    """``python -m validation.perf.history DB WORKDIR --runs N --scenes S``: generate (module
    docstring); DB an SQLite path or an SQLAlchemy URL. Prints the median seconds of one run's record."""
    import argparse
    import sys

    from validation.errors import HistoryError
    from validation.history.database import open_history
    from validation.timings import median
    p = argparse.ArgumentParser(prog="python -m validation.perf.history", description=main.__doc__)
    p.add_argument("history", metavar="DB")
    p.add_argument("workdir", metavar="WORKDIR", help="made: the git repository and the report folders")
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--scenes", type=int, default=40)
    p.add_argument("--timing-runs", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.runs < 4 or a.scenes < 2 or a.timing_runs < 1:
        p.error("--runs 4, --scenes 2 and --timing-runs 1 at least (the planted changes need them)")
    try:
        history = open_history(a.history)
    except HistoryError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()

    def progress(i, n):
        if i % 100 == 0 or i == n:
            print(f"{i} of {n} runs recorded ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    try:
        made = generate(history, Plan(runs=a.runs, scenes=a.scenes, seed=a.seed, timing_runs=a.timing_runs),
                        Path(a.workdir), progress)
    finally:
        history.close()
    print(f"{a.runs} runs x {a.scenes} scenes in {time.perf_counter() - t0:.0f} s; record of one run: median "
          f"{median(made.record_seconds):.3f} s; planted: {made.planted}; repo {made.repo}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
