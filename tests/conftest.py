"""Shared fixtures: a scene file that uses every key of the format, a tiny renderable one, a mesh;
and the session's closing count of busy-machine skips (tests/busy.py)."""
import pytest

from tests import busy
from tests.builders import POINT, material, one_sphere, sphere, toml_text
from tests.meshes import TETRA_OBJ

# Every key of the scene format, version 1 (README.md, "The scene format"). Indices matter to the tests:
# material[0..4] = phong, diffuse, roughplastic, roughconductor by name, by eta / k;
# object[0..5] = sphere, plane, box, cylinder, torus, mesh; light[0..4] = point, directional,
# spot, rectangle area, disk area.
FULL_SCENE = """\
name = "full"
description = "every key of the format"

[camera]
eye = [1, 2, 5]
target = [0, 0.5, 0]
up = [0, 1, 0]
fov = 35
width = 32
height = 24

[render]
shading = "gouraud"
model = "classic"
supersample = 2

[reference]
spp = 64
integrator = "path"
max_depth = 4

[effects]
shadows = false
indirect = true

[shadows]
resolution = 512
area_resolution = 64
bias = 0.5
slope_bias = 1.5
pcf = 5

[[material]]
name = "red-plastic"
bsdf = "phong"
diffuse = [0.5, 0.1, 0.1]
specular = 0.3
exponent = 50
ambient = [0.2, 0.05, 0.05]

[[material]]
name = "chalk"
bsdf = "diffuse"
diffuse = 0.8

[[material]]
name = "plastic"
bsdf = "roughplastic"
diffuse = [0.1, 0.2, 0.6]
alpha = 0.2
distribution = "ggx"
ior = 1.5

[[material]]
name = "gold"
bsdf = "roughconductor"
alpha = 0.05
conductor = "Au"

[[material]]
name = "custom-metal"
bsdf = "roughconductor"
distribution = "beckmann"
eta = [0.2, 0.9, 1.1]
k = 3.9

[[object]]
shape = "sphere"
name = "ball"
center = [0, 1, 0]
radius = 0.5
subdivisions = 2
normals = "analytic"
material = "red-plastic"

[[object]]
shape = "plane"
center = [0, 0, 0]
normal = [0, 2, 0]
size = [4, 3]
subdivisions = 1
normals = "face"
material = "chalk"
transform = { translate = [0, -0.5, 0], rotate = { axis = [1, 0, 0], angle = 10 }, scale = 2 }

[[object]]
shape = "box"
center = [1, 0, 0]
size = [0.5, 0.6, 0.7]
material = "plastic"
transform = { scale = [1, 2, 3] }

[[object]]
shape = "cylinder"
center = [-1, 0, 0]
radius = 0.3
height = 0.8
subdivisions = 1
material = "gold"

[[object]]
shape = "torus"
center = [0, 0, -1]
major_radius = 0.6
minor_radius = 0.2
subdivisions = 1
material = "custom-metal"

[[object]]
shape = "mesh"
file = "meshes/tetra.obj"
normals = "face"
material = "chalk"
[object.transform]
translate = [0, 0, 1]
rotate = { axis = [0, 0, 3], angle = -45 }

[[light]]
type = "point"
position = [2, 2, 3]
intensity = 10

[[light]]
type = "directional"
direction = [0, -2, 0]
irradiance = [1, 2, 3]

[[light]]
type = "spot"
position = [0, 3, 0]
target = [0, 0, 0]
intensity = 20
cutoff = 30
beam = 22.5

[[light]]
type = "area"
shape = "rectangle"
center = [0, 3, 0]
normal = [0, -1, 0]
size = [1, 0.5]
radiance = 5
samples = 4

[[light]]
type = "area"
shape = "disk"
center = [1, 3, 0]
normal = [0, 0, -5]
radius = 0.25
radiance = [1, 0, 2]

[ambient]
radiance = 0.1
"""

# Small enough to render in a few hundred milliseconds: 16 x 16, 80 triangles, the loader's phong
# material (kd 0.5), one point light. Tests edit its text (one key per line) to make bad files.
TINY_SCENE = toml_text(one_sphere(material(diffuse=0.5), POINT, size=16, obj=sphere(subdivisions=1)))


def _scene_folder(root):
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    (root / "meshes" / "tetra.obj").write_text(TETRA_OBJ)
    return root


@pytest.fixture
def scene_dir(tmp_path):
    """A fresh folder holding meshes/tetra.obj, for scene files written next to it."""
    return _scene_folder(tmp_path / "scenes")


@pytest.fixture(scope="session")
def shared_scene_dir(tmp_path_factory):
    """As scene_dir, once per session (for hypothesis tests, which refuse function-scoped fixtures)."""
    return _scene_folder(tmp_path_factory.mktemp("scenes"))


@pytest.fixture
def write_scene(scene_dir):
    """write_scene(text, name="scene.toml") -> the path of a scene file in scene_dir."""
    def write(text, name="scene.toml"):
        path = scene_dir / name
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        return path
    return write


@pytest.fixture(scope="session")
def full_scene_text():
    return FULL_SCENE


@pytest.fixture(scope="session")
def tiny_scene_text():
    return TINY_SCENE


@pytest.fixture(scope="session")
def browser():
    """Headless Chromium through playwright, once per session (tests/browser.py)."""
    from pathlib import Path

    from tests.browser import ARGS, CHROMIUM
    sync_api = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip("no chromium (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    busy.note(report, call)
    return report


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_terminal_summary(terminalreporter):
    # around the terminal's own summary, so the count comes after the short test summary (-ra)
    yield
    busy.summary(terminalreporter)
