"""The machine and the software a run measured on: what timings depend on.

:func:`environment` gives the versions (phong, the harness, Mitsuba, Dr.Jit, numpy, Python) and the
machine (platform, CPU model, cores, Dr.Jit's threads) that metrics.json records; timings are only
comparable between runs of one machine and the same versions. :func:`machine_key` names that
class of runs: a SHA-256 (16 hex digits) of the CPU model, the core count, Dr.Jit's thread count,
the Dr.Jit backend and the Dr.Jit, Mitsuba and phong versions, and, for a worker of a LocalCluster
of N > 1 processes (validation.cluster: they share the machine's cores), that N
(:func:`share_cores`); the run history compares timings only between runs of one key.
:func:`here` is what a scene's timings record of the process that measured them (a cluster
worker's, in a distributed run): its key, host, process id and CPUs.

:func:`speed_probe` times a fixed Dr.Jit workload that owes nothing to the renderer (a few
transcendental operations and a scatter-add over 65,536 lanes, the kind of kernel a frame
launches): measured beside every timed frame, it says how fast the machine itself ran then. On a
machine shared with other work it is bimodal here (0.45 ms with both cores, 0.8 ms when another
process holds one), and a pass of the renderer moves with it.
"""
from __future__ import annotations

import os
import platform
import socket
import time

import drjit as dr
import mitsuba as mi
import numpy as np

import phong
import validation
from phong.backend import types_for
from validation.store import json_digest

__all__ = ["cpu_name", "environment", "machine_key", "here", "share_cores", "shared_by", "SHARED_BY_ENV", "speed_probe",
           "MACHINE_KEY_FIELDS"]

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


def here(backend: str = "llvm") -> dict:
    """This process's machine (module docstring): {"key", "host", "pid", "processor", "cpu_count",
    "drjit_threads", "shared_by", "worker"}; ``worker`` is None here (a cluster worker adds its
    address)."""
    env = environment()
    m = env["machine"]
    return {"key": machine_key(env, backend), "host": socket.gethostname(), "pid": os.getpid(),
            "processor": m["processor"], "cpu_count": m["cpu_count"], "drjit_threads": m["drjit_threads"],
            "shared_by": m.get("shared_by"), "worker": None}


def speed_probe(backend: str = "llvm") -> float:
    """Seconds of one fixed Dr.Jit workload on ``backend`` (module docstring), the device idle at
    both ends. Its kernel compiles (or loads from Dr.Jit's cache) on the first call: time later ones."""
    jit = types_for(backend)
    t0 = time.perf_counter()
    x = dr.arange(jit.Float, 1 << 16) * 1e-4
    y = x
    for _ in range(6):
        y = dr.fma(dr.sin(y), 0.9, dr.cos(x) * 0.1)
    bins = dr.zeros(jit.Float, 1024)
    dr.scatter_reduce(dr.ReduceOp.Add, bins, y, dr.arange(jit.UInt32, 1 << 16) & 1023)
    dr.eval(bins)
    dr.sync_thread()
    return time.perf_counter() - t0
