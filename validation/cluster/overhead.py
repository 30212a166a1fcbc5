"""What a task costs beyond its work: the scheduling overhead of a pool, measured.

    python -m validation.cluster.overhead [--workers N | --cluster ADDRESS] [--tasks T] [--mb M]

Submits T tasks that do nothing (through validation.cluster.tasks.call, as every unit of work) and
T that return M MB each (a 96 x 96 scene's files are about 0.5 to 1.2 MB, a 512 x 512 one's 28 times
that), waits for all, and prints the wall time per task of each batch, the medians of three rounds,
against the same calls made in this process. On a LocalCluster of N workers the no-op batch's time
per task is the overhead a scene pays (submission, scheduling, the wrapper, the result's trip back);
the payload batch adds moving its files.
"""
from __future__ import annotations

import argparse
import time

from validation.cluster.client import connect
from validation.cluster.tasks import Context, call, code_digest
from validation.timings import median

__all__ = ["nothing", "payload", "measure"]


def nothing() -> None:
    """A unit of work that does nothing."""


def payload(mb: float) -> bytes:
    """A unit of work that returns ``mb`` megabytes."""
    return bytes(int(mb * 1e6))


def _batch(pool, fn, args, n: int) -> float:
    t0 = time.perf_counter()
    futures = [pool.submit(fn, *args, label=f"{fn.__name__}{i}") for i in range(n)]
    for out in pool.results(futures, fn.__name__, lines=False):
        assert out.error is None, out.error
    return (time.perf_counter() - t0) / n


def measure(pool, tasks: int = 200, mb: float = 1.0, rounds: int = 3) -> dict:
    """{"nothing", "payload", "in_process"}: seconds per task, medians of ``rounds``."""
    ctx = Context(code=code_digest(), token="overhead")
    t0 = time.perf_counter()
    for _ in range(tasks):
        call(ctx, nothing)
    local = (time.perf_counter() - t0) / tasks
    _batch(pool, nothing, (), 2 * len(pool.client.scheduler_info()["workers"]))      # warm: imports
    runs = {"nothing": [], "payload": []}
    for _ in range(rounds):
        runs["nothing"].append(_batch(pool, nothing, (), tasks))
        runs["payload"].append(_batch(pool, payload, (mb,), tasks))
    return {k: median(v) for k, v in runs.items()} | {"in_process": local}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.cluster.overhead", description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="a LocalCluster of N workers (default 2)")
    g.add_argument("--cluster", default=None)
    p.add_argument("--tasks", type=int, default=200)
    p.add_argument("--mb", type=float, default=1.0)
    a = p.parse_args(argv)
    with connect(a.workers or (None if a.cluster else 2), a.cluster) as pool:
        r = measure(pool, a.tasks, a.mb)
    print(f"per task: {1e3 * r['nothing']:.2f} ms (a no-op), {1e3 * r['payload']:.2f} ms (returning {a.mb:g} MB); "
          f"the same call in this process: {1e3 * r['in_process']:.3f} ms ({a.tasks} tasks a batch, medians of 3)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
