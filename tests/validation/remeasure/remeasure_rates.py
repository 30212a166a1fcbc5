"""The remeasurement's rates on this machine: ``python -m tests.validation.remeasure.remeasure_rates N``.

Builds the repository of tests/validation/remeasure/test_remeasure.py, its B commit's shade pass
heavier by ``--slower`` (default 0.10: the extra kernel's lanes calibrated here, in this process, to
that fraction of sphere-point's shade pass on one Dr.Jit thread), then runs N comparisons of A
against itself on the default scenes (validation.remeasure.DEFAULT_SCENES) and N of A against B on
sphere-point (``--factor``, default 1.05: a 10 % step is no step beyond 1.1), and prints per
comparison and in all: the same code's regressions and "faster" findings (false alarms) and the
slower pass found. Each comparison takes 20-60 s on 2 busy cores."""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from tests.validation.remeasure.test_remeasure import ROOT, heavier, make_repo
from validation.remeasure import default_scenes, remeasure

#: the scene of the slower pass: its shade pass (4-8 ms here on one thread) is long enough that
#: 10 % of it is beyond the 0.1 ms a timing must move by
SCENE = ROOT / "scenes" / "sphere-point.toml"


def calibrated_lanes(slower: float) -> int:
    """Lanes of the extra kernel that cost ``slower`` times SCENE's shade pass, here."""
    import drjit as dr

    import phong
    from phong.backend import types_for
    dr.set_thread_count(1)
    r = phong.Renderer(phong.load_scene(SCENE))
    for _ in range(3):
        r.render()
    shade = statistics.median(r.render().timings["shade"] for _ in range(30))
    jit, lanes = types_for("llvm"), 1 << 20
    times = []
    for _ in range(30):
        t0 = time.perf_counter()
        x = dr.arange(jit.Float, lanes) * 1e-6
        for _ in range(4):
            x = dr.fma(dr.sin(x), 0.9, dr.cos(x) * 0.1)
        dr.eval(x)
        dr.sync_thread()
        times.append(time.perf_counter() - t0)
    return max(1024, int(lanes * slower * shade / statistics.median(times[5:])))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("n", type=int)
    ap.add_argument("--slower", type=float, default=0.10)
    ap.add_argument("--factor", type=float, default=1.05)
    ap.add_argument("--frames", type=int, default=30)
    args = ap.parse_args()
    lanes = calibrated_lanes(args.slower)
    print(f"B: shade + {args.slower:.0%} (extra kernel of {lanes} lanes)", flush=True)
    same_alarms, found = 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        repo, (a, b) = make_repo(Path(tmp), heavier(lanes))
        for i in range(args.n):
            c = remeasure(a, a, default_scenes(ROOT), frames=args.frames, repo=repo, env_dir=Path(tmp) / "envs")
            alarms = [f.name for f in c.findings if f.verdict in ("slower", "faster")]
            same_alarms += bool(alarms)
            c2 = remeasure(a, b, [SCENE], frames=args.frames, factor=args.factor, repo=repo,
                           env_dir=Path(tmp) / "envs")
            shade = next(f for f in c2.findings if f.subject == "shade")
            found += shade.verdict == "slower"
            print(f"{i + 1}: same code: {len(c.findings)} measures, false alarms {alarms or 'none'}; "
                  f"slower B: shade {shade.verdict} ({shade.note})", flush=True)
    print(f"same code: {args.n - same_alarms} of {args.n} comparisons without an alarm; "
          f"the {args.slower:.0%} slower pass found in {found} of {args.n} (factor {args.factor:g})")


if __name__ == "__main__":
    main()
