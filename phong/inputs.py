"""Scene inputs by file suffix: a suffix that another package registers a loader for under the
entry-point group
``phong.scene_loaders`` (the entry point's name is the suffix without its dot, its object a callable
``loader(path, defines: dict, skip_unsupported: bool) -> Scene`` that raises SceneError) is read by
that loader; any other file is this package's TOML format (phong.loader), whatever its suffix.

The harness registers its Mitsuba XML reader there (``xml``), so ``phong render scene.xml`` reads
Mitsuba scenes without phong importing the harness. ``-D KEY=VALUE`` defines reach the loader; a
TOML scene has none to take.
"""
from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path

from .scene import Scene, SceneError

__all__ = ["GROUP", "load_scene_file", "loaders", "parse_define"]

GROUP = "phong.scene_loaders"


def loaders() -> dict[str, object]:
    """Suffix (".xml") -> entry point, of every registered loader."""
    return {f".{ep.name.lower().lstrip('.')}": ep for ep in entry_points(group=GROUP)}


def parse_define(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` -> (KEY, VALUE); ValueError when there is no ``=`` or KEY is empty."""
    key, eq, value = text.partition("=")
    if not eq or not key.strip():
        raise ValueError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value


def load_scene_file(path, defines: dict | None = None, skip_unsupported: bool = False) -> Scene:
    """The scene of a file, by its suffix (module docstring)."""
    from . import loader
    path = Path(path)
    found = loaders().get(path.suffix.lower()) if path.suffix.lower() != ".toml" else None
    if found is not None:
        return found.load()(path, dict(defines or {}), skip_unsupported)
    if defines:
        hint = "" if path.suffix.lower() in ("", ".toml") else \
            f"; no loader is registered for {path.suffix!r} (entry points {GROUP}: reinstall the package)"
        raise SceneError(path, "-D", f"a TOML scene takes no defines (got {', '.join(sorted(defines))}){hint}")
    return loader.load_scene(path)
