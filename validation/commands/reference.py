"""``phong-validate reference SCENE -o OUT.exr [--spp N] ...``: one Mitsuba reference, its mean
image and its standard-error image (OUT_stderr.exr beside it), from the cache when it holds it. A scene
with spectra renders spectrally (its truth, llvm_ad_spectral) unless ``--materials`` maps it to a plugin."""
from __future__ import annotations

import sys
from pathlib import Path

from validation.commands.args import add_scene_inputs, defines, non_negative_int, positive_int, spp_or_auto
from validation.commands.common import warnings_to_stderr
from validation.errors import CliError


def add_arguments(parser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="a scene .toml file, or a Mitsuba .xml file (its truth: the "
                                                       "file itself, unless an option below changes the render)")
    add_scene_inputs(parser)
    parser.add_argument("-o", "--output", required=True, metavar="OUT.exr",
                        help="the mean image; the standard error goes to OUT_stderr.exr beside it")
    parser.add_argument("--spp", type=spp_or_auto, help="samples per pixel, at least 2, or \"auto\" (until precise "
                                                        "enough; default: the scene's [reference] spp)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="base seed (default 0)")
    parser.add_argument("--integrator", choices=("auto", "direct", "path"),
                        help="default: the scene's [reference] integrator, else from its effects")
    parser.add_argument("--max-depth", type=int, help="path tracing depth, -1 for no limit (default: the scene's)")
    parser.add_argument("--materials", choices=("scene", "phong", "blinnphong"), default="scene",
                        help="the scene's BSDFs, or every material mapped to the phong (or blinnphong) plugin")
    parser.add_argument("--backend", default="llvm", help="llvm (default), cuda, or a Mitsuba *_rgb variant")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write $PHONG_CACHE")
    parser.add_argument("--width", type=positive_int)
    parser.add_argument("--height", type=positive_int)


def command(args) -> int:
    import numpy as np

    from validation.mitsuba.reference import render_reference, write_reference
    from validation.store import check_writable
    from validation.suite import load_scene_file
    out = Path(args.output)
    if out.suffix.lower() != ".exr":
        raise CliError(f"{out}: expected an .exr output file (OUT.exr)")
    check_writable(out)
    scene = load_scene_file(args.scene, defines(args), args.skip_unsupported)
    truth = args.integrator in (None, "auto") and args.max_depth is None and args.materials == "scene" \
        and args.width is None and args.height is None
    with warnings_to_stderr():
        ref = render_reference(scene, spp=args.spp, seed=args.seed, integrator=args.integrator,
                               max_depth=args.max_depth, materials=args.materials, backend=args.backend,
                               cache=not args.no_cache, progress=True, width=args.width, height=args.height,
                               spectral=scene.spectral and args.materials == "scene", truth=truth)
    try:
        mean_path, err_path = write_reference(ref, out)
    except OSError as e:
        raise CliError(f"{out}: cannot write ({e.strerror or e})") from None
    H, W = ref.shape
    fg = ref.mean.max(axis=2) > 0
    rel = float(np.median((ref.stderr.max(axis=2)[fg] / ref.mean.max(axis=2)[fg]))) if fg.any() else 0.0
    auto = ref.precision
    how = (f" (auto: power {auto['reached']:.4f} against a 2 % change of kd, target {auto['target']:g})" if auto
           else "")
    print(f"{scene.name}: {W}x{H} {ref.integrator} {ref.spp} spp{how} ({ref.variant}) in {ref.seconds:.2f} s"
          f"{' (cached)' if ref.cached else ''}; median relative stderr {rel:.2%} -> {mean_path}, {err_path}")
    if auto and auto["message"]:
        print(f"{scene.name}: {auto['message']}", file=sys.stderr)
    return 0
