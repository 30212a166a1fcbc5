"""The machine and the software a run measured on: what timings depend on.

:func:`environment` gives the versions (phong, the harness, Mitsuba, Dr.Jit, numpy, Python) and the
machine (platform, CPU model, cores, Dr.Jit's threads) that metrics.json records; timings are only
comparable between runs of one machine and the same versions. :func:`machine_key` names that
class of runs: a SHA-256 (16 hex digits) of the CPU model, the core count, Dr.Jit's thread count,
the Dr.Jit backend and the Dr.Jit, Mitsuba and phong versions, and, for a worker of a LocalCluster
of N > 1 processes (validation.cluster: they share the machine's cores), that N
(:func:`share_cores`); the run history compares timings only between runs of one key.
:func:`here` is what a scene's timings record of the process that measured them (a cluster
worker's, in a distributed run): its key, host, process id and CPUs. :func:`source_digest` names
the code itself: a SHA-256 of the source of packages, modules and functions (the key of a cached
result that code computed; what a cluster's workers must run the same of).

:func:`speed_probe` times a fixed Dr.Jit workload that owes nothing to the renderer (a few
transcendental operations and a scatter-add over 65,536 lanes, the kind of kernel a frame
launches): measured beside every timed frame, it says how fast the machine itself ran then. On a
machine shared with other work it is bimodal here (0.45 ms with both cores, 0.8 ms when another
process holds one), and a pass of the renderer moves with it.
"""
from __future__ import annotations

import hashlib
import inspect
import os
import platform
import socket
import time
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np

import phong
import validation
from phong.backend import types_for
from validation.store import json_digest

__all__ = ["cpu_name", "environment", "machine_key", "here", "share_cores", "shared_by", "SHARED_BY_ENV", "speed_probe",
           "source_digest", "MACHINE_KEY_FIELDS", "SOURCE_FILES"]

#: what a machine key is made of: (section of environment(), field); and the backend
MACHINE_KEY_FIELDS = (("machine", "processor"), ("machine", "cpu_count"), ("machine", "drjit_threads"),
                      ("versions", "drjit"), ("versions", "mitsuba"), ("versions", "phong"))


_SHARED_BY: list[int] = []
#: how a process started by a worker that shares the cores (a backfilled commit's run) learns it
SHARED_BY_ENV = "PHONG_VALIDATE_SHARED_BY"


def share_cores(processes: int | None) -> None:
    """Say that this process shares the machine's cores with ``processes`` - 1 others running the
    same work (a LocalCluster's workers), or None / 1 that it does not: environment() records it
    as ``shared_by`` and machine_key() makes it part of the key (such timings do not compare with
    a lone process's)."""
    _SHARED_BY[:] = [processes] if processes and processes > 1 else []


def shared_by() -> int | None:
    """The N of :func:`share_cores`, else of ``$PHONG_VALIDATE_SHARED_BY`` (set for the processes
    a worker starts), else None."""
    if _SHARED_BY:
        return _SHARED_BY[0]
    try:
        n = int(os.environ.get(SHARED_BY_ENV, ""))
    except ValueError:
        return None
    return n if n > 1 else None


def cpu_name() -> str:
    """The processor's model name (Linux /proc/cpuinfo), else platform.processor()."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or ""


def environment() -> dict:
    """{"versions": phong, validation, mitsuba, drjit, numpy, python; "machine": platform, CPUs}."""
    threads = int(dr.thread_count())
    machine = {"platform": platform.platform(), "machine": platform.machine(), "processor": cpu_name(),
               "cpu_count": os.cpu_count() or 0, "drjit_threads": threads}
    if shared_by():
        machine["shared_by"] = shared_by()
    return {"versions": {"phong": phong.__version__, "validation": validation.__version__,
                         "mitsuba": mi.__version__, "drjit": dr.__version__, "numpy": np.__version__,
                         "python": platform.python_version()},
            "machine": machine}


def machine_key(env: dict | None, backend: str) -> str:
    """The key of the runs whose timings compare: 16 hex digits of a SHA-256 of
    MACHINE_KEY_FIELDS of ``env`` (environment(), or the "machine" and "versions" a metrics.json
    recorded) and the Dr.Jit backend ("llvm" | "cuda")."""
    env = env or environment()
    parts = {f"{section}.{name}": env.get(section, {}).get(name) for section, name in MACHINE_KEY_FIELDS}
    parts["backend"] = backend
    if env.get("machine", {}).get("shared_by"):         # only then: a lone process's key is as it always was
        parts["machine.shared_by"] = env["machine"]["shared_by"]
    return json_digest(parts)[:16]


#: a package's files that make its results (what :func:`source_digest` reads of a package)
SOURCE_FILES = ("*.py", "*.html", "*.css", "*.json", "*.mako")


def source_digest(*code) -> str:
    """SHA-256 of the source of ``code``, in order: of a package, every file of SOURCE_FILES under
    it (its path below the package's folder, a NUL, its bytes; files sorted); of a module, class or
    function, its source text, or, where there is none (a frozen install), its name and the
    harness's version."""
    h = hashlib.sha256()
    for obj in code:
        if hasattr(obj, "__path__"):           # a package: its files
            root = Path(obj.__file__).parent
            files = sorted({p for pattern in SOURCE_FILES for p in root.rglob(pattern) if "__pycache__" not in p.parts})
            for p in files:
                h.update(f"{obj.__name__}/{p.relative_to(root).as_posix()}\0".encode())
                h.update(p.read_bytes())
            continue
        try:
            h.update(inspect.getsource(obj).encode())
        except (OSError, TypeError):
            h.update(f"{obj.__name__}@{validation.__version__}".encode())
    return h.hexdigest()


def here(backend: str = "llvm") -> dict:
    """This process's machine (module docstring): {"key", "host", "pid", "processor", "cpu_count",
    "drjit_threads", "shared_by", "worker"}; ``worker`` is None here (a cluster worker adds its
    address)."""
    env = environment()
    m = env["machine"]
    return {"key": machine_key(env, backend), "host": socket.gethostname(), "pid": os.getpid(),
            "processor": m["processor"], "cpu_count": m["cpu_count"], "drjit_threads": m["drjit_threads"],
            "shared_by": m.get("shared_by"), "worker": None}


#: the speed probe's lanes (about 0.5 ms on 2 cores here)
PROBE_LANES = 1 << 16


def speed_probe(backend: str = "llvm", lanes: int = PROBE_LANES) -> float:
    """Seconds of one fixed Dr.Jit workload on ``backend`` (module docstring), the device idle at
    both ends; ``lanes`` scales it (tests/validation/probe_spread.py measures its spread by length).
    Its kernel compiles (or loads from Dr.Jit's cache) on the first call: time later ones."""
    jit = types_for(backend)
    t0 = time.perf_counter()
    x = dr.arange(jit.Float, lanes) * 1e-4
    y = x
    for _ in range(6):
        y = dr.fma(dr.sin(y), 0.9, dr.cos(x) * 0.1)
    bins = dr.zeros(jit.Float, 1024)
    dr.scatter_reduce(dr.ReduceOp.Add, bins, y, dr.arange(jit.UInt32, lanes) & 1023)
    dr.eval(bins)
    dr.sync_thread()
    return time.perf_counter() - t0
