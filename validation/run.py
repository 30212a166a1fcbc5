"""``phong-validate run SCENE_OR_DIR... [-o OUTDIR] [--spp N] [--supersample K]``: the main job.

Renders every scene natively and in Mitsuba, measures its divergence ladder
(validation/divergence.py) and the cost of its effects (validation/costs.py), and writes the
report (validation/report.py): OUTDIR/index.html, OUTDIR/metrics.json, OUTDIR/<scene>/...

1. Every scene is loaded and checked before anything renders: the TOML (phong.load_scene), its
   meshes (phong.geometry.scene_geometry), its Mitsuba translation (validation.mitsuba_scene),
   unique folder names. A directory stands for its ``*.toml`` files (not its sub-folders).
2. Each scene's ladder renders with a progress bar per scene and per render (on a terminal;
   otherwise one line per scene on stderr).
3. Result hooks (:data:`RESULT_HOOKS`, and ``validation.stability.scene_result_hook`` when that
   module defines it) may add entries to a scene's result, e.g. ``"stability"``; a ``"stability"``
   entry with ``"verdict": "fail"`` and ``"must_pass": true`` fails the scene (otherwise it is shown).
4. The report is staged and moved into OUTDIR only when complete; a summary table is printed.

Exit status: 0 every test that must pass passed; 1 one failed; 2 bad input or environment (one
line on stderr naming the file and key; nothing written).
"""
from __future__ import annotations

import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

__all__ = ["add_arguments", "command", "collect", "load_all", "RESULT_HOOKS"]

#: callables (scene, ladder, entry) -> dict | None; a dict returned is merged into the scene's entry
RESULT_HOOKS: list[Callable] = []


# --------------------------------------------------------------------------- arguments

def _supersample(text: str) -> int:
    import argparse
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in 1..16, got {text!r}") from None
    if not 1 <= v <= 16:
        raise argparse.ArgumentTypeError(f"expected an integer in 1..16, got {v}")
    return v


def add_arguments(parser) -> None:
    """The ``run`` subcommand's arguments (validation/cli.py)."""
    from validation.cli import positive_int
    from validation.divergence import DEFAULT_SUPERSAMPLE, MUST_PASS_MODES
    parser.add_argument("scenes", nargs="+", metavar="SCENE_OR_DIR", help="scene .toml files, or folders of them")
    parser.add_argument("-o", "--output", default="reports/latest", metavar="OUTDIR",
                        help="the report's folder (default reports/latest)")
    parser.add_argument("--spp", type=positive_int, help="reference samples per pixel (default: each scene's "
                                                         "[reference] spp; at least 2)")
    parser.add_argument("--supersample", type=_supersample, metavar="K",
                        help=f"native K x K samples per pixel (default {DEFAULT_SUPERSAMPLE}, or the scene's if more)")
    parser.add_argument("--must-pass", choices=MUST_PASS_MODES, default="auto",
                        help="which agreement tests must pass: auto (where the physics says so), all, none")
    parser.add_argument("--seed", type=int, default=0, help="the references' base seed (default 0)")
    parser.add_argument("--backend", choices=("llvm", "cuda"), default="llvm", help="Dr.Jit backend of both sides")
    parser.add_argument("--timing-runs", type=positive_int, default=3, metavar="R",
                        help="warm runs per variant when timing the effects (default 3; medians)")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write the reference cache")


# --------------------------------------------------------------------------- input

def collect(paths) -> list[Path]:
    """The scene files named (phong.cli.scene_files: folders as their ``*.toml``, sorted; CliError
    when a path does not exist or a folder holds no scene), each once."""
    from phong.cli import scene_files
    seen, out = set(), []
    for f in scene_files(paths):
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def load_all(files: list[Path], spp: int | None) -> list[tuple[Path, object, str]]:
    """[(file, scene, folder name)] with every scene validated (module docstring, step 1)."""
    import phong
    from phong import geometry
    from phong.scene import SceneError
    from validation import mitsuba_scene as ms
    from validation.report import slug
    out, names = [], {}
    for f in files:
        scene = phong.load_scene(f)
        geometry.scene_geometry(scene)            # mesh files: SceneError naming object[i].file
        try:
            ms.scene_spec(scene, spp=max(2, spp or scene.reference.spp))
        except ms.MitsubaSceneError as e:
            raise SceneError(f, "reference", str(e)) from None
        if spp is None and scene.reference.spp < 2:
            raise SceneError(f, "reference.spp", f"expected at least 2 (a standard error needs two samples), "
                                                 f"got {scene.reference.spp}")
        s = slug(scene.name)
        if s in names:
            raise SceneError(f, "name", f"{scene.name!r} gives the report folder {s!r}, as {names[s]} does; "
                                        f"give the scenes distinct names")
        names[s] = f
        out.append((f, scene, s))
    return out


def _check_output(outdir: Path) -> None:
    from validation.cli import CliError
    import os
    if outdir.exists() and not outdir.is_dir():
        raise CliError(f"{outdir}: exists and is not a folder")
    parent = outdir.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{outdir}: cannot write here ({parent} is not a writable folder)")
    if outdir.is_dir() and not os.access(outdir, os.W_OK | os.X_OK):
        raise CliError(f"{outdir}: the folder is not writable")


# --------------------------------------------------------------------------- progress

class RichProgress:
    """divergence's progress protocol on a rich progress display: a bar per scene and per render."""

    def __init__(self, count: int):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
        self.console = Console(stderr=True)
        self.live = self.console.is_terminal
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TimeElapsedColumn(), console=self.console, disable=not self.live)
        self.count, self.index, self.task = count, 0, None

    def __enter__(self):
        self.bar.start()
        return self

    def __exit__(self, *exc):
        self.bar.stop()
        return False

    @contextmanager
    def scene(self, name: str):
        self.index += 1
        self.name = name
        self.task = self.bar.add_task(f"[{self.index}/{self.count}] {name}", total=1)
        yield self

    def scene_done(self, verdict: str, seconds: float) -> None:
        total = next((t.total for t in self.bar.tasks if t.id == self.task), 1)
        self.bar.update(self.task, completed=total, description=f"[{self.index}/{self.count}] {self.name}: {verdict}")
        if not self.live:
            print(f"[{self.index}/{self.count}] {self.name}: {verdict} ({seconds:.1f} s)", file=sys.stderr, flush=True)

    def scene_total(self, total: int) -> None:
        self.bar.update(self.task, total=total, completed=0)

    @contextmanager
    def render(self, label: str, total: int = 1):
        t = self.bar.add_task(f"    {label}", total=total)
        try:
            yield lambda done, total_=None: self.bar.update(t, completed=done)
        finally:
            self.bar.remove_task(t)
            self.bar.advance(self.task)


# --------------------------------------------------------------------------- hooks

def _hooks() -> list[Callable]:
    hooks = list(RESULT_HOOKS)
    try:
        from validation import stability
    except ImportError:
        return hooks
    except Exception as e:  # noqa: BLE001 - a broken optional module must not stop the run
        warnings.warn(f"validation.stability could not be loaded ({type(e).__name__}: {e}); no stability section",
                      RuntimeWarning, stacklevel=2)
        return hooks
    hook = getattr(stability, "scene_result_hook", None)
    if callable(hook):
        hooks.append(hook)
    return hooks


def _apply_hooks(hooks, scene, ladder, entry: dict) -> None:
    for hook in hooks:
        extra = hook(scene, ladder, entry)
        if extra:
            entry.update(extra)
    st = entry.get("stability")
    if isinstance(st, dict) and st.get("verdict") == "fail" and st.get("must_pass") is True:
        entry["verdict"] = "fail"


# --------------------------------------------------------------------------- the run

def _one_scene(file, scene, slug_, settings, progress, staging, hooks) -> dict:
    from validation import divergence, report
    with progress.scene(scene.name):
        lad = divergence.ladder(scene, settings, progress)
        rungs = report.finite([r.as_dict() for r in lad.rungs if r.step != "ambient"])
        files = report.write_scene_files(lad, staging.root / slug_, rungs)
        entry = report.scene_entry(lad, file, slug_, files)
        _apply_hooks(hooks, scene, lad, entry)
        progress.scene_done(entry["verdict"], lad.seconds)
    return entry


def _settings(args):
    from validation.divergence import Settings
    return Settings(spp=args.spp, supersample=args.supersample, seed=args.seed, backend=args.backend,
                    cache=not args.no_cache, must_pass=args.must_pass, timing_runs=args.timing_runs)


def command(args) -> int:
    """``phong-validate run``: 0 passed, 1 a test that must pass failed, 2 bad input."""
    from validation.cli import CliError
    if args.spp is not None and args.spp < 2:
        raise CliError(f"--spp: expected at least 2 (a standard error needs two samples), got {args.spp}")
    outdir = Path(args.output)
    _check_output(outdir)
    scenes = load_all(collect(args.scenes), args.spp)
    import phong
    phong.backend.types_for(args.backend)        # BackendError (exit 2) before anything renders
    from validation import report
    settings = _settings(args)
    t0 = time.perf_counter()
    entries = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hooks = _hooks()
        with report.Staging(outdir) as staging, RichProgress(len(scenes)) as progress:
            for file, scene, slug_ in scenes:
                entries.append(_one_scene(file, scene, slug_, settings, progress, staging, hooks))
            status = 1 if any(e["verdict"] == "fail" for e in entries) else 0
            for e in entries:
                report.attach_sweep(e, outdir)
            refused = _refused(args.scenes)
            status = 1 if status or any(not r["passed"] for r in refused) else 0
            doc = report.document(entries, _settings_dict(settings), _command_line(args),
                                  time.perf_counter() - t0, status)
            if refused:
                doc["refused"] = report.finite(refused)
            report.write_report(doc, staging.root)
            staging.commit()
    for msg in dict.fromkeys(str(w.message) for w in caught):
        print(f"phong-validate: warning: {msg}", file=sys.stderr)
    print_summary(doc, outdir)
    return status


def _refused(paths) -> list[dict]:
    """The scenes of FOLDER/refused/ for every folder given: each must be refused by the loader
    with one line that names the file and the key (validation.stability.check_refused)."""
    from validation import stability
    out = []
    for p in map(Path, paths):
        if p.is_dir() and (p / "refused").is_dir():
            out += stability.refused_cases(p)
    return out


def _command_line(args) -> list[str]:
    """The command as given (its options in canonical form), for metrics.json."""
    out = ["phong-validate", "run", *map(str, args.scenes), "-o", str(args.output)]
    for opt in ("spp", "supersample", "must_pass", "seed", "backend", "timing_runs"):
        out += [f"--{opt.replace('_', '-')}", str(getattr(args, opt))] if getattr(args, opt) is not None else []
    return out + (["--no-cache"] if args.no_cache else [])


def _settings_dict(settings) -> dict:
    from dataclasses import asdict
    return asdict(settings)


def print_summary(doc: dict, outdir: Path) -> None:
    """The summary table on stdout."""
    from rich.console import Console
    from rich.table import Table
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
    v = doc["summary"]["verdicts"]
    console.print(f"{v['pass']} pass, {v['fail']} fail, {v['diverges']} diverge (expected), "
                  f"{v.get('untested', 0)} untested; report: {outdir / 'index.html'}")


def _g(x) -> str:
    return "-" if x is None else f"{x:.3g}"
