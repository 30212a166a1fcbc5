"""What accuracy costs in time: the benchmark against Mesa's llvmpipe (bench.py, llvmpipe.py) and
sweeps of native settings and Mitsuba sample counts, timed and scored (sweep.py, sweep_page.py);
and the harness's own time over a long history: a history of N runs x S scenes generated through the
recording API (history.py) and the dashboard, compare and record timed on it (history_bench.py)."""
