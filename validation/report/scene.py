"""One scene of the report: its ladder (with other renderers' images on it), its stability table,
its files and its metrics.json entry, written under a folder of the caller's (a staging folder, or
a cluster worker's own temporary folder).

    entry = scene_report(item, settings, progress, root, sources, checked)

``item`` is a validation.suite.SuiteScene; ``sources`` the ``--image`` / ``--renderer`` options
(validation.ladder.external) and ``checked`` what external.check_sources made of them: the images
read, {(slug, label): (array, path)}, and the renderers imported, {label: callable}.
"""
from __future__ import annotations

from pathlib import Path

from phong.failures import step
from validation.ladder import divergence, external
from validation.machine import here
from validation.report.document import scene_entry
from validation.report.files import write_scene_files
from validation.stability.checks import scene_stability

__all__ = ["scene_report", "measure_external"]


def measure_external(lad, item, srcs, checked, must_pass_mode, progress) -> None:
    """The other renderers' images of this scene on its ladder (validation.ladder.external)."""
    must = must_pass_mode == "all"
    for s in srcs:
        if s.kind == "image":
            image, path = checked["images"][item.slug, s.label]
            external.measure(lad, s, image, file=path, must_pass=must)
            continue
        with progress.render(f"external · {s.label}", 1) as advance, step(s.option, item.file):
            image, seconds = external.call_renderer(s, checked["renderers"][s.label], item.scene)
            advance(1)
        external.measure(lad, s, image, seconds=seconds, must_pass=must)


def scene_report(item, settings, progress, root: Path, srcs=(), checked=None) -> dict:
    """One scene: its ladder (with the other renderers' images) and stability table, its files
    written under ``root / item.slug``; its entry, with the ``machine`` that rendered and timed it
    (validation.machine.here) and the ``phases`` its time went to (validation.phases)."""
    with progress.scene(item.scene.name):
        with step("the ladder", item.file):
            lad = divergence.ladder(item.scene, settings, progress)
        phases = lad.phases
        if srcs:
            with phases.timed("other renderers"):
                measure_external(lad, item, srcs, checked, settings.must_pass, progress)
        with step("writing its files", item.file), phases.timed("scene files"):
            files = write_scene_files(lad, Path(root) / item.slug)
        with step("its stability table", item.file), phases.timed("stability"):
            stability = scene_stability(item.scene, lad)
        with phases.timed("metrics"):
            entry = scene_entry(lad, item.file, item.slug, files, stability=stability)
        entry["machine"] = here(settings.backend)
        entry["phases"] = phases.as_dict()
        progress.scene_done(entry["verdict"], lad.seconds)
    return entry
