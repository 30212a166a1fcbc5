"""OBJ + MTL: ``materials = "file"`` gives one object per material group with the MTL's Phong
coefficients, an emissive group becomes a rectangle light, and what is missing or ignored is a
one-line warning naming the file. Small files written here (CRLF, tabs, relative indices); the
real assets in ../shared/assets/objmtl and meshes where they exist."""
from pathlib import Path

import numpy as np
import pytest

import phong
from phong import geometry, objmtl

ASSETS = Path(__file__).resolve().parents[2].parent / "shared" / "assets"
needs_assets = pytest.mark.skipif(not (ASSETS / "objmtl").is_dir(), reason=f"no real assets at {ASSETS}")

# two groups (a red floor quad, a glossy triangle) and an emissive quad above, written the way
# real files are: CRLF, a tab after "v", relative indices, usemtl before or after g
OBJ = """mtllib box.mtl
v -1 0 1
v 1 0 1
v 1 0 -1
v\t-1 0 -1
g floor
usemtl red
f -4 -3 -2 -1
v 0 0.5 0
v 0.5 0.5 0
v 0 1 0
usemtl shiny
g tri
f -3 -2 -1
v -0.25 2 -0.25
v 0.25 2 -0.25
v 0.25 2 0.25
v -0.25 2 0.25
g lamp
usemtl lamp
f -4 -3 -2 -1
""".replace("\n", "\r\n")
MTL = """newmtl red
Ka 0.1 0.02 0.02 # a comment after the numbers
Kd 0.6 0.1 0.1
Ks 0 0 0
Ns 10
illum 2
Ni 1.5
newmtl shiny
Kd 0.7 0.7 0.7
Ks 0.5 0.5 0.5
Ns 250
d 0.5
map_Kd missing.png
newmtl lamp
Kd 0 0 0
Ke 5 4 3
""".replace("\n", "\r\n")


def _scene(path, obj="box.obj", **keys):
    doc = {"camera": {"eye": [0, 1, 4], "target": [0, 0.5, 0], "width": 16, "height": 16},
           "object": [{"shape": "mesh", "file": obj, "materials": "file", **keys}]}
    return phong.parse_scene(doc, path / "scene.toml")


@pytest.fixture
def box(tmp_path):
    (tmp_path / "box.obj").write_bytes(OBJ.encode())
    (tmp_path / "box.mtl").write_bytes(MTL.encode())
    return tmp_path


def test_groups_become_objects_with_the_mtl_coefficients(box):
    s = _scene(box)
    by_part = {o.part: s.material(o.material) for o in s.objects}
    assert set(by_part) == {"red", "shiny"}                        # the lamp is a light now
    red, shiny = by_part["red"], by_part["shiny"]
    assert (red.bsdf, red.diffuse, red.specular, red.exponent) == ("phong", (0.6, 0.1, 0.1), (0.0, 0.0, 0.0), 10.0)
    assert red.ambient == (0.1, 0.02, 0.02)                       # the comment does not cost the line
    assert shiny.diffuse == (0.7, 0.7, 0.7) and shiny.specular == (0.5, 0.5, 0.5) and shiny.exponent == 250.0
    assert red.name == "box:red"
    g = geometry.scene_geometry(s)
    floor = g.meshes[[o.part for o in s.objects].index("red")]
    np.testing.assert_allclose(floor.positions.min(0), [-1, 0, -1]) and np.testing.assert_allclose(
        floor.positions.max(0), [1, 0, 1])                        # the tab-separated vertex was read
    assert len(floor.faces) == 2 and g.triangle_count == 3


def test_an_emissive_group_is_a_rectangle_light(box):
    (light,) = _scene(box).lights
    assert light.shape == "rectangle" and light.radiance == (5.0, 4.0, 3.0)
    np.testing.assert_allclose(light.center, [0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(light.normal, [0, -1, 0], atol=1e-12)   # the side its winding faces
    assert sorted(light.size) == pytest.approx([0.5, 0.5])
    moved = _scene(box, transform={"translate": [0, 1, 0]}).lights[0]
    np.testing.assert_allclose(moved.center, [0, 3, 0], atol=1e-12)


def test_what_is_ignored_or_missing_is_a_one_line_warning(box):
    w = _scene(box).warnings
    assert all("\n" not in x for x in w)
    text = " | ".join(w)
    assert "ignored MTL keys ni" in text
    assert "material 'shiny': d = 0.5 (transparency) ignored" in text
    assert "Kd + Ks > 1" in text and "'shiny'" in text
    assert f"{box / 'missing.png'}: texture file not found" in text


def test_a_missing_mtl_is_grey_with_a_warning(box):
    (box / "box.mtl").unlink()
    s = _scene(box)
    assert any(f"{box / 'box.mtl'}: MTL file not found" in x for x in s.warnings)
    assert {s.material(o.material).diffuse for o in s.objects} == {(0.5, 0.5, 0.5)} and not s.lights
    img = phong.render(s)
    assert np.isfinite(img).all()


def test_a_textured_mtl_material(box):
    from PIL import Image
    Image.fromarray(np.full((2, 2, 3), 255, np.uint8)).save(box / "white.png")
    (box / "box.mtl").write_bytes(MTL.replace("map_Kd missing.png", "map_Kd -s 1 1 1 white.png").encode())
    shiny = next(_scene(box).material(o.material) for o in _scene(box).objects if o.part == "shiny")
    assert shiny.diffuse_map is not None and shiny.diffuse_map.path == box / "white.png"
    assert shiny.diffuse == pytest.approx((1.0, 1.0, 1.0))


def test_map_ns_is_an_exponent_map_times_ns(box, tmp_path):
    """MTL's map_Ns (a grey map, raw) times Ns: the range [0, Ns]; written back as map_Ns with Ns."""
    from PIL import Image

    from phong import writers
    Image.fromarray(np.array([[0, 255]], np.uint8), "L").save(box / "gloss.png")
    (box / "box.mtl").write_bytes(MTL.replace("map_Kd missing.png", "map_Ns gloss.png").encode())
    s = _scene(box)
    shiny = next(s.material(o.material) for o in s.objects if o.part == "shiny")
    assert shiny.exponent_map.path == box / "gloss.png" and shiny.exponent_map.raw
    assert shiny.exponent_range == (0.0, 250.0) and shiny.exponent == pytest.approx(125.0)
    (ignored,) = [w for w in s.warnings if "ignored MTL keys" in w]
    assert ignored.split("ignored MTL keys ")[1].split(" (")[0] == "ni"      # map_Ns is read
    mtl = writers.write_obj(s, tmp_path / "out")[1].read_text()
    (block,) = [b for b in mtl.split("newmtl ") if "map_Ns" in b]
    assert "\nNs 250\n" in block and block.rstrip().endswith("gloss.png")


def test_relative_indices_rewritten_as_absolute():
    text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nvt 0 0\nf 1/-1 2/-1 -1/-1\n"
    assert objmtl.normalized_obj(text) == b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0 0 1\nvt 0 0\nf 1/1 2/1 4/1\n"
    plain = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    assert objmtl.normalized_obj(plain) is plain


@needs_assets
def test_the_cornell_box_assets():
    s = _scene(ASSETS / "objmtl", obj="CornellBox-Original.obj")
    assert len(s.objects) == 7 and len(s.lights) == 1
    light = s.lights[0]
    assert light.radiance == (17.0, 12.0, 4.0) and light.size == pytest.approx((0.47, 0.38))
    assert light.center[1] == pytest.approx(1.98)
    walls = {o.part: s.material(o.material) for o in s.objects}
    assert walls["rightWall"].diffuse == (0.14, 0.45, 0.091) and walls["rightWall"].ambient == (0.14, 0.15, 0.091)
    assert geometry.scene_geometry(s).triangle_count == 34         # 36 less the light's two
    sphere = _scene(ASSETS / "objmtl", obj="CornellBox-Sphere.obj")
    assert geometry.scene_geometry(sphere).triangle_count == 2186 and len(sphere.lights) == 1
    assert any("illum 5 taken as illum 2" in w for w in sphere.warnings)
    for scene in (s, sphere):
        assert np.isfinite(phong.render(scene)).all()
