"""``phong-validate reference SCENE -o OUT.exr [--spp N]`` and the dispatcher's error handling."""
import contextlib
import io
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phong
from tests.builders import camera_at, material, scene_text, sphere, spot_light
from validation import commands as cli

SCRIPT = shutil.which("phong-validate", path=str(Path(sys.executable).parent)) or None


def run(*args, env=None):
    """The console script when installed, else ``python -m validation`` (same main)."""
    cmd = [SCRIPT, *args] if SCRIPT else [sys.executable, "-m", "validation", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})}, timeout=120)


def in_process(*args):
    """``phong-validate ARGS`` in this process (argparse's exits too), as run() answers: returncode, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(list(args))
        except SystemExit as e:
            status = e.code
    return subprocess.CompletedProcess(args, status, out.getvalue(), err.getvalue())


def test_reference_writes_mean_and_stderr(write_scene, tiny_scene_text, tmp_path, isolated_cache):
    scene = write_scene(tiny_scene_text)
    out = tmp_path / "refs" / "tiny.exr"
    r = run("reference", str(scene), "-o", str(out), "--spp", "32")
    assert r.returncode == 0, r.stderr
    assert "32 spp" in r.stdout and "tiny_stderr.exr" in r.stdout
    mean, err = phong.read_exr(out), phong.read_exr(tmp_path / "refs" / "tiny_stderr.exr")
    assert mean.shape == err.shape == (16, 16, 3)
    assert mean.max() > 0 and err.max() > 0 and (err[mean.max(axis=2) == 0] == 0).all()
    assert sorted(p.name for p in out.parent.iterdir()) == ["tiny.exr", "tiny_stderr.exr"]
    assert "Traceback" not in r.stderr
    # the second run comes from the cache: the same bytes of image
    r2 = in_process("reference", str(scene), "-o", str(tmp_path / "again.exr"), "--spp", "32")
    assert r2.returncode == 0 and "(cached)" in r2.stdout
    assert np.array_equal(phong.read_exr(tmp_path / "again.exr"), mean)


def test_reference_in_process(write_scene, tiny_scene_text, tmp_path, capsys):
    scene = write_scene(tiny_scene_text)
    assert cli.main(["reference", str(scene), "-o", str(tmp_path / "a.exr"), "--spp", "8", "--no-cache"]) == 0
    assert (tmp_path / "a.exr").is_file() and (tmp_path / "a_stderr.exr").is_file()
    assert "8 spp" in capsys.readouterr().out


# the spot's beam (40 degrees) wider than its cutoff (30)
BAD_SCENE = scene_text(camera=camera_at((0, 0, 4), size=16), materials=[material()], objects=[sphere()],
                       lights=[spot_light((0, 3, 0), (0, 0, 0), 20, 30, beam=40)])


# Each case in this process (the same main, its exit status and stderr; an exception that escaped
# it would fail the test), and "bad-key" through the console script too: one subprocess shows the
# real script's exit status and one-line stderr, the others need not pay its ~2 s of imports.
@pytest.mark.parametrize("case, through", [pytest.param(c, in_process, id=c) for c in (
    "missing", "bad-key", "bad-toml", "png", "spp-1", "spp-x", "folder", "no-output")]
    + [pytest.param("bad-key", run, id="bad-key-script")])
def test_bad_input_is_one_line_and_exit_2(case, through, write_scene, tiny_scene_text, tmp_path):
    good = write_scene(tiny_scene_text, "good.toml")
    out = tmp_path / "out.exr"
    args = {
        "missing": ["reference", str(tmp_path / "nope.toml"), "-o", str(out)],
        "bad-key": ["reference", str(write_scene(BAD_SCENE, "bad.toml")), "-o", str(out)],
        "bad-toml": ["reference", str(write_scene("[camera\n", "broken.toml")), "-o", str(out)],
        "png": ["reference", str(good), "-o", str(tmp_path / "out.png")],
        "spp-1": ["reference", str(good), "-o", str(out), "--spp", "1"],
        "spp-x": ["reference", str(good), "-o", str(out), "--spp", "many"],
        "folder": ["reference", str(good), "-o", str(tmp_path)],
        "no-output": ["reference", str(good)],
    }[case]
    if case == "folder":
        (tmp_path / "x.exr").mkdir()
        args[-1] = str(tmp_path / "x.exr")
    r = through(*args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and "error" in lines[0], r.stderr
    if case == "bad-key":
        assert "bad.toml" in lines[0] and "light[0].beam" in lines[0]
    if case == "missing":
        assert "nope.toml" in lines[0]
    assert not out.exists() and not (tmp_path / "out_stderr.exr").exists()


def test_unwritable_output_is_exit_2(write_scene, tiny_scene_text, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = in_process("reference", str(write_scene(tiny_scene_text)), "-o", str(blocker / "out.exr"), "--spp", "4")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_help_lists_subcommands():
    r = run("--help")
    assert r.returncode == 0 and "reference" in r.stdout
    r = in_process()               # the script's own exit status is the --help's above and bad-key-script's
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = in_process("nonsense")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert set(cli.SUBCOMMANDS) >= {"reference"}


def test_no_subcommands_help_loads_mitsuba():
    """`phong-validate X --help` answers without loading Mitsuba (a command imports the harness only
    when it runs): one interpreter asks every subcommand for its help."""
    code = ("import contextlib, io, sys\n"
            "from validation.commands import SUBCOMMANDS, main\n"
            "for name in SUBCOMMANDS:\n"
            "    with contextlib.redirect_stdout(io.StringIO()):\n"
            "        try:\n"
            "            main([name, '--help'])\n"
            "        except SystemExit as e:\n"
            "            assert e.code == 0, (name, e.code)\n"
            "    assert 'mitsuba' not in sys.modules, name\n"
            "print(len(SUBCOMMANDS))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout.split()[-1]) == len(cli.SUBCOMMANDS) >= 8
