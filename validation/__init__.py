"""validation: the harness that checks the native Phong renderer against Mitsuba 3.

One sub-package a job, in the order pyproject.toml's import-linter contract enforces (each
imports only those below it; the modules beside them sit at the bottom, but for suite, which sits
between perf and report):

    validation.commands   ``phong-validate``: one module per subcommand, argparse and glue
    validation.cluster    the harness's work on Dask: --workers N, --cluster ADDRESS
    validation.history    the run history: record, compare, series, change points, the dashboard, backfill
    validation.research   studies: the ladder across a grid of a scene's parameters
    validation.perf       the benchmark against Mesa's llvmpipe, sweeps of accuracy against time
    validation.report     metrics.json, the run's exit status, the HTML pages and their figures
    validation.ladder     the divergence ladder from the truth to native flat shading, effect costs,
                          other renderers' images on it
    validation.fit        best-fit Phong and Blinn-Phong per BSDF, the materials atlas
    validation.stability  numerical hard cases, their catalogue, scene transforms, the float64 oracle
    validation.mitsuba    the scene in Mitsuba: variant, translation, the BSDF plugins, references
    validation.builds     a commit checked out in a worktree of its own with its environment, run there
    validation.publish    figures (PNG, PDF, SVG) and tables (CSV, LaTeX) in a publication style
    validation.measure    image metrics, regions, the agreement z-test, trusted pixels (no Mitsuba)

and beside them ``suite`` (loading and checking the scenes of a run), ``machine`` (the machine and
versions timings depend on, the speed probe), ``progress`` (progress bars), ``timings`` (the
statistics of timing samples), ``clock`` (the UTC time documents record), ``store`` (atomic
writes, the JSON writer, digests, the cache), ``names`` (the one rule by which a name becomes a
folder), ``errors`` (HarnessError and its kinds), ``masking`` (a URL's password
hidden wherever it is shown or recorded) and ``digests`` (the one JSON hash).

    from validation.mitsuba.reference import render_reference    # mean + stderr, cached
    from validation.measure.agreement import agreement_of         # per-pixel z-test, native vs reference

Importing ``validation`` does not load Mitsuba; it does point Dr.Jit at a usable libLLVM (phong.backend)
before any module of the harness imports drjit. ``python -m validation`` is ``phong-validate``.
"""
from phong import backend as _backend  # noqa: F401 - sets DRJIT_LIBLLVM_PATH before drjit is imported

__version__ = "0.1.0"
