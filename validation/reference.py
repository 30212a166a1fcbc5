"""Reference renders: the scene in Mitsuba 3, with a per-pixel standard error, cached.

    ref = render_reference(scene, spp=256, seed=0)
    ref.mean, ref.stderr        # (H, W, 3) float32: the estimate and its standard error
    ref.variance                # stderr ** 2, the variance of the mean

How the error bars are made: per-sample second moments. The integrator the scene calls for
(``direct`` or ``path``, see validation/mitsuba_scene.py) is wrapped in a small integrator,
``rgb_moment``, that returns each camera sample's radiance L and, as three AOV channels, L^2 per
RGB channel. The film (``hdrfilm``, box filter: each sample lands in exactly one pixel) averages
both, so a pass of n samples gives per pixel m1 = mean(L) and m2 = mean(L^2). Mitsuba's own
``moment`` integrator is not used because it records the second moment of CIE XYZ, not of the
RGB channels. The render runs in P passes with independent seeds (for the progress bar, and to
bound memory); their moments are pooled in float64:

    M1 = sum_i n_i m1_i / N,   M2 = sum_i n_i m2_i / N,   N = spp = sum_i n_i
    s^2 = (M2 - M1^2) N / (N - 1)          (sample variance of one camera sample, >= 0)
    stderr = sqrt(s^2 / N)                 (standard error of the pixel mean M1)

The sampler is ``independent``, so the N samples of a pixel are i.i.d. and this is an unbiased
variance estimate with N - 1 degrees of freedom: with N >= 64 the z-test of
validation/consistency.py may treat it as exact. Where every sample of a pixel is the same
(background, unlit surface) stderr is 0. M2 - M1^2 loses precision when the per-sample spread is
below ~1e-3 of the mean (float32 accumulation in the film); the agreement test adds a float32
tolerance for that.

Variant: ``llvm_ad_rgb`` by default; ``cuda_ad_rgb`` when asked for and available; ``scalar_rgb``
only as a fallback, with a warning that says why (validation.mitsuba_scene.use_variant).

Cache: ``$PHONG_CACHE`` (default ``~/.cache/phong-validation``) / ``references/<key>.npz``, the key
a SHA-256 of everything that changes the image: the Mitsuba scene description (camera, the mesh
arrays themselves, materials, lights, integrator, max_depth), the bytes of the mesh files, spp,
seed, the pass layout, the variant, the Mitsuba and Dr.Jit versions, and the source of the
``phong`` plugin and of this module's integrator. Entries are written to a temporary name and
renamed; each holds a SHA-256 of its arrays, and an entry that does not load, does not match its
checksum or its key, or has the wrong shape is ignored, deleted and rendered again.
"""
from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import math
import os
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from phong.scene import Scene

__all__ = ["Reference", "ReferenceError", "render_reference", "cache_dir", "cache_key", "write_reference",
           "FORMAT", "MAX_LANES"]

#: version of the cache entry format and of the variance method; bump to invalidate old entries
FORMAT = 1
#: samples per pass at most (pixels x spp per pass): bounds the wavefront's memory
MAX_LANES = 1 << 21
#: passes at least (when spp allows): the progress bar's granularity
MIN_PASSES = 8


class ReferenceError(RuntimeError):
    """A reference could not be rendered (Mitsuba failed, or produced NaN / Inf)."""


@dataclass(frozen=True, eq=False)
class Reference:
    """A Mitsuba reference: the mean image and its per-pixel standard error."""
    mean: np.ndarray            # (H, W, 3) float32 radiance
    stderr: np.ndarray          # (H, W, 3) float32 standard error of mean
    spp: int
    integrator: str             # "direct" | "path"
    max_depth: int | None       # path only
    variant: str                # e.g. "llvm_ad_rgb"
    seconds: float              # wall time of the render (of the original render when cached)
    seed: int = 0
    passes: int = 1
    materials: str = "scene"    # "scene" | "phong" (validation.mitsuba_scene)
    key: str = ""               # the cache key
    cached: bool = False        # loaded from the cache
    warning: str | None = None  # e.g. why scalar_rgb was used
    versions: dict = field(default_factory=dict)

    @property
    def variance(self) -> np.ndarray:
        """The variance of the pixel mean, stderr ** 2."""
        return np.square(self.stderr.astype(np.float64)).astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        return self.mean.shape[:2]

    def meta(self) -> dict:
        """Everything but the images, JSON-serialisable (the report's "reference" entry)."""
        return {"spp": self.spp, "integrator": self.integrator, "max_depth": self.max_depth,
                "variant": self.variant, "seconds": self.seconds, "seed": self.seed, "passes": self.passes,
                "materials": self.materials, "key": self.key, "cached": self.cached, "warning": self.warning,
                "variance": "per-sample RGB second moments (rgb_moment), N - 1 degrees of freedom",
                "versions": dict(self.versions)}


# --------------------------------------------------------------------------- the moment integrator

_integrators: dict[str, type] = {}


def _define_integrator():
    import mitsuba as mi

    class RGBMoment(mi.SamplingIntegrator):
        """Radiance L of the nested integrator, plus L^2 per RGB channel as AOVs m2.R/G/B."""

        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.nested = props.get("nested")
            if self.nested is None:
                raise ValueError("rgb_moment: needs a nested integrator")

        def sample(self, scene, sampler, ray, medium=None, active=True):
            L, valid, aovs = self.nested.sample(scene, sampler, ray, medium, active)
            return L, valid, [L[0] * L[0], L[1] * L[1], L[2] * L[2]] + list(aovs)

        def aov_names(self):
            return ["m2.R", "m2.G", "m2.B"] + list(self.nested.aov_names())

        def traverse(self, callback):
            callback.put("nested", self.nested, mi.ParamFlags.NonDifferentiable)

        def to_string(self):
            return f"RGBMoment[nested = {self.nested}]"

    return RGBMoment


def _register_integrator():
    import mitsuba as mi
    v = mi.variant()
    if v not in _integrators:
        cls = _define_integrator()
        mi.register_integrator("rgb_moment", lambda props: cls(props))
        _integrators[v] = cls


# --------------------------------------------------------------------------- cache

def cache_dir() -> Path:
    """``$PHONG_CACHE`` or ``~/.cache/phong-validation``."""
    env = os.environ.get("PHONG_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "phong-validation"


def _file_digest(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _versions() -> dict:
    import drjit as dr
    import mitsuba as mi
    return {"mitsuba": mi.__version__, "drjit": dr.__version__}


def _code_digest() -> str:
    """The source of the ``phong`` plugin and of the moment integrator: a change re-renders."""
    from validation import phong_bsdf
    h = hashlib.sha256()
    for obj in (phong_bsdf, _define_integrator):
        try:
            h.update(inspect.getsource(obj).encode())
        except (OSError, TypeError):  # no source (frozen install): fall back to the version
            from validation import __version__
            h.update(f"{obj.__name__}@{__version__}".encode())
    return h.hexdigest()


def cache_key(scene: Scene, spec: dict, spp: int, seed: int, passes: int, variant: str) -> str:
    """The SHA-256 of everything that changes the reference image (see the module docstring)."""
    from validation.mitsuba_scene import spec_digest
    meshes = sorted(str(o.file) for o in scene.objects if o.shape == "mesh" and o.file is not None)
    doc = {
        "format": FORMAT, "spec": spec_digest(spec), "spp": int(spp), "seed": int(seed), "passes": int(passes),
        "variant": variant, "versions": _versions(), "code": _code_digest(),
        "mesh_files": [_file_digest(p) for p in meshes],
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _array_digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _entry_path(key: str) -> Path:
    return cache_dir() / "references" / f"{key}.npz"


def _load_entry(key: str, shape: tuple[int, int]) -> Reference | None:
    """The cached reference, or None (missing, unreadable, corrupt: a bad file is removed)."""
    path = _entry_path(key)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            mean, stderr = z["mean"], z["stderr"]
            meta = json.loads(bytes(z["meta"]).decode())
        ok = (meta.get("key") == key and meta.get("format") == FORMAT
              and mean.shape == stderr.shape == (shape[0], shape[1], 3)
              and mean.dtype == stderr.dtype == np.float32
              and meta.get("digest") == _array_digest(mean, stderr)
              and np.isfinite(mean).all() and np.isfinite(stderr).all())
        if not ok:
            raise ValueError("entry does not match its key, shape or checksum")
        return Reference(mean=mean, stderr=stderr, spp=int(meta["spp"]), integrator=meta["integrator"],
                         max_depth=meta["max_depth"], variant=meta["variant"], seconds=float(meta["seconds"]),
                         seed=int(meta["seed"]), passes=int(meta["passes"]), materials=meta["materials"],
                         key=key, cached=True, warning=meta.get("warning"), versions=meta.get("versions", {}))
    except Exception as e:  # noqa: BLE001 - any failure to read means "not cached"
        warnings.warn(f"reference cache: ignoring a bad entry {path} ({type(e).__name__}: {e}); rendering again",
                      RuntimeWarning, stacklevel=3)
        try:
            path.unlink()
        except OSError:
            pass
        return None


def _store_entry(ref: Reference) -> None:
    path = _entry_path(ref.key)
    meta = dict(ref.meta(), format=FORMAT, digest=_array_digest(ref.mean, ref.stderr))
    meta.pop("cached", None)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{ref.key[:16]}.", suffix=".npz.tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez_compressed(f, mean=ref.mean, stderr=ref.stderr,
                                    meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    except OSError as e:  # a read-only cache must not fail the render
        warnings.warn(f"reference cache: cannot write {path} ({e})", RuntimeWarning, stacklevel=3)


# --------------------------------------------------------------------------- rendering

def pass_layout(width: int, height: int, spp: int) -> list[int]:
    """Samples per pixel of each pass: at least MIN_PASSES passes (if spp allows), each with at
    most MAX_LANES samples in all, equal sizes but for the last."""
    per_pass = max(1, min(math.ceil(spp / MIN_PASSES), MAX_LANES // max(1, width * height)))
    full, rest = divmod(spp, per_pass)
    return [per_pass] * full + ([rest] if rest else [])


def _pass_seed(seed: int, i: int) -> int:
    """A 32-bit seed per (seed, pass): distinct seeds never share a pass's random numbers."""
    d = hashlib.sha256(f"{seed}:{i}".encode()).digest()
    return int.from_bytes(d[:4], "little")


class _Progress:
    """Adapter for progress = False | True | rich.progress.Progress | callable(done, total)."""

    def __init__(self, progress, total: int, label: str):
        self.total, self.own, self.bar, self.task, self.fn = total, None, None, None, None
        if progress is True:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
            console = Console(stderr=True)
            # on a terminal only: a log or a pipe gets no bar drawn over and over, nor a stray last frame
            self.own = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("spp"), TimeElapsedColumn(), console=console,
                                disable=not console.is_terminal)
            self.bar = self.own
        elif hasattr(progress, "add_task"):
            self.bar = progress
        elif callable(progress):
            self.fn = progress
        if self.bar is not None:
            self.task = self.bar.add_task(label, total=total)

    def __enter__(self):
        if self.own is not None:
            self.own.start()
        return self

    def advance(self, done: int):
        if self.bar is not None:
            self.bar.update(self.task, completed=done)
        if self.fn is not None:
            self.fn(done, self.total)

    def __exit__(self, *exc):
        if self.own is not None:   # a borrowed bar keeps its finished task; its owner stops it
            self.own.stop()
        return False


def _render_moments(mscene, layout: list[int], seed: int, progress) -> tuple[np.ndarray, np.ndarray]:
    """Pooled per-pixel (M1, M2), float64 (H, W, 3), over the passes of ``layout``."""
    import drjit as dr
    import mitsuba as mi
    film = mscene.sensors()[0].film()
    s1 = s2 = None
    done = 0
    for i, n in enumerate(layout):
        mi.render(mscene, spp=n, seed=_pass_seed(seed, i))
        dr.sync_thread()
        channels = dict(film.bitmap().split())
        m1 = np.asarray(channels["<root>"], dtype=np.float64)[..., :3]
        m2 = np.asarray(channels["m2"], dtype=np.float64)[..., :3]
        s1 = n * m1 if s1 is None else s1 + n * m1
        s2 = n * m2 if s2 is None else s2 + n * m2
        done += n
        progress.advance(done)
    return s1 / done, s2 / done


def render_reference(scene: Scene, spp: int | None = None, seed: int = 0, *, integrator: str | None = None,
                     max_depth: int | None = None, materials: str = "scene", backend: str | None = None,
                     cache: bool = True, progress: bool | Callable | object = False,
                     width: int | None = None, height: int | None = None) -> Reference:
    """Render (or load from the cache) the Mitsuba reference of ``scene``.

    spp: samples per pixel (default: the scene's ``[reference] spp``). seed: the base seed.
    integrator / max_depth: override the scene's (validation.mitsuba_scene.choose_integrator).
    materials: "scene" (the scene's BSDFs) or "phong" (every material as the ``phong`` plugin).
    backend: None / "llvm" / "cuda" or a Mitsuba *_rgb variant (validation.mitsuba_scene.use_variant).
    cache: read and write ``$PHONG_CACHE``. progress: False, True (a rich bar on stderr), a
    ``rich.progress.Progress`` to add a task to, or a callable ``(done_spp, total_spp)``.
    width / height: override the camera's image size.
    Raises ReferenceError when Mitsuba fails or returns NaN / Inf.
    """
    from validation import mitsuba_scene as ms
    spp = int(spp if spp is not None else scene.reference.spp)
    if spp < 2:
        raise ValueError(f"spp: expected at least 2 (a variance needs two samples), got {spp}")
    choice = ms.use_variant(backend)
    _register_integrator()
    spec = ms.scene_spec(scene, integrator=integrator, max_depth=max_depth, materials=materials, spp=spp,
                         seed=seed, width=width, height=height)
    W, H = spec["sensor"]["film"]["width"], spec["sensor"]["film"]["height"]
    layout = pass_layout(W, H, spp)
    key = cache_key(scene, spec, spp, seed, len(layout), choice.variant)
    if cache:
        hit = _load_entry(key, (H, W))
        if hit is not None:
            hit = dataclasses.replace(hit, materials=materials)  # the same image may serve both modes
            if progress is not False and progress is not None:
                with _Progress(progress, spp, f"{scene.name}: reference (cached)") as bar:
                    bar.advance(spp)
            return hit

    import mitsuba as mi
    nested = spec["integrator"]
    t0 = time.perf_counter()
    try:
        d = ms.build(spec)
        d["integrator"] = {"type": "rgb_moment", "nested": nested}
        mscene = mi.load_dict(d)
        with _Progress(progress, spp, f"{scene.name}: reference {nested['type']} {W}x{H}") as bar:
            M1, M2 = _render_moments(mscene, layout, seed, bar)
    except ms.MitsubaSceneError:
        raise
    except Exception as e:  # noqa: BLE001 - Mitsuba raises RuntimeError and friends
        raise ReferenceError(f"{scene.name}: Mitsuba failed: {type(e).__name__}: {e}") from e
    seconds = time.perf_counter() - t0
    var = np.maximum(M2 - M1 * M1, 0.0) * (spp / (spp - 1))
    stderr = np.sqrt(var / spp)
    bad = ~(np.isfinite(M1) & np.isfinite(stderr))
    if bad.any():
        y, x = np.argwhere(bad.any(axis=2))[0]
        raise ReferenceError(f"{scene.name}: Mitsuba returned {int(bad.any(axis=2).sum())} pixel(s) with NaN / Inf "
                             f"(first at x={x}, y={y})")
    ref = Reference(mean=M1.astype(np.float32), stderr=stderr.astype(np.float32), spp=spp,
                    integrator=nested["type"], max_depth=nested.get("max_depth"), variant=choice.variant,
                    seconds=seconds, seed=int(seed), passes=len(layout), materials=materials, key=key,
                    cached=False, warning=choice.warning, versions=_versions())
    if cache:
        _store_entry(ref)
    return ref


def stderr_path(out) -> Path:
    """OUT.exr -> OUT_stderr.exr (beside it)."""
    out = Path(out)
    return out.with_name(f"{out.stem}_stderr{out.suffix}")


def write_reference(ref: Reference, out) -> tuple[Path, Path]:
    """The mean image to ``out`` (.exr) and the standard error to OUT_stderr.exr; both are written to
    temporary names first and renamed only when both are complete."""
    from phong.image import write_exr
    out = Path(out)
    if out.suffix.lower() != ".exr":
        raise ValueError(f"{out}: expected an .exr output file")
    err = stderr_path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmps = []
    try:
        for target, image in ((out, ref.mean), (err, ref.stderr)):
            fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".exr", dir=target.parent)
            os.close(fd)
            tmps.append(tmp)
            write_exr(tmp, image)
        umask = os.umask(0)
        os.umask(umask)
        for tmp in tmps:  # mkstemp makes 0600 files; outputs get the usual permissions
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmps[0], out)
        os.replace(tmps[1], err)
    finally:
        for tmp in tmps:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return out, err


# --------------------------------------------------------------------------- `phong-validate reference`

def add_arguments(parser) -> None:
    """The ``reference`` subcommand's arguments (validation/cli.py)."""
    from validation.cli import positive_int
    parser.add_argument("scene", metavar="SCENE", help="a scene .toml file")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.exr",
                        help="the mean image; the standard error goes to OUT_stderr.exr beside it")
    parser.add_argument("--spp", type=positive_int, help="samples per pixel (default: the scene's [reference] spp)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--integrator", choices=("auto", "direct", "path"),
                        help="default: the scene's [reference] integrator, else from its effects")
    parser.add_argument("--max-depth", type=int, help="path tracing depth (default: the scene's)")
    parser.add_argument("--materials", choices=("scene", "phong"), default="scene",
                        help="the scene's BSDFs, or every material mapped to the phong plugin")
    parser.add_argument("--backend", default="llvm", help="llvm (default), cuda, or a Mitsuba *_rgb variant")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write $PHONG_CACHE")
    parser.add_argument("--width", type=positive_int)
    parser.add_argument("--height", type=positive_int)


def _check_writable(out: Path) -> None:
    """Fail before rendering when OUT cannot be written: its nearest existing folder must be a
    writable folder."""
    from validation.cli import CliError
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise CliError(f"{out}: cannot write ({parent} is not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{out}: cannot write ({parent} is not writable)")


def command(args) -> int:
    """``phong-validate reference SCENE -o OUT.exr [--spp N]``."""
    import sys

    import phong
    from validation.cli import CliError
    out = Path(args.output)
    if out.suffix.lower() != ".exr":
        raise CliError(f"{out}: expected an .exr output file (OUT.exr)")
    if out.is_dir():
        raise CliError(f"{out}: is a folder; expected OUT.exr")
    _check_writable(out)
    if args.spp is not None and args.spp < 2:
        raise CliError(f"--spp: expected at least 2 (the standard error needs two samples), got {args.spp}")
    scene = phong.load_scene(args.scene)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ref = render_reference(scene, spp=args.spp, seed=args.seed, integrator=args.integrator,
                               max_depth=args.max_depth, materials=args.materials, backend=args.backend,
                               cache=not args.no_cache, progress=True, width=args.width, height=args.height)
    for w in caught:
        print(f"phong-validate: warning: {w.message}", file=sys.stderr)
    try:
        mean_path, err_path = write_reference(ref, out)
    except OSError as e:
        raise CliError(f"{out}: cannot write ({e.strerror or e})") from None
    H, W = ref.shape
    fg = ref.mean.max(axis=2) > 0
    rel = float(np.median((ref.stderr.max(axis=2)[fg] / ref.mean.max(axis=2)[fg]))) if fg.any() else 0.0
    print(f"{scene.name}: {W}x{H} {ref.integrator} {ref.spp} spp ({ref.variant}) in {ref.seconds:.2f} s"
          f"{' (cached)' if ref.cached else ''}; median relative stderr {rel:.2%} -> {mean_path}, {err_path}")
    return 0
