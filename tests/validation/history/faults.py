"""Faults injected into the native renderer for the comparison tests, each a context manager that
patches one function of phong for the length of a run (the real renderer otherwise)."""
from __future__ import annotations

import contextlib
import dataclasses
import importlib
import time

import pytest

render_module = importlib.import_module("phong.render")


@contextlib.contextmanager
def scaled_material(material: str, **factors):
    """The native side reads material ``material``'s Phong coefficients scaled (kd=1.02: 2 % more
    diffuse reflectance); Mitsuba, and every other material, as they are."""
    real = render_module.material_params

    def params(*args, **kw):
        out = dict(real(*args, **kw))
        if material in out:
            p = out[material]
            out[material] = dataclasses.replace(p, **{k: tuple(f * x for x in getattr(p, k))
                                                      for k, f in factors.items()})
        return out

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(render_module, "material_params", params)
        yield


@contextlib.contextmanager
def slower_phong_shading(seconds: float):
    """Phong shading's pass (inside the renderer's "shade" timer) takes ``seconds`` longer: the
    same kernels, then that much more work on the CPU (a busy loop: work that a busy machine slows
    as it slows the rest; a sleep would give the CPU away and wake late by milliseconds there).
    The loop runs where every frame passes on the host, not inside a traced function: a frozen
    pixel pass (phong.frozen) replays its kernels without calling the shading code again."""
    real_pass, real_shade = render_module.Renderer._pixel_pass, render_module._shade

    def busy():
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass

    def pixel_pass(self, method, *args, **kw):
        found = real_pass(self, method, *args, **kw)
        if method != "phong":
            return found

        def slower(frame):
            out = found(frame)
            busy()
            return out
        return slower

    def shade(jit, dev, view, vis, k, method, *args, **kw):     # a frame with buffers
        out = real_shade(jit, dev, view, vis, k, method, *args, **kw)
        if method == "phong":
            busy()
        return out

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(render_module.Renderer, "_pixel_pass", pixel_pass)
        mp.setattr(render_module, "_shade", shade)
        yield


@contextlib.contextmanager
def slower_frame(seconds: float):
    """Every native frame takes ``seconds`` longer, outside its timed passes: a busy loop (as
    slower_phong_shading's) before the rasterizer's kernels, on the host, where a slow Python loop
    would be; only the frame's total (the wall time of Renderer.render) sees it."""
    real = render_module.Renderer._cull_mask

    def cull_mask(self, view):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass
        return real(self, view)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(render_module.Renderer, "_cull_mask", cull_mask)
        yield
