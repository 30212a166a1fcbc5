"""The truth of a scene read from Mitsuba 3 XML: the file itself, rendered as it stands.

``mi.load_file(file, **defines)`` gives the scene (its sensor, film, reconstruction filter and
sampler, every shape, BSDF, texture and emitter exactly as written); the integrator is the file's
own with ``moment`` and ``aov`` unwrapped to the integrator inside (they only add channels), nested
in the harness's ``rgb_moment`` so that the reference carries its per-pixel variance (validation.
mitsuba.reference). A file without an integrator gets Mitsuba's default, ``path``. spp is the
harness's (the file's ``sample_count`` unless ``--spp``), so is the seed of each pass.

The ladder's other Mitsuba rungs are this parse with only what each rung changes changed
(validation.mitsuba.xml_rungs); :meth:`Truth.translation` is the file's native translation they are
measured against (loaded once per process and key).

The cache key is the SHA-256 of the defines, the integrator and the bytes of every file the scene
reads: the XML files (includes too) and every ``filename`` a plugin names, resolved as Mitsuba
resolves it.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import mitsuba as mi

from phong.scene import Scene
from validation.mitsuba import xml_scene
from validation.store import digest, file_digest

__all__ = ["Truth", "FORMAT", "integrator_dict"]

FORMAT = xml_scene.FORMAT


def _kind(node) -> str:
    return str(node.type).rsplit(".", 1)[-1]


def _refs(node) -> list[int]:
    p = node.props
    return [p[k].index() for k in p.keys() if p.type(k) == mi.Properties.Type.ResolvedReference]


def integrator_dict(state) -> dict:
    """The file's integrator as a ``mi.load_dict`` dict, ``moment`` / ``aov`` unwrapped (``path``
    when the file names none)."""
    node = next((state.nodes[i] for i in _refs(state.nodes[0]) if _kind(state.nodes[i]) == "Integrator"), None)
    while node is not None and node.props.plugin_name() in xml_scene.INTEGRATOR_WRAPPERS:
        node = next((state.nodes[i] for i in _refs(node) if _kind(state.nodes[i]) == "Integrator"), None)
    if node is None:
        return {"type": "path"}
    p = node.props
    return {"type": p.plugin_name(), **{k: p[k] for k in p.keys() if p.type(k) != mi.Properties.Type.ResolvedReference}}


class Truth:
    """The XML source of ``scene`` (``scene.source``), ready to render."""

    def __init__(self, scene: Scene):
        self.file = Path(scene.source.file)
        self.defines = dict(scene.source.defines)
        self.state, self.resolver = xml_scene.parse(self.file, self.defines, strict=False)
        self.integrator = integrator_dict(self.state)
        self.size = (scene.camera.width, scene.camera.height)

    def files(self) -> list[Path]:
        """Every file the scene reads: its XML files and the files its plugins name."""
        out = [Path(str(f)) for f in self.state.files]
        for node in self.state.nodes:
            p = node.props
            if ("filename" in p) and p.type("filename") == mi.Properties.Type.String:
                f = Path(str(self.resolver.resolve(str(p["filename"]))))
                if f.is_file():
                    out.append(f)
        return list(dict.fromkeys(out))

    def key(self) -> str:
        return digest({"format": FORMAT, "defines": sorted(self.defines.items()),
                       "integrator": {k: str(v) for k, v in self.integrator.items()},
                       "files": [[f.name, file_digest(f)] for f in self.files()]})

    def translation(self) -> Scene:
        """The file's native translation (validation.mitsuba.xml_scene.load_xml, whatever it leaves
        out named), once per process for this key."""
        return _translation(self.file, tuple(sorted(self.defines.items())), self.key())

    def load(self, rung=None):
        """(the Mitsuba scene, the rgb_moment integrator around the file's own), or around those of
        ``rung`` (validation.mitsuba.xml_rungs.Rung: a changed parse and its integrator)."""
        thread = mi.Thread.thread()
        saved = mi.FileResolver(mi.file_resolver())
        try:           # as mi.load_file does, with the defines a file does not use ignored (see load_xml)
            state = rung.state if rung is not None else self.state
            thread.set_file_resolver(self.resolver)
            mscene = mi.parser.instantiate(xml_scene.config(strict=False), mi.parser.ParserState(state))
        finally:
            thread.set_file_resolver(saved)
        nested = rung.integrator if rung is not None else self.integrator
        integrator = mi.load_dict({"type": "rgb_moment", "nested": mi.load_dict(dict(nested))})
        return mscene, integrator


@lru_cache(maxsize=4)
def _translation(file: Path, defines: tuple, key: str) -> Scene:
    return xml_scene.load_xml(file, dict(defines), skip_unsupported=True, strict=False)
