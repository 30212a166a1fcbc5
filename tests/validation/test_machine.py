"""validation.machine.source_digest: the one digest of code (the caches' keys, the cluster's
check that its workers run the client's code), checked against SHA-256 computed here by hand."""
from __future__ import annotations

import hashlib
import inspect
from pathlib import Path

import validation.builds
from validation.builds import git as git_module
from validation.machine import SOURCE_FILES, source_digest


def test_a_function_or_module_is_its_source_text_in_order():
    a, b = inspect.getsource(source_digest), inspect.getsource(git_module)
    assert source_digest(source_digest, git_module) == hashlib.sha256((a + b).encode()).hexdigest()
    assert source_digest(git_module, source_digest) != source_digest(source_digest, git_module)


def test_a_package_is_its_files_names_and_bytes():
    root = Path(validation.builds.__file__).parent
    h = hashlib.sha256()
    files = sorted({p for pattern in SOURCE_FILES for p in root.rglob(pattern) if "__pycache__" not in p.parts})
    assert [p.name for p in files] == ["__init__.py", "build.py", "environment.py", "git.py", "worktree.py"]
    for p in files:
        h.update(f"validation.builds/{p.name}\0".encode() + p.read_bytes())
    assert source_digest(validation.builds) == h.hexdigest()


def test_the_speed_probe_scales_with_its_lanes():
    """speed_probe's ``lanes``: 256 times the work takes longer (medians of 3: one slow sample of a
    busy machine cannot turn the order round), the default is PROBE_LANES."""
    import statistics

    from validation.machine import PROBE_LANES, speed_probe
    speed_probe(lanes=1 << 12)
    speed_probe(lanes=1 << 20)                # compiled once each, untimed
    small = statistics.median(speed_probe(lanes=1 << 12) for _ in range(3))
    big = statistics.median(speed_probe(lanes=1 << 20) for _ in range(3))
    assert big > small > 0 and PROBE_LANES == 1 << 16
