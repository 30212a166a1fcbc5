"""``run`` on a cluster: every scene's ladder a task (validation.cluster.tasks.scene), its files
written into the client's staging folder as it arrives, so that the client holds one scene's files
at a time and the report appears in OUTDIR all at once, or not at all.

    entries, errors = run_scenes(pool, scenes, settings, sources, checked, staging.root)

``entries`` are the scenes' metrics.json entries in the suite's order; ``errors`` the scenes whose
task raised, each ``{"name", "slug", "file", "error", "machine"}`` (the others finish).
"""
from __future__ import annotations

from pathlib import Path

from validation.cluster import tasks
from validation.names import is_relative_path
from validation.suite import SuiteScene, absolute, file_digests

__all__ = ["run_scenes"]


def _verdict(value: dict) -> str:
    return value["entry"]["verdict"]


def run_scenes(pool, scenes, settings, sources, checked, root: Path) -> tuple[list[dict], list[dict]]:
    """(entries, errors) of every scene run on ``pool`` (module docstring)."""
    futures = []
    for i, item in enumerate(scenes):
        images = {k: v for k, v in checked["images"].items() if k[0] == item.slug}
        there = SuiteScene(Path(item.file).absolute(), absolute(item.scene), item.slug)
        futures.append(pool.submit(tasks.scene, there, settings, tuple(sources), images,
                                   file_digests(item.scene, item.file), str(item.file), label=item.scene.name, tag=i))
    entries, errors = {}, {}
    for out in pool.results(futures, "scenes", note=_verdict):
        item = scenes[out.tag]
        if out.error is not None:
            errors[out.tag] = {"name": item.scene.name, "slug": item.slug, "file": str(item.file),
                               "error": out.error, "machine": out.worker or None}
            continue
        folder = Path(root) / item.slug
        outside = [rel for rel in out.value["files"] if not is_relative_path(rel)]
        if outside:                    # a worker's file names are never followed out of the scene's folder
            errors[out.tag] = {"name": item.scene.name, "slug": item.slug, "file": str(item.file),
                               "error": f"the worker sent a file that is not in the scene's folder: {outside[0]!r}",
                               "machine": out.worker or None}
            continue
        for rel, data in out.value["files"].items():
            path = folder / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        entries[out.tag] = out.value["entry"]
    return [entries[i] for i in sorted(entries)], [errors[i] for i in sorted(errors)]
