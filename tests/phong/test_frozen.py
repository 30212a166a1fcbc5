"""Frozen pixel passes (phong/frozen.py): the same image to the bit, traced once per Renderer."""
from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from dataclasses import dataclass

import drjit as dr
import numpy as np
import pytest

import phong
from phong import frozen
from tests.builders import ROOT, SUITE, camera_at, glossy, plane, scene_doc, sphere

SIZE = 24          # every suite scene, small: the passes' kernels are the same at every size
MODELS = ("physical", "classic")


def frames(renderer, shading, model, n):
    return [renderer.render(shading, model, width=SIZE, height=SIZE) for _ in range(n)]


@pytest.mark.parametrize("path", sorted(SUITE.glob("*.toml")), ids=lambda p: p.stem)
def test_every_suite_scene_is_the_same_frozen_unfrozen_and_fresh(path):
    """Per suite scene, every shading and three models: a frozen Renderer's first frame (traced
    and recorded) and its next (replayed), an unfrozen Renderer's frame and a fresh frozen
    Renderer's give the same bits; the frozen one recorded each pass once."""
    scene = phong.load_scene(path)
    warm, cold = phong.Renderer(scene, freeze=True), phong.Renderer(scene, freeze=False)
    for model in MODELS:
        for shading in ("flat", "gouraud", "phong"):
            got = frames(warm, shading, model, 2)
            reference = cold.render(shading, model, width=SIZE, height=SIZE)
            for i, f in enumerate(got):
                assert np.array_equal(f.image, reference.image), (path.stem, model, shading, i)
            assert np.isfinite(reference.image).all()
    fresh = phong.Renderer(scene, freeze=True).render("phong", "classic", width=SIZE, height=SIZE)
    assert np.array_equal(fresh.image, cold.render("phong", "classic", width=SIZE, height=SIZE).image)
    assert warm._passes and all(p.recordings == 1 for p in warm._passes.values()), path.stem
    assert all(p.recordings == 0 for p in cold._passes.values())


def test_a_pass_is_recorded_once_per_setting_and_again_only_for_new_shadow_settings():
    """A pass per (shading, model, supersampling, size): each recorded once over many frames.
    Shadow maps built again with the same settings go to the passes without a recording (the
    image stays); maps of another resolution make a new pass, whose image is an unfrozen
    Renderer's."""
    scene = phong.parse_scene(scene_doc(
        camera=camera_at((0, 1.5, 4), target=(0, 0, 0), fov=40, size=32), materials=[glossy(0.5, 0.3, 20)],
        objects=[sphere(subdivisions=2), plane(center=(0, -1, 0), normal=(0, 1, 0), size=(6, 6))],
        lights=[{"type": "point", "position": [1, 3, 2], "intensity": 9}]))
    r = phong.Renderer(scene)
    assert r.freeze is True
    first = {}
    for _ in range(4):
        for k in (1, 2):
            for size in (16, 20):
                f = r.render("phong", "classic", supersample=k, width=size, height=size)
                first.setdefault((k, size), f.image)
                assert np.array_equal(f.image, first[(k, size)])
    assert len(r._passes) == 4 and [p.recordings for p in r._passes.values()] == [1, 1, 1, 1]
    assert r.effects.shadows
    for _ in range(2):
        r.drop_shadow_maps()
        again = r.render("phong", "classic", supersample=2, width=20, height=20)
        assert again.stats["shadow_maps"] == "built" and np.array_equal(again.image, first[(2, 20)])
    assert [p.recordings for p in r._passes.values()] == [1, 1, 1, 1]
    coarse = dataclasses.replace(r.shadow_settings, resolution=r.shadow_settings.resolution // 4)
    r.shadow_settings = coarse
    got = r.render("phong", "classic", width=16, height=16)
    plain = phong.Renderer(scene, shadow_settings=coarse, freeze=False).render("phong", "classic", width=16, height=16)
    assert got.stats["shadow_maps"] == "built" and np.array_equal(got.image, plain.image)
    assert not np.array_equal(got.image, first[(1, 16)])      # the coarse maps show
    assert [p.recordings for p in r._passes.values()] == [1, 1, 1, 1]   # the (1, 16) pass is a new one


def test_buffers_frames_are_not_frozen_and_agree():
    """A frame that asks for buffers shades unfrozen (it keeps the terms) and gives the image of
    the frozen frames."""
    scene = phong.load_scene(SUITE / "sphere-point.toml")
    r = phong.Renderer(scene)
    a = r.render("gouraud", "classic", width=SIZE, height=SIZE)
    b = r.render("gouraud", "classic", width=SIZE, height=SIZE, buffers=True)
    assert np.array_equal(a.image, b.image) and "depth" in b.buffers


def test_the_switch_turns_freezing_off_for_every_renderer():
    """PHONG_FREEZE=0 in the environment: Renderers trace every frame (no recording)."""
    code = ("import phong; from tests.builders import SUITE; r = phong.Renderer(phong.load_scene(SUITE / "
            "'sphere-point.toml')); r.render(width=8, height=8); "
            "print(r.freeze, [p.recordings for p in r._passes.values()])")
    env = dict(os.environ, PHONG_FREEZE="0", PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False [0]"


@dataclass
class Node:
    x: object
    items: list
    name: str = "n"


def test_arrays_and_rebuild_keep_the_structure_and_the_plain_values():
    Float = dr.llvm.Float
    a, b, c = Float(1.0, 2.0), Float(3.0), Float(4.0, 5.0, 6.0)
    tree = (Node(a, [b, {"k": c, "plain": 7}], "top"), 2.5)
    assert [dr.width(v) for v in frozen.arrays(tree)] == [2, 1, 3]
    out = frozen.rebuild(tree, iter([c, a, b]))
    assert out[1] == 2.5 and out[0].name == "top" and out[0].items[1]["plain"] == 7
    assert [v for v in frozen.arrays(out)] == [c, a, b]
    assert tree[0].x is a       # the tree itself is not changed


class Hidden:
    """Holds an array where phong.frozen does not look (not a dataclass, list, tuple or dict)."""

    def __init__(self, a):
        self.a = a


def test_a_pass_reading_an_array_it_was_not_given_falls_back_to_tracing():
    Float, UInt32 = dr.llvm.Float, dr.llvm.UInt32
    table = Float(10.0, 20.0, 30.0)
    dr.eval(table)

    def fn(static, dynamic):
        return dr.gather(Float, static.a, UInt32(dynamic)) + dynamic

    p = frozen.FrozenPass(fn, Hidden(table), freeze=True)
    with pytest.warns(RuntimeWarning, match="cannot freeze this pass"):
        out = p(Float(0.0, 2.0))
    assert out.numpy().tolist() == [10.0, 32.0] and p.freeze is False
    assert p(Float(1.0)).numpy().tolist() == [21.0]


def test_a_pass_over_given_arrays_replays_with_new_values():
    Float = dr.llvm.Float

    def fn(static, dynamic):
        return static["scale"] * dynamic[0] + dynamic[1]

    p = frozen.FrozenPass(fn, {"scale": Float(2.0, 3.0)}, freeze=True)
    assert p([Float(1.0, 1.0), Float(0.5, 0.5)]).numpy().tolist() == [2.5, 3.5]
    assert p([Float(4.0, 5.0), Float(1.0, 2.0)]).numpy().tolist() == [9.0, 17.0]
    assert p.recordings == 1


def _texture_png(path, seed, size=8):
    """A size x size RGB image of random texels (every bilinear weight shows)."""
    from PIL import Image
    Image.fromarray(np.random.default_rng(seed).integers(0, 256, (size, size, 3), dtype=np.uint8)).save(path)
    return path


def test_textured_scenes_are_frozen_and_the_same_to_the_bit(tmp_path):
    """A textured scene's pixel pass is frozen like any other (the textures are inputs of the
    recording): two materials, the diffuse slot of one and the specular slot of the other
    textured, bilinear and nearest, repeat and mirror, a UV-mapped sphere over a quad, shadows;
    every shading, two models: a frozen Renderer's first and next frames, an unfrozen one's, its
    frame with buffers and a fresh frozen one's give the same bits, each pass recorded once."""
    _texture_png(tmp_path / "a.png", 1)
    _texture_png(tmp_path / "b.png", 2, size=5)
    doc = scene_doc(
        camera=camera_at((0, 1.5, 4), target=(0, 0, 0), fov=40, size=32),
        materials=[{"name": "m", "bsdf": "phong", "diffuse": {"texture": "a.png"}, "specular": 0.3,
                    "exponent": 20},
                   {"name": "floor", "bsdf": "phong", "diffuse": 0.4,
                    "specular": {"texture": "b.png", "filter": "nearest", "wrap": "mirror"}, "exponent": 8}],
        objects=[sphere(subdivisions=2), plane("floor", center=(0, -1, 0), normal=(0, 1, 0), size=(6, 6))],
        lights=[{"type": "point", "position": [1, 3, 2], "intensity": 9}])
    scene = phong.parse_scene(doc, tmp_path / "scene.toml")
    warm, cold = phong.Renderer(scene, freeze=True), phong.Renderer(scene, freeze=False)
    assert len(warm.dev.textures) == 2 and warm.effects.shadows
    for model in MODELS:
        for shading in ("flat", "gouraud", "phong"):
            reference = cold.render(shading, model).image
            # a frame with buffers shades the terms one by one (shading.flat / gouraud gathers), the
            # pixel pass from the pre-pass's packed record (shading.terms_record): the same bits
            assert np.array_equal(cold.render(shading, model, buffers=True).image, reference), (model, shading)
            for i, f in enumerate(warm.render(shading, model) for _ in range(3)):
                assert np.array_equal(f.image, reference), (model, shading, i)
            assert np.isfinite(reference).all() and reference.max() > 0
    assert len(warm._passes) == 6 and all(p.recordings == 1 for p in warm._passes.values())
    fresh = phong.Renderer(scene, freeze=True).render("phong", "classic").image
    assert np.array_equal(fresh, cold.render("phong", "classic").image)


def test_a_frozen_pass_reads_the_texels_it_is_given():
    """A texture handed to a FrozenPass is an input of its recording: the replay with another
    texture of the same shape (refresh) looks up the new texels, not the recorded ones."""
    from drjit.llvm import Array2f, TensorXf, Texture2f

    def texture(value):
        t = np.full((4, 4, 3), value, dtype=np.float32)
        t[1, 2] = 2 * value
        return Texture2f(TensorXf(t), use_accel=False, filter_mode=dr.FilterMode.Linear)

    def fn(static, uv):
        return static["t"].eval(uv)[0]

    uv = Array2f(dr.llvm.Float(0.625, 0.125), dr.llvm.Float(0.375, 0.125))   # texel (row 1, col 2), (0, 0)
    p = frozen.FrozenPass(fn, {"t": texture(1.0)}, freeze=True)
    assert p(uv).numpy().tolist() == [2.0, 1.0]
    assert p(uv).numpy().tolist() == [2.0, 1.0]
    assert p.refresh({"t": texture(3.0)})
    assert p(uv).numpy().tolist() == [6.0, 3.0]
    assert p.recordings == 1
