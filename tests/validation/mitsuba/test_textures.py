"""Textures against Mitsuba's ``bitmap``: the same file, filter, wrap mode and sRGB decoding, on
a quad, a mesh whose uv leave [0, 1] (every wrap mode) and a sphere (longitude / latitude), by
the agreement test (diffuse, directional light); an asymmetric texture proves both renderers put
uv (0, 0) at the image's top-left, and the ``phong`` plugin (the ladder's BRDF-model rung) reads
textures too."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import phong
from tests.builders import camera_at, directional_light, plane, scene_doc, sphere
from validation.measure.agreement import agreement_of
from validation.mitsuba.reference import render_reference

SPP = 64
K = 4


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("textures")
    y, x = np.mgrid[0:16, 0:32]
    a = np.stack([40 + 200 * x / 31, 40 + 200 * y / 15, 120 + 0 * x], -1).astype(np.uint8)
    a[:4, :6] = 255                       # a white patch at the top-left: the orientation
    Image.fromarray(a).save(d / "grad.png")
    # a unit quad in the xy plane whose uv run over [-0.5, 1.5]^2 (trimesh's v up)
    (d / "quad.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
                                "vt -0.5 -0.5\nvt 1.5 -0.5\nvt 1.5 1.5\nvt -0.5 1.5\n"
                                "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    return d


def _scene(folder, objects, texture, bsdf="diffuse", name="t"):
    m = {"name": "m", "bsdf": bsdf, "diffuse": texture}
    if bsdf == "phong":
        m.update(specular=0.2, exponent=20)
    doc = scene_doc(camera=camera_at((0, 0.3, 3), fov=45, size=32), materials=[m], objects=objects,
                    lights=[directional_light([-0.3, -0.4, -1], math.pi)], name=name)
    return phong.parse_scene(doc, folder / f"{name}.toml")


def _agree(scene, materials="scene"):
    ref = render_reference(scene, spp=SPP, cache=False, materials=materials)
    frame = phong.render(scene, supersample=K, buffers=True)
    return agreement_of(frame, ref), frame, ref


@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_a_mesh_quad_agrees_in_every_wrap_mode(folder, wrap):
    scene = _scene(folder, [{"shape": "mesh", "file": "quad.obj", "material": "m"}],
                   {"texture": "grad.png", "wrap": wrap, "filter": "bilinear"}, name=f"quad-{wrap}")
    a, frame, ref = _agree(scene)
    assert a.passed, a.note
    assert a.pixels_tested > 500


def test_a_sphere_agrees_and_the_orientation_is_the_same_both_ways(folder):
    scene = _scene(folder, [sphere(subdivisions=4)], {"texture": "grad.png"}, name="sphere")
    a, frame, ref = _agree(scene)
    assert a.passed, a.note
    # the image upside down (as if v = 0 were its bottom) is far from Mitsuba's
    upside_down = folder / "grad-flipped.png"
    Image.open(folder / "grad.png").transpose(Image.Transpose.FLIP_TOP_BOTTOM).save(upside_down)
    wrong = phong.render(_scene(folder, [sphere(subdivisions=4)], {"texture": upside_down.name}, name="flip"),
                         supersample=K, buffers=True)
    b = agreement_of(wrong, ref)
    assert not b.passed and b.fraction_passed < 0.5


def test_an_asymmetric_quad_nearest_texels(folder):
    """Nearest texels on a quad facing the camera head-on, a 2 x 2 texture whose texel edges fall
    on pixel edges (a discontinuity inside a pixel is the box filter's to integrate, which k x k
    samples do only to 1 / k): red at the top-left in both renderers."""
    a = np.zeros((2, 2, 3), np.uint8)
    a[0, 0], a[0, 1], a[1, 0], a[1, 1] = (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)
    Image.fromarray(a).save(folder / "four.png")
    scene = _scene(folder, [plane(normal=[0, 0, 1], size=[2, 2])], {"texture": "four.png", "filter": "nearest"},
                   name="plane")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, eye=(0.0, 0.0, 3.0)))
    agree, frame, ref = _agree(scene)
    assert agree.passed, agree.note
    for image in (frame.image, ref.mean):
        red = np.argwhere((image[..., 0] > 0.5) & (image[..., 1] < 0.1) & (image[..., 2] < 0.1))
        assert len(red) > 20 and red[:, 0].max() < 16 and red[:, 1].max() < 16    # the top-left quarter


def test_the_phong_plugin_reads_textures(folder):
    """The ladder's BRDF-model rung renders every material as the ``phong`` plugin: a textured kd
    reaches it as a ``bitmap``."""
    scene = _scene(folder, [sphere(subdivisions=4)], {"texture": "grad.png"}, bsdf="phong", name="phong")
    a, _, _ = _agree(scene, materials="phong")
    assert a.passed, a.note


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
@pytest.mark.parametrize("wrap, filter", [("repeat", "bilinear"), ("mirror", "nearest"), ("clamp", "bilinear")])
def test_the_float64_oracle_reads_textures_as_the_renderer(folder, shading, wrap, filter):
    """The stability checks' float64 oracle looks texels up on its own (numpy): the float32
    renderer matches it in every shading, filter and wrap mode (uv outside [0, 1] on the quad)."""
    from validation.stability import oracle
    scene = _scene(folder, [{"shape": "mesh", "file": "quad.obj", "material": "m"}],
                   {"texture": "grad.png", "wrap": wrap, "filter": filter}, name=f"oracle-{wrap}")
    frame = phong.render(scene, shading=shading, buffers=True)
    want = oracle.shade(scene, frame.buffers["triangle"], shading)
    lit = frame.buffers["triangle"] >= 0
    # nearest texels: a pixel centre within float32 rounding of a texel edge may take either texel
    close = np.isclose(frame.image, want, rtol=1e-4, atol=1e-6).all(-1)
    assert lit.sum() > 500 and close[lit].mean() > (0.995 if filter == "nearest" else 0.9999)


def test_a_worker_gets_absolute_texture_paths_and_their_digests(folder, monkeypatch):
    """For a cluster worker (another working directory): the textures' paths made absolute, and
    their bytes among the files the worker must hold."""
    from validation import suite
    from validation.store import file_digest
    monkeypatch.chdir(folder.parent)
    (folder / "rel.toml").write_text('[camera]\n[[material]]\nname = "m"\nbsdf = "diffuse"\n'
                                     'diffuse = { texture = "grad.png" }\n'
                                     '[[object]]\nshape = "sphere"\nmaterial = "m"\n')
    scene = phong.load_scene(Path(folder.name) / "rel.toml")
    assert not scene.materials[0].diffuse_map.path.is_absolute()
    moved = suite.absolute(scene)
    assert moved.materials[0].diffuse_map.path == folder / "grad.png"
    assert suite.file_digests(scene)[str(folder / "grad.png")] == file_digest(folder / "grad.png")


def test_a_gltf_base_color_factor_tints_the_texture_in_both_renderers(folder, tmp_path, monkeypatch):
    """A glTF quad whose baseColorFactor tints its baseColorTexture: both renderers read the one
    tinted texture (factor x decoded texels) and agree by the agreement test; the reference is
    Mitsuba's ``phong`` plugin of the mapped coefficients (the BRDF-model rung: the texture, not
    the principled-to-Phong mapping, is under test)."""
    from tests.phong.test_gltf import write_gltf
    monkeypatch.setenv("PHONG_CACHE", str(tmp_path / "cache"))
    quad = {"name": "quad", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.4, 0.2, 1.0],
                                                     "baseColorTexture": {"index": 0}, "metallicFactor": 0.0,
                                                     "roughnessFactor": 0.5}}
    Image.open(folder / "grad.png").save(tmp_path / "grad.png")
    path = write_gltf(tmp_path, [quad, {"name": "lamp"}], [{"source": 0}], [], ["grad.png"])
    doc = scene_doc(camera=camera_at((0, 0, 3), fov=45, size=32), materials=[],
                    objects=[{"shape": "mesh", "file": path.name, "materials": "file"}],
                    lights=[directional_light([-0.3, -0.4, -1], math.pi)], name="tinted")
    scene = phong.parse_scene(doc, tmp_path / "tinted.toml")
    a, frame, ref = _agree(scene, materials="phong")
    assert a.passed, a.note
    assert a.pixels_tested > 300
    # the reference is tinted: its red over blue on the quad is 3.39 (untinted 1.48: the factor's
    # 0.9 / 0.2 on the diffuse part, the grey specular part unchanged; a factor applied to the
    # sRGB-encoded texels instead would give far more)
    quad_pixels = frame.buffers["triangle"] >= 0
    r, b = ref.mean[quad_pixels][:, 0].sum(), ref.mean[quad_pixels][:, 2].sum()
    assert 3.2 < r / b < 3.6
