"""``phong-validate bench [--quick] [--frames N] [--size PX | --sizes WxH,...] [--json OUT]``: the native renderer's
speed against Mesa's llvmpipe on the same frame (validation/perf/bench.py). Without moderngl, EGL
or llvmpipe it says what to install and exits 2."""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from validation.commands.args import non_negative_int, positive_int


def add_arguments(parser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="small sizes for tests and CI (96 px, icospheres of 320 and 1,280 triangles, 3 frames)")
    parser.add_argument("--frames", type=positive_int, metavar="N",
                        help="timed frames per case, medians reported (default 20; quick 3)")
    parser.add_argument("--warmup", type=non_negative_int, metavar="N",
                        help="untimed frames first (default 3; quick 1)")
    parser.add_argument("--size", type=positive_int, metavar="PX",
                        help="image width = height of every case, the scaling tables and the memory case "
                             "(default: the cases at 96, 256, 1024 and 3840x2160, the rest at 1024; quick 96)")
    parser.add_argument("--sizes", type=sizes, metavar="WxH,...",
                        help="the cases' sizes, e.g. 96x96,256x256 (default 96x96,256x256,1024x1024,3840x2160)")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON")
    parser.add_argument("--no-scaling", action="store_true", help="skip the scaling tables")
    parser.add_argument("--backend", choices=("llvm", "cuda"), default="llvm", help="the native Dr.Jit backend")
    parser.add_argument("--libegl", metavar="LIB",
                        help="the EGL library to load (default: the system's libEGL; GLCONTEXT_LINUX_LIBEGL overrides)")


def sizes(text: str) -> tuple:
    """``96x96,3840x2160`` -> ((96, 96), (3840, 2160))."""
    out = []
    for part in text.split(","):
        w, sep, h = part.strip().lower().partition("x")
        if not (sep and w.isdigit() and h.isdigit() and int(w) > 0 and int(h) > 0):
            raise argparse.ArgumentTypeError(f"expected sizes like 96x96,3840x2160, got {text!r}")
        out.append((int(w), int(h)))
    return tuple(out)


def settings_from(args):
    """The bench's settings: the full or quick preset with the options given."""
    from validation.perf.bench import FULL, QUICK
    s = QUICK if args.quick else FULL
    if args.frames:
        s = replace(s, frames=args.frames)
    if args.warmup is not None:
        s = replace(s, warmup=args.warmup)
    if args.size:
        s = replace(s, size=args.size, sizes=((args.size, args.size),))
    if args.sizes:
        s = replace(s, sizes=args.sizes)
    return replace(s, scaling=not args.no_scaling, backend=args.backend, libegl=args.libegl)


def command(args) -> int:
    from phong.backend import BackendError
    from validation.errors import BenchError
    from validation.perf.bench import print_report, run_bench
    from validation.store import check_writable, write_json
    if args.json:
        check_writable(args.json)
    progress = (lambda msg: print(f"  {msg}", file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    try:
        res = run_bench(settings_from(args), progress)
    except BackendError as e:
        raise BenchError(str(e)) from None
    if args.json:
        write_json(Path(args.json), res)
    print_report(res)
    if args.json:
        print(f"results written to {args.json}")
    return 0
