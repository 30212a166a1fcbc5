"""The scene loader: every key of the format, its defaults, and every error naming file and key path."""
import copy
import math
import tomllib
from pathlib import Path

import pytest

import phong
from phong import geometry
from phong.loader import parse_scene
from phong.scene import (
    AreaLight,
    Camera,
    DirectionalLight,
    EffectOverrides,
    Material,
    PointLight,
    ReferenceSettings,
    RenderSettings,
    ShadowSettings,
    SpotLight,
    Transform,
)

S2 = math.sqrt(0.5)


def _approx(v):
    return pytest.approx(v, rel=1e-12, abs=1e-12)


# --------------------------------------------------------------------------- every key

@pytest.fixture
def full(write_scene, full_scene_text):
    return phong.load_scene(write_scene(full_scene_text, "full.toml"))


def test_top_level_camera_and_settings(full):
    assert full.name == "full" and full.description == "every key of the format"
    assert full.camera == Camera(eye=(1.0, 2.0, 5.0), target=(0.0, 0.5, 0.0), up=(0.0, 1.0, 0.0),
                                 fov=35.0, width=32, height=24)
    assert full.render == RenderSettings(shading="gouraud", model="classic", supersample=2)
    assert full.reference == ReferenceSettings(spp=64, integrator="path", max_depth=4)
    assert full.effects == EffectOverrides(shadows=False, indirect=True, specular=None, ambient=None)
    assert full.shadows == ShadowSettings(resolution=512, area_resolution=64, bias=0.5, slope_bias=1.5, pcf=5)
    assert full.ambient.radiance == (0.1, 0.1, 0.1)
    assert full.path.name == "full.toml"


def test_materials_of_each_bsdf(full):
    assert [m.name for m in full.materials] == ["red-plastic", "chalk", "plastic", "gold", "custom-metal"]
    phong_m, chalk, plastic, gold, metal = full.materials
    assert phong_m == Material("red-plastic", "phong", diffuse=(0.5, 0.1, 0.1), specular=(0.3, 0.3, 0.3),
                               exponent=50.0, ambient=(0.2, 0.05, 0.05))
    assert chalk == Material("chalk", "diffuse", diffuse=(0.8, 0.8, 0.8))       # grey number -> (x, x, x)
    assert (plastic.bsdf, plastic.diffuse, plastic.alpha, plastic.distribution, plastic.ior) == \
        ("roughplastic", (0.1, 0.2, 0.6), 0.2, "ggx", 1.5)
    assert (gold.bsdf, gold.conductor, gold.alpha, gold.eta, gold.k) == ("roughconductor", "Au", 0.05, None, None)
    assert (metal.conductor, metal.eta, metal.k, metal.distribution) == \
        (None, (0.2, 0.9, 1.1), (3.9, 3.9, 3.9), "beckmann")
    assert full.material("gold") is gold


def test_objects_of_each_shape(full, scene_dir):
    sphere, plane, box, cyl, torus, mesh = full.objects
    assert [o.shape for o in full.objects] == ["sphere", "plane", "box", "cylinder", "torus", "mesh"]
    assert (sphere.name, sphere.center, sphere.radius, sphere.subdivisions, sphere.normals, sphere.material) == \
        ("ball", (0.0, 1.0, 0.0), 0.5, 2, "analytic", "red-plastic")
    assert sphere.transform.is_identity
    assert (plane.normal, plane.size, plane.subdivisions, plane.normals) == ((0.0, 1.0, 0.0), (4.0, 3.0), 1, "face")
    assert plane.transform == Transform(translate=(0.0, -0.5, 0.0), axis=(1.0, 0.0, 0.0), angle=10.0,
                                        scale=(2.0, 2.0, 2.0))
    assert (box.center, box.size, box.transform.scale) == ((1.0, 0.0, 0.0), (0.5, 0.6, 0.7), (1.0, 2.0, 3.0))
    assert (cyl.radius, cyl.height, cyl.subdivisions, cyl.material) == (0.3, 0.8, 1, "gold")
    assert (torus.major_radius, torus.minor_radius, torus.center) == (0.6, 0.2, (0.0, 0.0, -1.0))
    assert mesh.file == scene_dir / "meshes" / "tetra.obj"        # relative to the scene file
    assert mesh.transform == Transform(translate=(0.0, 0.0, 1.0), axis=(0.0, 0.0, 1.0), angle=-45.0)


def test_lights_of_each_type(full):
    point, directional, spot, rect, disk = full.lights
    assert point == PointLight((2.0, 2.0, 3.0), (10.0, 10.0, 10.0))
    assert directional == DirectionalLight((0.0, -1.0, 0.0), (1.0, 2.0, 3.0))          # unit direction
    assert spot == SpotLight((0.0, 3.0, 0.0), (0.0, 0.0, 0.0), (20.0,) * 3, cutoff=30.0, beam=22.5)
    assert rect == AreaLight("rectangle", (0.0, 3.0, 0.0), (0.0, -1.0, 0.0), (5.0,) * 3, size=(1.0, 0.5), samples=4)
    assert rect.area == 0.5
    assert disk == AreaLight("disk", (1.0, 3.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 2.0), radius=0.25, samples=16)
    assert disk.area == _approx(math.pi / 16)


def test_mesh_relative_path_loads(full):
    mesh = geometry.object_mesh(full.objects[5], full.path, 5)
    assert mesh.faces.shape == (4, 3) and mesh.positions.shape == (12, 3)    # face normals: unshared


# --------------------------------------------------------------------------- defaults

MINIMAL = """\
[camera]

[[material]]
name = "m"

[[object]]
shape = "sphere"
material = "m"
"""


def test_defaults(write_scene):
    s = phong.load_scene(write_scene(MINIMAL, "tiny-name.toml"))
    assert s.name == "tiny-name" and s.description == ""          # name defaults to the file's stem
    assert s.camera == Camera((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0, 256, 256)
    assert s.render == RenderSettings("phong", "physical", 1)
    # spp "auto": batches until precise enough, at most max_spp 16384; None: the max_depth rule (8 here)
    assert s.reference == ReferenceSettings("auto", "auto", None, 16384) and s.reference.auto
    assert s.effects == EffectOverrides() and s.shadows == ShadowSettings()
    assert s.materials == (Material("m", "phong", diffuse=(0.5,) * 3, specular=(0.0,) * 3, exponent=1.0,
                                    ambient=None),)
    o = s.objects[0]
    assert (o.center, o.radius, o.subdivisions, o.normals, o.transform) == \
        ((0.0, 0.0, 0.0), 1.0, 3, "smooth", Transform())
    assert s.lights == () and s.ambient is None


def _with(extra):
    return MINIMAL + extra


@pytest.mark.parametrize("obj, expect", [
    ('shape = "plane"', dict(normal=(0.0, 1.0, 0.0), size=(1.0, 1.0), subdivisions=0)),
    ('shape = "box"', dict(size=(1.0, 1.0, 1.0), subdivisions=0)),
    ('shape = "cylinder"', dict(radius=0.5, height=1.0, subdivisions=3)),
    ('shape = "torus"', dict(major_radius=1.0, minor_radius=0.25, subdivisions=3)),
    ('shape = "sphere"\ntransform = { rotate = { axis = [1, 1, 0], angle = 90 } }',
     {"transform.axis": (S2, S2, 0.0), "transform.angle": 90.0, "transform.scale": (1.0, 1.0, 1.0)}),
    ('shape = "sphere"\ntransform = { translate = [1, 2, 3] }', dict(transform=Transform(translate=(1.0, 2.0, 3.0)))),
])
def test_shape_defaults(write_scene, obj, expect):
    o = phong.load_scene(write_scene(_with(f'\n[[object]]\nmaterial = "m"\n{obj}\n'))).objects[1]
    for k, v in expect.items():
        got = o
        for part in k.split("."):
            got = getattr(got, part)
        assert got == (_approx(v) if isinstance(v, tuple) else v), k


@pytest.mark.parametrize("mat, expect", [
    ('bsdf = "diffuse"', dict(diffuse=(0.5,) * 3, specular=(0.0,) * 3)),
    ('bsdf = "roughplastic"', dict(alpha=0.1, distribution="beckmann", ior=1.49)),
    ('bsdf = "roughconductor"', dict(conductor="Al", alpha=0.1, distribution="beckmann", eta=None, k=None)),
    ('bsdf = "phong"\nspecular = [0.1, 0.2, 0.3]', dict(specular=(0.1, 0.2, 0.3), ambient=None)),
])
def test_material_defaults(write_scene, mat, expect):
    m = phong.load_scene(write_scene(_with(f'\n[[material]]\nname = "n"\n{mat}\n'))).materials[1]
    for k, v in expect.items():
        assert getattr(m, k) == v, k


@pytest.mark.parametrize("light, expect", [
    ('type = "spot"\nposition = [0, 3, 0]\ntarget = [0, 0, 0]\nintensity = 1\ncutoff = 40',
     dict(beam=30.0, cutoff=40.0)),                                           # beam = 0.75 cutoff
    ('type = "area"\ncenter = [0, 3, 0]\nnormal = [0, -1, 0]\nradiance = 1',
     dict(shape="rectangle", size=(1.0, 1.0), samples=16)),
    ('type = "area"\nshape = "disk"\ncenter = [0, 3, 0]\nnormal = [0, -1, 0]\nradiance = 1',
     dict(radius=0.5, samples=16)),
])
def test_light_defaults(write_scene, light, expect):
    lt = phong.load_scene(write_scene(_with(f"\n[[light]]\n{light}\n"))).lights[0]
    for k, v in expect.items():
        assert getattr(lt, k) == v, k


# --------------------------------------------------------------------------- errors (dict edits)

DELETE = object()


def _edit(doc, path, value):
    *parents, last = path
    node = doc
    for p in parents:
        node = node[p]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value


NAN, INF = float("nan"), float("inf")

# (edits: [(path, value)], key the error must name, fragment of what was expected)
ERRORS = [
    # unknown keys, top level and nested
    ([(("colour",), 1)], "colour", "unknown key"),
    ([(("camera", "aperture"), 1)], "camera.aperture", "unknown key"),
    ([(("render", "samples"), 4)], "render.samples", "unknown key"),
    ([(("reference", "seed"), 4)], "reference.seed", "unknown key"),
    ([(("effects", "shadow"), True)], "effects.shadow", "unknown key"),
    ([(("shadows", "size"), 256)], "shadows.size", "unknown key"),
    ([(("material", 1, "specular"), 0.5)], "material[1].specular", "unknown key"),     # diffuse has none
    ([(("object", 5, "center"), [0, 0, 0])], "object[5].center", "unknown key"),       # mesh has none
    ([(("object", 1, "transform", "shear"), 1)], "object[1].transform.shear", "unknown key"),
    ([(("object", 1, "transform", "rotate", "degrees"), 1)], "object[1].transform.rotate.degrees", "unknown key"),
    ([(("light", 0, "direction"), [0, -1, 0])], "light[0].direction", "unknown key"),
    ([(("ambient", "intensity"), 1)], "ambient.intensity", "unknown key"),
    # wrong types
    ([(("name",), 3)], "name", "expected a string, got number 3"),
    ([(("camera",), 5)], "camera", "expected a table, got number 5"),
    ([(("camera", "fov"), "40")], "camera.fov", "expected a number, got string '40'"),
    ([(("camera", "width"), 32.0)], "camera.width", "expected an integer, got number 32.0"),
    ([(("camera", "height"), True)], "camera.height", "expected an integer, got boolean true"),
    ([(("camera", "eye"), [0, 0])], "camera.eye", "expected a list of 3 numbers, got a list of 2"),
    ([(("camera", "eye"), [0, "a", 4])], "camera.eye[1]", "expected a number, got string 'a'"),
    ([(("material",), {"name": "m"})], "material", "expected an array of tables ([[material]])"),
    ([(("material", 0, "diffuse", 1), "x")], "material[0].diffuse[1]", "expected a number"),
    ([(("material", 0, "diffuse"), [0.5, 0.1])], "material[0].diffuse", "non-negative number or [r, g, b]"),
    ([(("material", 0, "diffuse"), True)], "material[0].diffuse", "got boolean true"),
    ([(("material", 0, "bsdf"), "glass")], "material[0].bsdf", 'expected one of "phong", "diffuse"'),
    ([(("object", 0, "shape"), "cone")], "object[0].shape", "got 'cone'"),
    ([(("object", 0, "normals"), "flat")], "object[0].normals", 'one of "smooth", "face", "analytic"'),
    ([(("object", 0, "subdivisions"), 2.5)], "object[0].subdivisions", "expected an integer"),
    ([(("object", 0, "subdivisions"), 9)], "object[0].subdivisions", "in [0, 8], got 9"),
    ([(("object", 0), 7)], "object[0]", "expected a table"),
    ([(("render", "shading"), "toon")], "render.shading", 'one of "flat", "gouraud", "phong"'),
    ([(("render", "model"), "pbr")], "render.model", 'one of "physical", "classic"'),
    ([(("render", "supersample"), 0)], "render.supersample", "in [1, 16], got 0"),
    ([(("reference", "integrator"), "bdpt")], "reference.integrator", 'one of "auto", "direct", "path"'),
    ([(("reference", "spp"), 0)], "reference.spp", "got 0"),
    ([(("reference", "spp"), "many")], "reference.spp", 'expected "auto" or an integer in [1, 1048576], got \'many\''),
    ([(("reference", "max_spp"), 1)], "reference.max_spp", "in [2, 1048576], got 1"),
    ([(("reference", "max_spp"), "auto")], "reference.max_spp", "expected an integer"),
    ([(("effects", "shadows"), "yes")], "effects.shadows", "expected true or false, got string 'yes'"),
    ([(("shadows", "pcf"), 4)], "shadows.pcf", "expected an odd number"),
    ([(("shadows", "resolution"), 4)], "shadows.resolution", "got 4"),
    ([(("shadows", "bias"), -1)], "shadows.bias", ">= 0"),
    ([(("light", 0, "type"), "laser")], "light[0].type", "got 'laser'"),
    ([(("light",), {"type": "point"})], "light", "expected an array of tables ([[light]])"),
    ([(("object", 1, "transform"), "identity")], "object[1].transform", "expected a table"),
    ([(("object", 1, "transform", "rotate"), 30)], "object[1].transform.rotate", "expected a table"),
    ([(("object", 1, "transform", "scale"), "big")], "object[1].transform.scale", "expected a number"),
    ([(("object", 1, "transform", "scale"), 0)], "object[1].transform.scale", "expected a number > 0, got 0"),
    ([(("object", 2, "transform", "scale"), [1, 0, 1])], "object[2].transform.scale[1]", "> 0"),
    ([(("object", 3, "radius"), 0)], "object[3].radius", "> 0, got 0"),
    ([(("object", 4, "minor_radius"), 0.7)], "object[4].minor_radius", "minor_radius < major_radius"),
    # NaN, Inf and numbers out of any sensible range
    ([(("camera", "fov"), NAN)], "camera.fov", "expected a finite number, got nan"),
    ([(("camera", "eye", 2), -INF)], "camera.eye[2]", "finite"),
    ([(("light", 0, "intensity"), INF)], "light[0].intensity", "finite"),
    ([(("material", 0, "diffuse", 1), NAN)], "material[0].diffuse[1]", "finite"),
    ([(("object", 0, "radius"), NAN)], "object[0].radius", "finite"),
    ([(("object", 1, "transform", "rotate", "angle"), NAN)], "object[1].transform.rotate.angle", "finite"),
    ([(("camera", "eye", 0), 1e308)], "camera.eye[0]", "|x| <= 1e30"),
    ([(("camera", "fov"), 10 ** 400)], "camera.fov", "|x| <= 1e30"),          # beyond float: no OverflowError
    ([(("camera", "width"), -10 ** 400)], "camera.width", "in [1, 16384]"),
    # negative radiometric quantities and colours
    ([(("light", 0, "intensity"), -1)], "light[0].intensity", "expected a number >= 0, got -1"),
    ([(("light", 1, "irradiance", 2), -3)], "light[1].irradiance[2]", ">= 0"),
    ([(("light", 3, "radiance"), -5)], "light[3].radiance", ">= 0"),
    ([(("ambient", "radiance"), -0.1)], "ambient.radiance", ">= 0"),
    ([(("material", 0, "specular"), -0.3)], "material[0].specular", ">= 0"),
    ([(("material", 4, "k"), [-1, 1, 1])], "material[4].k[0]", ">= 0"),
    ([(("material", 0, "exponent"), -1)], "material[0].exponent", ">= 0"),
    ([(("light", 3, "size"), [1, 0])], "light[3].size[1]", "> 0"),
    # zero-length directions
    ([(("light", 1, "direction"), [0, 0, 0])], "light[1].direction", "non-zero direction"),
    ([(("light", 3, "normal"), [0, 0, 0])], "light[3].normal", "non-zero direction"),
    ([(("object", 1, "normal"), [0, 0, 0])], "object[1].normal", "non-zero direction"),
    ([(("object", 1, "transform", "rotate", "axis"), [0, 0, 0])], "object[1].transform.rotate.axis", "non-zero"),
    ([(("camera", "up"), [0, 0, 0])], "camera.up", "non-zero direction"),
    ([(("light", 2, "target"), [0, 3, 0])], "light[2].target", "different from the position"),
    # the spot cone
    ([(("light", 2, "beam"), 40)], "light[2].beam", "expected beam <= cutoff (30), got 40"),
    ([(("light", 2, "cutoff"), 120)], "light[2].cutoff", "expected a number <= 90, got 120"),
    ([(("light", 2, "cutoff"), 0)], "light[2].cutoff", "expected a number > 0, got 0"),
    ([(("light", 2, "beam"), -1)], "light[2].beam", ">= 0"),
    ([(("light", 2, "cutoff"), DELETE)], "light[2].cutoff", "missing; expected a number"),
    # materials
    ([(("object", 0, "material"), "blue")], "object[0].material", "unknown material 'blue'; defined: red-plastic"),
    ([(("material", 1, "name"), "red-plastic")], "material[1].name", "duplicate material name 'red-plastic'"),
    ([(("material", 0, "name"), DELETE)], "material[0].name", "missing; expected a string"),
    ([(("material", 3, "conductor"), "Unobtainium")], "material[3].conductor", "unknown conductor 'Unobtainium'"),
    ([(("material", 3, "eta"), 1.0)], "material[3].conductor", "either conductor or eta and k"),
    ([(("material", 4, "k"), DELETE)], "material[4].k", "expected both eta and k"),
    ([(("material", 2, "alpha"), 0)], "material[2].alpha", "> 0"),
    ([(("material", 2, "ior"), 1.0)], "material[2].ior", "> 1"),
    ([(("material", 2, "distribution"), "phong")], "material[2].distribution", 'one of "beckmann", "ggx"'),
    # camera
    ([(("camera", "eye"), [0, 5, 0]), (("camera", "target"), [0, 0, 0])], "camera.up", "not parallel"),
    ([(("camera", "eye"), [0, -5, 0]), (("camera", "target"), [0, 0, 0])], "camera.up", "not parallel"),
    ([(("camera", "target"), [1, 2, 5])], "camera.target", "a target different from the eye"),
    ([(("camera", "width"), 0)], "camera.width", "expected an integer in [1, 16384], got 0"),
    ([(("camera", "height"), 20000)], "camera.height", "got 20000"),
    ([(("camera", "fov"), 0)], "camera.fov", "> 0"),
    ([(("camera", "fov"), 180)], "camera.fov", "<= 179"),
    ([(("camera",), DELETE)], "camera", "missing; expected a [camera] table"),
    # objects and lights
    ([(("object",), [])], "object", "at least one [[object]]"),
    ([(("object", 0, "shape"), DELETE)], "object[0].shape", "missing"),
    ([(("object", 5, "file"), "meshes/nope.obj")], "object[5].file", "mesh file not found"),
    ([(("object", 5, "file"), "x" * 300)], "object[5].file", "mesh file not found"),     # no OSError
    ([(("object", 5, "file"), DELETE)], "object[5].file", "missing"),
    ([(("object", 5, "normals"), "analytic")], "object[5].normals", "primitive shape"),
    ([(("light", 4, "size"), [1, 1])], "light[4].size", "a disk has radius, not size"),
    ([(("light", 3, "radius"), 1)], "light[3].radius", "a rectangle has size"),
    ([(("light", 3, "shape"), "sphere")], "light[3].shape", 'one of "rectangle", "disk"'),
    ([(("light", 3, "samples"), 0)], "light[3].samples", "got 0"),
    ([(("light", 0, "position"), DELETE)], "light[0].position", "missing; expected a list of 3 numbers"),
    ([(("light", 0), [])], "light[0]", "expected a table"),
    ([(("ambient", "radiance"), DELETE)], "ambient.radiance", "missing"),
]


def _ids(case):
    return case[1] + ":" + case[2][:24]


@pytest.fixture(scope="module")
def full_doc(full_scene_text):
    return tomllib.loads(full_scene_text)


@pytest.mark.parametrize("edits, key, expected", ERRORS, ids=map(_ids, ERRORS))
def test_error_names_file_key_and_expectation(full_doc, scene_dir, edits, key, expected):
    doc = copy.deepcopy(full_doc)
    for path, value in edits:
        _edit(doc, path, value)
    file = scene_dir / "bad.toml"
    with pytest.raises(phong.SceneError) as info:
        parse_scene(doc, file)
    e = info.value
    assert (e.file, e.key) == (str(file), key)
    assert expected in e.detail
    assert str(e) == f"{file}: {key}: {e.detail}"


def test_full_scene_is_valid_as_a_dict(full_doc, scene_dir):
    """The base of ERRORS loads, so every error above comes from its one edit."""
    assert len(parse_scene(copy.deepcopy(full_doc), scene_dir / "full.toml").objects) == 6


def test_unknown_keys_all_listed(full_doc, scene_dir):
    doc = copy.deepcopy(full_doc)
    doc["camera"].update(zoom=1, aperture=2)
    with pytest.raises(phong.SceneError, match=r"camera\.aperture: unknown key \(also: zoom\)"):
        parse_scene(doc, scene_dir / "s.toml")


def test_message_stays_one_line(full_doc, scene_dir):
    doc = copy.deepcopy(full_doc)
    doc["camera"]["a\nb\u2028c"] = 1
    doc["material"][0]["name"] = "two\nlines"
    with pytest.raises(phong.SceneError) as info:
        parse_scene(doc, scene_dir / "s.toml")
    assert len(str(info.value).splitlines()) == 1
    assert "camera.a\\nb\\u2028c: unknown key" in str(info.value)


# --------------------------------------------------------------------------- errors (file level)

@pytest.mark.parametrize("text, key, expected", [
    ("fov = nan", "camera.fov", "expected a finite number, got nan"),
    ("fov = inf", "camera.fov", "expected a finite number, got inf"),
    ("fov = -inf", "camera.fov", "finite"),
    ("fov = 1e400", "camera.fov", "finite"),                      # TOML overflows to inf
    ("fov = 1" + "0" * 400, "camera.fov", "|x| <= 1e30"),         # a TOML integer beyond float
    ("width = 0", "camera.width", "got 0"),
    ("up = [0, 0, 1]", "camera.up", "not parallel"),
    ("target = [0, 0, 4]", "camera.target", "different from the eye"),
])
def test_camera_line_errors(write_scene, tiny_scene_text, text, key, expected):
    key_name = text.split(" =")[0]
    lines = [ln for ln in tiny_scene_text.splitlines() if not ln.startswith(key_name + " =")]
    path = write_scene("\n".join(lines).replace("[camera]", f"[camera]\n{text}"))
    with pytest.raises(phong.SceneError) as info:
        phong.load_scene(path)
    assert (info.value.key, info.value.file) == (key, str(path))
    assert expected in info.value.detail


@pytest.mark.parametrize("content, expected", [
    (b"[camera\nfov = 40\n", "invalid TOML"),
    (b"[camera]\nfov = 40\nfov = 41\n", "invalid TOML"),
    (b"a = " + b"[" * 5000 + b"]" * 5000, "invalid TOML"),                 # no RecursionError
    (b"a = " + b"9" * 5000, "invalid TOML"),                                # no int-conversion ValueError
    (b"[camera]\nfov = 40 # caf\xe9\n", "cannot read the file ('utf-8' codec can't decode"),
    (b"\xff\xfe[\x00c\x00", "cannot read the file"),
])
def test_unparseable_file(write_scene, content, expected):
    path = write_scene(content)
    with pytest.raises(phong.SceneError) as info:
        phong.load_scene(path)
    assert info.value.key == "" and str(info.value).startswith(f"{path}: {expected}")


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(phong.SceneError, match=r"nope\.toml: file not found$"):
        phong.load_scene(tmp_path / "nope.toml")
    with pytest.raises(phong.SceneError, match="cannot read the file"):
        phong.load_scene(tmp_path)


# --------------------------------------------------------------------------- mesh files

MESH_SCENE = MINIMAL + '\n[[object]]\nshape = "mesh"\nfile = "meshes/{name}"\nmaterial = "m"\n'


@pytest.mark.parametrize("name, content, expected", [
    ("garbage.ply", bytes(range(256)) * 3, "cannot read mesh"),
    ("garbage.obj", b"\x89\xfe\x00garbage\xff" * 40, "cannot read mesh"),
    ("garbage.stl", b"\x00\xff" * 200, "cannot read mesh"),
    ("truncated.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", "cannot read mesh"),
    ("empty.obj", b"", "holds no triangles"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "holds no triangles"),
    ("bad-index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "cannot read mesh"),
])
def test_unreadable_mesh(write_scene, scene_dir, name, content, expected):
    (scene_dir / "meshes" / name).write_bytes(content)
    path = write_scene(MESH_SCENE.format(name=name))
    scene = phong.load_scene(path)                       # the loader checks the file is there ...
    assert scene.objects[1].file == scene_dir / "meshes" / name
    with pytest.raises(phong.SceneError) as info:        # ... geometry reads it
        geometry.scene_geometry(scene)
    assert (info.value.file, info.value.key) == (str(path), "object[1].file")
    assert expected in info.value.detail and name in info.value.detail


def test_missing_mesh_names_object_index(write_scene):
    path = write_scene(MESH_SCENE.format(name="nope.ply"))
    with pytest.raises(phong.SceneError) as info:
        phong.load_scene(path)
    assert str(info.value) == f"{path}: object[1].file: mesh file not found: {Path(path).parent}/meshes/nope.ply"


@pytest.mark.parametrize("key, toml_key, value", [
    ("object[0].radius", "radius", "1e20"),
    ("camera.eye", None, None),
])
def test_lengths_beyond_float32_reach_are_refused(tmp_path, key, toml_key, value):
    """A radius of 1e20 m squared overflows float32 (Gouraud turned NaN): the loader refuses
    lengths beyond phong.scene.MAX_LENGTH, naming the key."""
    text = """
[camera]
eye = [0, 0, 4]
[[material]]
name = "m"
[[object]]
shape = "sphere"
radius = 1
material = "m"
"""
    if toml_key:
        text = text.replace("radius = 1", f"{toml_key} = {value}")
    else:
        text = text.replace("eye = [0, 0, 4]", "eye = [0, 0, 4e13]")
    f = tmp_path / "far.toml"
    f.write_text(text)
    with pytest.raises(phong.SceneError) as e:
        phong.load_scene(f)
    assert e.value.key == key and "within 1e+12 m" in str(e.value)
