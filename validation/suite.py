"""The scenes of a run: named on the command line, loaded and checked before anything renders.

A folder stands for its ``*.toml`` files and its mesh files (a mesh alone is a scene:
phong.mesh_scene; not its sub-folders); each file is taken once. Every
scene is checked in full first (its TOML, its mesh files, its Mitsuba translation, a report folder
of its own: :func:`report_folders`, validation.names.folder_name of its name), so that bad input
gets exit status 2 before any work is done.

For a cluster worker, whose working directory is another: :func:`absolute` gives a scene whose file
and mesh files are named by absolute paths, :func:`file_digests` their bytes' SHA-256, and
:func:`check_files` (on the worker) refuses files that are missing there or not the client's.
"""
from __future__ import annotations

import dataclasses
import socket
import sys
from dataclasses import dataclass
from pathlib import Path

from phong import geometry, inputs
from phong.cli import scene_files
from phong.scene import Scene, SceneError
from validation.errors import ClusterError, MitsubaSceneError
from validation.mitsuba import scene as mitsuba_scene
from validation.mitsuba import xml_scene
from validation.names import folder_name
from validation.store import file_digest

__all__ = ["SuiteScene", "collect", "report_folders", "load_all", "load_scene_file", "SCENE_SUFFIXES", "check_scene",
           "absolute", "file_digests",
           "check_files"]


@dataclass(frozen=True)
class SuiteScene:
    """A scene of the run: its file, the loaded scene and its report folder's name."""
    file: Path
    scene: Scene
    slug: str


def collect(paths) -> list[Path]:
    """The scene files named (folders as their ``*.toml``, sorted; CliError when a path does not
    exist or a folder holds no scene), each once."""
    seen, out = set(), []
    for f in scene_files(paths):
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


#: the scene formats the harness reads besides TOML, by suffix
SCENE_SUFFIXES = {".xml": "Mitsuba 3 XML"}


def load_scene_file(path, defines: dict | None = None, skip_unsupported: bool = False,
                    strict: bool = True) -> Scene:
    """The scene of a file, by its suffix: ``.xml`` Mitsuba 3 XML (validation.mitsuba.xml_scene, with
    the ``-D`` defines; ``strict``: a define the file does not use is an error), anything else
    phong's TOML (phong.inputs, which refuses defines)."""
    if Path(path).suffix.lower() == ".xml":
        return xml_scene.load_xml(path, defines, skip_unsupported, strict)
    return inputs.load_scene_file(path, defines, skip_unsupported)


def check_scene(scene: Scene, f, spp: int | str | None) -> None:
    """What the loader cannot see: the mesh files read, the Mitsuba translation, spp >= 2 (``spp``
    a number, "auto" or None: the scene's)."""
    geometry.scene_geometry(scene)            # mesh files: SceneError naming object[i].file
    fixed = spp if isinstance(spp, int) else None
    try:
        mitsuba_scene.scene_spec(scene, spp=max(2, fixed or scene.reference.spp_or(scene.reference.max_spp)),
                                 spectral=scene.spectral)
    except MitsubaSceneError as e:
        raise SceneError(f, "reference", str(e)) from None
    if spp is None and not scene.reference.auto and scene.reference.spp < 2:
        raise SceneError(f, "reference.spp", f"expected at least 2 (a standard error needs two samples), "
                                             f"got {scene.reference.spp}")


def report_folders(scenes) -> list[str]:
    """The folder of each ``(file, scene)`` (validation.names.folder_name of its name), or
    SceneError naming the file and ``name`` where two scenes would share one."""
    out, owner = [], {}
    for f, scene in scenes:
        folder = folder_name(scene.name)
        if folder in owner:
            raise SceneError(f, "name", f"{scene.name!r} gives the report folder {folder!r}, as {owner[folder]} "
                                        f"does; give the scenes distinct names")
        owner[folder] = f
        out.append(folder)
    return out


def load_all(files: list[Path], spp: int | None, defines: dict | None = None,
             skip_unsupported: bool = False) -> list[SuiteScene]:
    """Every scene loaded and checked (module docstring); SceneError names the file and the key.
    ``defines`` (``-D``) reach the scenes that take them (Mitsuba XML); a TOML scene refuses them,
    and an XML scene those it does not use, only when it is the one scene named."""
    loaded = []
    alone = len(files) == 1         # one file: a define it does not use is an error, as ``mitsuba -D``
    for f in files:
        own = defines if (Path(f).suffix.lower() in SCENE_SUFFIXES or alone) else None
        scene = load_scene_file(f, own, skip_unsupported, strict=alone)
        for w in scene.warnings:
            print(f"warning: {w}", file=sys.stderr)
        check_scene(scene, f, spp)
        loaded.append((f, scene))
    return [SuiteScene(f, scene, folder) for (f, scene), folder in zip(loaded, report_folders(loaded), strict=True)]


# --------------------------------------------------------------------------- on another machine

def _abs(path):
    return None if path is None else Path(path).absolute()


def absolute(scene: Scene) -> Scene:
    """The scene with its file's, its source's and its mesh files' paths absolute (against this
    process's working directory), for a worker whose working directory is another."""
    objects = tuple(dataclasses.replace(o, file=_abs(o.file)) if o.file is not None else o for o in scene.objects)
    materials = tuple(_absolute_maps(m) for m in scene.materials)
    return dataclasses.replace(scene, path=_abs(scene.path), objects=objects, materials=materials,
                               source=dataclasses.replace(scene.source, file=_abs(scene.source.file)))


_MAPS = ("diffuse_map", "specular_map", "ambient_map", "exponent_map")


def _absolute_maps(m):
    """A material with its textures' paths absolute."""
    maps = {k: dataclasses.replace(t, path=_abs(t.path)) for k in _MAPS if (t := getattr(m, k)) is not None}
    return dataclasses.replace(m, **maps) if maps else m


def _texture_paths(scene: Scene) -> list:
    return [t.path for m in scene.materials for k in _MAPS if (t := getattr(m, k)) is not None]


def file_digests(scene: Scene, file=None) -> dict[str, str]:
    """{absolute path: SHA-256} of the scene file (``file``, else the scene's own), its mesh files
    and its textures."""
    paths = [file if file is not None else scene.path, *(o.file for o in scene.objects if o.file is not None),
             *_texture_paths(scene)]
    return {str(_abs(p)): file_digest(p) for p in dict.fromkeys(paths) if p is not None}


def check_files(digests: dict[str, str], worker: str | None = None) -> None:
    """ClusterError unless every file of ``digests`` (file_digests on the client) is here with the
    client's bytes: a worker needs the scene files at the client's paths (shared storage, or the same
    checkout in the same place)."""
    who = f"worker {worker or socket.gethostname()}"
    for path, want in digests.items():
        try:
            same = file_digest(path) == want
        except OSError as e:
            raise ClusterError(f"{who}: cannot read {path} ({e.strerror or e}): every worker needs the scene files "
                               f"at the client's paths (shared storage, or the same checkout in the same place)") \
                from None
        if not same:
            raise ClusterError(f"{who}: {path} is not the client's file (other bytes): every worker needs the same "
                               f"scene files")
