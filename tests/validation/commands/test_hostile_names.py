"""Hostile names end to end: scenes and materials named ``../../x``, ``/abs``, ``a/b``, ``..``, with a
NUL, 300 characters long, and ``a b`` / ``a/b`` / ``a-b`` (equal after the slug), through `run`
(with --history), `dashboard`, `sweep`, `study`, `fit`, `atlas`, `history` (a commit's run in a
worktree of a copy of this checkout) and `compare` of a foreign metrics.json. Nothing is written
outside the output folder (every command runs in an empty working directory inside the test's tree,
and the whole tree is compared before and after), every scene has a folder of its own, and a name
that cannot be used is refused with exit status 2 and one line naming the file and the key.
"""
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.builders import POINT, camera_at, glossy, lambertian, one_sphere, scene_doc, scene_file, sphere
from validation.commands import main as phong_validate
from validation.names import folder_name

HOSTILE = ["../../x", "/abs", "a/b", "..", "nul\0name", "n" * 300, "a b", "a-b"]
SMALL = ["--spp", "16", "--supersample", "1", "--timing-runs", "1"]


def _tag(name: str) -> str:
    return hashlib.sha256(name.encode()).hexdigest()[:8]


def _tree(root: Path) -> set[str]:
    """Every file and folder under ``root``, relative."""
    return {p.relative_to(root).as_posix() for p in root.rglob("*")}


def _written(root: Path, before: set[str], *allowed: str) -> set[str]:
    """What appeared under ``root`` outside the ``allowed`` paths (and their parents)."""
    def inside(p):
        return any(p == a or p.startswith(a + "/") or a.startswith(p + "/") for a in allowed)
    return {p for p in _tree(root) - before if not inside(p)}


def _call(argv, root: Path, capsys):
    """phong-validate with the working directory an empty folder of the tree: a relative path that
    escaped would land in the tree and be seen."""
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root / "cwd")
        try:
            status = phong_validate([str(a) for a in argv])
        except SystemExit as e:
            status = e.code
    cap = capsys.readouterr()
    return status, cap.out, cap.err


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """The tree: scenes/sN.toml, one per hostile name (8 x 8 pixels, a glossy sphere, a point light),
    and cwd/, the commands' empty working directory."""
    root = tmp_path_factory.mktemp("hostile")
    (root / "scenes").mkdir()
    (root / "cwd").mkdir()
    for i, name in enumerate(HOSTILE):
        scene_file(root / "scenes" / f"s{i}.toml", one_sphere(glossy(0.5, 0.3, 20), size=8, name=name))
    return root


@pytest.fixture(scope="module")
def ran(root, tmp_path_factory):
    """`run scenes/ -o w/o/out --history w/h.db` (the cache outside the tree): (status, stderr, tree before)."""
    before = _tree(root)
    cache = tmp_path_factory.mktemp("hostile-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PHONG_CACHE", str(cache))
        mp.chdir(root / "cwd")
        try:
            status = phong_validate(["run", str(root / "scenes"), "-o", str(root / "w" / "o" / "out"),
                                     "--history", str(root / "w" / "h.db"), "--must-pass", "none", *SMALL])
        except SystemExit as e:
            status = e.code
    return status, before


def test_run_writes_every_scene_into_a_folder_of_its_own_inside_outdir(root, ran):
    status, before = ran
    assert status == 0
    assert _written(root, before, "w/o/out", "w/h.db", "w/h.images") == set()
    assert not Path("/abs").exists()
    out = root / "w" / "o" / "out"
    doc = json.loads((out / "metrics.json").read_text())
    slugs = {s["name"]: s["slug"] for s in doc["scenes"]}
    assert sorted(slugs) == sorted(HOSTILE)
    assert slugs == {n: folder_name(n) for n in HOSTILE} and len(set(slugs.values())) == len(HOSTILE)
    assert slugs["a-b"] == "a-b" and slugs["a b"] == f"a-b-{_tag('a b')}" and slugs["a/b"] == f"a-b-{_tag('a/b')}"
    assert slugs["../../x"] == f"x-{_tag('../../x')}" and slugs[".."] == f"scene-{_tag('..')}"
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(slugs.values())
    for s in doc["scenes"]:
        assert (out / s["slug"] / "index.html").is_file() and s["page"] == f"{s['slug']}/index.html"


def test_dashboard_gives_every_scene_a_page_of_its_own(root, ran, capsys):
    before = _tree(root)
    status, _, err = _call(["dashboard", "--history", root / "w" / "h.db", "-o", root / "w" / "site", "--images", "1"],
                           root, capsys)
    assert status == 0, err
    assert _written(root, before, "w/site") == set()
    doc = json.loads((root / "w" / "site" / "dashboard.json").read_text())
    pages = {s["name"]: s["page"] for s in doc["scenes"]}
    assert pages == {n: f"scenes/{folder_name(n)}.html" for n in HOSTILE}
    assert sorted(p.name for p in (root / "w" / "site" / "scenes").iterdir()) == sorted(
        f"{folder_name(n)}.html" for n in HOSTILE)


def test_sweep_writes_into_the_run_folders(root, ran, capsys):
    before = _tree(root)
    names = ["../../x", "a b", "a/b", "a-b"]
    files = [root / "scenes" / f"s{HOSTILE.index(n)}.toml" for n in names]
    status, _, err = _call(["sweep", *files, "-o", root / "w" / "sweeps", "--quick", "--runs", "1"], root, capsys)
    assert status == 0, err
    assert _written(root, before, "w/sweeps") == set()
    assert sorted(p.name for p in (root / "w" / "sweeps").iterdir()) == sorted(folder_name(n) for n in names)
    for n in names:
        assert json.loads((root / "w" / "sweeps" / folder_name(n) / "sweep.json").read_text())["scene"] == n


def test_sweep_refuses_two_scenes_of_one_name(root, capsys, tmp_path):
    twin = shutil.copy(root / "scenes" / "s0.toml", tmp_path / "twin.toml")
    status, _, err = _call(["sweep", root / "scenes" / "s0.toml", twin, "-o", tmp_path / "sweeps", "--quick"],
                           root, capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "twin.toml" in err and "name" in err and f"x-{_tag('../../x')}" in err and "distinct names" in err
    assert not (tmp_path / "sweeps").exists()


def test_study_stays_in_its_folder(root, capsys):
    before = _tree(root)
    status, _, err = _call(["study", root / "scenes" / "s0.toml", "--vary", "camera.fov=40", "-o", root / "w" / "study",
                            *SMALL], root, capsys)
    assert status == 0, err
    assert _written(root, before, "w/study") == set()
    assert json.loads((root / "w" / "study" / "study.json").read_text())["scene"] == "../../x"


def test_fit_names_every_material_s_figures_apart(root, capsys):
    names = ["../../x", "..", "n" * 300, "a b", "a/b", "a-b"]
    mats = [lambertian(0.2 + 0.05 * i, name=n) for i, n in enumerate(names)]
    doc = scene_doc(name="materials", camera=camera_at((0, 0, 4), target=(0, 0, 0), size=8), materials=mats,
                    objects=[sphere(n, center=(i, 0, 0), radius=0.2, subdivisions=1) for i, n in enumerate(names)],
                    lights=[POINT])
    scene_file(root / "materials.toml", doc)
    before = _tree(root)
    status, _, err = _call(["fit", root / "materials.toml", "-o", root / "w" / "fit", "--samples", "256"], root, capsys)
    assert status == 0, err
    assert _written(root, before, "w/fit") == set()
    fits = json.loads((root / "w" / "fit" / "fit.json").read_text())["fits"]
    assert [e["material"] for e in fits] == names
    stems = {e["material"]: e["figures"]["lobes"] for e in fits}
    assert stems == {e["material"]: f"fit/{folder_name(e['material'], 'material')}-{e['digest'][:8]}_lobes.png"
                     for e in fits}
    assert len(set(stems.values())) == len(names)
    assert sorted(p.name for p in (root / "w" / "fit" / "fit").glob("*.png")) == sorted(
        Path(e["figures"][k]).name for e in fits for k in ("lobes", "residuals"))


def test_atlas_stays_in_its_folder(root, capsys):
    before = _tree(root)
    status, _, err = _call(["atlas", "-o", root / "w" / "at las", "--family", "Cu", "--roughness", "0.5", "--size",
                            "8", "--spp", "4", "--samples", "256"], root, capsys)
    assert status == 0, err
    assert _written(root, before, "w/at las") == set()
    assert (root / "w" / "at las" / "atlas.json").is_file()


@pytest.mark.parametrize("key, value, where", [
    ("slug", "../../x", "scenes[0].slug"),
    ("slug", "/abs", "scenes[0].slug"),
    ("exr", "../../../x.exr", "scenes[0].files.renders['truth'].exr"),
])
def test_compare_refuses_a_foreign_report_whose_names_leave_it(root, ran, tmp_path, capsys, key, value, where):
    out = root / "w" / "o" / "out"
    doc = json.loads((out / "metrics.json").read_text())
    if key == "slug":
        doc["scenes"][0]["slug"] = value
    else:
        doc["scenes"][0]["files"]["renders"]["truth"]["exr"] = value
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "metrics.json").write_text(json.dumps(doc))
    status, _, err = _call(["compare", out, foreign], root, capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert f"{foreign / 'metrics.json'}: {where}: {value!r} is not a file or folder name" in err


def test_history_records_a_commit_s_hostile_scenes_in_its_own_tree(root, tmp_path_factory):
    """`history BASE..NEXT` on a copy of this checkout: NEXT's own run of three hostile scenes (a child
    process in a worktree), recorded; nothing lands in the tree but the history, its images, the
    environments and the logs."""
    from tests.validation.history.test_backfill import _commit, copy_of_this_checkout
    from validation.history.database import open_history
    from validation.history.record import load_run
    repo = copy_of_this_checkout(tmp_path_factory.mktemp("hostile-repo") / "repo")
    base = _commit(repo, "base: this checkout")
    with open(repo / "README.md", "a") as f:
        f.write("\nA line of the hostile-names test.\n")
    head = _commit(repo, "next: a README line")
    names = ["../../x", "a b", "a-b"]
    scenes = [str(root / "scenes" / f"s{HOSTILE.index(n)}.toml") for n in names]
    w = root / "hist"
    before = _tree(root)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PHONG_CACHE"] = str(tmp_path_factory.mktemp("hostile-history-cache"))
    p = subprocess.run([sys.executable, "-m", "validation", "history", f"{base}..{head}", "--repo", str(repo),
                        "--history", str(w / "h.sqlite"), "--env-dir", str(w / "envs"), "--logs", str(w / "logs"),
                        "--branch", "main", *scenes, "--must-pass", "none", *SMALL],
                       cwd=root / "cwd", env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"[1/1] {head[:12]} recorded run 1" in p.stdout, p.stdout
    assert _written(root, before, "hist/h.sqlite", "hist/h.images", "hist/envs", "hist/logs") == set()
    history = open_history(str(w / "h.sqlite"))
    try:
        assert sorted(load_run(history, 1).scenes) == sorted(names)
    finally:
        history.close()
