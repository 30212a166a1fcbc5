"""Names made safe for the file system: the one rule by which a name the program did not choose (a
scene's, a material's, an object's, a name read back from another run's metrics.json or from a
history) becomes a file or folder name. It lives in the renderer, the lowest package that needs it
(phong.writers names exported files by it); the harness uses it as validation.names.

:func:`folder_name` is the rule every such path goes through. A name that is already a plain name
(letters, digits, '.', '_' and '-', neither starting nor ending with '.' or '-', at most
:data:`LONGEST` characters) is its own folder; any other name (``../../x``, ``/abs``, ``a/b``,
``..``, a NUL, 300 characters, an empty one) becomes its :func:`slug`, cut short, with ``-`` and
the first 8 hex digits of the SHA-256 of the name itself: a single path component that cannot
climb out of its folder, the same on every run, and distinct for names that the slug alone would
make equal (``a b`` and ``a/b``). :func:`is_folder_name` tells whether a name read back (a
``slug`` in a foreign metrics.json) is one this rule could have made, and :func:`is_relative_path`
whether a path another process sent (a cluster worker's files) is made of such names only, so that
a reader refuses anything else rather than following it.
"""
from __future__ import annotations

import hashlib
import re

__all__ = ["LONGEST", "slug", "folder_name", "is_folder_name", "is_relative_path"]

#: the longest folder name made: far below the 255 bytes of a file name, with room for a suffix
#: (``_residuals.png``) and for the staging folder's prefix and pid (validation.store.Staging)
LONGEST = 80
_DIGEST = 8                     # hex digits of the name's SHA-256 that keep lossy slugs apart
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def slug(name: str, empty: str = "scene") -> str:
    """``name`` with every run of characters other than letters, digits, '.', '_' and '-' as one
    '-', stripped of '-' and '.' at its ends (so never ``.`` or ``..``), cut to :data:`LONGEST`;
    ``empty`` when nothing is left. Not unique: a path takes :func:`folder_name`."""
    return _UNSAFE.sub("-", name).strip("-.")[:LONGEST] or empty


def folder_name(name: str, empty: str = "scene") -> str:
    """The folder (or file stem) for ``name`` (module docstring): ``name`` itself when it is a
    plain name, else its slug with ``-`` and 8 hex digits of its SHA-256."""
    plain = slug(name, empty)
    if plain == name:
        return plain
    # surrogatepass: a name from a file system may carry lone surrogates, and still gets a digest
    tag = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:_DIGEST]
    return f"{plain[:LONGEST - _DIGEST - 1].rstrip('-.') or empty}-{tag}"


def is_folder_name(text) -> bool:
    """Whether ``text`` is a string that :func:`folder_name` maps to itself: one plain path
    component (never empty, ``.``, ``..``, absolute, or holding a '/')."""
    return isinstance(text, str) and folder_name(text) == text


def is_relative_path(text) -> bool:
    """Whether ``text`` is a '/'-separated path whose every part :func:`is_folder_name` accepts:
    one that, joined to a folder, stays inside it."""
    return isinstance(text, str) and all(is_folder_name(part) for part in text.split("/"))
