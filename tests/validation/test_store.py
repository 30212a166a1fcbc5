"""validation/store.py: atomic files and folders, stale staging folders, the content-addressed cache;
their files and folders get the usual modes from many threads at once."""
import json
import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from tests.permissions import TEST_UMASK, UmaskWatch, current_umask, modes, umask_set_to
from validation import store


def test_staging_commits_or_leaves_nothing(tmp_path):
    out = tmp_path / "o"
    with store.Staging(out) as st:
        (st.root / "x").mkdir()
        (st.root / "x" / "a.txt").write_text("a")
        (st.root / "index.html").write_text("i")
        st.commit()
    assert (out / "x" / "a.txt").read_text() == "a" and (out / "index.html").read_text() == "i"
    with pytest.raises(RuntimeError):
        with store.Staging(out) as st:
            (st.root / "index.html").write_text("half")
            raise RuntimeError("boom")
    assert (out / "index.html").read_text() == "i" and not list(tmp_path.glob(".o.staging-*"))


def test_a_killed_runs_staging_folder_is_removed_by_the_next(tmp_path):
    """A run killed with SIGKILL leaves .OUT.staging-<pid>-*; the next Staging of OUT removes the
    folders whose process is gone, and keeps a live process's."""
    out = tmp_path / "out"
    code = ("import os, sys; from validation.store import Staging\n"
            f"st = Staging({str(out)!r}); open(st.root / 'half.exr', 'w').write('x')\n"
            "os.kill(os.getpid(), 9)\n")
    subprocess.run([sys.executable, "-c", code], timeout=120)
    stale = list(tmp_path.glob(".out.staging-*"))
    assert len(stale) == 1 and (stale[0] / "half.exr").is_file()
    alive = tmp_path / f".out.staging-{os.getppid()}-keep"       # pytest's parent: alive
    alive.mkdir()
    with store.Staging(out) as st:
        assert sorted(p.name for p in tmp_path.glob(".out.staging-*")) == sorted([alive.name, st.root.name])
    assert not stale[0].exists() and alive.is_dir()


def test_atomic_write_leaves_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "a.json"
    store.write_json(path, {"v": 1})

    def broken(tmp):
        open(tmp, "w").write("{\"v\": 2")
        raise OSError("disk full")
    with pytest.raises(OSError, match="disk full"):
        store.write_with(path, broken)
    assert json.loads(path.read_text()) == {"v": 1} and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    with pytest.raises(ValueError):
        store.write_json(path, {"v": float("nan")})          # never a NaN in a JSON file
    assert json.loads(path.read_text()) == {"v": 1}


RUNS = 6      # per thread


def _a_run_and_its_cache(folder, start: threading.Barrier) -> None:
    """What a task of a Dask worker writes: a report staged and committed into OUTDIR (files in a
    sub-folder too), and cache entries stored under their lock."""
    cache = store.Cache("references", root=folder / "cache")
    start.wait()
    for i in range(RUNS):
        with store.Staging(folder / f"out-{i}") as st:
            store.write_json(st.root / "scene" / "data.json", {"i": i})
            store.write_text(st.root / "metrics.json", "{}")
            st.commit()
        key = store.digest([str(folder), i])
        with cache.lock(key):
            cache.store(key, {"i": i}, image=np.full((2, 2), float(i)))


def test_staged_reports_and_cache_entries_from_eight_threads_get_the_usual_modes(tmp_path):
    """8 threads stage and commit reports and store cache entries at once, while another reads the
    umask from /proc/self/status: it never changes, every file (committed, cache entry, lock) is
    0666 & ~umask and every folder 0777 & ~umask (the staging folder, mkdtemp's 0700, is not one of
    them: its files move out of it, and it is removed)."""
    start = threading.Barrier(8)
    with umask_set_to(TEST_UMASK), UmaskWatch() as watch:
        with ThreadPoolExecutor(8) as pool:
            for f in [pool.submit(_a_run_and_its_cache, tmp_path / f"t{n}", start) for n in range(8)]:
                f.result()
        assert current_umask() == TEST_UMASK
    assert watch.reads > 0 and watch.seen == {TEST_UMASK}
    assert modes(tmp_path) == {"files": {0o666 & ~TEST_UMASK}, "folders": {0o777 & ~TEST_UMASK}}
    t3 = tmp_path / "t3"
    assert sorted(p.relative_to(t3).as_posix() for p in t3.rglob("*") if p.is_file() and "cache" not in p.parts) == \
        sorted(f"out-{i}/{f}" for i in range(RUNS) for f in ("metrics.json", "scene/data.json"))
    assert len(list((t3 / "cache" / "references").glob("*.npz"))) == RUNS
    assert store.Cache("references", root=t3 / "cache").load(store.digest([str(t3), 5]))["image"][0, 0] == 5.0


def test_digest_is_canonical_and_sensitive():
    a = {"b": [1, 2.5, None], "a": np.arange(4, dtype=np.float32)}
    assert store.digest(a) == store.digest({"a": np.arange(4, dtype=np.float32), "b": [1, 2.5, None]})
    assert store.digest(a) != store.digest({**a, "a": np.arange(4, dtype=np.float64)})
    assert store.digest([1]) != store.digest((1.0,)) and store.digest(1) != store.digest(True)
    with pytest.raises(TypeError):
        store.digest(object())


def test_cache_round_trip_and_a_corrupt_entry_is_removed(tmp_path):
    cache = store.Cache("things", root=tmp_path)
    key = store.digest("the key")
    assert cache.load(key) is None
    mean = np.linspace(0, 1, 12, dtype=np.float32).reshape(2, 2, 3)
    cache.store(key, {"spp": 4, "note": "x"}, mean=mean)
    hit = cache.load(key)
    assert hit.meta == {"spp": 4, "note": "x"} and np.array_equal(hit["mean"], mean)
    path = cache.path(key)
    with np.load(path) as z:                           # the same document, one value of the image changed
        meta = z["__meta__"]
    tampered = mean.copy()
    tampered[0, 0, 0] = 0.5
    with open(path, "wb") as f:
        np.savez_compressed(f, __meta__=meta, mean=tampered)
    with pytest.warns(RuntimeWarning, match="things cache: ignoring a bad entry.*checksum"):
        assert cache.load(key) is None
    assert not path.exists()
    cache.store(key, {"spp": 4}, mean=mean)
    path.write_bytes(path.read_bytes()[:40])           # a torn file
    with pytest.warns(RuntimeWarning, match="things cache: ignoring a bad entry"):
        assert cache.load(key) is None
    other = store.digest("another key")
    cache.store(key, {"spp": 4}, mean=mean)
    os.replace(path, cache.path(other))                # an entry under the wrong name
    with pytest.warns(RuntimeWarning, match="key or format"):
        assert cache.load(other) is None
    with pytest.raises(ValueError):
        cache.path("../../etc/passwd")


def test_json_digest_is_the_sha256_of_the_sorted_json_text():
    """Keys sorted, json's default separators: a dict's order does not change its key, a value does."""
    import hashlib
    text = '{"a": [1, 2.5, null], "b": "x"}'
    assert store.json_digest({"b": "x", "a": [1, 2.5, None]}) == hashlib.sha256(text.encode()).hexdigest()
    assert store.json_digest({"a": [1, 2.5, None], "b": "x"}) == store.json_digest({"b": "x", "a": [1, 2.5, None]})
    assert store.json_digest({"a": 1}) != store.json_digest({"a": 1.0})
