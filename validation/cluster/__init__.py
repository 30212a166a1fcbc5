"""The harness's independent work on Dask's distributed scheduler: ``--workers N`` (a LocalCluster
on this machine) or ``--cluster tls://HOST:PORT`` (an existing scheduler and its workers; or
tcp://, which lets anyone in).

    client.py   connect(): the pool; submit() a unit of work, results() as each finishes
    security.py the client's TLS certificates for a tls:// scheduler; the warning for tcp://
    tasks.py    what a worker runs: call() around every unit of work, scene() (a scene's ladder)
    report.py   run's scenes on the pool, their files into the client's staging folder

The units of work: a scene's ladder (run), a sweep point (validation.perf.sweep), a study variant
(validation.research.study). A new one is a module-level function of picklable arguments that
returns a picklable value; ``pool.submit(fn, *args, label=..., tag=...)`` runs it on a worker
through tasks.call, and the client writes every output itself.
"""
