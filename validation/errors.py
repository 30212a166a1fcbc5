"""The harness's errors: every one that means "bad input or environment" derives from HarnessError.

``phong-validate`` turns a HarnessError (and the native side's SceneError, ImageError, BackendError,
an OSError) into one line on stderr and exit status 2; anything else is a bug and shows its type.

| error              | raised when                                                           |
|--------------------|-----------------------------------------------------------------------|
| CliError           | a command-line argument or an output path is unusable                 |
| MitsubaSceneError  | a scene cannot be expressed in Mitsuba, or no Mitsuba variant can run |
| ReferenceError     | Mitsuba failed to render a reference, or returned NaN / Inf            |
| BenchError         | the benchmark's other side (Mesa's llvmpipe) cannot run here           |
| StoreError         | the output folder or the cache cannot be written                      |
| HistoryError       | the run history cannot be opened, read or written, or a run it names is missing |
| ClusterError       | the Dask scheduler cannot be reached or was lost, or a worker cannot run the harness |
| BuildError         | a commit cannot be checked out, or its environment cannot be made      |
"""
from __future__ import annotations

__all__ = ["HarnessError", "CliError", "MitsubaSceneError", "ReferenceError", "BenchError", "StoreError",
           "HistoryError", "ClusterError", "BuildError"]


class HarnessError(Exception):
    """Bad input or environment: exit status 2 with this one-line message."""


class CliError(HarnessError):
    """A command-line argument, or a path it names, cannot be used."""


class MitsubaSceneError(HarnessError, ValueError):
    """The scene cannot be expressed in Mitsuba (or an argument is invalid)."""


class ReferenceError(HarnessError, RuntimeError):  # noqa: A001 - the harness's name for it; never the builtin
    """A reference could not be rendered (Mitsuba failed, or produced NaN / Inf)."""


class BenchError(HarnessError, RuntimeError):
    """The environment cannot run the benchmark."""


class StoreError(HarnessError, OSError):
    """An output or a cache entry cannot be written."""


class HistoryError(HarnessError):
    """The run history (a database) cannot be used, or BASE / NEW names no run in it."""


class ClusterError(HarnessError):
    """The Dask scheduler cannot be reached, or the connection to it was lost (validation.cluster)."""


class BuildError(HarnessError):
    """A commit cannot be checked out into a worktree, or its environment made (validation.builds)."""
