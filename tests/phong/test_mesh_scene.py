"""A mesh file alone is a scene (phong.mesh_scene): the default camera frames the mesh's bounding
sphere, three lights (key point, fill directional, rim spot) and a grey floor under it; `phong
render` takes mesh files and folders of them. The real meshes of ../shared/assets/meshes where
they exist: every one renders, lit, without NaN."""
from pathlib import Path

import numpy as np
import pytest

import phong
from phong import camera, cli, geometry, mesh_scene
from tests.meshes import TETRA_OBJ

ASSETS = Path(__file__).resolve().parents[2].parent / "shared" / "assets"


@pytest.fixture
def tetra(tmp_path):
    f = tmp_path / "tetra.obj"
    f.write_text(TETRA_OBJ)
    return f


def _projected(scene, p):
    """Pixel coordinates of world points ``p`` in the scene's camera."""
    view = camera.view(scene.camera, 1)
    rel = np.asarray(p) - np.asarray(scene.camera.eye)
    z = rel @ view.forward
    x = (rel @ view.right) / (z * view.tan_x)
    y = (rel @ view.up) / (z * view.tan_y)
    return (x + 1) / 2 * scene.camera.width, (1 - y) / 2 * scene.camera.height


def test_the_default_scene_frames_the_mesh(tetra):
    s = phong.load_scene(tetra)
    assert s.name == "tetra" and "A mesh alone" in s.description and "grey floor" in s.description
    assert [light.type for light in s.lights] == ["point", "directional", "spot"]
    mesh, floor = geometry.scene_geometry(s).meshes
    x, y = _projected(s, mesh.positions)
    assert (x > 0).all() and (x < s.camera.width).all() and (y > 0).all() and (y < s.camera.height).all()
    assert floor.positions[:, 1].max() == pytest.approx(mesh.positions[:, 1].min())
    # the key light delivers E = 2.5 W/m^2 at the centre of the bounding sphere
    c = np.asarray(s.camera.target)
    key = s.lights[0]
    assert key.intensity[0] / np.sum((np.asarray(key.position) - c) ** 2) == pytest.approx(2.5)
    img = phong.render(s)
    assert np.isfinite(img).all() and img.max() > 0


def test_a_mesh_without_materials_is_grey_plastic(tmp_path):
    import trimesh
    trimesh.creation.box().export(tmp_path / "box.ply")
    s = phong.load_scene(tmp_path / "box.ply")
    m = s.material(s.objects[0].material)
    assert (m.bsdf, m.diffuse, m.specular, m.exponent) == ("phong", (0.5,) * 3, (0.1,) * 3, 40.0)
    assert "a grey plastic" in s.description


def test_phong_render_takes_mesh_files_and_folders(tetra, tmp_path, capsys):
    assert mesh_scene.is_mesh(tetra) and not mesh_scene.is_mesh(tmp_path / "scene.toml")
    assert cli.scene_files([tmp_path]) == [tetra]
    out = tmp_path / "out"
    assert cli.main(["render", str(tmp_path), "-o", str(out), "--width", "24", "--height", "24"]) == 0
    img = phong.read_exr(out / "tetra.exr")
    assert img.shape == (24, 24, 3) and np.isfinite(img).all() and img.max() > 0


def test_a_missing_or_broken_mesh_names_the_file(tmp_path):
    with pytest.raises(phong.SceneError, match="nothing.obj: file not found"):
        phong.load_scene(tmp_path / "nothing.obj")
    (tmp_path / "empty.obj").write_text("# no vertices\n")
    with pytest.raises(phong.SceneError, match="empty.obj: "):
        phong.load_scene(tmp_path / "empty.obj")


@pytest.mark.skipif(not (ASSETS / "meshes").is_dir(), reason=f"no real assets at {ASSETS}")
@pytest.mark.parametrize("name", ["beetle", "ogre", "spot", "stanford-bunny", "suzanne", "teapot"])
def test_every_real_mesh_renders_lit_without_nan(name):
    s = phong.load_scene(ASSETS / "meshes" / f"{name}.obj")
    f = phong.render(s, width=32, height=32, buffers=True)
    assert np.isfinite(f.image).all()
    on_mesh = f.buffers["object"] == 0
    assert on_mesh.sum() > 30 and f.image[on_mesh].max() > 0.05


def test_phong_validate_run_takes_a_mesh_alone(tetra, tmp_path):
    """`phong-validate run tetra.obj`: a page that states the default scene, a verdict, the
    stability checks and finite images (tiny: 8 reference samples, one timing run)."""
    import json

    from validation.commands import main as phong_validate
    out = tmp_path / "report"
    status = phong_validate(["run", str(tetra), "-o", str(out), "--spp", "8", "--timing-runs", "1"])
    assert status in (0, 1)                       # a verdict, never bad input (2) or a crash
    (s,) = json.loads((out / "metrics.json").read_text())["scenes"]
    assert s["name"] == "tetra" and s["verdict"] in ("pass", "fail", "diverges")
    assert "A mesh alone" in s["description"] and "A mesh alone" in (out / s["page"]).read_text()
    assert s["stability"]["verdict"] in ("pass", "fail") and s["stability"]["checks"]
    for f in s["files"]["renders"].values():
        assert np.isfinite(phong.read_exr(out / s["slug"] / f["exr"])).all()
