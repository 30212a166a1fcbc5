"""Images: EXR (float32 linear, through OpenEXR) and PNG (sRGB-encoded with colour-science).

PNG display transform: v = sRGB_OETF(clip(exposure_scale * L, 0, 1)), exposure_scale =
2^exposure, L the linear radiance.

Every file is written through :func:`atomic_write` (the harness's reports, figures and JSON too):
the content goes to a temporary name in the destination's folder, which ``os.replace`` then moves
onto the destination in one step. A reader sees the old file or the new one, never a half-written
one, and a failed write leaves nothing behind (the temporary file is removed). The file gets the
usual permissions of a new file, 0666 & ~umask: the temporary file is created with mode 0666 and
the kernel masks it with the umask, which this module never reads or sets (Python reads it only by
setting it, for every thread of the process at once: a Dask worker's other tasks too).
``fsync=True`` also flushes the file to the disk before the rename, for files that must survive a
crash, not only a failure.
"""
from __future__ import annotations

import contextlib
import os
import secrets
import tempfile
from pathlib import Path

import numpy as np


class ImageError(ValueError):
    pass


def atomic_write(path, write, *, fsync: bool = False) -> None:
    """Write ``path`` all at once: ``write(tmp)`` writes the content to ``tmp``, a new empty file
    in the same folder (by name, in place, closing what it opens), which then replaces ``path``.

    The folder is created if needed. On any exception, from ``write`` too, the temporary file is
    removed and the exception propagates; ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_file_beside(path)
    try:
        write(tmp)
        if fsync:
            # write() closed its file, so its data sit in the OS's cache: flush them to the disk
            # before the rename can make the new name point at them
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _new_file_beside(path: Path) -> str:
    """A new empty file ``.STEM.RANDOM.SUFFIX`` in ``path``'s folder, made as mkstemp makes one
    (O_EXCL: never someone else's file) but with mode 0666, which the kernel masks with the umask."""
    for _ in range(tempfile.TMP_MAX):
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(6)}{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return str(tmp)
    raise FileExistsError(f"{path.parent}: no free temporary name after {tempfile.TMP_MAX} tries")


def _check(image) -> np.ndarray:
    a = np.asarray(image, dtype=np.float32)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise ImageError(f"expected an (H, W, 3) image, got shape {a.shape}")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    if not np.isfinite(a).all():
        raise ImageError("image holds NaN or Inf values")
    return np.ascontiguousarray(a)


def srgb(image, exposure: float = 0.0) -> np.ndarray:
    """8-bit sRGB of linear radiance (display transform of the module docstring)."""
    import colour
    v = np.clip(np.asarray(image, dtype=np.float64) * 2.0 ** exposure, 0.0, 1.0)
    return np.round(colour.cctf_encoding(v, function="sRGB") * 255).astype(np.uint8)


def write_exr(path, image, channels: str = "RGB"):
    import OpenEXR
    a = _check(image)
    path = Path(path)

    def write(tmp):
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with OpenEXR.File(header, {channels: a[:, :, :len(channels)]}) as f:
            f.write(tmp)

    atomic_write(path, write)


def read_exr(path) -> np.ndarray:
    import OpenEXR
    try:
        with OpenEXR.File(str(path)) as f:
            ch = f.channels()
            if "RGB" in ch:
                a = ch["RGB"].pixels
            elif "RGBA" in ch:
                a = ch["RGBA"].pixels[:, :, :3]
            else:
                a = next(iter(ch.values())).pixels
    except Exception as e:  # noqa: BLE001 - OpenEXR raises RuntimeError / OSError variants
        raise ImageError(f"{path}: cannot read EXR ({e})") from None
    a = np.asarray(a, dtype=np.float32)
    if a.ndim == 2:
        a = a[:, :, None]
    return a


def write_png(path, image, exposure: float = 0.0):
    from PIL import Image
    a = srgb(_check(image), exposure)
    path = Path(path)
    atomic_write(path, lambda tmp: Image.fromarray(a[:, :, :3], "RGB").save(tmp, format="PNG"))


def write_image(path, image, exposure: float = 0.0):
    """EXR or PNG by extension; atomic."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".exr":
        write_exr(path, image)
    elif ext == ".png":
        write_png(path, image, exposure)
    else:
        raise ImageError(f"{path}: unknown image type {ext!r}; expected .exr or .png")
