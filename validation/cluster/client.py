"""Where the work runs: this process (the default), a LocalCluster of N worker processes on this
machine (``--workers N``), or an existing Dask scheduler (``--cluster tls://HOST:PORT`` with this
client's certificates, validation.cluster.security; or ``tcp://HOST:PORT``, which lets anyone in).

    pool = connect(workers=2)                 # None when neither is asked for: run in-process
    pool = connect(address="tls://10.0.0.5:8786", tls=TlsFiles("ca.pem", "me.pem", "me.key"))
    with pool:
        futures = [pool.submit(fn, *args, label=name, tag=i) for i, ... in enumerate(...)]
        for out in pool.results(futures, "scenes", note=lambda value: value["verdict"]):
            out.tag, out.value, out.error, out.worker

:meth:`Pool.submit` sends ``fn(*args)`` through validation.cluster.tasks.call (one wrapper for
every unit of work: the client's code checked, the cache, the journal, the warnings);
:meth:`Pool.results` yields each task as it finishes, one progress bar over them (off a terminal,
one line per task), and keeps in this process's cache what a worker whose cache is not this one
stored or used (reference entries, fits), and prints the workers' warnings once each. A task that raises
comes back as an :class:`Outcome` with its one-line ``error``; a worker that dies (killed, out of
memory) has its task rerun on another by the scheduler, up to Dask's
``distributed.scheduler.allowed-failures`` times (3), after which the task is an error too.
Losing the scheduler, failing to reach it, or a TLS handshake that either side refuses, is a
:class:`validation.errors.ClusterError` (exit 2);
Ctrl-C cancels the tasks; either way the caller's staging folder is dropped and OUTDIR stays as it
was.

A LocalCluster binds to 127.0.0.1 only (the dashboard too); its workers are processes with one
task thread each and this process's Dr.Jit thread count (the native images' last bits depend on
it), so N workers compete for the cores: their machine key carries N (validation.machine).
"""
from __future__ import annotations

import logging
import os
import re
import socket
import sys
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import drjit as dr

from validation.cluster import tasks
from validation.cluster.security import TlsFiles, client_security, tls_failure, warn_if_open
from validation.errors import ClusterError
from validation.progress import rich_progress
from validation.store import Cache, cache_dir

__all__ = ["connect", "Pool", "Outcome", "DEFAULT_DASHBOARD_PORT", "CONNECT_TIMEOUT_S"]

DEFAULT_DASHBOARD_PORT = 8787
CONNECT_TIMEOUT_S = 10


@dataclass
class Outcome:
    """A finished task: its value, or its error (one line), and the worker that ran it."""
    label: str
    tag: object
    value: object = None
    error: str | None = None
    worker: dict = field(default_factory=dict)
    seconds: float = 0.0


def _free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _failure(e: BaseException) -> tuple[str, dict]:
    """A task's failure in one line, and the worker it happened on (where known)."""
    if isinstance(e, tasks.TaskFailed):
        return e.message, e.worker
    if type(e).__name__ == "KilledWorker":
        return f"every worker that ran it died (a crash, or out of memory): {tasks.one_line(e)}", {}
    return tasks.one_line(e), {}


class Pool:
    """A Dask client and, for ``--workers``, the LocalCluster it owns (module docstring)."""

    def __init__(self, client, cluster, mode: str, address: str, cache: str | None, threads: int | None,
                 figure_style: str, shared_by: int | None = None):
        self.client, self.cluster, self.mode, self.address = client, cluster, mode, address
        token = uuid.uuid4().hex
        self.marker = tasks.marker(cache_dir(), token)
        try:
            self.marker.parent.mkdir(parents=True, exist_ok=True)
            self.marker.write_text(f"{socket.gethostname()} {os.getpid()}\n")
        except OSError:            # an unwritable cache: every worker sends its entries back, which then only warn
            pass
        self.context = tasks.Context(code=tasks.code_digest(), token=token, cache=cache, threads=threads,
                                     shared_by=shared_by, figure_style=figure_style)
        self.labels: dict[str, tuple[str, object]] = {}
        self._workers = 0

    # ----------------------------------------------------------------- what metrics.json records

    @property
    def dashboard(self) -> str | None:
        info = self.client.scheduler_info()
        return self.client.dashboard_link if "dashboard" in info.get("services", {}) else None

    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def describe(self) -> dict:
        """{"mode": "local" | "scheduler", "scheduler", "dashboard", "workers" (at the start)}."""
        return {"mode": self.mode, "scheduler": self.address, "dashboard": self.dashboard, "workers": self._workers}

    def announce(self) -> None:
        self._workers = self.workers()
        what = (f"a LocalCluster of {self._workers} worker processes (scheduler {self.address})" if self.mode == "local"
                else f"the scheduler at {self.address} ({self._workers} workers now)")
        board = self.dashboard or "none (the scheduler serves no dashboard: install bokeh there)"
        print(f"phong-validate: running on {what}; Dask dashboard: {board}", file=sys.stderr, flush=True)
        if not self._workers:
            print("phong-validate: the scheduler has no workers yet: the tasks wait for `dask worker "
                  f"{self.address}`", file=sys.stderr, flush=True)

    # ----------------------------------------------------------------- submitting and gathering

    def submit(self, fn, *args, label: str, tag=None):
        """A future of ``tasks.call(context, fn, *args)``; args may hold other futures of this pool."""
        key = f"{fn.__name__}-{label}-{uuid.uuid4().hex[:8]}"
        future = self.client.submit(tasks.call, self.context, fn, *args, key=key, pure=False)
        self.labels[future.key] = (label, tag)
        return future

    def results(self, futures, what: str, note=None, release: bool = True, lines: bool = True):
        """Each of ``futures`` as an :class:`Outcome`, as it finishes (module docstring). With
        ``release``, each future is let go once its outcome is taken, so that its worker frees the
        result (keep the ones that later tasks take as arguments); without ``lines``, no line per
        task off a terminal (the caller prints its own)."""
        from distributed import as_completed
        bar = rich_progress()
        live = bar.console.is_terminal
        done, total = 0, len(futures)
        try:
            with bar:
                task = bar.add_task(what, total=total)
                for future in as_completed(futures, loop=self.client.loop):
                    out = self._outcome(future)
                    done += 1
                    said = out.error and f"error: {out.error}" or (note(out.value) if note else "done")
                    where = out.worker.get("worker") or out.worker.get("host")
                    where = f", {where}" if where else ""
                    bar.update(task, completed=done, description=f"{what}: {out.label} {said}"[:80])
                    if lines and not live:
                        print(f"[{done}/{total}] {out.label}: {said} ({out.seconds:.1f} s{where})", file=sys.stderr,
                              flush=True)
                    yield out
                    if release:
                        future.release()
        except BaseException:
            try:
                self.client.cancel([f for f in futures if not f.done()])
            except Exception:  # noqa: BLE001 - a scheduler that is gone has nothing left to cancel
                pass
            raise

    def _outcome(self, future) -> Outcome:
        label, tag = self.labels.pop(future.key, (future.key, None))
        if future.status == "cancelled":
            raise ClusterError(f"lost the connection to the Dask scheduler at {self.address}: the tasks in flight "
                               f"are lost (run again when it is back)")
        if future.status == "error":
            error, worker = _failure(future.exception())
            return Outcome(label, tag, error=error, worker=worker)
        r = future.result()
        self._keep(r)
        return Outcome(label, tag, value=r.value, worker=r.worker, seconds=r.seconds)

    def _keep(self, r: tasks.Returned) -> None:
        """What the worker stored in, or used from, a cache that is not this one, into this one; its
        warnings."""
        for name, key, data in r.entries:
            if re.fullmatch(r"[a-z][a-z0-9-]*", name):
                Cache(name).adopt(key, data)
        if r.fitted:
            from validation.fit import table
            table.record(r.fitted)
        for msg in r.warnings:
            warnings.warn(msg, RuntimeWarning, stacklevel=2)

    # ----------------------------------------------------------------- closing

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        self.marker.unlink(missing_ok=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                self.client.close(timeout=5)
            except Exception:  # noqa: BLE001 - a client whose scheduler is gone closes as it can
                pass
            if self.cluster is not None:
                try:
                    self.cluster.close(timeout=10)
                except Exception:  # noqa: BLE001 - its processes end with this one anyway
                    pass


def _import():
    try:
        import distributed
    except ImportError as e:
        raise ClusterError(f"--workers / --cluster need Dask's distributed package ({e}): "
                           f"pip install 'dask[distributed]'") from None
    return distributed


def connect(workers: int | None = None, address: str | None = None, cache: str | None = None,
            figure_style: str = "screen", tls: TlsFiles | None = None) -> Pool | None:
    """The pool for ``--workers N`` or ``--cluster ADDRESS``; None for neither (run in-process).
    ``cache``: ``--cache DIR``, the folder the workers use (None: each its own ``$PHONG_CACHE``);
    ``tls``: ``--tls-ca-file``, ``--tls-cert``, ``--tls-key`` for a tls:// ADDRESS."""
    if workers is None and address is None:
        return None
    if address is None and tls is not None and tls.given():
        raise ClusterError("--tls-ca-file, --tls-cert and --tls-key are for --cluster tls://HOST:PORT; a LocalCluster "
                           "(--workers) listens on 127.0.0.1 only")
    cache = str(Path(cache).expanduser().absolute()) if cache is not None else None   # the workers' cwd is another
    distributed = _import()
    # this process reports what goes wrong in one line (a lost scheduler: exit 2), never Dask's tracebacks;
    # the workers and a scheduler of their own log in their own processes
    for name in ["distributed", *[n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]]:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    if workers is not None:
        pool = _local_cluster(distributed, workers, cache, figure_style)
    else:
        pool = Pool(_client(distributed, address, tls), None, "scheduler", address, cache, None, figure_style)
    pool.announce()
    return pool


def _local_cluster(distributed, workers: int, cache: str | None, figure_style: str) -> Pool:
    port = DEFAULT_DASHBOARD_PORT if _free(DEFAULT_DASHBOARD_PORT) else 0
    # the client's Dr.Jit thread count, not a share of the cores: the native renderer's images depend
    # on it in their last bits (its box filter's sums split by thread), and a run must give this
    # process's results; the workers then compete for the cores, which their machine key says
    threads = dr.thread_count()
    try:
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=f"127.0.0.1:{port}",
                                           silence_logs=logging.ERROR)
        client = distributed.Client(cluster, set_as_default=False)
    except Exception as e:  # noqa: BLE001 - whatever stops the processes from starting, in one line
        raise ClusterError(f"--workers {workers}: cannot start a LocalCluster ({type(e).__name__}: {e})") from None
    return Pool(client, cluster, "local", cluster.scheduler_address, cache, threads, figure_style, workers)


def _client(distributed, address: str, tls: TlsFiles | None):
    """A Client of the scheduler at ``address``, with this client's certificates for tls://."""
    security = client_security(address, tls)
    warn_if_open(address)
    try:
        return distributed.Client(address, timeout=CONNECT_TIMEOUT_S, security=security, set_as_default=False)
    except Exception as e:  # noqa: BLE001 - OSError, TimeoutError and Dask's own, in one line
        refused = tls_failure(e)
        if refused is not None:
            raise ClusterError(f"--cluster {address}: the TLS handshake failed ({refused}): the scheduler lets in "
                               f"only certificates signed by its CA, and this client trusts only a scheduler "
                               f"signed by --tls-ca-file") from None
        raise ClusterError(f"--cluster {address}: cannot reach the Dask scheduler ({' '.join(str(e).split())})") \
            from None
