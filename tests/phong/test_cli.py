"""`phong render`: bad input exits 2 with one line naming file and key, and writes nothing; good input renders."""
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import phong
from phong.cli import main

# The console script next to the interpreter (.venv/bin/phong), else the module it runs.
_SCRIPT = Path(sys.executable).with_name("phong")
PHONG = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "phong.cli"]
TIMINGS = re.compile(r" in \d+\.\d ms \((\w+ \d+\.\d ms, )*\w+ \d+\.\d ms\)$")


def run_main(argv, capsys):
    """phong.cli.main in-process: (exit status, stdout, stderr)."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:          # argparse errors exit from inside parse_args
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def assert_refused(rc, err, *names):
    assert rc == 2
    assert len(err.splitlines()) == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    for name in names:
        assert str(name) in err, (name, err)


def files_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


# --------------------------------------------------------------------------- bad scene files

MESH_OBJECT = '\n[[object]]\nshape = "mesh"\nfile = "meshes/{}"\nmaterial = "m"\n'
SPOT = '\n[[light]]\ntype = "spot"\nposition = [0, 3, 0]\ntarget = [0, 0, 0]\nintensity = 5\ncutoff = 20\nbeam = 25\n'


def _sub(old, new):
    return lambda text: text.replace(old, new, 1)


def _add(extra):
    return lambda text: text + extra


# (edit of the tiny scene, mesh files to write, the key the message names, a fragment of it)
BAD_SCENES = {
    "nan": (_sub("fov = 40", "fov = nan"), {}, "camera.fov", "finite"),
    "inf-intensity": (_sub("intensity = 10", "intensity = inf"), {}, "light[0].intensity", "finite"),
    "negative-intensity": (_sub("intensity = 10", "intensity = -1"), {}, "light[0].intensity", ">= 0"),
    "unknown-top-key": (lambda t: "colour = 1\n" + t, {}, "colour", "unknown key"),
    "unknown-nested-key": (_sub("diffuse = 0.5", "diffuse = 0.5\nglossy = 1"), {}, "material[0].glossy",
                           "unknown key"),
    "wrong-type": (_sub("subdivisions = 1", 'subdivisions = "one"'), {}, "object[0].subdivisions", "integer"),
    "beam-over-cutoff": (_add(SPOT), {}, "light[1].beam", "beam <= cutoff"),
    "unknown-material": (_sub('material = "m"', 'material = "gold"'), {}, "object[0].material", "'gold'"),
    "duplicate-material": (_sub("[[object]]", '[[material]]\nname = "m"\n\n[[object]]'), {}, "material[1].name",
                           "duplicate"),
    "up-parallel": (_sub("fov = 40", "fov = 40\nup = [0, 0, -1]"), {}, "camera.up", "parallel"),
    "width-0": (_sub("width = 16", "width = 0"), {}, "camera.width", "got 0"),
    "zero-rotate-axis": (_sub("subdivisions = 1", "subdivisions = 1\ntransform = { rotate = { axis = [0, 0, 0], "
                                                  "angle = 5 } }"), {}, "object[0].transform.rotate.axis", "zero"),
    "invalid-toml": (_sub("[camera]", "[camera"), {}, "", "invalid TOML"),
    "not-utf8": (lambda t: t.encode() + b"# \xe9\xff\n", {}, "", "utf-8"),
    "missing-mesh": (_add(MESH_OBJECT.format("nope.obj")), {}, "object[1].file", "not found"),
    "garbage-mesh": (_add(MESH_OBJECT.format("bad.ply")), {"bad.ply": bytes(range(256)) * 4}, "object[1].file",
                     "cannot read mesh"),
    "no-triangles": (_add(MESH_OBJECT.format("pts.obj")), {"pts.obj": b"v 0 0 0\nv 1 0 0\n"}, "object[1].file",
                     "no triangles"),
}


def _bad_scene(case, tiny_scene_text, scene_dir):
    edit, meshes, key, fragment = BAD_SCENES[case]
    for name, content in meshes.items():
        (scene_dir / "meshes" / name).write_bytes(content)
    text = edit(tiny_scene_text)
    path = scene_dir / "bad.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path, key, fragment


@pytest.mark.parametrize("case", BAD_SCENES)
def test_bad_scene_in_process(case, tiny_scene_text, scene_dir, tmp_path, capsys):
    path, key, fragment = _bad_scene(case, tiny_scene_text, scene_dir)
    rc, out, err = run_main(["render", path, "-o", tmp_path / "out" / "img.png"], capsys)
    assert_refused(rc, err, f"phong: error: {path}: {key}" if key else f"phong: error: {path}: ", fragment)
    assert out == ""
    assert files_under(tmp_path / "out") == []                  # no image, no temporary file


@pytest.mark.parametrize("case", ["nan", "garbage-mesh", "not-utf8"])
def test_bad_scene_subprocess(case, tiny_scene_text, scene_dir, tmp_path):
    path, key, fragment = _bad_scene(case, tiny_scene_text, scene_dir)
    p = subprocess.run([*PHONG, "render", str(path), "-o", str(tmp_path / "out" / "img.exr")],
                       capture_output=True, text=True, timeout=60)
    assert_refused(p.returncode, p.stderr, path, key, fragment)
    assert p.stdout == "" and files_under(tmp_path / "out") == []


def test_bad_mesh_in_a_later_scene_writes_nothing(tiny_scene_text, scene_dir, tmp_path, capsys):
    """Every scene (its meshes included) is checked before the first image is written."""
    (scene_dir / "a.toml").write_text(tiny_scene_text)
    (scene_dir / "meshes" / "bad.obj").write_bytes(b"\x00\xff garbage \x89" * 50)
    (scene_dir / "b.toml").write_text(tiny_scene_text + MESH_OBJECT.format("bad.obj"))
    rc, out, err = run_main(["render", scene_dir, "-o", tmp_path / "out"], capsys)
    assert_refused(rc, err, scene_dir / "b.toml", "object[1].file", "cannot read mesh")
    assert out == "" and files_under(tmp_path / "out") == []


# --------------------------------------------------------------------------- bad command lines

@pytest.fixture
def tiny(write_scene, tiny_scene_text):
    return write_scene(tiny_scene_text, "tiny.toml")


@pytest.mark.parametrize("args, expected", [
    (["--shading", "toon"], "argument --shading: invalid choice: 'toon'"),
    (["--model", "pbr"], "argument --model: invalid choice: 'pbr'"),
    (["--width", "0"], "argument --width: expected a positive integer, got 0"),
    (["--height", "-3"], "argument --height: expected a positive integer, got -3"),
    (["--width", "abc"], "argument --width: expected a positive integer, got 'abc'"),
    (["--width", "20000"], "--width: expected at most 16384, got 20000"),
    (["--supersample", "17"], "--supersample: expected at most 16, got 17"),
    (["--backend", "metal"], "argument --backend: invalid choice: 'metal'"),
    (["--exposure", "nan"], "argument --exposure: expected a finite number of stops in [-100, 100], got 'nan'"),
    (["--exposure", "2000"], "argument --exposure: expected a finite number of stops"),     # 2^EV overflows
    (["--exposure", "bright"], "argument --exposure: expected a number, got 'bright'"),
    (["-o", "@/img.jpg"], "@/img.jpg: unknown image type '.jpg'; expected OUT.exr, OUT.png or a folder"),
    (["-o", "@/img.tiff"], "unknown image type '.tiff'"),
])
def test_bad_flag(args, expected, tiny, tmp_path, capsys):
    args = [a.replace("@", str(tmp_path / "out")) for a in args]
    rc, out, err = run_main(["render", tiny, *args, *([] if "-o" in args else ["-o", tmp_path / "out"])], capsys)
    assert_refused(rc, err, expected.replace("@", str(tmp_path / "out")))
    assert files_under(tmp_path / "out") == []


def test_missing_scene_path(tmp_path, capsys):
    rc, _, err = run_main(["render", tmp_path / "nope.toml", "-o", tmp_path / "o.png"], capsys)
    assert_refused(rc, err, f"phong: error: {tmp_path / 'nope.toml'}: file not found")
    assert files_under(tmp_path) == []


def test_folder_without_scenes(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    rc, _, err = run_main(["render", tmp_path / "empty", "-o", tmp_path / "out"], capsys)
    assert_refused(rc, err, f"{tmp_path / 'empty'}: no *.toml scene files in this folder")
    assert files_under(tmp_path) == ["empty"]


def test_one_output_file_for_two_scenes(tiny, scene_dir, tmp_path, capsys):
    other = scene_dir / "other.toml"
    other.write_text(tiny.read_text())
    rc, _, err = run_main(["render", tiny, other, "-o", tmp_path / "out" / "o.png"], capsys)
    assert_refused(rc, err, "o.png: one output file for 2 scenes; give a folder instead")
    assert files_under(tmp_path / "out") == []


def test_no_subcommand_and_no_scene(capsys):
    rc, _, err = run_main([], capsys)
    assert_refused(rc, err, "the following arguments are required")
    rc, _, err = run_main(["render"], capsys)
    assert_refused(rc, err, "the following arguments are required: SCENE")


def test_output_that_is_a_folder(tiny, tmp_path, capsys):
    """The rename onto a folder fails: exit 2, and the temporary file is removed."""
    (tmp_path / "out" / "img.png").mkdir(parents=True)
    rc, out, err = run_main(["render", tiny, "-o", tmp_path / "out" / "img.png", "--width", "8", "--height", "8"],
                            capsys)
    assert_refused(rc, err, f"{tmp_path / 'out' / 'img.png'}: cannot write")
    assert files_under(tmp_path / "out") == ["img.png"]


def test_unwritable_output(tiny, tmp_path, capsys):
    blocker = tmp_path / "out" / "file.txt"
    blocker.parent.mkdir()
    blocker.write_text("not a folder")
    rc, out, err = run_main(["render", tiny, "-o", blocker / "img.png", "--width", "8", "--height", "8"], capsys)
    assert_refused(rc, err, f"{blocker / 'img.png'}: cannot write")
    assert files_under(tmp_path / "out") == ["file.txt"]


# --------------------------------------------------------------------------- good input

def test_render_png_subprocess(tiny, tmp_path):
    out = tmp_path / "out" / "img.png"
    p = subprocess.run([*PHONG, "render", str(tiny), "-o", str(out), "--width", "24", "--height", "16"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    line, = p.stdout.splitlines()
    assert line.startswith("tiny: 24x16 phong/physical k=1 ") and f"-> {out} in " in line
    assert TIMINGS.search(line), line
    assert files_under(tmp_path / "out") == ["img.png"]          # the temporary file was renamed
    with Image.open(out) as im:
        assert (im.format, im.size, im.mode) == ("PNG", (24, 16), "RGB")
        a = np.asarray(im)
    assert a.max() > 0 and a[0, 0].max() == 0                     # a lit sphere on black


def test_render_exr_in_process(tiny, tmp_path, capsys):
    out = tmp_path / "out" / "img.exr"
    rc, stdout, err = run_main(["render", tiny, "-o", out, "--shading", "flat", "--model", "classic",
                                "--width", "20"], capsys)
    assert (rc, err) == (0, "")
    assert "tiny: 20x16 flat/classic k=1 " in stdout and f"-> {out} in " in stdout and TIMINGS.search(stdout.strip())
    img = phong.read_exr(out)
    assert img.shape == (16, 20, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.min() >= 0 and img.max() > 0
    assert files_under(tmp_path / "out") == ["img.exr"]


def test_render_folder(tiny_scene_text, tmp_path, capsys):
    src = tmp_path / "scenes"
    src.mkdir()
    for name in ("a", "b"):
        (src / f"{name}.toml").write_text(tiny_scene_text)
    rc, stdout, err = run_main(["render", src, "-o", tmp_path / "out", "--width", "8", "--height", "8"], capsys)
    assert (rc, err) == (0, "")
    assert files_under(tmp_path / "out") == ["a.exr", "a.png", "b.exr", "b.png"]
    lines = stdout.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["a", "b"]
    assert f"-> {tmp_path / 'out' / 'a.exr'}, {tmp_path / 'out' / 'a.png'} in " in lines[0]
    assert phong.read_exr(tmp_path / "out" / "b.exr").shape == (8, 8, 3)


def test_temporary_names_never_left(tiny, tmp_path, capsys):
    rc, _, _ = run_main(["render", tiny, "-o", tmp_path / "x.png", "--width", "8", "--height", "8"], capsys)
    assert rc == 0
    assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []
