"""validation: the harness that checks the native Phong renderer against Mitsuba 3.

One sub-package a job:

    validation.mitsuba    the scene in Mitsuba: variant, translation, the BSDF plugins, references
    validation.measure    image metrics, regions, the agreement z-test, trusted pixels (no Mitsuba)
    validation.ladder     the divergence ladder from the truth to native flat shading, effect costs,
                          other renderers' images on it
    validation.stability  numerical hard cases, their catalogue, scene transforms, the float64 oracle
    validation.report     metrics.json, the HTML pages and their figures
    validation.perf       the benchmark against Mesa's llvmpipe, sweeps of accuracy against time
    validation.research   studies: the ladder across a grid of a scene's parameters
    validation.commands   ``phong-validate``: one module per subcommand

and beside them ``errors`` (HarnessError and its kinds), ``store`` (atomic writes, the JSON writer,
the cache), ``names`` (the one rule by which a name becomes a folder), ``progress`` (progress bars)
and ``suite`` (loading and checking the scenes of a run).

    from validation.mitsuba.reference import render_reference    # mean + stderr, cached
    from validation.measure.agreement import agreement_of         # per-pixel z-test, native vs reference

Importing ``validation`` does not load Mitsuba; it does point Dr.Jit at a usable libLLVM (phong.backend)
before any module of the harness imports drjit. ``python -m validation`` is ``phong-validate``.
"""
from phong import backend as _backend  # noqa: F401 - sets DRJIT_LIBLLVM_PATH before drjit is imported

__version__ = "0.1.0"
