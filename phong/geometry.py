"""Geometry: primitives and mesh files as indexed triangle meshes in world space, with vertex normals.

Every object becomes a :class:`Mesh` (float64 positions and unit vertex normals, int32 faces).
The Mitsuba side of the harness builds its meshes from these very arrays, so both renderers
see the same triangles.

Primitives (local frame, then the object's ``center``, then its transform):

- sphere: icosphere of ``subdivisions`` (20 * 4^s triangles) and ``radius``;
- plane: a ``size = [w, h]`` rectangle facing ``normal``, a (2^s x 2^s)-quad grid; its in-plane axes
  are :func:`frame` (normal), w along the first, h along the second (as area lights);
- box: ``size = [x, y, z]``, each face a (2^s x 2^s)-quad grid with its own vertices;
- cylinder: ``radius``, ``height`` along +y, 8 * 2^s sections, capped, caps with their own vertices;
- torus: ``major_radius`` R in the xz plane, ``minor_radius`` r, 8 * 2^s x 4 * 2^s sections;
- mesh: any file trimesh reads, path relative to the scene file; its zero-area triangles are dropped
  (:func:`drop_degenerate`); ``part`` takes only the faces of one material (phong.objmtl); its
  triangles and vertices are put in a space-filling curve's order (:func:`spatial_order`: a file's
  own order can cost a frame half its time in cache misses).

A textured object also gets texture coordinates (``Mesh.uv``): a mesh file's own, the
primitives' parametrizations of phong.uv, its vertices split at uv seams.

Normals: ``smooth`` is the area-weighted average of the faces around a vertex (n_v = normalize(
sum_f A_f n_f)); ``face`` gives every triangle its own vertices with the face normal; ``analytic``
is the exact surface normal of the primitive at each vertex (the lecture's parametric normals).
Transforms move normals with the inverse transpose. Transform = T(translate) R(axis, angle) S(scale).

:func:`scene_geometry` caches the concatenated meshes by content (the scene and each mesh file's
size and times), so the renderer and the harness share one tessellation per scene state.
"""
from __future__ import annotations

import math
import os
import weakref
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError, cKDTree

from . import objmtl
from . import uv as uvmap
from .scene import Object, Scene, SceneError, Transform


@dataclass(frozen=True, eq=False)
class Mesh:
    positions: np.ndarray   # (V, 3) float64, world space
    normals: np.ndarray     # (V, 3) float64, unit
    faces: np.ndarray       # (F, 3) int32
    closed: bool = False    # watertight: back faces can never be seen from outside
    uv: np.ndarray | None = None   # (V, 2) float64 texture coordinates, (0, 0) the image's top-left; textured only


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """All objects concatenated: what the rasterizer consumes."""
    meshes: tuple[Mesh, ...]
    positions: np.ndarray     # (V, 3)
    normals: np.ndarray       # (V, 3)
    faces: np.ndarray         # (F, 3) int32
    face_object: np.ndarray   # (F,) int32: the object each triangle belongs to
    uv: np.ndarray | None = None   # (V, 2): the meshes' uv (zeros for a mesh without), None when none has any

    @property
    def triangle_count(self) -> int:
        return int(self.faces.shape[0])


# --------------------------------------------------------------------------- frames & transforms

def frame(n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An orthonormal basis (tangent, bitangent, n) around the unit vector n (Duff et al. 2017, as
    Mitsuba's ``coordinate_system``); planes and area lights use it, so both renderers agree on them."""
    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    sign = math.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    tangent = np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    bitangent = np.array([b, sign + n[1] * n[1] * a, -n[1]])
    return tangent, bitangent, n


def rotation(axis, angle_deg: float) -> np.ndarray:
    """3x3 rotation about a unit axis by angle degrees (Rodrigues)."""
    x, y, z = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    th = math.radians(angle_deg)
    c, s, C = math.cos(th), math.sin(th), 1.0 - math.cos(th)
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


def matrix(transform: Transform) -> np.ndarray:
    """4x4 matrix of T(translate) R(axis, angle) S(scale)."""
    m = np.eye(4)
    m[:3, :3] = rotation(transform.axis, transform.angle) @ np.diag(transform.scale)
    m[:3, 3] = transform.translate
    return m


def transform_points(positions, m: np.ndarray) -> np.ndarray:
    """Positions (N, 3) moved by the 4x4 matrix m."""
    return positions @ m[:3, :3].T + m[:3, 3]


def transform_normals(normals, m: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) moved by the inverse transpose of m's linear part, so that they stay
    perpendicular to the moved surface under non-uniform scale."""
    return normalize_rows(normals @ np.linalg.inv(m[:3, :3]))  # (M^-T n) as row vectors


def normalize_rows(v: np.ndarray, fallback=None) -> np.ndarray:
    """Unit rows; a zero row becomes ``fallback`` (or stays zero), never NaN."""
    length = np.linalg.norm(v, axis=1, keepdims=True)
    ok = length > 1e-30
    out = np.where(ok, v / np.where(ok, length, 1.0), 0.0)
    if fallback is not None:
        out = np.where(ok, out, fallback)
    return out


def unit_face_normals(positions, faces) -> np.ndarray:
    p = positions[faces]
    return normalize_rows(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))


def smooth_normals(positions, faces) -> np.ndarray:
    """Area-weighted vertex normals: the unnormalized cross product is 2 A n_f."""
    p = positions[faces]
    weighted = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    acc = np.zeros_like(positions)
    for k in range(3):  # three vectorized scatters, one per triangle corner
        np.add.at(acc, faces[:, k], weighted)
    return normalize_rows(acc)


def welded_smooth_normals(p, f):
    """Area-weighted vertex normals over the mesh welded by position: a mesh file split at its uv
    seams gets the normals it would have without them."""
    unique, inverse = np.unique(p, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    return smooth_normals(unique, inverse[f])[inverse]


def unshare(positions, faces):
    """Every triangle gets its own three vertices (for face normals)."""
    p = positions[faces].reshape(-1, 3)
    f = np.arange(p.shape[0], dtype=np.int32).reshape(-1, 3)
    return p, f


# --------------------------------------------------------------------------- primitives
# Each returns (positions, faces, analytic normals) in the local frame, centred at the origin.

def _grid(nu: int, nv: int):
    """Vertices (u, v) in [0, 1]^2 of an nu x nv quad grid and its counter-clockwise triangles."""
    u, v = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="xy")
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nv + 1, nu + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return u.ravel(), v.ravel(), faces.astype(np.int32)


def _rect(center, tangent, bitangent, n, w, h, level):
    u, v, faces = _grid(2 ** level, 2 ** level)
    p = center + np.outer(u - 0.5, tangent) * w + np.outer(v - 0.5, bitangent) * h
    if np.dot(np.cross(tangent, bitangent), n) < 0:
        faces = faces[:, ::-1]
    return p, faces, np.tile(n, (p.shape[0], 1))


def sphere(radius, level):
    m = trimesh.creation.icosphere(subdivisions=level, radius=1.0)
    n = normalize_rows(np.asarray(m.vertices, dtype=np.float64))
    return n * radius, np.asarray(m.faces, dtype=np.int32), n


def plane(normal, size, level):
    tangent, bitangent, n = frame(normal)
    return _rect(np.zeros(3), tangent, bitangent, n, size[0], size[1], level)


def box(size, level):
    parts = []
    ext = np.asarray(size, dtype=np.float64) / 2
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            tangent, bitangent = np.roll(np.eye(3), -1, 0)[axis], np.roll(np.eye(3), -2, 0)[axis]
            w, h = 2 * ext[(axis + 1) % 3], 2 * ext[(axis + 2) % 3]
            parts.append(_rect(n * ext, tangent, bitangent, n, w, h, level))
    return _concat(parts)


def cylinder(radius, height, level):
    sections = 8 * 2 ** level
    u, v, faces = _grid(sections, 1)
    faces = np.where(faces % (sections + 1) == sections, faces - sections, faces)  # weld the seam
    phi = 2 * np.pi * u
    ring = np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], -1)
    side = (ring * radius + np.outer(v - 0.5, [0, height, 0]), faces, ring)
    parts = [side]
    for sign in (-1.0, 1.0):
        k = np.arange(sections)
        rim = np.stack([np.sin(2 * np.pi * k / sections), np.zeros(sections), np.cos(2 * np.pi * k / sections)], -1)
        p = np.vstack([[0, 0, 0], rim * radius]) + [0, sign * height / 2, 0]
        f = np.stack([np.zeros(sections), 1 + k, 1 + (k + 1) % sections], -1).astype(np.int32)
        if sign < 0:
            f = f[:, ::-1]
        parts.append((p, f, np.tile([0, sign, 0], (p.shape[0], 1))))
    return _concat(parts)


def torus(major, minor, level):
    m = trimesh.creation.torus(major, minor, major_sections=8 * 2 ** level, minor_sections=4 * 2 ** level)
    p = np.asarray(m.vertices, dtype=np.float64)
    # trimesh builds it around z; our convention is the xz plane (axis +y)
    p = p[:, [0, 2, 1]] * [1, 1, -1]
    faces = np.asarray(m.faces, dtype=np.int32)
    ring = p * [1, 0, 1]
    core = normalize_rows(ring) * major
    n = normalize_rows(p - core)
    return p, faces, n


def _concat(parts):
    ps, fs, ns, offset = [], [], [], 0
    for p, f, n in parts:
        ps.append(p)
        fs.append(f + offset)
        ns.append(n)
        offset += p.shape[0]
    return np.vstack(ps), np.vstack(fs).astype(np.int32), np.vstack(ns)


# --------------------------------------------------------------------------- objects

def _primitive(obj: Object):
    s = obj.subdivisions
    if obj.shape == "sphere":
        return sphere(obj.radius, s)
    if obj.shape == "plane":
        return plane(obj.normal, obj.size, s)
    if obj.shape == "box":
        return box(obj.size, s)
    if obj.shape == "cylinder":
        return cylinder(obj.radius, obj.height, s)
    if obj.shape == "torus":
        return torus(obj.major_radius, obj.minor_radius, s)
    raise ValueError(obj.shape)


def load_mesh_file(path, file_for_errors, key) -> tuple[np.ndarray, np.ndarray]:
    """(positions, faces) of a mesh file (see :func:`load_mesh_file_uv`)."""
    p, f, _ = load_mesh_file_uv(path, file_for_errors, key)
    return p, f


def load_mesh_file_uv(path, file_for_errors, key, part=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(positions, faces, uv or None) of a mesh file read by trimesh (only the faces of material
    ``part``, phong.objmtl, when given); uv as (u, 1 - v), v = 0 at the image's top (trimesh's
    v = 0 is its bottom), as Mitsuba's OBJ loader stores it."""
    try:
        if part is not None:
            m = dict(objmtl.scene_parts(path)).get(part)
            if m is None:
                raise SceneError(file_for_errors, key, f"mesh {path} has no faces of material {part!r}")
        else:
            m = objmtl.load(path, "mesh")
    except SceneError:
        raise
    except ImportError:
        # trimesh reaches for optional text-encoding packages when a file is not a mesh it knows
        raise SceneError(file_for_errors, key, f"cannot read mesh {path}: not a mesh file trimesh can parse") from None
    except Exception as e:  # noqa: BLE001 - trimesh raises many types for unreadable files
        raise SceneError(file_for_errors, key, f"cannot read mesh {path}: {e}") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise SceneError(file_for_errors, key, f"mesh {path} holds no triangles")
    p = np.asarray(m.vertices, dtype=np.float64)
    if not np.isfinite(p).all():
        raise SceneError(file_for_errors, key, f"mesh {path} has non-finite vertex positions")
    uv = getattr(m.visual, "uv", None)
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if uv.shape != (p.shape[0], 2) or not np.isfinite(uv).all():
            uv = None
        else:
            uv = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
    return p, np.asarray(m.faces, dtype=np.int32), uv


def object_mesh(obj: Object, scene_file=None, index: int = 0, uv: bool = False) -> Mesh:
    """One object as a world-space mesh with the normals it asks for; with ``uv`` (a textured
    material) also its texture coordinates (:mod:`phong.uv`), its vertices split where a seam
    gives one position two uv. An object whose arrays were given (a mesh Mitsuba loaded) is as given."""
    if obj.arrays is not None:
        return _given_mesh(obj)
    corner_uv = None
    if obj.shape == "mesh":
        p, f, vertex_uv = load_mesh_file_uv(obj.file, scene_file, f"object[{index}].file", obj.part)
        analytic = None
        f = drop_degenerate(p, f)
        if len(f) == 0:
            raise SceneError(scene_file, f"object[{index}].file", f"mesh {obj.file} holds only zero-area triangles")
        if uv:
            corner_uv = vertex_uv[f] if vertex_uv is not None else np.zeros((len(f), 3, 2))
    else:
        p, f, analytic = _primitive(obj)
        if uv:
            corner_uv = uvmap.primitive_uv(obj, p, f, analytic, frame(obj.normal)[:2])
        p = p + np.asarray(obj.center)
    m = matrix(obj.transform)
    closed = obj.shape in ("sphere", "box", "cylinder", "torus") or _watertight(p, f)
    if obj.normals == "face":
        p, f = unshare(p, f)
        p = transform_points(p, m)
        n = np.repeat(unit_face_normals(p, f), 3, axis=0)
        if corner_uv is not None:
            return Mesh(p, n, f.astype(np.int32), closed, corner_uv.reshape(-1, 2))
    elif obj.normals == "analytic":
        p, n = transform_points(p, m), transform_normals(analytic, m)
    else:
        p = transform_points(p, m)
        # a textured mesh file is split at its uv seams: average its normals across them
        n = welded_smooth_normals(p, f) if (corner_uv is not None and obj.shape == "mesh") \
            else smooth_normals(p, f)
    if corner_uv is not None:
        p, n, f, vertex_uv = uvmap.split_seams(p, n, f, corner_uv)
        if obj.shape == "mesh":
            p, n, f, vertex_uv = spatial_order(p, n, f, vertex_uv)
        return Mesh(p, n, f.astype(np.int32), closed, vertex_uv)
    if obj.shape == "mesh":
        p, n, f = spatial_order(p, n, f)
    return Mesh(p, n, f.astype(np.int32), closed)


def _given_mesh(obj: Object) -> Mesh:
    """A mesh given as world-space arrays (phong.scene.MeshArrays): its own vertex normals when it has
    them and the object asks for smooth normals, else the face normals."""
    a = obj.arrays
    p, f = np.asarray(a.positions, dtype=np.float64), np.asarray(a.faces, dtype=np.int32)
    closed = _watertight(p, f)
    if obj.normals == "face" or a.normals is None:
        p, f = unshare(p, f)
        return Mesh(p, np.repeat(unit_face_normals(p, f), 3, axis=0), f.astype(np.int32), closed)
    n = normalize_rows(np.asarray(a.normals, dtype=np.float64), smooth_normals(p, f))
    return Mesh(p, n, f, closed)


MORTON_BITS = 10   # per axis: a 1024^3 grid over the bounding box


def _spread(q):
    """The bits of ``q`` (uint64 < 2^10) two zeros apart, for a 3-d Morton code."""
    q = q & 0x3FF
    q = (q | (q << 16)) & 0x030000FF
    q = (q | (q << 8)) & 0x0300F00F
    q = (q | (q << 4)) & 0x030C30C3
    return (q | (q << 2)) & 0x09249249


def spatial_order(p, n, f, *per_vertex):
    """The mesh with its triangles along a Z-order (Morton) curve of their centroids and its
    vertices numbered by first use: neighbours in the image are neighbours in memory, so a
    frame's gathers hit the cache whatever order the file had. The same positions and normals
    (only their order changes; ``per_vertex`` arrays, texture coordinates, follow the vertices):
    every triangle is the same bits. The sort is stable: triangles with one centroid (duplicates)
    keep their order, and so their depth-test ties."""
    if len(f) < 2:
        return (p, n, f, *per_vertex)
    c = p[f].mean(axis=1)
    lo, hi = c.min(axis=0), c.max(axis=0)
    scale = (2 ** MORTON_BITS - 1) / np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(((c - lo) * scale).astype(np.int64), 0, 2 ** MORTON_BITS - 1).astype(np.uint64)
    code = _spread(q[:, 0]) | (_spread(q[:, 1]) << np.uint64(1)) | (_spread(q[:, 2]) << np.uint64(2))
    f = f[np.argsort(code, kind="stable")]
    used, first = np.unique(f.ravel(), return_index=True)
    old = np.full(len(p), -1, dtype=np.int64)
    order = used[np.argsort(first, kind="stable")]            # vertices by first use
    old[order] = np.arange(len(order))
    return (p[order], n[order], old[f].astype(f.dtype), *(x[order] for x in per_vertex))



def _watertight(p, f) -> bool:
    """Closed and wound outwards: every edge shared by two faces in opposite directions and a
    positive volume. Only then are back faces never seen from outside (a watertight mesh with some
    faces wound the wrong way would lose them to back-face culling)."""
    try:
        m = trimesh.Trimesh(p, f, process=False)
        if not (m.is_watertight and m.is_winding_consistent):
            return False
        q = np.asarray(p, dtype=np.float64)[np.asarray(f)]
        return bool(np.einsum("ij,ij->", q[:, 0], np.cross(q[:, 1], q[:, 2])) > 0)   # 6 x the signed volume
    except Exception:  # noqa: BLE001 - trimesh's checks fail in many ways on a broken mesh: not watertight then
        return False


def bounding_rectangle(positions: np.ndarray, faces: np.ndarray):
    """(center, normal, (w, h), planar, exact) of the rectangle bounding planar faces in the
    light's frame; ``planar`` False when the faces do not lie on a plane."""
    p = positions[np.unique(faces)]
    q = positions[faces]
    area_normal = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]).sum(0)
    length = np.linalg.norm(area_normal)
    if not length > 0:
        return None, None, None, False, False
    n = area_normal / length
    centroid = p.mean(0)
    size = float(np.linalg.norm(p.max(0) - p.min(0)))
    planar = bool(np.abs((p - centroid) @ n).max() <= 1e-4 * max(size, 1e-30)) and \
        bool((unit_face_normals(positions, faces) @ n > 0.999).all())
    t, b, _ = frame(n)
    u, v = (p - centroid) @ t, (p - centroid) @ b
    lo, hi = np.array([u.min(), v.min()]), np.array([u.max(), v.max()])
    center = centroid + t * (lo[0] + hi[0]) / 2 + b * (lo[1] + hi[1]) / 2
    w, h = float(hi[0] - lo[0]), float(hi[1] - lo[1])
    faces_area = 0.5 * np.linalg.norm(np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]), axis=1).sum()
    exact = bool(abs(faces_area - w * h) <= 1e-6 * max(w * h, 1e-30))
    return center, n, (w, h), planar, exact


# --------------------------------------------------------------------------- convexity

CONVEX_RTOL = 1e-5   # of the bounding box's diagonal: trimesh's tol.planar, far below a shadow map's texel
_shape_cache: weakref.WeakKeyDictionary[Mesh, str] = weakref.WeakKeyDictionary()


def self_shadowing(mesh: Mesh) -> str:
    """Whether a mesh on its own can shadow itself, in a word: "convex" (closed and convex: it
    cannot), "flat" (every vertex on one plane: it cannot), "open" (convex but not closed: a
    hemisphere shadows its inside) or "nonconvex". Cached per mesh."""
    if mesh not in _shape_cache:
        tol = CONVEX_RTOL * float(np.linalg.norm(mesh.positions.max(0) - mesh.positions.min(0)))
        if flat(mesh.positions, tol):
            kind = "flat"
        elif not convex(mesh.positions, mesh.faces, tol, closed=mesh.closed):
            kind = "nonconvex"
        else:
            kind = "convex" if mesh.closed else "open"
        _shape_cache[mesh] = kind
    return _shape_cache[mesh]


def flat(p, tol: float) -> bool:
    """Every point within ``tol`` of the plane through their mean across their least spread."""
    q = np.asarray(p, dtype=np.float64) - np.mean(p, axis=0)
    n = np.linalg.eigh(q.T @ q)[1][:, 0]
    return bool(np.abs(q @ n).max() <= tol)


def convex(p, faces, tol: float, closed: bool = False) -> bool:
    """Every vertex on the inner side of every face's plane, within ``tol`` (metres):

        max_v n_f . (v - p_f) <= tol     for every face f (unit normal n_f, a vertex p_f),

    the winding giving n_f's side; faces of zero area have no plane and are skipped. No F x V
    matrix, in up to three steps:

    1. across every edge, the neighbouring face's far vertex (O(F log F)): above the plane by
       more than ``tol``, the mesh is not convex (most meshes that are not convex stop here);
    2. a closed mesh bent outwards at every edge (up to a hair that cannot add up to ``tol``
       over the mesh) whose faces all turn their backs on its centroid c and wrap around c once
       (their solid angles seen from c add up to 4 pi) is a star-shaped surface that is convex
       everywhere locally, hence convex (O(F));
    3. otherwise (flat regions stored with float noise, open meshes, several parts) the maximum
       over all vertices, the support of their convex hull in direction n_f: a walk along the
       hull's edges that moves while n_f . v grows reaches it (a linear function on a convex
       polytope has no local maximum that is not global), starting from a vertex of the hull
       facet whose normal is nearest n_f, where a convex mesh's walk ends at once.
    """
    p = np.asarray(p, dtype=np.float64)
    faces = np.asarray(faces)
    q = p[faces]
    n = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)   # zero: a plane nothing violates
    base = np.einsum("ij,ij->i", n, q[:, 0])
    over, edge = _bend_across_edges(p, faces, n, base)
    if over > tol:
        return False
    if closed and edge > 0:
        diag = float(np.linalg.norm(p.max(0) - p.min(0)))
        # an inward bend of eps per edge of length e curves the surface by ~eps / e^2: over the
        # mesh's size that adds up to eps (diag / e)^2 / 2, kept ten times below tol
        if over <= 0.2 * tol * (edge / diag) ** 2 and _star_shaped(q, n, base):
            return True
    return _below_every_plane(p, n, base, tol)


def _bend_across_edges(p, faces, n, base) -> tuple[float, float]:
    """(the largest height of a face's far vertex above its neighbour's plane, over the edges
    shared by exactly two faces; their median length), (-inf, 0) where there are none."""
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    far = np.roll(faces, -2, axis=1).reshape(-1)
    key = np.minimum(a, b).astype(np.int64) * p.shape[0] + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key = key[order]
    group = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    two = group[np.diff(np.r_[group, key.size]) == 2]
    if not two.size:
        return -np.inf, 0.0
    i, j = order[two], order[two + 1]
    fi, fj = i // 3, j // 3
    over = max((np.einsum("ij,ij->i", n[fi], p[far[j]]) - base[fi]).max(),
               (np.einsum("ij,ij->i", n[fj], p[far[i]]) - base[fj]).max())
    return float(over), float(np.median(np.linalg.norm(p[a[i]] - p[b[i]], axis=1)))


def _star_shaped(q, n, base) -> bool:
    """The centroid strictly behind every face's plane, and the faces' solid angles seen from it
    (Van Oosterom and Strackee) adding up to 4 pi: they wrap around it exactly once."""
    volume = np.einsum("ij,ij->i", q[:, 0], np.cross(q[:, 1], q[:, 2]))       # 6 x signed tetrahedra
    if not volume.sum() > 0:
        return False
    c = (volume[:, None] * q.sum(1)).sum(0) / (4.0 * volume.sum())
    if not (n @ c - base < 0).all():
        return False
    r = q - c
    d = np.linalg.norm(r, axis=2)
    num = np.einsum("ij,ij->i", r[:, 0], np.cross(r[:, 1], r[:, 2]))
    den = (d[:, 0] * d[:, 1] * d[:, 2] + np.einsum("ij,ij->i", r[:, 0], r[:, 1]) * d[:, 2]
           + np.einsum("ij,ij->i", r[:, 0], r[:, 2]) * d[:, 1] + np.einsum("ij,ij->i", r[:, 1], r[:, 2]) * d[:, 0])
    return bool(abs(2.0 * np.arctan2(num, den).sum() - 4.0 * np.pi) < np.pi)


def _below_every_plane(p, n, base, tol: float) -> bool:
    """max_v n_f . v - base_f <= tol for every face, through the convex hull of the vertices."""
    try:
        hull = ConvexHull(p)
    except QhullError:   # all points on a plane or a line: no hull with a volume
        return False
    # the hull's vertex graph (every edge of every facet, both ways) as CSR
    t = hull.simplices
    src = np.concatenate([t[:, 0], t[:, 1], t[:, 2], t[:, 1], t[:, 2], t[:, 0]])
    dst = np.concatenate([t[:, 1], t[:, 2], t[:, 0], t[:, 0], t[:, 1], t[:, 2]])
    order = np.argsort(src, kind="stable")
    dst = dst[order]
    start = np.searchsorted(src[order], np.arange(p.shape[0] + 1))
    _, facet = cKDTree(hull.equations[:, :3]).query(n)
    at = t[facet, 0]
    value = np.einsum("ij,ij->i", n, p[at])
    todo = np.arange(n.shape[0])
    while todo.size:
        if (value[todo] - base[todo] > tol).any():
            return False
        c = at[todo]
        deg = start[c + 1] - start[c]
        first = np.cumsum(deg) - deg
        cols = dst[np.arange(deg.sum()) - np.repeat(first, deg) + np.repeat(start[c], deg)]
        v = np.einsum("ij,ij->i", np.repeat(n[todo], deg, axis=0), p[cols])
        best = np.maximum.reduceat(v, first)
        pick = np.minimum.reduceat(np.where(v == np.repeat(best, deg), np.arange(v.size), v.size), first)
        up = best > value[todo]
        at[todo[up]], value[todo[up]] = cols[pick[up]], best[up]
        todo = todo[up]
    return True


def drop_degenerate(p, f, rtol: float = 1e-12):
    """The faces of nonzero area: a triangle whose cross product is <= rtol (longest edge)^2
    (collinear or repeated vertices, to float64 rounding) covers nothing, but snapped to the
    raster's 1/16-sample grid its three vertices need not stay collinear: it would become a
    sliver that wins samples from the triangles it lies on, shaded without a plane."""
    f = np.asarray(f)
    if len(f) == 0:
        return f
    p = np.asarray(p, dtype=np.float64)
    a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    u, v, w = b - a, c - a, c - b
    longest = np.maximum(np.maximum(np.einsum("ij,ij->i", u, u), np.einsum("ij,ij->i", v, v)),
                         np.einsum("ij,ij->i", w, w))
    x = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    y = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    z = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    keep = np.sqrt(x * x + y * y + z * z) > rtol * longest
    return f if keep.all() else f[keep]


def clear_cache():
    """Forget every cached scene geometry (to time a scene's set-up from its files)."""
    _scene_geometry.cache_clear()


def scene_geometry(scene: Scene) -> SceneGeometry:
    """Every object of the scene, concatenated.

    Cached by content: the scene (immutable) together with each mesh file's (path, size, mtime,
    ctime), so that a mesh file rewritten on disk is read again rather than served stale."""
    return _scene_geometry(scene, _mesh_stamps(scene))


def _mesh_stamps(scene: Scene) -> tuple:
    """What identifies the content of the scene's mesh files without reading them: os.stat's size
    and modification and change times (ctime catches a same-size rewrite that restored the mtime).
    A file that cannot be stat'ed gets no stamp; reading it then fails with the loader's error."""
    stamps = []
    for o in scene.objects:
        if o.shape == "mesh" and o.file is not None:
            path = os.path.abspath(o.file)
            try:
                st = os.stat(path)
            except OSError:
                stamps.append((path, None))
                continue
            stamps.append((path, st.st_size, st.st_mtime_ns, st.st_ctime_ns))
    return tuple(stamps)


@lru_cache(maxsize=32)
def _scene_geometry(scene: Scene, mesh_stamps: tuple) -> SceneGeometry:
    """scene_geometry's work; ``mesh_stamps`` is only part of the cache key."""
    meshes = tuple(object_mesh(o, scene.path, i, uv=scene.material(o.material).textured)
                   for i, o in enumerate(scene.objects))
    offsets = np.cumsum([0] + [m.positions.shape[0] for m in meshes])
    faces = np.vstack([m.faces + off for m, off in zip(meshes, offsets[:-1], strict=True)]).astype(np.int32)
    face_object = np.concatenate([np.full(m.faces.shape[0], i, np.int32) for i, m in enumerate(meshes)])
    uv = None
    if any(m.uv is not None for m in meshes):
        uv = np.vstack([m.uv if m.uv is not None else np.zeros((m.positions.shape[0], 2)) for m in meshes])
    return SceneGeometry(meshes, np.vstack([m.positions for m in meshes]),
                         np.vstack([m.normals for m in meshes]), faces, face_object, uv)
