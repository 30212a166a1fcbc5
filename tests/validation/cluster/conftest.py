"""A real Dask cluster on 127.0.0.1 for the cluster tests: ``dask scheduler`` and two ``dask worker``
processes (no nanny, one thread each: a worker killed with SIGKILL stays dead, so its task must
rerun on the other), started from another working directory with a cache of their own, and the
client (``phong-validate``) as a subprocess of this interpreter. With ``tls``, the scheduler and
its workers speak TLS only, with certificates that :func:`certificates` writes (Dask's
``Security.temporary()``: one self-signed certificate, its own CA)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.builders import ROOT

DASK = Path(sys.executable).parent / "dask"


def env(**extra) -> dict:
    """This environment, with the worktree first on the path (its code on every side)."""
    e = dict(os.environ, PYTHONPATH=str(ROOT), **{k: str(v) for k, v in extra.items()})
    e.pop("PHONG_DEBUG", None)
    return e


def client(args, cache, environment: dict | None = None, **kw) -> subprocess.Popen:
    """``phong-validate ARGS`` as a subprocess run from the worktree, its own ``$PHONG_CACHE`` (and
    the variables of ``environment``)."""
    return subprocess.Popen([sys.executable, "-m", "validation", *map(str, args)], cwd=ROOT,
                            env=env(PHONG_CACHE=cache, **(environment or {})),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def executing(dask_worker) -> list[str]:
    """(run on every worker) the keys of the tasks it is executing now."""
    return [str(ts.key) for ts in dask_worker.state.executing]


def wait_executing(monitor, timeout: float = 60.0) -> str:
    """The address of a worker that is executing a task (polls; the task has begun)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        busy = [a for a, keys in monitor.run(executing).items() if keys]
        if busy:
            return busy[0]
        time.sleep(0.05)
    raise AssertionError("no worker began a task")


@dataclass(frozen=True)
class Certificates:
    """PEM files: ``ca`` the CA certificate, ``cert`` a certificate it signed, ``key`` its key."""
    ca: Path
    cert: Path
    key: Path

    def options(self) -> list[str]:
        """The flags of `dask scheduler`, `dask worker` and `phong-validate` that name them."""
        return ["--tls-ca-file", str(self.ca), "--tls-cert", str(self.cert), "--tls-key", str(self.key)]

    def security(self):
        from distributed import Security
        return Security(tls_ca_file=str(self.ca), tls_client_cert=str(self.cert), tls_client_key=str(self.key),
                        require_encryption=True)


def certificates(folder: Path) -> Certificates:
    """A new self-signed certificate (its own CA: it trusts itself and what it signed, nothing else)
    and its key, written into ``folder`` (the key readable by this user only)."""
    from distributed import Security
    temporary = Security.temporary()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "cert.pem").write_text(temporary.tls_ca_file)
    fd = os.open(folder / "key.pem", os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(temporary.tls_client_key)
    return Certificates(folder / "cert.pem", folder / "cert.pem", folder / "key.pem")


class Cluster:
    """A scheduler and its workers (processes of this test session); ``address``, ``monitor``
    (a Client of this process), ``worker_cache`` (the workers' $PHONG_CACHE). With ``tls``, every
    process of it speaks TLS with those certificates, and only to peers that show one."""

    def __init__(self, folder: Path, workers: int, tls: Certificates | None = None):
        self.folder, self.file = folder, folder / "scheduler.json"
        self.worker_cache = folder / "worker-cache"
        self.logs = folder / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.tls_options = ["--protocol", "tls", *tls.options()] if tls else []
        self.scheduler = self._start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0",
                                                   "--dashboard-address", "127.0.0.1:0", "--scheduler-file", self.file,
                                                   *self.tls_options])
        t0 = time.monotonic()
        while not self.file.is_file() and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        self.address = json.loads(self.file.read_text())["address"]
        self.workers: list[subprocess.Popen] = []
        from distributed import Client
        self.monitor = Client(self.address, set_as_default=False, timeout=30,
                              security=tls.security() if tls else None)
        self.ensure(workers)

    def _start(self, name, args) -> subprocess.Popen:
        log = open(self.logs / f"{name}-{len(list(self.logs.iterdir()))}.log", "w")
        return subprocess.Popen([str(DASK), *map(str, args)], cwd=self.folder, env=env(PHONG_CACHE=self.worker_cache),
                                stdout=log, stderr=subprocess.STDOUT)

    def ensure(self, n: int) -> None:
        """At least ``n`` live workers (starting new ones as needed)."""
        self.workers = [w for w in self.workers if w.poll() is None]
        for _ in range(n - len(self.workers)):
            self.workers.append(self._start("worker", ["worker", "--scheduler-file", self.file, "--nthreads", "1",
                                                       "--no-nanny", "--host", "127.0.0.1", *self.tls_options]))
        self.monitor.wait_for_workers(n, timeout=60)

    def pids(self) -> dict[str, int]:
        return self.monitor.run(os.getpid)

    def stop(self) -> None:
        self.monitor.close()
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and two workers on 127.0.0.1 for the module's tests."""
    pytest.importorskip("distributed")
    c = Cluster(tmp_path_factory.mktemp("dask"), workers=2)
    yield c
    c.stop()
