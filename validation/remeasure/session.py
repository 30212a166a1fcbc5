"""Two builds measured side by side: a long-lived worker per build, their frames interleaved.

    with sides("main", "HEAD") as (a, b):                      # git refs, worktrees or source folders
        m = interleaved(a, b, [Path("scenes/sphere-point.toml")], frames=30, seed=1, processes=3)
    m.samples["B"]["sphere-point"][k][i]["shade"]               # seconds: frame i of B's process k

A side is a git ref checked out as a build (validation.builds: its own worktree; its environment made
once per dependency set and shared with the history's backfills) or a folder of source (a worktree
or any checkout: it runs as it is, with this environment's python). Each side runs ``processes``
workers (validation.remeasure.worker) in its tree, Dr.Jit on ``threads`` threads, each of which loads
every scene once and warms its kernels; then, scene by scene, frame i of A (one frame of each of its
processes) and frame i of B are rendered one right after the other, in an order drawn anew for every
pair (a coin flip of ``random.Random(seed)``, the processes of a side shuffled too). Whatever the
machine does, a process that takes a core for a second, a clock that drops, hits the frames of a
pair alike, and no side is always first (the second of a pair finds the caches as the first left
them). What a pair cannot share is a process's own lasting state: see PROCESSES.

A worker that cannot start, load a scene or render a frame raises BuildError with its side, its
scene and its last line; the workers are ended and the builds removed whatever happens.
"""
from __future__ import annotations

import contextlib
import json
import random
import select
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from validation.builds.build import Build, checked_out
from validation.builds.git import code_repository, git
from validation.errors import BuildError

__all__ = ["Side", "Measured", "sides", "interleaved", "WORKER", "LOAD_TIMEOUT_S", "FRAME_TIMEOUT_S", "THREADS",
           "PROCESSES"]

#: the worker's source, run by each build's python with ``-c`` in its tree (its own phong first)
WORKER = (Path(__file__).parent / "worker.py").read_text()
#: seconds a worker may take to start, load the scenes and warm them; to render one frame
LOAD_TIMEOUT_S = 900.0
FRAME_TIMEOUT_S = 300.0
#: Dr.Jit threads a worker renders with. One: on a shared machine a pass of many small kernels
#: with Dr.Jit's pool of two threads takes 1.7 times as long in one process as in another, for
#: the whole life of the process (its launches wait for woken threads), the code the same;
#: measured here, 2 of 4 same-code sessions then called a pass faster at p < 0.002
THREADS = 1
#: worker processes per side. Three: a process can stay slow for its whole life (measured here,
#: the code the same and Dr.Jit on one thread: the shade pass of 2 of 12 processes two to four
#: times as slow as that of the process beside it, frame after frame), so each side is judged by
#: its fastest process (validation.remeasure.judge)
PROCESSES = 3


@dataclass(frozen=True)
class Side:
    """One side of the comparison: its label ("A" | "B"), the ref or folder as given, and its build."""
    label: str
    ref: str
    build: Build

    @property
    def commit(self) -> str | None:
        return self.build.commit or None


@dataclass
class Measured:
    """The interleaved frames of both sides: ``samples[label][scene][k][i]`` the timings of frame i
    of the side's process k ({pass: seconds}, "total" the whole frame), rendered beside the other
    side's frames i; ``first[scene][i]`` the side that went first in pair i."""
    a: Side
    b: Side
    scenes: dict[str, str]                        # scene name -> its file
    frames: int
    warmup: int
    seed: int
    threads: int
    processes: int
    samples: dict[str, dict[str, list[list[dict[str, float]]]]] = field(default_factory=dict)
    first: dict[str, list[str]] = field(default_factory=dict)
    seconds: float = 0.0


def _folder_build(folder: Path, scratch: Path, log) -> Build:
    """A folder of source as a build: run as it is, with this process's python."""
    commit = git(["rev-parse", "HEAD"], folder) or ""
    return Build(folder, commit, folder.resolve(), Path(sys.executable), "this environment (a source folder)",
                 scratch, log)


@contextlib.contextmanager
def _side(label: str, ref: str, repo: Path, env_dir: Path, scratch: Path, log):
    folder = Path(ref)
    if folder.is_dir():
        if not (folder / "phong").is_dir():
            raise BuildError(f"{label} {ref}: a folder without phong/ (expected a checkout of this project)")
        yield Side(label, ref, _folder_build(folder, scratch, log))
        return
    sha = git(["rev-parse", "--verify", "--quiet", f"{ref}^{{commit}}"], repo)
    if not sha:
        raise BuildError(f"{label} {ref}: neither a folder nor a commit of {repo}")
    with checked_out(repo, sha, env_dir, log=log) as build:
        yield Side(label, ref, build)


@contextlib.contextmanager
def sides(a: str, b: str, repo: Path | None = None, env_dir: Path | None = None, log=None):
    """The two sides (module docstring) for the block; BuildError when one cannot be made."""
    repo = Path(repo) if repo is not None else code_repository()
    if env_dir is None:
        from validation.store import cache_dir
        env_dir = cache_dir() / "history-envs"      # the backfill's: one environment per dependency set
    with tempfile.TemporaryDirectory(prefix="phong-remeasure-") as tmp, \
            _side("A", a, repo, Path(env_dir), Path(tmp), log) as side_a, \
            _side("B", b, repo, Path(env_dir), Path(tmp), log) as side_b:
        yield side_a, side_b


class Worker:
    """A side's worker process (validation.remeasure.worker), spoken to in JSON lines."""

    def __init__(self, side: Side, folder: Path, index: int = 0):
        self.side = side
        self.errors = folder / f"worker-{side.label}{index}.stderr"
        with open(self.errors, "w") as err:
            self.proc = side.build.start(["-c", WORKER], stderr=err)

    def _last_words(self) -> str:
        try:
            lines = [ln.strip() for ln in self.errors.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            lines = []
        return lines[-1] if lines else f"exit status {self.proc.poll()}"

    def _where(self, what: str) -> str:
        return f"{self.side.label} ({self.side.ref}): {what}"

    def send(self, request: dict, what: str) -> None:
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
        except OSError:
            raise BuildError(f"{self._where(what)}: the worker ended ({self._last_words()})") from None

    def answer(self, timeout: float, what: str) -> dict:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        line = self.proc.stdout.readline() if ready else None
        if line is None:
            raise BuildError(f"{self._where(what)}: no answer within {timeout:g} s")
        if not line:
            raise BuildError(f"{self._where(what)}: the worker ended ({self._last_words()})")
        answer = json.loads(line)
        if not answer.get("ok"):
            raise BuildError(f"{self._where(what)}: {answer.get('error')}")
        return answer

    def ask(self, request: dict, timeout: float, what: str) -> dict:
        """The worker's answer to ``request``; BuildError naming the side and ``what`` otherwise."""
        self.send(request, what)
        return self.answer(timeout, what)

    def close(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.proc.stdin.write('{"op": "quit"}\n')
                self.proc.stdin.close()
            try:
                self.proc.wait(10)
            except Exception:          # noqa: BLE001 - a worker that will not end is killed
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            with contextlib.suppress(OSError):
                f.close()


def _check_loaded(worker: Worker, answer: dict) -> None:
    tree = worker.side.build.tree.resolve()
    here = Path(answer["phong"]).resolve()
    if tree not in here.parents:         # its phong must be the build's own, not an installed one
        raise BuildError(f"{worker.side.label} ({worker.side.ref}): imported phong from {here}, not from {tree}")


def interleaved(a: Side, b: Side, files: list[Path], frames: int = 30, warmup: int = 2, seed: int | None = None,
                threads: int = THREADS, processes: int = PROCESSES, echo=None) -> Measured:
    """Every scene's frames of both sides, interleaved pair by pair (module docstring)."""
    seed = random.SystemRandom().randrange(1 << 31) if seed is None else seed
    rng = random.Random(seed)
    t0 = time.perf_counter()
    names = [f.stem for f in files]
    m = Measured(a, b, dict(zip(names, map(str, files), strict=True)), frames, warmup, seed, threads, processes,
                 {"A": {}, "B": {}}, {})
    load = {"op": "load", "scenes": [str(f.resolve()) for f in files], "warmup": warmup, "threads": threads}
    with tempfile.TemporaryDirectory(prefix="phong-remeasure-workers-") as tmp, contextlib.ExitStack() as stack:
        workers: dict[str, list[Worker]] = {"A": [], "B": []}
        for k in range(processes):             # started A, B, A, B, ...: neither side is always the first
            for side in (a, b):
                w = Worker(side, Path(tmp), k)
                stack.callback(w.close)
                workers[side.label].append(w)
                w.send(load, f"loading {len(files)} scene(s)")        # every worker warms at once
        for w in workers["A"] + workers["B"]:
            _check_loaded(w, w.answer(LOAD_TIMEOUT_S, f"loading {len(files)} scene(s)"))
        for i, (name, f) in enumerate(zip(names, files, strict=True)):
            if echo:
                echo(f"{name}: {frames} frames a side ({processes} process(es) each), A and B interleaved")
            m.first[name] = []
            for label in ("A", "B"):
                m.samples[label][name] = [[] for _ in range(processes)]
            for _ in range(frames):
                order = ("A", "B") if rng.random() < 0.5 else ("B", "A")
                m.first[name].append(order[0])
                for label in order:
                    for k in rng.sample(range(processes), processes):
                        answer = workers[label][k].ask({"op": "frame", "scene": i}, FRAME_TIMEOUT_S, f"{f}: a frame")
                        m.samples[label][name][k].append({p: float(v) for p, v in answer["timings"].items()})
    m.seconds = time.perf_counter() - t0
    return m
