"""Textures in the native renderer: reading and checking images (8 / 16 bits, sRGB or raw, EXR),
the primitives' uv, the orientation convention and the per-sample lookup of every shading.

The lit scene: a 2 x 2 quad facing the camera under a directional light of irradiance E = pi
along -z, so a diffuse texel kd shows radiance kd E / pi = kd exactly, whatever the shading."""
import math

import numpy as np
import OpenEXR
import pytest
from PIL import Image

import phong
from phong import geometry, textures
from phong.scene import Object
from tests.builders import camera_at, directional_light, plane, scene_doc

QUADRANTS = {"top-left": (255, 0, 0), "top-right": (0, 255, 0), "bottom-left": (0, 0, 255),
             "bottom-right": (255, 255, 255)}


def quadrant_png(path):
    """A 4 x 4 image, one colour per 2 x 2 quadrant (QUADRANTS): an orientation is visible."""
    a = np.zeros((4, 4, 3), np.uint8)
    a[:2, :2], a[:2, 2:] = QUADRANTS["top-left"], QUADRANTS["top-right"]
    a[2:, :2], a[2:, 2:] = QUADRANTS["bottom-left"], QUADRANTS["bottom-right"]
    Image.fromarray(a).save(path)
    return path


def quad_doc(texture: dict, size=32):
    return scene_doc(camera=camera_at((0, 0, 3), fov=40, size=size),
                     materials=[{"name": "m", "bsdf": "diffuse", "diffuse": texture}],
                     objects=[plane(normal=[0, 0, 1], size=[2, 2])],
                     lights=[directional_light([0, 0, -1], math.pi)])


def test_srgb_decoding_raw_and_the_mean(tmp_path):
    Image.fromarray(np.full((2, 3, 3), 128, np.uint8)).save(tmp_path / "grey.png")
    srgb = textures.load(tmp_path / "grey.png")
    raw = textures.load(tmp_path / "grey.png", raw=True)
    # 128 / 255 = 0.50196 decodes to ((0.50196 + 0.055) / 1.055)^2.4 = 0.21586
    assert srgb.mean == pytest.approx((0.2158605,) * 3, abs=1e-6)
    assert raw.mean == pytest.approx((128 / 255,) * 3, abs=1e-6)
    assert (srgb.width, srgb.height) == (3, 2) and srgb.digest == raw.digest
    assert textures.srgb_to_linear(np.array([0.04045]))[0] == pytest.approx(0.04045 / 12.92)


def test_16_bit_grey_and_exr(tmp_path):
    a = np.array([[0, 65535], [32768, 16384]], np.uint16)
    Image.fromarray(a).save(tmp_path / "grey16.png")
    t = textures.load(tmp_path / "grey16.png", raw=True)
    assert textures.texels(t)[1, 0, 0] == pytest.approx(32768 / 65535, abs=1e-6)
    assert textures.texels(t)[0, 1].tolist() == [1.0, 1.0, 1.0]
    rgb = np.array([[[0.25, 2.0, 0.0]]], np.float32)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"RGB": rgb}) as f:
        f.write(str(tmp_path / "hdr.exr"))
    e = textures.load(tmp_path / "hdr.exr")
    assert e.linear and e.mean == pytest.approx((0.25, 2.0, 0.0))   # linear, values above 1 kept


@pytest.mark.parametrize("texture, key, expected", [
    ({"texture": "missing.png"}, "material[0].diffuse.texture", "texture file not found"),
    ({"texture": "notes.png"}, "material[0].diffuse.texture", "not an image Pillow can read"),
    ({"texture": "quad.png", "filter": "cubic"}, "material[0].diffuse.filter", 'one of "bilinear", "nearest"'),
    ({"texture": "quad.png", "wrap": "tile"}, "material[0].diffuse.wrap", '"repeat", "clamp", "mirror"'),
    ({"texture": "quad.png", "gamma": 2.2}, "material[0].diffuse.gamma", "unknown key"),
    ({"filter": "nearest"}, "material[0].diffuse.texture", "missing"),
])
def test_bad_textures_name_the_file_and_key(tmp_path, texture, key, expected):
    quadrant_png(tmp_path / "quad.png")
    (tmp_path / "notes.png").write_text("not an image")
    file = tmp_path / "scene.toml"
    with pytest.raises(phong.SceneError) as info:
        phong.parse_scene(quad_doc(texture), file)
    assert (info.value.file, info.value.key) == (str(file), key)
    assert expected in info.value.detail and "\n" not in str(info.value)


def test_a_light_colour_cannot_be_a_texture(tmp_path):
    quadrant_png(tmp_path / "quad.png")
    doc = quad_doc({"texture": "quad.png"})
    doc["light"][0]["irradiance"] = {"texture": "quad.png"}
    with pytest.raises(phong.SceneError, match=r"light\[0\].irradiance: expected a non-negative number"):
        phong.parse_scene(doc, tmp_path / "scene.toml")


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_orientation_and_per_sample_lookup(tmp_path, shading):
    """uv (0, 0) is the image's top-left: the quad shows the image upright, each quadrant's texel
    colour (sRGB 255 -> 1, 0 -> 0) exactly, in every shading (flat and Gouraud modulate their
    lighting by the texel at the sample, not at a vertex or the centroid)."""
    quadrant_png(tmp_path / "quad.png")
    scene = phong.parse_scene(quad_doc({"texture": "quad.png", "filter": "nearest"}), tmp_path / "scene.toml")
    image = phong.render(scene, shading=shading)
    # the quad spans |x|, |y| <= 1 at distance 3, fov 40: its quadrants' centres at pixels ~ (16 +- 6.9)
    at = {"top-left": image[10, 10], "top-right": image[10, 22], "bottom-left": image[22, 10],
          "bottom-right": image[22, 22]}
    for name, colour in QUADRANTS.items():
        np.testing.assert_allclose(at[name], np.array(colour) / 255, atol=2e-6, err_msg=name)


def test_textured_coefficient_multiplies_the_lighting(tmp_path):
    """A phong material with a diffuse texture and a plain specular: diffuse term = texel x lighting,
    the specular term untouched (the same as with the texture's mean as a colour)."""
    quadrant_png(tmp_path / "quad.png")
    doc = quad_doc({"texture": "quad.png", "filter": "nearest"})
    doc["material"][0] = {"name": "m", "bsdf": "phong", "diffuse": {"texture": "quad.png", "filter": "nearest"},
                          "specular": 0.2, "exponent": 20}
    doc["light"] = [{"type": "point", "position": [0.5, 0.5, 2], "intensity": 4.0}]
    scene = phong.parse_scene(doc, tmp_path / "scene.toml")
    f = phong.render(scene, buffers=True)
    white = dict(doc, material=[dict(doc["material"][0], diffuse=1.0)])
    g = phong.render(phong.parse_scene(white, tmp_path / "scene.toml"), buffers=True)
    np.testing.assert_allclose(f.buffers["specular"], g.buffers["specular"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(f.buffers["diffuse"][10, 22], g.buffers["diffuse"][10, 22] * [0, 1, 0], atol=1e-7)
    np.testing.assert_allclose(f.buffers["diffuse"][22, 22], g.buffers["diffuse"][22, 22], rtol=1e-6)


@pytest.mark.parametrize("shape, kw", [("plane", {}), ("box", {"size": (1.0, 2.0, 3.0)}), ("sphere", {}),
                                       ("cylinder", {}), ("torus", {})])
def test_primitive_uv_cover_the_unit_square_without_backward_triangles(shape, kw):
    m = geometry.object_mesh(Object(shape, "m", subdivisions=2, **kw), uv=True)
    plain = geometry.object_mesh(Object(shape, "m", subdivisions=2, **kw))
    assert m.uv.shape == (m.positions.shape[0], 2) and np.isfinite(m.uv).all()
    assert m.uv.min() >= 0.0 and m.uv.max() <= 1.5
    # the same triangles (seams split vertices, never move them) and the same normals
    np.testing.assert_array_equal(m.positions[m.faces], plain.positions[plain.faces])
    np.testing.assert_allclose(m.normals[m.faces], plain.normals[plain.faces], atol=1e-12)
    span = np.ptp(m.uv[m.faces], axis=1)
    near_pole = np.abs(m.positions[m.faces][:, :, 1]).max(1) > 0.9 if shape == "sphere" else False
    assert (span[~near_pole if shape == "sphere" else slice(None), 0] <= 0.5 + 1e-9).all()


def test_sphere_longitude_latitude():
    m = geometry.object_mesh(Object("sphere", "m", radius=2.0, subdivisions=3), uv=True)
    n = m.positions / 2.0
    np.testing.assert_allclose(m.uv[:, 1], np.arccos(np.clip(n[:, 1], -1, 1)) / np.pi, atol=1e-12)
    front = np.argmax(n[:, 2])                  # +z: atan2(0, 1) = 0 -> u = 1/2
    assert m.uv[front, 0] == pytest.approx(0.5, abs=0.02)


def test_mesh_file_uv_flipped_to_the_top_left_convention(tmp_path):
    """trimesh's v = 0 is the image's bottom; a mesh keeps (u, 1 - v)."""
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0.25 1\nf 1/1 2/2 3/3\n")
    m = geometry.object_mesh(Object("mesh", "m", file=tmp_path / "tri.obj"), uv=True)
    at = {tuple(p): tuple(uv) for p, uv in zip(m.positions.round(6), m.uv.round(6), strict=True)}
    assert at[(0.0, 0.0, 0.0)] == (0.0, 1.0) and at[(1.0, 0.0, 0.0)] == (1.0, 1.0)
    assert at[(0.0, 1.0, 0.0)] == (0.25, 0.0)


def test_the_uv_record_gives_the_vertices_uv_interpolated_to_the_bit(tmp_path):
    """Each triangle's corner uv ride in one packet (shading.UV_RECORD floats): at every sample of
    a frame (a UV-mapped sphere, walked, over a wide quad, tested per sample) the uv are to the bit
    the three vertices' own uv, gathered one by one, weighted by the sample's barycentrics."""
    import drjit as dr

    from phong import raster, shading
    quadrant_png(tmp_path / "quad.png")
    doc = quad_doc({"texture": "quad.png"}, size=24)
    doc["object"] = [{"shape": "sphere", "material": "m", "radius": 0.6, "subdivisions": 2},
                     {"shape": "plane", "material": "m", "normal": [0, 0, 1], "size": [3, 3], "center": [0, 0, -1]}]
    scene = phong.parse_scene(doc, tmp_path / "scene.toml")
    r = phong.Renderer(scene, freeze=False)
    jit, dev, view = r.jit, r.dev, r._view(1, None, None)
    vis = raster.rasterize(jit, view, 1, dev.positions, dev.faces, r._cull_mask(view))
    assert vis.wide and vis.walked
    surf = shading.Surface(jit, dev, vis.keys, shading.sample_rays(jit, view, 1, unit=False), vis.wide, vis.walked)
    vertex_uv = np.asarray(r.geometry.uv, dtype=np.float32)
    per_vertex = jit.Array2f(jit.Float(vertex_uv[:, 0]), jit.Float(vertex_uv[:, 1]))
    c = [dr.gather(jit.Array2f, per_vertex, i, surf.valid) for i in surf.idx]
    lam = surf.lam
    expected = c[0] * lam[0] + c[1] * lam[1] + c[2] * lam[2]
    got = surf.uv
    valid = np.asarray(surf.valid)
    assert valid.mean() > 0.9
    for k in range(2):
        assert np.array_equal(np.asarray(got[k])[valid], np.asarray(expected[k])[valid])
    assert set(dev.texture_index) == {"diffuse", "ambient"}     # ka follows kd; no specular texture
