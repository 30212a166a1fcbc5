"""Where the harness keeps what it writes: atomic files, atomic output folders, and one cache.

Atomic files: :func:`write_text`, :func:`write_json` and :func:`write_with` write to a temporary
name in the target's folder and rename it over the target (``phong.image.atomic_write``, the one
implementation), so a reader never sees half a file and a failed write leaves the old one.

JSON: :func:`write_json` is the one writer of the harness's JSON files, and :func:`finite` the
one conversion of NaN and Inf to null: no file holds a NaN, nor the string "NaN" for a number.

Atomic folders: :class:`Staging` is a temporary folder beside OUTDIR whose files move into OUTDIR
only on ``commit()``; a failed run leaves OUTDIR as it was. A staging folder left behind by a
process that was killed (its name carries the process id) is removed by the next one.

The cache: :class:`Cache` is a content-addressed folder under :func:`cache_dir` (``$PHONG_CACHE``,
default ``~/.cache/phong-validation``, or the folder :func:`using_cache` names for one task). An
entry is named by its key, a SHA-256 (:func:`digest`) of everything that changes its content, and
holds numpy arrays and a JSON document (``meta``) with the key and a SHA-256 of the arrays and the
document: an entry that does not load, or whose key or checksum does not match, is removed and
reported as missing, never served. Two processes, on one
machine or on several that share the folder, that compute the same entry at once hold
:meth:`Cache.lock` around it: the second waits, then finds the entry the first stored.
:func:`recording` lists the entries a piece of work stored, so that a cluster worker whose cache is
not the client's can send them back (validation.cluster).
"""
from __future__ import annotations

import contextvars
import fcntl
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

import numpy as np

from phong.image import atomic_write
from validation.digests import json_digest  # noqa: F401 - re-exported: the digests' home is validation.digests
from validation.errors import CliError

__all__ = ["cache_dir", "using_cache", "recording", "note_written", "locked", "digest", "json_digest", "file_digest",
           "write_with", "write_text", "finite", "write_json", "check_writable", "Staging", "Cache", "CacheEntry"]


# --------------------------------------------------------------------------- digests

def digest(obj) -> str:
    """SHA-256 of a plain value: dicts (keys sorted), lists, tuples, numbers (by repr), strings,
    None, and numpy arrays (by dtype, shape and bytes). Anything else is a TypeError."""
    h = hashlib.sha256()

    def feed(x):
        if isinstance(x, dict):
            h.update(b"{")
            for k in sorted(x, key=repr):
                h.update(repr(k).encode())
                feed(x[k])
            h.update(b"}")
        elif isinstance(x, (list, tuple)):
            h.update(b"[")
            for v in x:
                feed(v)
            h.update(b"]")
        elif isinstance(x, np.ndarray):
            a = np.ascontiguousarray(x)
            h.update(f"nd{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        elif isinstance(x, np.generic):
            feed(x.item())
        elif x is None or isinstance(x, (bool, int, float, str)):
            h.update(repr(x).encode())
        else:
            raise TypeError(f"digest: cannot hash {type(x).__name__}")

    feed(obj)
    return h.hexdigest()


def file_digest(path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------- atomic files

def write_with(path, write: Callable[[str], None], *, fsync: bool = False) -> Path:
    """``write(tmp)`` writes a temporary file that then replaces ``path`` (folders made as needed)."""
    path = Path(path)
    atomic_write(path, write, fsync=fsync)
    return path


def write_text(path, text: str, *, fsync: bool = False) -> Path:
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    return write_with(path, write, fsync=fsync)


def finite(x):
    """``x`` with every NaN / Inf float replaced by None, numpy scalars made Python, dict keys
    strings and paths strings: a document :func:`write_json` takes (JSON has no NaN)."""
    if isinstance(x, dict):
        return {str(k): finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, Path):
        return str(x)
    return x


def write_json(path, data, *, indent: int | None = 1) -> Path:
    """The harness's one JSON writer: ``allow_nan=False``, so a NaN or Inf left in ``data`` is a
    ValueError (a bug upstream), never a NaN (or the string "NaN") in a file; a document whose
    numbers may not be finite goes through :func:`finite` first, which writes them as null."""
    return write_text(path, json.dumps(data, indent=indent, allow_nan=False))


def check_writable(path, folder: bool = False) -> None:
    """CliError unless ``path`` can be written: a file (or, with ``folder``, a folder) that is, or can
    be made, inside a writable folder. Called before any work, so a bad output fails at once."""
    path = Path(path)
    if path.exists() and path.is_dir() != folder:
        raise CliError(f"{path}: exists and is {'not ' if folder else ''}a folder")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{path}: cannot write here ({parent} is not a writable folder)")
    if folder and path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise CliError(f"{path}: the folder is not writable")


# --------------------------------------------------------------------------- atomic folders

def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # someone else's process: alive
        return True
    return True


class Staging:
    """A temporary folder beside OUTDIR; ``commit()`` moves its files into OUTDIR.

    The folder is ``.<OUTDIR name>.staging-<pid>-<random>``. Use it as a context manager: an
    exception (or leaving without commit) removes it. Files named in ``last`` are moved last, in
    that order (an index that links everything else)."""

    def __init__(self, outdir, last: tuple[str, ...] = ("metrics.json", "index.html")):
        self.outdir = Path(outdir)
        self.last = last
        parent = self.outdir.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        self.remove_stale(parent, self.outdir.name)
        self.root = Path(tempfile.mkdtemp(prefix=f".{self.outdir.name}.staging-{os.getpid()}-", dir=parent))

    @staticmethod
    def remove_stale(parent: Path, name: str) -> list[Path]:
        """Remove the staging folders of OUTDIR ``name`` whose process is gone; returns them."""
        pattern = re.compile(rf"^\.{re.escape(name)}\.staging-(\d+)-")
        gone = []
        for p in parent.glob(f".{name}.staging-*"):
            m = pattern.match(p.name)
            if p.is_dir() and m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
                shutil.rmtree(p, ignore_errors=True)
                gone.append(p)
        return gone

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        shutil.rmtree(self.root, ignore_errors=True)
        return False

    def commit(self) -> None:
        """Every staged file into OUTDIR (folders made as needed), the ``last`` files at the end."""
        files = sorted(p for p in self.root.rglob("*") if p.is_file())
        rel = {p: p.relative_to(self.root).as_posix() for p in files}
        last = sorted((p for p in files if rel[p] in self.last), key=lambda p: self.last.index(rel[p]))
        for p in [p for p in files if p not in last] + last:
            target = self.outdir / rel[p]
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(p, target)


# --------------------------------------------------------------------------- the cache

_ROOT: contextvars.ContextVar[Path | None] = contextvars.ContextVar("phong_cache_root", default=None)
_JOURNAL: contextvars.ContextVar[list | None] = contextvars.ContextVar("phong_cache_journal", default=None)


def cache_dir() -> Path:
    """The folder of :func:`using_cache` around the caller, else ``$PHONG_CACHE``, else
    ``~/.cache/phong-validation``."""
    root = _ROOT.get()
    if root is not None:
        return root
    env = os.environ.get("PHONG_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "phong-validation"


@contextmanager
def using_cache(root):
    """Inside, :func:`cache_dir` is ``root`` (None: as it was). A context variable, so it holds for
    this thread (one task of a cluster worker) only, and is undone on the way out."""
    token = _ROOT.set(Path(root).expanduser().absolute() if root is not None else _ROOT.get())
    try:
        yield cache_dir()
    finally:
        _ROOT.reset(token)


@contextmanager
def recording():
    """Inside, every entry a :class:`Cache` stores or loads, as ``("entry", cache name, key, path)``,
    and every :func:`note_written` is appended to the list this yields: what a piece of work wrote
    into its cache or took from it. Per thread, as :func:`using_cache`."""
    journal: list = []
    token = _JOURNAL.set(journal)
    try:
        yield journal
    finally:
        _JOURNAL.reset(token)


def note_written(*record) -> None:
    """Add a record to the journal of :func:`recording`, if one is open (else nothing)."""
    journal = _JOURNAL.get()
    if journal is not None:
        journal.append(record)


@contextmanager
def locked(path):
    """An exclusive lock on the file ``path`` (made as needed): ``flock``, which a second process,
    or another thread opening the file, waits on, and which the kernel releases when the holder
    dies (also SIGKILL), so a killed process never leaves a stale lock. Over NFS Linux maps it to
    the server's byte-range locks. Yields False, unlocked, where the file cannot be made (a
    folder that is not writable): the caller goes on without it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        f = open(path, "a")
    except OSError:
        yield False
        return
    with f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield True
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class CacheEntry(dict):
    """A loaded entry: its arrays by name, and ``meta``, the JSON document stored with them."""

    def __init__(self, arrays: dict, meta: dict):
        super().__init__(arrays)
        self.meta = meta


def _checksum(arrays: dict, meta: dict) -> str:
    return digest([{k: arrays[k] for k in sorted(arrays)}, json.dumps(meta, sort_keys=True)])


class Cache:
    """Content-addressed entries under ``cache_dir() / name`` (see the module docstring)."""

    FORMAT = 1

    def __init__(self, name: str, root: Path | None = None):
        self.name = name
        self.root = Path(root) if root is not None else None

    @property
    def folder(self) -> Path:
        return (self.root or cache_dir()) / self.name

    def path(self, key: str) -> Path:
        if not re.fullmatch(r"[0-9a-f]{16,128}", key):
            raise ValueError(f"cache key: expected a hex digest, got {key!r}")
        return self.folder / f"{key}.npz"

    def load(self, key: str) -> CacheEntry | None:
        """The entry, or None when it is missing; a bad entry is removed (with a warning)."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files if k != "__meta__"}
                stored = json.loads(bytes(z["__meta__"]).decode())
            meta = stored["meta"]
            if stored.get("key") != key or stored.get("format") != self.FORMAT:
                raise ValueError("the entry's key or format does not match")
            if stored.get("checksum") != _checksum(arrays, meta):
                raise ValueError("the entry's checksum does not match its content")
            note_written("entry", self.name, key, path)     # used: a cluster worker sends it back too
            return CacheEntry(arrays, meta)
        except Exception as e:  # noqa: BLE001 - any failure to read means "not cached"
            self.discard(key, f"{type(e).__name__}: {e}")
            return None

    def discard(self, key: str, why: str) -> None:
        """Remove a bad entry, saying why."""
        path = self.path(key)
        warnings.warn(f"{self.name} cache: ignoring a bad entry {path} ({why}); computing it again",
                      RuntimeWarning, stacklevel=3)
        try:
            path.unlink()
        except OSError:
            pass

    def store(self, key: str, meta: dict, **arrays) -> Path | None:
        """Write an entry (atomically, fsynced); a cache that cannot be written only warns."""
        path = self.path(key)
        arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
        doc = {"key": key, "format": self.FORMAT, "meta": meta, "checksum": _checksum(arrays, meta)}
        blob = np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8)

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez_compressed(f, __meta__=blob, **arrays)
        try:
            write_with(path, write, fsync=True)
        except OSError as e:
            warnings.warn(f"{self.name} cache: cannot write {path} ({e})", RuntimeWarning, stacklevel=2)
            return None
        note_written("entry", self.name, key, path)
        return path

    def lock(self, key: str):
        """:func:`locked` on ``KEY.npz.lock`` beside the entry: held around computing an entry, so
        that two processes that would compute it at once compute it once (the second, let in when
        the first is done, loads what the first stored)."""
        path = self.path(key)
        return locked(path.with_name(path.name + ".lock"))

    def adopt(self, key: str, data: bytes) -> Path | None:
        """Store an entry from the bytes of its file, as another machine's :meth:`store` wrote it
        (unless it is here already); checked as :meth:`load` checks it: a bad one is not kept."""
        path = self.path(key)
        if path.is_file():
            return path

        def write(tmp):
            with open(tmp, "wb") as f:
                f.write(data)
        try:
            write_with(path, write, fsync=True)
        except OSError as e:
            warnings.warn(f"{self.name} cache: cannot write {path} ({e})", RuntimeWarning, stacklevel=2)
            return None
        return path if self.load(key) is not None else None
