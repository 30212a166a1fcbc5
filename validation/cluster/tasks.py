"""What a cluster worker runs: every unit of work through one wrapper, :func:`call`.

    call(context, fn, *args) -> Returned(value, worker, entries, fitted, warnings, seconds)

``fn`` is a plain module-level function of picklable arguments (a scene's ladder: :func:`scene`;
a sweep point: validation.perf.sweep.native_point and friends; a study variant:
validation.research.study.run_variant). Around it, :func:`call`

- refuses to run other code than the client's: the SHA-256 of the phong and validation packages'
  source files (:func:`code_digest`) must be the client's, or the task fails with a message that
  says so (results from two versions of the harness must never mix in one report);
- runs one task at a time per worker process (Dr.Jit and Mitsuba already use every core it is
  given, and a timed frame must not share its process with another task's frames), with the
  Dr.Jit thread count the client asks for (a LocalCluster's: the client's own, since the native
  renderer's last bits depend on it), and says when the process shares the machine's cores with
  other workers (validation.machine.share_cores: part of the machine key);
- points the caches at ``--cache DIR`` (validation.store.using_cache; without it, the worker's own
  ``$PHONG_CACHE``) and lists what ``fn`` stored there or loaded from it (validation.store.recording:
  a task rerun after its worker died finds the entries the dead one stored, and must send them
  back as if it had rendered them). Where that
  folder is not the client's (the client's marker file ``.clients/<token>`` is not in it: no shared
  storage), the entries' files and the fitted parameters travel back in :class:`Returned` and the
  client keeps them in its own cache (validation.cluster.client);
- collects the warnings ``fn`` raised, for the client to print once each, and turns its failure
  into :class:`TaskFailed`: one line, and the worker it happened on;
- passes a dependency's value: an argument that is another task's :class:`Returned` (a Dask
  future of one, resolved by the scheduler) is given to ``fn`` as its value.

:func:`scene` is the unit of ``run``: the scene's ladder, stability table and files
(validation.report.scene.scene_report) rendered in a temporary folder of the worker's own; it
returns the metrics.json entry and the files' bytes, and the client writes them into its staging
folder, so that the report stays atomic. Scene and mesh files are read at the client's paths
(made absolute by the client: validation.suite.absolute) and must be the client's: same bytes (a
worker without them, or with other versions of them, fails the scene with a message that says so:
validation.suite.check_files).
"""
from __future__ import annotations

import functools
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import drjit as dr

import phong
import validation
from validation.errors import ClusterError, HarnessError
from validation.ladder import external
from validation.machine import here, share_cores, source_digest
from validation.progress import NoProgress
from validation.publish import figures
from validation.report.scene import scene_report
from validation.store import cache_dir, recording, using_cache
from validation.suite import SuiteScene, check_files

__all__ = ["Context", "Returned", "TaskFailed", "call", "scene", "code_digest", "worker_address", "marker", "one_line"]

_ONE_AT_A_TIME = threading.Lock()


@dataclass(frozen=True)
class Context:
    """What the client sends with every task."""
    code: str                       # the client's code_digest()
    token: str                      # the client's cache marker: is this worker's cache the client's?
    cache: str | None = None        # --cache DIR; None: the worker's own $PHONG_CACHE
    threads: int | None = None      # Dr.Jit threads of the worker process; None: as it has them
    shared_by: int | None = None    # a LocalCluster's N: the worker processes sharing this machine's cores
    figure_style: str = "screen"


@dataclass
class Returned:
    """A task's value and what came with it."""
    value: object
    worker: dict                    # validation.machine.here() and the worker's address
    entries: list = field(default_factory=list)   # (cache name, key, file bytes) for the client's cache
    fitted: list = field(default_factory=list)    # (Material, Fit) pairs for the client's fitted table
    warnings: list = field(default_factory=list)  # distinct messages
    seconds: float = 0.0


class TaskFailed(Exception):
    """A unit of work raised on a worker: its failure in one line, and the worker (validation.machine.here
    and its address). Its arguments are both, so that it pickles back to the client as it is."""

    def __init__(self, message: str, worker: dict):
        super().__init__(message, worker)
        self.message, self.worker = message, worker

    def __str__(self) -> str:
        return self.message


def one_line(e: BaseException) -> str:
    """An exception in one line: a HarnessError's message as it is, anything else with its type."""
    text = " ".join(str(e).split())
    return text if isinstance(e, HarnessError) else f"{type(e).__name__}: {text}"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the phong and validation packages' source files (names and bytes), as this process
    found them when first asked."""
    return source_digest(phong, validation)


def worker_address() -> str | None:
    """The address of the Dask worker running this, or None outside one."""
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return None


def marker(root: Path, token: str) -> Path:
    """The file by which a worker tells that its cache folder is the client's (module docstring)."""
    return Path(root) / ".clients" / token


def _where(backend: str = "llvm") -> dict:
    return here(backend) | {"worker": worker_address()}


def _value(a):
    return a.value if isinstance(a, Returned) else a


def call(ctx: Context, fn, *args) -> Returned:
    """``fn(*args)`` as the module docstring says; its value and what came with it."""
    with _ONE_AT_A_TIME:
        if code_digest() != ctx.code:
            w = _where()
            raise ClusterError(f"worker {w['worker'] or w['host']}: runs other phong-validation code than the client "
                               f"(source digest {code_digest()[:12]}, the client's {ctx.code[:12]}): run the same "
                               f"version on every worker")
        if ctx.threads and dr.thread_count() != ctx.threads:
            dr.set_thread_count(ctx.threads)
        share_cores(ctx.shared_by)
        t0 = time.perf_counter()
        with using_cache(ctx.cache), recording() as journal, warnings.catch_warnings(record=True) as caught, \
                figures.style(ctx.figure_style):
            warnings.simplefilter("always")
            try:
                value = fn(*map(_value, args))
            except Exception as e:  # noqa: BLE001 - the client reports any failure of the unit, in one line
                raise TaskFailed(one_line(e), _where()) from None
            shared = marker(cache_dir(), ctx.token).is_file()
            used = dict.fromkeys((r[1], r[2], r[3]) for r in journal if r[0] == "entry" and Path(r[3]).is_file())
            entries = [] if shared else [(name, key, Path(path).read_bytes()) for name, key, path in used]
            fitted = [] if shared else [pair for r in journal if r[0] == "fitted" for pair in r[1]]
        return Returned(value, _where(), entries, fitted, list(dict.fromkeys(str(w.message) for w in caught)),
                        time.perf_counter() - t0)


# --------------------------------------------------------------------------- run: a scene's ladder

def scene(item: SuiteScene, settings, sources, images: dict, digests: dict, file: str) -> dict:
    """One scene of ``run`` (module docstring): {"entry": its metrics.json entry, "files": {path
    under the scene's folder: bytes}}. ``item``'s paths are absolute (validation.suite.absolute),
    ``digests`` its files' (validation.suite.file_digests), ``file`` the scene file as the client
    named it (the entry's "file"); ``images`` the ``--image`` arrays of this scene, {(slug, label):
    (array, path)}; the ``--renderer`` callables are imported here."""
    check_files(digests, worker_address())
    checked = {"images": images, "renderers": {s.label: external.resolve(s) for s in sources if s.kind == "renderer"}}
    with tempfile.TemporaryDirectory(prefix="phong-cluster-") as tmp:
        entry = scene_report(item, settings, NoProgress(), Path(tmp), sources, checked)
        folder = Path(tmp) / item.slug
        files = {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}
    entry["file"] = file
    entry["machine"]["worker"] = worker_address()
    return {"entry": entry, "files": files}
