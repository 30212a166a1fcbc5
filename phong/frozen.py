"""Frozen passes: a pass traced once per Renderer, its kernels replayed on the next frames.

Dr.Jit traces every frame: Python walks the pass and records some hundreds of operations before
a kernel (from the kernel cache) runs. That is a fixed cost of a frame, about as large as a
96 x 96 frame's kernels. ``dr.freeze`` records a function's kernels on its first call and, on a
call with compatible inputs, launches them again without tracing.

A frozen function's inputs are every Dr.Jit array it reads (a texture's tensor included: a
``Texture2f`` is handed over whole, Dr.Jit visits it, and a lookup replays on the texels given; one
it was not handed cannot be recorded), and Dr.Jit visits them on every call; visiting a Renderer's
whole uploaded scene (dataclasses of lights, shadow maps, materials) costs more than tracing a small
pass. So a :class:`FrozenPass` hands Dr.Jit only a flat tuple of the arrays: the structure around
them (dataclasses, lists, tuples, dicts and the plain Python values in them: the camera, the lights,
the settings) is fixed when the pass is made and rebuilt around the arrays only while it records.
The arrays of the fixed part (``static``: the uploaded scene) are collected once; those of the
per-frame part (``dynamic``: the visibility keys, the wide triangles) every frame, and their
structure (the length of each list) is part of the key under which Dr.Jit keeps a recording: a
change records again, never replays the wrong kernels.

The Renderer keys its passes by shading, model, supersampling, size and what raster found
(whether anything was walked); new shadow maps (new arrays in ``static``) go to a pass through
:meth:`FrozenPass.refresh`, which checks that the plain values around them are those recorded
(else the Renderer makes a new pass), so rebuilding maps of the same settings records nothing.
"""
from __future__ import annotations

import dataclasses
import gc
import warnings

import drjit as dr
import numpy as np


def leaf(x) -> bool:
    """Whether ``x`` is one input of a frozen pass: a Dr.Jit array or a Dr.Jit texture (which
    Dr.Jit visits itself: its tensor is an input, so a lookup replays on the texels given)."""
    return dr.is_array_v(x) or bool(getattr(type(x), "IsTexture", False))


def arrays(tree) -> list:
    """The Dr.Jit arrays (and textures, :func:`leaf`) of ``tree`` (dataclasses, lists, tuples,
    dicts), in a fixed order."""
    out = []
    _collect(tree, out)
    return out


def _collect(x, out):
    if leaf(x):
        out.append(x)
    elif isinstance(x, (list, tuple)):
        for v in x:
            _collect(v, out)
    elif isinstance(x, dict):
        for v in x.values():
            _collect(v, out)
    elif dataclasses.is_dataclass(x) and not isinstance(x, type):
        for f in dataclasses.fields(x):
            _collect(getattr(x, f.name), out)


def rebuild(tree, leaves):
    """``tree`` with its Dr.Jit arrays replaced, in :func:`arrays`'s order, from the iterator
    ``leaves``; what holds no array is kept as it is."""
    if leaf(tree):
        return next(leaves)
    if isinstance(tree, (list, tuple)):
        return type(tree)(rebuild(v, leaves) for v in tree)
    if isinstance(tree, dict):
        return {k: rebuild(v, leaves) for k, v in tree.items()}
    if dataclasses.is_dataclass(tree) and not isinstance(tree, type):
        changes = {f.name: rebuild(getattr(tree, f.name), leaves) for f in dataclasses.fields(tree) if f.init}
        return dataclasses.replace(tree, **changes)
    return tree


class _Fixed:
    """The plain part of a pass's inputs, seen by Dr.Jit as one opaque Python object (it hashes
    its identity: one FrozenPass, one structure)."""

    def __init__(self, static):
        self.static = static
        self.template = None     # the dynamic part of the call being recorded


class FrozenPass:
    """``fn(static, dynamic)`` (returning Dr.Jit arrays), frozen with ``dr.freeze`` when
    ``freeze`` is True, else called as it is (the same trace, every frame)."""

    def __init__(self, fn, static, freeze: bool = True):
        self.fn, self.freeze = fn, freeze
        self._fixed = _Fixed(static)
        self._static_arrays = tuple(arrays(static))
        self._signature = _shape(static)
        fixed = self._fixed

        # refers to no FrozenPass: a reference cycle through a frozen function, torn down by the
        # garbage collector, aborts Dr.Jit
        def replay(static_arrays, dynamic_arrays, shape):
            return fn(rebuild(fixed.static, iter(static_arrays)), rebuild(fixed.template, iter(dynamic_arrays)))

        self._frozen = dr.freeze(replay)

    def refresh(self, static) -> bool:
        """Take the arrays of ``static`` (new shadow maps, say) for the next replays; True if that
        is possible (its structure and plain values are those recorded), else False (make a
        new FrozenPass)."""
        if _shape(static) != self._signature:
            return False
        self._fixed.static = static
        self._static_arrays = tuple(arrays(static))
        return True

    @property
    def recordings(self) -> int:
        """How many times Dr.Jit recorded the pass (0 when not frozen)."""
        return self._frozen.n_recordings if self.freeze else 0

    def __call__(self, dynamic):
        if not self.freeze:
            return self.fn(self._fixed.static, dynamic)
        self._fixed.template = dynamic
        # the garbage collector stays off while Dr.Jit records or replays: freeing another
        # frozen function's variables in the middle of a recording aborts the process
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._frozen(self._static_arrays, tuple(arrays(dynamic)), _shape(dynamic))
        except RuntimeError as e:
            if "frozen function" not in str(e):
                raise
            # an array the pass reads that is not among its inputs (held by an object that is
            # not a dataclass, list, tuple or dict): trace this pass every frame instead
            warnings.warn(f"phong.frozen: cannot freeze this pass, tracing it every frame ({e})", RuntimeWarning,
                          stacklevel=2)
            self.freeze = False
            return self.fn(self._fixed.static, dynamic)
        finally:
            if collecting:
                gc.enable()


def _shape(x):
    """The structure of ``x`` as plain values (the lengths of its lists, its numbers; no Dr.Jit
    arrays): a change in it makes Dr.Jit record the pass again."""
    if leaf(x):
        return 0
    if isinstance(x, np.ndarray):
        return (x.shape, x.tobytes())
    if isinstance(x, (list, tuple)):
        return tuple(_shape(v) for v in x)
    if isinstance(x, dict):
        return tuple((k, _shape(v)) for k, v in x.items())
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return tuple(_shape(getattr(x, f.name)) for f in dataclasses.fields(x))
    return x
