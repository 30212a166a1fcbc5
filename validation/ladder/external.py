"""Other renderers on the ladder: an image another renderer made of the same scene, measured as the
ladder's native rungs are.

    phong-validate run SCENE --image LABEL=PATH.exr --renderer LABEL=module:function

Sources (both may be repeated; LABEL: a letter or digit, then letters, digits, '.', '_' or '-', not
ending with '.' or '-': it names the render's files, ``external_<label>.exr``, so it is a plain name
of validation.names, and a label that is not one is refused, exit status 2):

- ``--image LABEL=PATH``: an OpenEXR file of the scene's resolution holding linear radiance
  (W m^-2 sr^-1, the box-filtered pixel average Mitsuba's ``hdrfilm`` records) in channels R, G, B
  (an A channel is ignored; half or full float). ``{scene}`` in PATH stands for each scene's name
  as its report folder spells it (``renders/{scene}.exr``), so one option serves a run of many
  scenes; a PATH without ``{scene}`` needs a run of exactly one scene.
- ``--renderer LABEL=module:function``: a Python callable ``function(scene, width, height)`` that
  returns a numpy float32 array (height, width, 3) of the same radiance; ``scene`` is the loaded
  :class:`phong.Scene`. It is imported before anything renders and called once per scene (its wall
  time is reported). ``validation.perf.llvmpipe:render`` is one: Mesa's OpenGL rasterizer.

Every image is checked before it is measured; anything else is bad input (exit status 2, one line
naming the file or the callable and what is wrong): a file that is missing or not an EXR, a
missing R, G or B channel, a size other than the scene's, NaN or Inf, negative values; a callable
that cannot be imported, raises, or returns something other than float32 (H, W, 3).

Each image becomes an :class:`ExternalRung` (a ladder rung with a label and a source), measured
as the native rungs are (validation.ladder.divergence.measure):

- ``vs_base`` (also given as ``vs_native``): against step 4, native Phong shading with the physical
  model: how far the other renderer is from this one;
- ``vs_truth``: against step 1, the truth, with HDR-FLIP;
- ``noise_test`` (also ``agreement``): the agreement test of step 4 (validation.measure.agreement),
  against step 3, Mitsuba with the phong BRDF and direct light only, within its Monte Carlo noise;

over the whole image and the regions of step 4's buffers (the ``shadow`` region included), with
the same false-colour maps. The agreement must pass only with ``--must-pass all``; otherwise it is
reported and leaves the scene's verdict alone (an image of another renderer is not this one's).
"""
from __future__ import annotations

import importlib
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from validation.errors import CliError, HarnessError
from validation.ladder import divergence
from validation.ladder.divergence import Render, Rung
from validation.measure.agreement import z_map
from validation.names import is_folder_name

__all__ = ["Source", "ExternalRung", "ExternalError", "parse_image", "parse_renderer", "check_sources",
           "image_path", "load_image", "check_array", "call_renderer", "measure", "resolve", "LABEL", "SCENE_FIELD"]

LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,39}")
SCENE_FIELD = "{scene}"
EXR_MAGIC = b"\x76\x2f\x31\x01"
BASE = "native_phong"          # vs_base / vs_native
NOISE_BASE = "phong_brdf"      # the agreement test's reference (step 3)


class ExternalError(HarnessError):
    """An external image or renderer that cannot be used (exit status 2)."""


@dataclass(frozen=True)
class Source:
    """One ``--image`` or ``--renderer`` option."""
    label: str
    kind: str                   # "image" | "renderer"
    spec: str                   # the PATH (maybe with {scene}) or module:function

    @property
    def option(self) -> str:
        return f"--{self.kind} {self.label}={self.spec}"

    @property
    def render_id(self) -> str:
        return f"external_{self.label}"


def _split(text: str, kind: str) -> tuple[str, str]:
    label, sep, spec = text.partition("=")
    what = "PATH.exr" if kind == "image" else "module:function"
    if not sep or not spec:
        raise CliError(f"--{kind} {text}: expected LABEL={what}")
    if not (LABEL.fullmatch(label) and is_folder_name(label)):     # it names the render's files
        raise CliError(f"--{kind} {text}: the label {label!r} must be 1-40 letters, digits, '.', '_' or '-', "
                       f"starting with a letter or digit, not ending with '.' or '-'")
    return label, spec


def parse_image(text: str) -> Source:
    """``LABEL=PATH`` of ``--image``."""
    label, spec = _split(text, "image")
    return Source(label, "image", spec)


def parse_renderer(text: str) -> Source:
    """``LABEL=module:function`` of ``--renderer``."""
    label, spec = _split(text, "renderer")
    module, sep, name = spec.partition(":")
    if not sep or not module or not name:
        raise CliError(f"--renderer {text}: expected LABEL=module:function, e.g. "
                       f"llvmpipe=validation.perf.llvmpipe:render")
    return Source(label, "renderer", spec)


def resolve(source: Source):
    """The callable of a ``--renderer`` (CliError when it cannot be imported or is not callable)."""
    module, _, name = source.spec.partition(":")
    try:
        obj = importlib.import_module(module)
    except Exception as e:  # noqa: BLE001 - any failure to import is the option's fault, in one line
        raise CliError(f"{source.option}: cannot import {module} ({type(e).__name__}: {e})") from None
    for part in name.split("."):
        if not hasattr(obj, part):
            raise CliError(f"{source.option}: {module} has no {name!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise CliError(f"{source.option}: {module}:{name} is a {type(obj).__name__}, not a callable")
    return obj


def image_path(source: Source, slug: str) -> Path:
    """The file of an ``--image`` for the scene whose report folder is ``slug``."""
    return Path(source.spec.replace(SCENE_FIELD, slug))


def check_sources(sources, scenes) -> dict:
    """Everything that can be checked before anything renders: distinct labels, an ``--image``
    without {scene} only for a run of one scene, every image file read and checked for every
    scene, every renderer imported. Returns {"images": {(slug, label): (array, path)},
    "renderers": {label: callable}}."""
    seen = {}
    for s in sources:
        if s.label in seen:
            raise CliError(f"{s.option}: the label {s.label!r} is already used by {seen[s.label].option}")
        seen[s.label] = s
    images, renderers = {}, {}
    for s in sources:
        if s.kind == "renderer":
            renderers[s.label] = resolve(s)
            continue
        if SCENE_FIELD not in s.spec and len(scenes) > 1:
            raise CliError(f"{s.option}: one image for {len(scenes)} scenes; write {SCENE_FIELD} in the path "
                           f"(e.g. renders/{SCENE_FIELD}.exr) to name each scene's image, or run one scene")
        for item in scenes:
            path = image_path(s, item.slug)
            cam = item.scene.camera
            images[item.slug, s.label] = (load_image(path, cam.width, cam.height, s), path)
    return {"images": images, "renderers": renderers}


# --------------------------------------------------------------------------- checking images

def _first(mask: np.ndarray) -> str:
    y, x = np.argwhere(mask)[0][:2]
    return f"x = {int(x)}, y = {int(y)}"


def _pixels(n: int) -> str:
    return "1 pixel holds" if n == 1 else f"{n} pixels hold"


def _values(a: np.ndarray, where: str) -> np.ndarray:
    """NaN / Inf and negative values refused; ``where`` begins the message."""
    bad = ~np.isfinite(a)
    if bad.any():
        px = bad.any(axis=-1)
        raise ExternalError(f"{where}: {_pixels(int(px.sum()))} NaN or Inf (the first at {_first(px)}); "
                            f"expected finite radiance")
    neg = a < 0
    if neg.any():
        px = neg.any(axis=-1)
        raise ExternalError(f"{where}: {_pixels(int(px.sum()))} negative values (down to {float(a.min()):.6g}, "
                            f"the first at {_first(px)}); expected radiance >= 0")
    return a


def load_image(path, width: int, height: int, source: Source | None = None) -> np.ndarray:
    """The (H, W, 3) float32 radiance of an EXR file, checked (module docstring); ExternalError names
    the file and what is wrong."""
    path = Path(path)
    where = f"{path}" + (f" ({source.option})" if source else "")
    if not path.is_file():
        raise ExternalError(f"{where}: no such file" + ("" if path.parent.is_dir() else f" (no folder {path.parent})"))
    with open(path, "rb") as f:
        head = f.read(4)
    if head != EXR_MAGIC:
        raise ExternalError(f"{where}: not an OpenEXR file (it starts with {head!r}, an EXR with {EXR_MAGIC!r})")
    import OpenEXR
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {name: np.asarray(c.pixels) for name, c in f.channels().items()}
    except Exception as e:  # noqa: BLE001 - OpenEXR raises RuntimeError / OSError variants
        raise ExternalError(f"{where}: cannot read the EXR ({e})") from None
    missing = [c for c in "RGB" if c not in channels]
    if missing:
        has = ", ".join(sorted(channels)) or "none"
        raise ExternalError(f"{where}: no channel {', '.join(missing)} (it has {has}); "
                            f"expected R, G, B (and optionally A) of linear radiance")
    for c in "RGB":
        if channels[c].dtype.kind != "f":
            raise ExternalError(f"{where}: channel {c} holds {channels[c].dtype} integers; "
                                f"expected half or float radiance")
    shape = channels["R"].shape
    if shape != (height, width):
        raise ExternalError(f"{where}: {shape[1]} x {shape[0]} pixels; the scene is {width} x {height}")
    a = np.stack([channels[c].astype(np.float32) for c in "RGB"], axis=-1)
    return np.ascontiguousarray(_values(a, where))


def check_array(image, where: str, width: int, height: int) -> np.ndarray:
    """A callable's result: a numpy float32 (height, width, 3) of finite, non-negative radiance."""
    if not isinstance(image, np.ndarray):
        raise ExternalError(f"{where}: returned a {type(image).__name__}; expected a numpy float32 array "
                            f"({height}, {width}, 3)")
    if image.dtype != np.float32:
        raise ExternalError(f"{where}: returned {image.dtype} values; expected float32")
    if image.shape != (height, width, 3):
        raise ExternalError(f"{where}: returned shape {tuple(image.shape)}; expected ({height}, {width}, 3)")
    return np.ascontiguousarray(_values(image, where))


def call_renderer(source: Source, fn, scene) -> tuple[np.ndarray, float]:
    """(checked image, wall seconds) of one call ``fn(scene, width, height)``."""
    cam = scene.camera
    where = f"{source.option}" + (f" (scene {scene.path})" if scene.path else f" (scene {scene.name})")
    t0 = time.perf_counter()
    try:
        image = fn(scene, cam.width, cam.height)
    except HarnessError as e:        # the renderer's own clear message (a missing library, say)
        raise ExternalError(f"{where}: {e}") from None
    except Exception as e:  # noqa: BLE001 - another renderer's failure is bad input here, in one line
        raise ExternalError(f"{where}: raised {type(e).__name__}: {e}") from None
    seconds = time.perf_counter() - t0
    return check_array(image, where, cam.width, cam.height), seconds


# --------------------------------------------------------------------------- measuring

@dataclass
class ExternalRung(Rung):
    """A rung of another renderer's image (module docstring): a ladder rung plus where it came from."""
    label: str = ""
    kind: str = ""                  # "image" | "renderer"
    source: str = ""                # the option as given
    file: str | None = None         # the EXR read (images)
    must_pass: bool = False
    seconds: float | None = None    # a renderer's wall time for its one call

    @property
    def verdict(self) -> str:
        return (self.noise_test or {}).get("verdict", "untested")

    def as_dict(self) -> dict:
        return {**super().as_dict(), "label": self.label, "kind": self.kind, "source": self.source,
                "file": self.file, "vs_native": self.vs_base, "agreement": self.noise_test,
                "verdict": self.verdict, "must_pass": self.must_pass, "seconds": self.seconds}


def measure(lad, source: Source, image: np.ndarray, file=None, seconds=None, must_pass: bool = False) -> ExternalRung:
    """Add ``image`` to the ladder ``lad`` as the render ``external_<label>`` and measure it."""
    rid = source.render_id
    meta = {"kind": "external", "source": source.option, "origin": source.kind,
            "file": str(file) if file is not None else None}
    render = Render(rid, f"external · {source.label}", "external", image, None, float(seconds or 0.0), meta)
    lad.renders[rid] = render
    r = lad.renders
    fg = np.asarray(lad.buffers["object"]) >= 0
    level = divergence.truth_level(r["truth"].image, fg)
    extra = {"shadow": lad.regions["shadow"]} if "shadow" in lad.regions else {}
    what = "an image file" if source.kind == "image" else f"the callable {source.spec}"
    rung = ExternalRung(
        "external", rid, f"{source.label}: {what}", "the renderer: native -> " + source.label,
        "another renderer's image against native Phong shading (physical model)", rid, BASE,
        "noise" if must_pass else "gap", label=source.label, kind=source.kind, source=source.option,
        file=str(file) if file is not None else None, must_pass=must_pass, seconds=seconds)
    rung.vs_base, rung.maps["base"], _ = divergence.measure(render, r[BASE], lad.buffers, extra, level, flip=False)
    rung.vs_truth, rung.maps["truth"], _ = divergence.measure(render, r["truth"], lad.buffers, extra, level)
    p3 = r[NOISE_BASE]
    rung.maps["z"] = z_map(image, p3.image, p3.stderr).max(axis=2).astype(np.float32)
    rung.noise_test = divergence.noise_test(render, r[NOISE_BASE], lad.buffers)
    rung.note = (f"agreement: against step 3 (Mitsuba, phong BRDF, direct light) within its noise; "
                 f"{'must pass (--must-pass all)' if must_pass else 'reported, not required'}")
    lad.external.append(rung)
    return rung
