"""Variants of a scene: one or more of its keys set to a range of values, each variant checked by
the loader before anything renders.

    --vary KEY=START:STOP:N      N values from START to STOP (evenly spaced; geometric with --log)
    --vary KEY=V1,V2,...         these values (TOML values: 3, 0.5, true, "ggx" or ggx, [1, 2])

KEY is a key path of the scene file as the loader's errors name them: ``camera.fov``,
``material[0].exponent``, ``material[1].alpha``, ``object[0].subdivisions``, ``light[0].size``,
``light[0].samples``, ``reference.spp``, ``shadows.resolution``, ``object[2].transform.scale``.
``name[i]`` is the i-th ``[[name]]`` table of the file (from 0); a table the file lacks
(``[reference]``) is created. A number given for a key that holds a list of numbers sets every
component (``light[0].size = 0.5`` is a 0.5 x 0.5 light, ``material[0].diffuse = 0.3`` a grey).
A range whose START and STOP are both integers gives integers (rounded; repeats dropped), so
``object[0].subdivisions=0:5:6`` and ``light[0].samples=1:64:7 --log`` do what they say.

Several ``--vary`` make a grid (every combination, the first key varying slowest). Every
variant is the scene file's TOML document with its values set, parsed again by the loader
(phong.parse_scene), so a bad key or value gets the loader's one-line SceneError naming the file
and the key, before anything renders.

A Mitsuba 3 XML scene (``.xml``) varies its ``<default>`` parameters, the ones ``-D KEY=VALUE``
sets: ``--vary r=0.2:0.8:4`` loads the file with ``-D r=0.2`` and so on (Mitsuba's own parser:
validation.mitsuba.xml_scene), the ``-D`` defines given for the rest. A KEY that is no
``<default>`` of the file (or of a file it includes) is refused with one line naming those it has:
the translation of the file's plugins is not a document whose keys could be set.
"""
from __future__ import annotations

import copy
import itertools
import math
import re
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import phong
from phong.scene import Scene, SceneError
from validation.errors import CliError
from validation.mitsuba import xml_scene
from validation.store import file_digest
from validation.suite import SCENE_SUFFIXES, load_scene_file

__all__ = ["Axis", "Variant", "parse_vary", "apply", "variants", "read_document", "describe", "xml_variants",
           "xml_defaults"]

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?")
_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
MAX_VARIANTS = 10_000


@dataclass(frozen=True)
class Axis:
    """One ``--vary``: a key and its values."""
    key: str
    values: tuple
    spacing: str            # "linear" | "log" (a range) | "list"

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)

    @property
    def log_scale(self) -> bool:
        """Whether a plot against this axis reads better on a log scale."""
        if not self.numeric or min(self.values) <= 0:
            return False
        return self.spacing == "log" or (self.spacing == "list" and max(self.values) / min(self.values) >= 16)


@dataclass(frozen=True)
class Variant:
    """One point of the grid: its index, its values and its scene."""
    index: int
    values: dict            # {key: value}, in the axes' order
    document: dict          # the TOML document with the values set
    scene: Scene

    @property
    def label(self) -> str:
        return describe(self.values)


def describe(values: dict) -> str:
    return ", ".join(f"{k}={_show(v)}" for k, v in values.items())


def _show(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, str):
        return v
    return str(v).replace(" ", "")


# --------------------------------------------------------------------------- --vary

def _split_values(text: str) -> list[str]:
    """Split at commas outside brackets and quotes: ``[1, 2],[3, 4]`` is two values."""
    out, depth, quote, cur = [], 0, None, ""
    for c in text:
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c == "[":
            depth += 1
        elif c == "]":
            depth -= 1
        elif c == "," and depth == 0:
            out.append(cur)
            cur = ""
            continue
        cur += c
    out.append(cur)
    return [v.strip() for v in out]


def _value(text: str, option: str):
    """A TOML value (a bare word is a string)."""
    if not text:
        raise CliError(f"{option}: an empty value")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, ValueError):
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]*", text):
            return text
        raise CliError(f"{option}: {text!r} is not a value (a number, true / false, a string or a list)") from None


def _range(key: str, spec: str, log: bool, option: str) -> Axis:
    parts = spec.split(":")
    if len(parts) != 3:
        raise CliError(f"{option}: expected KEY=START:STOP:N or KEY=V1,V2,...")
    a, b, n = parts
    if not (_NUMBER.fullmatch(a) and _NUMBER.fullmatch(b)):
        raise CliError(f"{option}: START and STOP must be numbers, got {a!r} and {b!r}")
    if not _INTEGER.fullmatch(n) or int(n) < 1:
        raise CliError(f"{option}: N must be a positive integer, got {n!r}")
    start, stop, count = float(a), float(b), int(n)
    if count > MAX_VARIANTS:
        raise CliError(f"{option}: N = {count} values; at most {MAX_VARIANTS}")
    if log and (start <= 0 or stop <= 0):
        raise CliError(f"{option}: --log needs START and STOP > 0, got {a} and {b}")
    if count == 1:
        values = [start]
    elif log:
        values = list(np.geomspace(start, stop, count))
    else:
        values = list(np.linspace(start, stop, count))
    if _INTEGER.fullmatch(a) and _INTEGER.fullmatch(b):
        values = list(dict.fromkeys(int(round(v)) for v in values))
    else:
        values = [float(v) for v in values]
    return Axis(key, tuple(values), "log" if log else "linear")


def parse_vary(text: str, log: bool = False) -> Axis:
    """One ``--vary KEY=...`` (module docstring); CliError when malformed."""
    option = f"--vary {text}"
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep or not key or not spec:
        raise CliError(f"{option}: expected KEY=START:STOP:N or KEY=V1,V2,...")
    _path(key, option)
    if ":" in spec and "[" not in spec and '"' not in spec:
        return _range(key, spec, log, option)
    values = tuple(_value(v, option) for v in _split_values(spec))
    return Axis(key, values, "list")


# --------------------------------------------------------------------------- setting a key

def _path(key: str, option: str = "") -> list[tuple[str, int | None]]:
    segments = key.split(".")
    out = []
    for s in segments:
        m = _SEGMENT.fullmatch(s)
        if not m:
            raise CliError(f"{option or key}: {key!r} is not a key path (e.g. material[0].exponent, camera.fov)")
        out.append((m.group(1), int(m.group(2)) if m.group(2) is not None else None))
    if out[-1][1] is not None:
        raise CliError(f"{option or key}: {key!r} names a table, not a value (e.g. {key}.radius)")
    return out


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def apply(document: dict, key: str, value, file=None) -> dict:
    """A copy of the TOML ``document`` with ``key`` set to ``value`` (module docstring);
    SceneError naming the file and the key when the path does not exist."""
    doc = copy.deepcopy(document)
    node, walked = doc, []
    path = _path(key)
    for i, (name, index) in enumerate(path):
        last = i == len(path) - 1
        walked.append(name if index is None else f"{name}[{index}]")
        where = ".".join(walked)
        if not isinstance(node, dict):
            raise SceneError(file, ".".join(walked[:-1]), f"is not a table, so it has no {name!r}")
        if last:
            old = node.get(name)
            if _is_number(value) and isinstance(old, list) and old and all(_is_number(x) for x in old):
                value = [value] * len(old)
            node[name] = value
            break
        if index is None:
            node = node.setdefault(name, {})
            continue
        tables = node.get(name)
        if not isinstance(tables, list):
            raise SceneError(file, where, f"the scene has no [[{name}]] tables")
        if index >= len(tables):
            raise SceneError(file, where, f"the scene has {len(tables)} [[{name}]] table"
                                          f"{'s' if len(tables) != 1 else ''} (from {name}[0])")
        node = tables[index]
    return doc


def read_document(path) -> dict:
    """The scene file's TOML document (loaded once by phong.load_scene first, for its errors)."""
    path = Path(path)
    phong.load_scene(path)
    return tomllib.loads(path.read_bytes().decode("utf-8"))


def _grid(axes: list[Axis]) -> list[str]:
    """The axes' keys, each once, and a grid of at most MAX_VARIANTS (CliError otherwise)."""
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise CliError(f"--vary {dup}: given twice; give each key once (its values: V1,V2,...)")
    total = math.prod(len(a.values) for a in axes)
    if total > MAX_VARIANTS:
        raise CliError(f"--vary: {total} variants; at most {MAX_VARIANTS}")
    return keys


def variants(path, axes: list[Axis], defines: dict | None = None, skip_unsupported: bool = False) -> list[Variant]:
    """Every variant of the grid, each parsed by the loader (SceneError: the file and the key); a
    Mitsuba XML file's by :func:`xml_variants`. A TOML scene refuses ``defines`` (phong.inputs)."""
    path = Path(path)
    if path.suffix.lower() in SCENE_SUFFIXES:
        return xml_variants(path, axes, defines or {}, skip_unsupported)
    if defines:
        load_scene_file(path, defines)       # the loader's one line: a TOML scene takes no defines
    base = read_document(path)
    keys = _grid(axes)
    out = []
    for i, combo in enumerate(itertools.product(*(a.values for a in axes))):
        values = dict(zip(keys, combo, strict=True))
        doc = base
        for k, v in values.items():
            doc = apply(doc, k, v, path)
        try:
            scene = phong.parse_scene(doc, path)
        except SceneError as e:
            raise SceneError(path, e.key, f"{e.detail} (variant {describe(values)})") from None
        out.append(Variant(i, values, doc, scene))
    return out


# --------------------------------------------------------------------------- a Mitsuba XML scene

def _define(value) -> str:
    """A --vary value as Mitsuba's ``-D`` text: true / false, a list as "a, b, c"."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return ", ".join(_define(v) for v in value)
    return str(value)


def xml_defaults(files) -> list[str]:
    """The ``<default name=...>`` of the files Mitsuba read for a scene (the file and its includes),
    each once: the keys an XML scene's study can vary. Names only: Mitsuba resolved their use."""
    names = []
    for f in files:
        for _, element in ET.iterparse(str(f)):
            if element.tag == "default" and element.get("name"):
                names.append(element.get("name"))
    return list(dict.fromkeys(names))


def xml_variants(path: Path, axes: list[Axis], defines: dict, skip_unsupported: bool) -> list[Variant]:
    """Every variant of a Mitsuba XML scene's grid (module docstring): the file loaded with the
    ``-D`` defines and each variant's values. ``Variant.document``: the format, the defines and the
    SHA-256 of every file Mitsuba read (what a kept variant is keyed by)."""
    state, _ = xml_scene.parse(path, defines)          # the file's own errors first, with the -D given
    files = [Path(str(f)) for f in state.files]
    names = xml_defaults(files)
    keys = _grid(axes)
    for key in keys:
        if key not in names:
            have = ", ".join(names) if names else "none"
            raise CliError(f"--vary {key}: {path} is a Mitsuba XML scene; a study varies its <default> parameters "
                           f"(the -D keys), and {key!r} is not one of them (it has: {have})")
        if key in defines:
            raise CliError(f"--vary {key}: also given as -D {key}=...; give it once")
    digests = {str(f): file_digest(f) for f in files}
    out = []
    for i, combo in enumerate(itertools.product(*(a.values for a in axes))):
        values = dict(zip(keys, combo, strict=True))
        these = {**defines, **{k: _define(v) for k, v in values.items()}}
        try:
            scene = xml_scene.load_xml(path, these, skip_unsupported)
        except SceneError as e:
            raise SceneError(path, e.key, f"{e.detail} (variant {describe(values)})") from None
        doc = {"format": "mitsuba-xml", "defines": dict(sorted(these.items())), "files": digests}
        out.append(Variant(i, values, doc, scene))
    return out
