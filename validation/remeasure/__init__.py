"""Interleaved A/B remeasurement: two builds timed side by side on this machine, frame by frame.

    phong-validate compare main HEAD --remeasure [SCENE_OR_DIR...] [--frames 30]

    worker.py    the worker of one build: its own phong, scenes loaded and warmed, a frame per request
    session.py   the two sides (git refs as builds, or source folders), a worker each, frames A / B in
                 an order drawn per pair
    judge.py     every pass and the whole frame judged on the paired ratios B / A (Wilcoxon signed-rank)

    comparison = remeasure("main", "HEAD", [Path("scenes/sphere-point.toml")], frames=30)

Two stored runs of one commit on a shared machine differ by whatever else the machine did then; two
builds measured in one session, their frames alternating, see the same machine (``asv continuous``,
pyperf, Chromium's Pinpoint measure so). DEFAULT_SCENES: the suite's scenes that render fastest,
together under a minute for 30 frames a side of 3 processes each on 2 busy cores (spheres, a
spot on a plane, facets, a highlight's shape).
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT_SCENES", "default_scenes", "remeasure"]

#: the scenes measured when none are named (scenes/ of the checkout compare runs from)
DEFAULT_SCENES = ("sphere-point", "sphere-directional", "sphere-ambient", "spot-plane", "showcase-facets",
                  "showcase-highlight-shape")


def default_scenes(root: Path) -> list[Path]:
    """DEFAULT_SCENES under ``root``/scenes."""
    return [root / "scenes" / f"{name}.toml" for name in DEFAULT_SCENES]


def remeasure(a: str, b: str, files: list[Path], frames: int = 30, warmup: int = 2, seed: int | None = None,
              factor: float | None = None, threads: int = 1, processes: int = 3, repo: Path | None = None,
              env_dir: Path | None = None, log=None, echo=None):
    """The Comparison (validation.history.compare) of builds ``a`` and ``b`` remeasured interleaved."""
    from validation.history.settings import FACTOR
    from validation.remeasure.judge import judge
    from validation.remeasure.session import interleaved, sides
    with sides(a, b, repo, env_dir, log) as (side_a, side_b):
        measured = interleaved(side_a, side_b, files, frames, warmup, seed, threads, processes, echo)
    return judge(measured, FACTOR if factor is None else factor)
