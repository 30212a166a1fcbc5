"""glTF 2.0 materials (phong.gltf, phong.mesh_materials): a texture's sampler gives its filter and
wrap mode, a base colour factor tints the base colour texture (factor x texel, the same texels for
the reference), emission (factor, strength, texture) makes an area light, a metallic-roughness
texture's mean is drawn, and normal and occlusion maps are named in a warning and ignored. The
files are written here: two quads in a .gltf whose buffer is a data URI, images beside it."""
import base64
import json
import struct

import numpy as np
import pytest
from PIL import Image

import phong
from phong.scene import AreaLight

QUAD = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
LAMP = [(-0.5, 2, -0.5), (0.5, 2, -0.5), (0.5, 2, 0.5), (-0.5, 2, 0.5)]      # wound to face down (-y)
UV = [(0, 1), (1, 1), (1, 0), (0, 0)]


def _buffer(quads):
    """One buffer of each quad's positions, uv and indices, and the accessors of each."""
    data, views, accessors = b"", [], []
    for q in quads:
        parts = (("VEC3", q, "<3f", 4), ("VEC2", UV, "<2f", 4), ("SCALAR", (0, 1, 2, 0, 2, 3), "<H", 6))
        for kind, values, fmt, n in parts:
            raw = b"".join(struct.pack(fmt, *(v if isinstance(v, tuple) else (v,))) for v in values)
            views.append({"buffer": 0, "byteOffset": len(data), "byteLength": len(raw)})
            acc = {"bufferView": len(views) - 1, "count": n, "type": kind,
                   "componentType": 5123 if kind == "SCALAR" else 5126}
            if kind == "VEC3":
                acc.update(min=list(np.min(q, 0).astype(float)), max=list(np.max(q, 0).astype(float)))
            accessors.append(acc)
            data += raw + b"\0" * (-len(raw) % 4)
    uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    return {"buffers": [{"byteLength": len(data), "uri": uri}], "bufferViews": views, "accessors": accessors}


def write_gltf(folder, materials, textures=(), samplers=(), images=()):
    """quad (material 0) and lamp (material 1) as a .gltf in ``folder``."""
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
           "nodes": [{"mesh": 0}, {"mesh": 1}], **_buffer([QUAD, LAMP]),
           "meshes": [{"primitives": [{"attributes": {"POSITION": 3 * i, "TEXCOORD_0": 3 * i + 1},
                                       "indices": 3 * i + 2, "material": i}]} for i in range(2)],
           "materials": materials, "textures": list(textures), "samplers": list(samplers),
           "images": [{"uri": u} for u in images]}
    (folder / "two.gltf").write_text(json.dumps(doc))
    return folder / "two.gltf"


def _load(folder, path):
    doc = {"camera": {"eye": [0, 0.5, 4], "target": [0, 0.5, 0], "width": 16, "height": 16},
           "object": [{"shape": "mesh", "file": path.name, "materials": "file"}]}
    return phong.parse_scene(doc, folder / "scene.toml")


def _material(scene, part):
    return scene.material(next(o for o in scene.objects if o.part == part).material)


@pytest.fixture
def folder(tmp_path):
    rgb = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)
    Image.fromarray(rgb).save(tmp_path / "base.png")
    mr = np.zeros((2, 2, 3), np.uint8)
    mr[..., 2] = [[255, 255], [0, 0]]        # blue: metallic, mean 0.5
    mr[..., 1] = [[51, 51], [51, 51]]        # green: roughness 0.2
    Image.fromarray(mr).save(tmp_path / "mr.png")
    Image.fromarray(np.full((2, 2, 3), 255, np.uint8)).save(tmp_path / "white.png")
    return tmp_path


@pytest.mark.parametrize("sampler, filter, wrap, named", [
    (None, "bilinear", "repeat", []),
    ({"magFilter": 9728, "minFilter": 9987, "wrapS": 33071, "wrapT": 33648}, "nearest", "clamp",
     ["a mipmapped minFilter", "wrapT mirror (one wrap mode for both axes: wrapS's clamp)"]),
    ({"magFilter": 9729, "wrapS": 33648, "wrapT": 33648}, "bilinear", "mirror", []),
])
def test_a_textures_sampler_gives_its_filter_and_wrap(folder, sampler, filter, wrap, named):
    texture = {"source": 0, **({"sampler": 0} if sampler else {})}
    path = write_gltf(folder, [{"name": "quad", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
                               {"name": "lamp"}], [texture], [sampler] if sampler else [], ["base.png"])
    s = _load(folder, path)
    t = _material(s, "quad").diffuse_map
    assert (t.filter, t.wrap, t.raw) == (filter, wrap, False)
    text = " | ".join(s.warnings)
    for n in named:
        assert f"baseColorTexture: {n}" in text
    if not named:
        assert "baseColorTexture:" not in text
    # the reference reads the same file with the same filter and wrap mode
    from validation.mitsuba.scene import bsdf_spec
    spec = bsdf_spec(_material(s, "quad"))["base_color"]
    assert (spec["type"], spec["filter_type"], spec["wrap_mode"]) == ("bitmap", filter, wrap)


def test_metallic_roughness_texture_mean_and_ignored_maps(folder):
    """Blue 0.5 on average times metallicFactor 0.8, green 0.2 times roughnessFactor 0.5; the
    normal and occlusion maps named in the one warning of the material."""
    quad = {"name": "quad", "normalTexture": {"index": 0}, "occlusionTexture": {"index": 0},
            "pbrMetallicRoughness": {"metallicFactor": 0.8, "roughnessFactor": 0.5,
                                     "metallicRoughnessTexture": {"index": 1}}}
    path = write_gltf(folder, [quad, {"name": "lamp"}], [{"source": 0}, {"source": 1}], [], ["white.png", "mr.png"])
    s = _load(folder, path)
    m = _material(s, "quad")
    assert m.bsdf == "principled" and m.diffuse_map is None
    assert m.metallic == pytest.approx(0.4, abs=1e-6) and m.roughness == pytest.approx(0.5 * 51 / 255, abs=1e-6)
    (w,) = [x for x in s.warnings if "'quad'" in x]
    assert "normalTexture" in w and "occlusionTexture" in w and "metallicRoughnessTexture's texels" in w
    assert "\n" not in w


def test_emission_makes_an_area_light(folder):
    """emissiveFactor x KHR_materials_emissive_strength x the emissive texture's mean (white: 1):
    the lamp's faces become a 1 x 1 m rectangle light facing down, of that radiance."""
    lamp = {"name": "lamp", "emissiveFactor": [1.0, 0.5, 0.25], "emissiveTexture": {"index": 0},
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}}}
    path = write_gltf(folder, [{"name": "quad"}, lamp], [{"source": 0}], [], ["white.png"])
    s = _load(folder, path)
    (light,) = s.lights
    assert isinstance(light, AreaLight) and light.shape == "rectangle"
    assert light.radiance == pytest.approx((4.0, 2.0, 1.0))
    assert light.size == pytest.approx((1.0, 1.0)) and light.normal == pytest.approx((0, -1, 0), abs=1e-9)
    assert [o.part for o in s.objects] == ["quad"]
    img = phong.render(s)
    assert np.isfinite(img).all() and img.max() > 0
    # an emissive texture without an emissiveFactor emits nothing (glTF), and is named
    lamp = {"name": "lamp", "emissiveTexture": {"index": 0}}
    s = _load(folder, write_gltf(folder, [{"name": "quad"}, lamp], [{"source": 0}], [], ["white.png"]))
    assert not s.lights and any("emissiveFactor is 0" in w for w in s.warnings)
    # a negative strength emits nothing either, named
    lamp = {"name": "lamp", "emissiveFactor": [1, 1, 1],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": -2.0}}}
    s = _load(folder, write_gltf(folder, [{"name": "quad"}, lamp]))
    assert not s.lights and any("a negative or non-finite emissiveFactor" in w for w in s.warnings)


def test_non_finite_factors_are_the_defaults_never_nan(folder):
    """JSON's 1e400 reads as inf: a baseColorFactor or metallicFactor of inf is glTF's default 1, named."""
    quad = {"name": "quad", "pbrMetallicRoughness": {"baseColorFactor": [1e400, 0.5, 0.5, 1], "metallicFactor": 1e400,
                                                     "roughnessFactor": 0.5}}
    s = _load(folder, write_gltf(folder, [quad, {"name": "lamp"}]))
    m = _material(s, "quad")
    assert m.diffuse == (1.0, 0.5, 0.5) and (m.metallic, m.roughness) == (1.0, 0.5)
    assert any("a non-finite baseColorFactor" in w and "a non-finite metallicFactor" in w for w in s.warnings)
    assert np.isfinite(phong.render(s)).all()


TINT = [0.8, 0.5, 0.25]


def _tinted_quad(folder, image, factor=TINT):
    """The quad with ``image`` as its base-colour texture times ``factor`` (metallic 0, roughness 0.5),
    lit by a directional light, 16 x 16 pixels."""
    pbr = {"baseColorFactor": [*factor, 1.0], "baseColorTexture": {"index": 0}, "metallicFactor": 0.0,
           "roughnessFactor": 0.5}
    quad = {"name": "quad", "pbrMetallicRoughness": pbr}
    path = write_gltf(folder, [quad, {"name": "lamp"}], [{"source": 0}], [], [image])
    doc = {"camera": {"eye": [0, 0, 3], "target": [0, 0, 0], "width": 16, "height": 16},
           "light": [{"type": "directional", "direction": [-0.3, -0.4, -1], "irradiance": 3.0}],
           "object": [{"shape": "mesh", "file": path.name, "materials": "file"}]}
    return phong.parse_scene(doc, folder / "scene.toml")


@pytest.fixture
def tint(folder, monkeypatch):
    """A 4 x 4 asymmetric texture and a black one; the cache in the test's folder."""
    monkeypatch.setenv("PHONG_CACHE", str(folder / "cache"))
    y, x = np.mgrid[0:4, 0:4]
    Image.fromarray(np.stack([40 + 60 * x, 40 + 60 * y, 200 - 40 * x], -1).astype(np.uint8)).save(folder / "tint.png")
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(folder / "black.png")
    return folder


def test_a_base_color_factor_tints_the_texture_texel_by_texel(tint):
    """glTF's base colour is factor x texel: the drawn texels are the decoded ones times the factor
    (float32, exactly), made once (a second load reads the same file), the mean likewise; the
    warning no longer names the factor; a white factor is the texture itself, unchanged."""
    from phong import textures
    plain = textures.load(tint / "tint.png")
    s = _tinted_quad(tint, "tint.png")
    t = _material(s, "quad").diffuse_map
    assert t.path.parent == tint / "cache" / "textures" and t.path.suffix == ".exr"
    want = (textures.texels(plain).astype(np.float64) * TINT).astype(np.float32)
    assert np.array_equal(textures.texels(t), want)
    assert t.mean == pytest.approx(tuple(m * f for m, f in zip(plain.mean, TINT, strict=True)), rel=1e-6)
    assert _material(s, "quad").diffuse == t.mean
    assert (t.filter, t.wrap, t.raw) == ("bilinear", "repeat", False)
    assert not any("baseColorFactor" in w for w in s.warnings)
    written = t.path.stat().st_mtime_ns
    again = _material(_tinted_quad(tint, "tint.png"), "quad").diffuse_map
    assert (again.path, again.digest, again.path.stat().st_mtime_ns) == (t.path, t.digest, written)
    white = _material(_tinted_quad(tint, "tint.png", [1.0, 1.0, 1.0]), "quad").diffuse_map
    assert white == plain
    # the reference's bitmap reads the tinted file
    from validation.mitsuba.scene import bsdf_spec
    spec = bsdf_spec(_material(s, "quad"))["base_color"]
    assert (spec["filename"], spec["digest"]) == (str(t.path), t.digest)


def test_a_cache_that_cannot_be_written_is_a_one_line_scene_error(tint, monkeypatch):
    (tint / "not-a-folder").write_text("")
    monkeypatch.setenv("PHONG_CACHE", str(tint / "not-a-folder"))
    with pytest.raises(phong.SceneError) as e:
        _tinted_quad(tint, "tint.png")
    text = str(e.value)
    assert "cannot write the tinted texture" in text and str(tint / "scene.toml") in text and "\n" not in text


def test_the_native_image_of_a_tinted_quad_is_the_factor_times_the_untinted(tint):
    """With B the image under a black texture (the specular part alone: ks = 0.04 does not follow the
    texture), the tinted image P and the untinted U: P - B = factor x (U - B), within float32."""
    tinted = phong.render(_tinted_quad(tint, "tint.png"))
    plain = phong.render(_tinted_quad(tint, "tint.png", [1, 1, 1]))
    black = phong.render(_tinted_quad(tint, "black.png"))
    lit = (plain - black).max(-1) > 0.05
    assert lit.sum() > 50
    np.testing.assert_allclose((tinted - black)[lit], ((plain - black) * TINT)[lit], rtol=1e-5, atol=1e-6)
    assert not np.allclose(tinted[lit], plain[lit], rtol=0.05)
