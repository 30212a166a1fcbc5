"""What ``phong-validate run`` concludes from its scenes: its exit status and its metrics.json document.

    refusals = refused(args.scenes)                  # FOLDER/refused/ of every folder given
    status = exit_status(entries, refusals, errors)
    doc = run_document(entries, errors, refusals, recorded, argv, started, status, code, outdir)

The exit status is 1 where a test that must pass failed: a scene's verdict (an agreement test that
must pass, its stability table), a scene of FOLDER/refused/ that the loader accepted, or a scene
whose cluster task raised (``errors``, validation.cluster.report); else 0. The document is
document.document's, each scene's sweep attached (document.attach_sweep) first and, after it, the
atlas beside OUTDIR, the refused scenes and the code's source (commit, branch, dirty), in that order.
"""
from __future__ import annotations

import time
from pathlib import Path

from validation.report import document
from validation.stability.checks import refused_cases
from validation.store import finite

__all__ = ["refused", "exit_status", "run_document"]


def refused(paths) -> list[dict]:
    """The scenes of FOLDER/refused/ for every folder given: each must be refused by the loader
    with one line that names the file and the key (validation.stability.checks.check_refused)."""
    return [r for p in map(Path, paths) if p.is_dir() and (p / "refused").is_dir() for r in refused_cases(p)]


def exit_status(entries: list[dict], refusals: list[dict], errors: list[dict]) -> int:
    """1 where a scene failed, a refused scene was accepted or a scene's task raised; else 0."""
    failed = (any(e["verdict"] == "fail" for e in entries) or any(not r["passed"] for r in refusals)
              or bool(errors))
    return 1 if failed else 0


def run_document(entries: list[dict], errors: list[dict], refusals: list[dict], settings: dict, argv: list[str],
                 started: float, status: int, code: dict, outdir: Path) -> dict:
    """metrics.json of a run that began at ``time.perf_counter() == started`` (its seconds: until now)
    and writes into ``outdir``; ``settings`` as recorded, ``argv`` the command as given."""
    for e in entries:
        document.attach_sweep(e, outdir)
    doc = document.document(entries, settings, argv, time.perf_counter() - started, status, errors=errors)
    document.attach_atlas(doc, outdir)
    if refusals:
        doc["refused"] = finite(refusals)
    doc["source"] = code
    return doc
