"""Export and import again: OBJ + MTL and glTF 2.0 (phong.writers, phong.objmtl, phong.gltf).
The same triangles, materials and lights come back within float precision, and
``phong-validate export`` writes only inside its folder."""
import math

import numpy as np
import pytest

import phong
from phong import geometry, writers
from phong.materials import phong_params, principled_params
from phong.names import folder_name
from tests.builders import camera_at, glossy, lambertian, plane, scene_doc, sphere
from validation.commands import main as phong_validate

LIGHTS = [{"type": "point", "position": [1, 2, 3], "intensity": [4, 5, 6]},
          {"type": "spot", "position": [0, 3, 1], "target": [0, 0, 0], "intensity": 7, "cutoff": 35, "beam": 20},
          {"type": "directional", "direction": [-1, -2, -0.5], "irradiance": [0.5, 0.6, 0.7]},
          {"type": "area", "center": [0, 2.5, 0], "normal": [0, -1, 0], "size": [0.5, 0.25], "radiance": [3, 2, 1]}]


@pytest.fixture
def scene(tmp_path):
    doc = scene_doc(camera=camera_at((0.5, 1, 4), fov=35, size=24),
                    materials=[glossy([0.5, 0.2, 0.1], 0.25, 80, name="red"), lambertian(0.6, name="grey")],
                    objects=[sphere("red", subdivisions=1), plane("grey", center=[0, -1, 0], size=[3, 3])],
                    lights=LIGHTS, name="round trip")
    return phong.parse_scene(doc, tmp_path / "scene.toml")


def _corners(s):
    g = geometry.scene_geometry(s)
    return np.sort(np.round(g.positions[g.faces].reshape(len(g.faces), -1), 9), axis=0)


def test_obj_round_trip(scene, tmp_path):
    out = tmp_path / "obj"
    obj, mtl, side = writers.write_obj(scene, out)[:3]
    assert obj.name == f"{folder_name('round trip')}.obj" and all(p.parent == out for p in (obj, mtl, side))
    back = phong.parse_scene({"camera": {}, "object": [{"shape": "mesh", "file": str(obj), "materials": "file"}]},
                             tmp_path / "back.toml")
    np.testing.assert_allclose(_corners(back), _corners(scene), atol=1e-9)
    for o in back.objects:
        m, want = back.material(o.material), phong_params(scene.material(o.part))
        assert phong_params(m).kd == pytest.approx(want.kd, abs=1e-15)
        assert phong_params(m).ks == pytest.approx(want.ks, abs=1e-15) and m.exponent == want.alpha
    (area,) = back.lights                                  # the rectangle light came back from its Ke quad
    want = scene.lights[3]
    np.testing.assert_allclose(area.center, want.center, atol=1e-12)
    np.testing.assert_allclose(area.normal, want.normal, atol=1e-12)
    assert area.radiance == want.radiance and sorted(area.size) == pytest.approx(sorted(want.size))
    import json
    lights = json.loads(side.read_text())["lights"]
    assert [x["type"] for x in lights] == ["point", "spot", "directional"] and lights[0]["intensity"] == [4, 5, 6]


def test_gltf_round_trip(scene, tmp_path):
    (glb,) = writers.write_gltf(scene, tmp_path / "gltf")
    back = phong.load_scene(glb)                         # a glTF alone: its own camera and lights
    assert "the file's camera" in back.description and "the file's lights" in back.description
    g, h = geometry.scene_geometry(scene), geometry.scene_geometry(back)
    mine = np.sort(np.round(g.positions[g.faces].reshape(len(g.faces), -1), 5), axis=0)
    theirs = h.positions[h.faces][h.face_object < len(back.objects) - 1]      # less the default floor
    np.testing.assert_allclose(np.sort(np.round(theirs.reshape(len(theirs), -1), 5), axis=0), mine, atol=2e-5)
    red = next(m for m in back.materials if m.name.endswith(":red"))
    assert red.bsdf == "principled" and red.diffuse == pytest.approx((0.5, 0.2, 0.1), abs=1e-7) and red.metallic == 0
    # roughness chosen so that the mapped exponent is the Phong one
    assert principled_params(red)[2] == pytest.approx(80.0, rel=1e-5)
    point, spot, directional = back.lights                 # the area light has no glTF form
    np.testing.assert_allclose(point.position, (1, 2, 3), atol=1e-6)
    np.testing.assert_allclose(point.intensity, (4, 5, 6), rtol=1e-6)
    assert spot.cutoff == pytest.approx(35) and spot.beam == pytest.approx(20)
    np.testing.assert_allclose(np.subtract(spot.target, spot.position) / math.dist(spot.target, spot.position),
                               np.array([0, -3, -1]) / math.sqrt(10), atol=1e-6)
    np.testing.assert_allclose(directional.direction, np.array([-1, -2, -0.5]) / math.sqrt(5.25), atol=1e-6)
    np.testing.assert_allclose(directional.irradiance, (0.5, 0.6, 0.7), rtol=1e-6)
    c = back.camera
    assert c.fov == pytest.approx(35) and c.eye == pytest.approx((0.5, 1, 4))
    np.testing.assert_allclose(np.subtract(c.target, c.eye), -np.array(c.eye) / np.linalg.norm(c.eye), atol=1e-6)


def test_export_command_writes_inside_its_folder(scene, tmp_path, capsys):
    src = tmp_path / "scene.toml"
    src.write_text('name = "../../evil"\n[camera]\n[[material]]\nname = "m"\n[[object]]\nshape = "sphere"\n'
                   'material = "m"\n')
    for fmt in ("obj", "gltf"):
        assert phong_validate(["export", str(src), "--format", fmt, "-o", str(tmp_path / "out")]) == 0
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    stem = folder_name("../../evil")             # phong.names: one plain component, no "/" left
    assert stem.startswith("evil-") and "/" not in stem
    assert written == [f"{stem}.glb", f"{stem}.lights.json", f"{stem}.mtl", f"{stem}.obj"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "scene.toml"]
    assert phong_validate(["export", str(tmp_path / "none.toml"), "--format", "obj", "-o", str(tmp_path)]) == 2
    assert "none.toml: file not found" in capsys.readouterr().err


def test_a_textured_glb_keeps_its_base_colour_texture_upright(tmp_path, monkeypatch):
    """A .glb written by trimesh with a base-colour texture (glTF uv, (0, 0) at the image's
    top-left): the embedded image is cached by content and drawn upright."""
    import trimesh
    from PIL import Image
    monkeypatch.setenv("PHONG_CACHE", str(tmp_path / "cache"))
    a = np.zeros((2, 2, 3), np.uint8)
    a[0, 0], a[0, 1], a[1, 0], a[1, 1] = (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)
    quad = trimesh.Trimesh([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    material = trimesh.visual.material.PBRMaterial(name="tex", baseColorTexture=Image.fromarray(a),
                                                   metallicFactor=0.0, roughnessFactor=1.0)
    quad.visual = trimesh.visual.TextureVisuals(uv=[[0, 0], [1, 0], [1, 1], [0, 1]], material=material)
    trimesh.Scene(quad).export(tmp_path / "quad.glb")
    doc = {"camera": {"eye": [0, 0, 3], "fov": 40, "width": 32, "height": 32},
           "object": [{"shape": "mesh", "file": "quad.glb", "materials": "file"}],
           "light": [{"type": "directional", "direction": [0, 0, -1], "irradiance": math.pi}]}
    s = phong.parse_scene(doc, tmp_path / "scene.toml")
    m = s.material(s.objects[0].material)
    assert m.bsdf == "principled" and m.diffuse_map is not None
    assert m.diffuse_map.path.parent == tmp_path / "cache" / "textures" and m.diffuse_map.path.stem == \
        m.diffuse_map.digest
    img = phong.render(s)
    # the quadrants' colours (bilinear filtering and the principled mapping's grey specular blur them)
    for (y, x), rgb in {(10, 10): (1, 0, 0), (10, 22): (0, 1, 0), (22, 10): (0, 0, 1), (22, 22): (1, 1, 1)}.items():
        c = img[y, x] / img[y, x].max()
        assert ((c > 0.9) == np.array(rgb, bool)).all() and (c[~np.array(rgb, bool)] < 0.5).all(), ((y, x), c)
