"""phong.image.atomic_write: all or nothing, the usual permissions (from many threads at once,
never touching the umask), and fsync on request."""
import ast
import os
import stat
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from phong.image import atomic_write, read_exr, write_exr, write_png
from tests.builders import ROOT
from tests.permissions import TEST_UMASK, UmaskWatch, current_umask, modes, umask_set_to


@pytest.mark.parametrize("fsync", [False, True])
def test_atomic_write_replaces_the_file_with_the_usual_permissions(tmp_path, fsync):
    path = tmp_path / "sub" / "out.json"
    atomic_write(path, lambda tmp: Path(tmp).write_text("old"))
    atomic_write(path, lambda tmp: Path(tmp).write_text("new"), fsync=fsync)
    assert path.read_text() == "new"
    mask = current_umask()
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert sorted(p.name for p in path.parent.iterdir()) == ["out.json"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "out.png"
    path.write_text("old")

    def fail(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(path, fail, fsync=True)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]


def test_a_write_that_removes_its_temporary_still_raises_its_own_error(tmp_path):
    def remove(tmp):
        os.unlink(tmp)
        raise ValueError("gone")

    with pytest.raises(ValueError, match="gone"):
        atomic_write(tmp_path / "x.exr", remove)
    assert list(tmp_path.iterdir()) == []


WRITERS = 16
WRITES = 12     # each of JSON, EXR and PNG, per thread


def _write_many(folder: Path, start: threading.Barrier) -> None:
    """One thread's share: JSON, EXR and PNG files (each through its own writer), each kind in a
    folder of its own made by its first write, each file written twice (new, then replaced)."""
    image = np.full((4, 4, 3), 0.25, dtype=np.float32)
    start.wait()
    for i in range(WRITES):
        for _ in range(2):
            atomic_write(folder / "json" / f"{i}.json", lambda tmp: Path(tmp).write_text("{}"))
            write_exr(folder / "exr" / f"{i}.exr", image)
            write_png(folder / "png" / f"{i}.png", image)


def test_sixteen_threads_writing_at_once_get_the_usual_modes_and_never_change_the_umask(tmp_path):
    """16 threads write 3 x 12 files each, twice, while another reads the umask again and again from
    /proc/self/status: it only ever sees the umask the test set, and every file is 0666 & ~umask,
    every folder 0777 & ~umask (a writer that set the umask, even to read it, would let another
    thread create a file or folder under the wrong one, or restore the wrong one for good)."""
    start = threading.Barrier(WRITERS)
    with umask_set_to(TEST_UMASK), UmaskWatch() as watch:
        with ThreadPoolExecutor(WRITERS) as pool:
            for f in [pool.submit(_write_many, tmp_path / f"t{n}", start) for n in range(WRITERS)]:
                f.result()
        assert current_umask() == TEST_UMASK
    assert watch.reads > 0 and watch.seen == {TEST_UMASK}
    assert modes(tmp_path) == {"files": {0o666 & ~TEST_UMASK}, "folders": {0o777 & ~TEST_UMASK}}
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert len(files) == WRITERS * 3 * WRITES                 # no temporary left behind
    assert np.array_equal(read_exr(tmp_path / "t7" / "exr" / "3.exr"), np.full((4, 4, 3), 0.25, np.float32))


def test_no_module_of_phong_or_validation_calls_umask():
    """os.umask is Python's only way to read the umask, and it sets it (for every thread): no module
    may call it."""
    calls = []
    for package in ("phong", "validation"):
        for p in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(p.read_text(), str(p))):
                f = node.func if isinstance(node, ast.Call) else None
                if getattr(f, "attr", None) == "umask" or getattr(f, "id", None) == "umask":
                    calls.append(f"{p.relative_to(ROOT)}:{node.lineno}")
    assert calls == []
