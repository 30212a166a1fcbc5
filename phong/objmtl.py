"""OBJ + MTL: a mesh file's own materials, per face group, as the Phong model's coefficients.

trimesh reads the OBJ (CRLF, tabs, negative indices, quads and n-gons, ``g`` / ``o`` / ``s`` /
``usemtl`` groups) and groups its faces by material; the MTL's numbers are read with trimesh's
own MTL parser (``trimesh.exchange.obj.parse_mtl``, full float precision). The keys:

==========  ==================================================================================
``Kd``      kd, the diffuse coefficient (linear RGB)
``Ks``      ks, the specular coefficient
``Ns``      alpha, the Phong exponent (clamped to [0, phong.scene.MAX_EXPONENT])
``Ka``      ka, the ambient coefficient (default: kd, as for any material)
``Ke``      emitted radiance, W/m^2/sr: faces with Ke > 0 become an area light (see below)
``d``       opacity: read; below 1 it is named in a warning and ignored (no transparency)
``illum``   read; every model is taken as illum 2 (Phong), others named in a warning
``map_Kd``  a texture of kd (sRGB), relative to the MTL file
``map_Ks``  a texture of ks (sRGB)
``map_Ns``  an exponent map (a grey map, raw): alpha = Ns g at a texel of grey g, the range [0, Ns]
==========  ==================================================================================

Other keys (``Ni``, ``Tf``, ``Tr``, ``bump``, ...) are named in a warning and ignored. The
material's truth is the harness's ``phong`` BSDF with those coefficients (f = kd / pi + ks
(alpha + 2) / (2 pi) max(0, r . b)^alpha), which conserves energy only when kd + ks <= 1: a
material with max(Kd + Ks) > 1 gets a warning.

Emission: the faces of a material with Ke > 0 are replaced by a rectangular area light of
radiance Ke: the plane of the faces (least squares), the side their winding faces, and the
rectangle bounding them in the light's frame (phong.geometry.frame). That is exact for a
rectangle aligned with the frame (the Cornell boxes' lights) and an approximation otherwise
(named in a warning); faces that do not lie on a plane are not a light (warning).

A missing MTL, a material the MTL does not define or a missing texture: a one-line warning naming
the file, and the grey default material (kd = 0.5, no specular) or no texture.
"""
from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .scene import MAX_EXPONENT, Color

KNOWN = {"name", "kd", "ks", "ka", "ns", "ke", "d", "illum", "map_kd", "map_ks", "map_ns", "diffuse", "ambient",
         "specular", "glossiness", "image", "newmtl"}
GREY = (0.5, 0.5, 0.5)


@dataclass(frozen=True)
class MtlMaterial:
    """One ``newmtl`` of an MTL file, as read."""
    name: str
    kd: Color = GREY
    ks: Color = (0.0, 0.0, 0.0)
    ns: float = 1.0
    ka: Color | None = None
    ke: Color = (0.0, 0.0, 0.0)
    d: float = 1.0
    illum: int = 2
    map_kd: Path | None = None
    map_ks: Path | None = None
    map_ns: Path | None = None
    ignored: tuple[str, ...] = ()


def _stamp(path: Path) -> tuple:
    st = os.stat(path)
    return str(path.resolve()), st.st_size, st.st_mtime_ns


def scene_parts(path) -> list[tuple[str, object]]:
    """[(material name, trimesh.Trimesh)] of an OBJ's faces grouped by material (the material
    name "" for faces with none), in the file's order; cached by the file's stamp."""
    return _parts(*_stamp(Path(path)))


def load(path, force: str):
    """trimesh.load of a mesh file. An OBJ is first normalized where trimesh would misread it
    (:func:`normalized_obj`); a file that needs nothing is read as it is."""
    import trimesh
    path = Path(path)
    if path.suffix.lower() == ".obj":
        data = path.read_bytes()
        fixed = normalized_obj(data)
        if fixed is not data:
            resolver = trimesh.resolvers.FilePathResolver(str(path))
            return trimesh.load(io.BytesIO(fixed), file_type="obj", resolver=resolver, force=force, process=True)
    return trimesh.load(str(path), force=force, process=True)


_FACE = re.compile(rb"^([ \t]*f[ \t]+)(.*?)([ \t]*\r?)$", re.MULTILINE)
_COUNTED = re.compile(rb"^[ \t]*(v|vt|vn)[ \t]", re.MULTILINE)


def normalized_obj(data: bytes) -> bytes:
    """The OBJ text with what trimesh misreads rewritten (``data`` itself when there is none):

    - tabs between words become spaces (trimesh's patterns expect a space after ``v``: a
      tab-separated vertex would be skipped and every index after it shifted);
    - negative (relative) indices become absolute ones: ``f -4 -3 -2 -1`` names the last four
      vertices read *before that line*, which trimesh resolves against the whole file's count.

    This only renames what the file says; trimesh still parses it."""
    out = data.replace(b"\t", b" ") if b"\t" in data else data
    if not re.search(rb"^[ \t]*f[ \t]+[^\r\n]*-\d", out, flags=re.MULTILINE):
        return out
    counts = {b"v": 0, b"vt": 0, b"vn": 0}
    events = sorted([(m.start(), "count", m.group(1)) for m in _COUNTED.finditer(out)]
                    + [(m.start(), "face", m) for m in _FACE.finditer(out)], key=lambda e: e[0])
    pieces, last = [], 0
    for _, kind, x in events:
        if kind == "count":
            counts[x] += 1
            continue
        corners = []
        for corner in x.group(2).split():
            refs = corner.split(b"/")
            for k, key in enumerate((b"v", b"vt", b"vn")[:len(refs)]):
                if refs[k].startswith(b"-") and refs[k][1:].isdigit():
                    refs[k] = str(counts[key] + 1 - int(refs[k][1:])).encode()
            corners.append(b"/".join(refs))
        pieces += [out[last:x.start()], x.group(1), b" ".join(corners), x.group(3)]
        last = x.end()
    pieces.append(out[last:])
    return b"".join(pieces)


@lru_cache(maxsize=16)
def _parts(path: str, size: int, mtime: int):
    import trimesh
    loaded = load(path, "scene")
    out: dict[str, list] = {}
    for g in loaded.dump(concatenate=False):     # each placed by its node's world transform
        if not isinstance(g, trimesh.Trimesh) or len(g.faces) == 0:
            continue
        material = getattr(g.visual, "material", None)
        out.setdefault(getattr(material, "name", None) or "", []).append(g)
    return [(name, gs[0] if len(gs) == 1 else trimesh.util.concatenate(gs)) for name, gs in out.items()]


def mtllibs(obj_path: Path) -> list[Path]:
    """The MTL files an OBJ names (``mtllib`` lines), relative to the OBJ."""
    text = obj_path.read_bytes().decode("utf-8", errors="replace")
    names = re.findall(r"^[ \t]*mtllib[ \t]+(.+?)[ \t]*\r?$", text, flags=re.MULTILINE)
    return [obj_path.parent / n for n in names]


def read_materials(obj_path, warn) -> dict[str, MtlMaterial]:
    """The materials of an OBJ's MTL files, by name; ``warn(message)`` for what is missing or ignored."""
    from trimesh.exchange.obj import parse_mtl
    obj_path = Path(obj_path)
    out: dict[str, MtlMaterial] = {}
    for mtl in mtllibs(obj_path):
        try:
            text = mtl.read_bytes()
        except OSError:
            warn(f"{mtl}: MTL file not found (named by {obj_path.name}); its materials are grey")
            continue
        # comments off first: trimesh would drop a whole "Ka 0.78 0.78 0.78 # White" line
        uncommented = re.sub(rb"#[^\r\n]*", b"", text)
        for name, raw in parse_mtl(uncommented, resolver=_NoFiles()).items():
            out[name] = _material(name, raw, mtl, uncommented, warn)
        ignored = sorted({k for m in out.values() for k in m.ignored})
        if ignored:
            warn(f"{mtl}: ignored MTL keys {', '.join(ignored)} (the Phong model reads Ka Kd Ks Ns Ke d illum "
                 "map_Kd map_Ks map_Ns)")
    return out


class _NoFiles:
    """A trimesh resolver that refuses every file: the textures are read by phong.textures."""

    def get(self, name):
        raise FileNotFoundError(name)


def _rgb(v, default) -> Color:
    try:
        x = [float(c) for c in (v if isinstance(v, (list, tuple)) else [v])]
    except (TypeError, ValueError):
        return default
    if len(x) == 1:
        x = x * 3
    if len(x) < 3 or not all(np.isfinite(x)):
        return default
    return tuple(max(0.0, c) for c in x[:3])


def _number(v, default) -> float:
    try:
        x = float(v[0] if isinstance(v, (list, tuple)) else v)
    except (TypeError, ValueError, IndexError):
        return default
    return x if np.isfinite(x) else default


def _map(text: bytes, material: str, key: str, mtl: Path) -> Path | None:
    """The file of ``key`` (map_Kd ...) in material ``material`` of the MTL text (the last word of
    its line: options such as ``-s 1 1 1`` come first), relative to the MTL."""
    block = re.split(rb"^[ \t]*newmtl[ \t]+", text, flags=re.MULTILINE)
    for b in block[1:]:
        head, _, body = b.partition(b"\n")
        if head.strip().decode("utf-8", errors="replace") != material:
            continue
        m = re.search(rb"^[ \t]*" + key.encode() + rb"[ \t]+(.+?)[ \t]*\r?$", body, flags=re.MULTILINE | re.IGNORECASE)
        if m:
            return mtl.parent / m.group(1).decode("utf-8", errors="replace").split()[-1]
    return None


def _material(name: str, raw: dict, mtl: Path, text: bytes, warn) -> MtlMaterial:
    kd = _rgb(raw.get("kd"), GREY)
    ks = _rgb(raw.get("ks"), (0.0, 0.0, 0.0))
    ns = min(max(_number(raw.get("ns"), 1.0), 0.0), MAX_EXPONENT)
    ka = _rgb(raw["ka"], None) if "ka" in raw else None
    ke = _rgb(raw.get("ke"), (0.0, 0.0, 0.0))
    d = _number(raw.get("d"), 1.0)
    illum = int(_number(raw.get("illum"), 2))
    ignored = sorted(k for k in raw if k not in KNOWN)
    if d < 1.0:
        warn(f"{mtl}: material {name!r}: d = {d:g} (transparency) ignored: drawn opaque")
    if illum not in (0, 1, 2):
        warn(f"{mtl}: material {name!r}: illum {illum} taken as illum 2 (Phong; no mirror, glass or ray tracing)")
    if max(a + b for a, b in zip(kd, ks, strict=True)) > 1.0:
        warn(f"{mtl}: material {name!r}: Kd + Ks > 1 reflects more light than it receives (not energy conserving)")
    maps = {}
    for key in ("map_Kd", "map_Ks", "map_Ns"):
        f = _map(text, name, key, mtl)
        if f is None:
            continue
        if not f.is_file():
            warn(f"{f}: texture file not found ({key} of material {name!r} in {mtl.name}); no texture")
        else:
            maps[key.lower()] = f
    return MtlMaterial(name, kd, ks, ns, ka, ke, d, illum, maps.get("map_kd"), maps.get("map_ks"), maps.get("map_ns"),
                       tuple(ignored))
