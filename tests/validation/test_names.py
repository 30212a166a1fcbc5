"""validation.names: the one rule by which a name becomes a folder. The standard suite's names keep
the folders they had; a hostile name becomes one plain component, the same every time, distinct from
every other name's."""
import hashlib
import tomllib

import pytest

from tests.builders import SUITE
from validation.names import LONGEST, folder_name, is_folder_name, is_relative_path, slug

HOSTILE = ["../../x", "/abs", "a/b", "..", ".", "", "nul\0name", "n" * 300, "a b", "a-b", "-a-", ".hidden",
           "a\\b", "a\nb", "é", "\udce9"]


def _tag(name: str) -> str:
    return hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:8]


def test_the_suite_keeps_its_folders():
    """Every scene and material name of scenes/ (the report folders and fit figures of today), but
    for the spectral scenes' patches, which are named as colour-science names them ("dark skin")."""
    names = set()
    for f in SUITE.rglob("*.toml"):
        if f.parent.name in ("colorchecker-illuminants", "metamers"):
            continue
        try:
            doc = tomllib.loads(f.read_text())
        except tomllib.TOMLDecodeError:           # scenes/hard/refused holds malformed files on purpose
            continue
        names.add(doc.get("name", f.stem))
        names.update(m["name"] for m in doc.get("material", []) if isinstance(m.get("name"), str))
    assert len(names) > 60
    assert {n for n in names if folder_name(n) != n} == set()
    assert folder_name("sphere-point") == "sphere-point" and folder_name("red-plastic", "material") == "red-plastic"


@pytest.mark.parametrize("name", HOSTILE)
def test_a_hostile_name_becomes_one_plain_component(name):
    f = folder_name(name)
    assert is_folder_name(f) and f not in ("", ".", "..") and "/" not in f and "\0" not in f
    assert len(f) <= LONGEST and f == folder_name(name)
    assert f == f"{slug(name)[:LONGEST - 9].rstrip('-.') or 'scene'}-{_tag(name)}" or f == name == "a-b"


def test_names_equal_after_the_slug_get_distinct_folders():
    assert slug("a b") == slug("a/b") == slug("a-b") == "a-b"
    assert folder_name("a-b") == "a-b"
    assert folder_name("a b") == f"a-b-{_tag('a b')}" and folder_name("a/b") == f"a-b-{_tag('a/b')}"
    assert len({folder_name(n) for n in HOSTILE}) == len(HOSTILE)
    long = folder_name("n" * 300)
    assert long == "n" * (LONGEST - 9) + "-" + _tag("n" * 300) and len(long) == LONGEST
    assert folder_name("n" * 300) != folder_name("n" * 301)


def test_the_empty_name_and_the_fallback():
    assert slug("") == "scene" and slug("..", "material") == "material"
    assert folder_name("", "material") == f"material-{_tag('')}" and folder_name("..") == f"scene-{_tag('..')}"


@pytest.mark.parametrize("text, ok", [("tiny-glossy", True), ("x-9cdf6a50", True), ("native_phong.exr", True),
                                      ("../x", False), ("/abs", False), ("..", False), ("", False), ("a b", False),
                                      ("n" * 81, False), (None, False), (3, False), (["a"], False)])
def test_is_folder_name(text, ok):
    assert is_folder_name(text) is ok


@pytest.mark.parametrize("text, ok", [("metrics.json", True), ("x-9cdf6a50/truth.exr", True), ("a/b/c.png", True),
                                      ("../x", False), ("a/../b", False), ("/abs/x", False), ("a//b", False),
                                      ("a/", False), ("", False), ("a b/c", False), (None, False)])
def test_is_relative_path(text, ok):
    assert is_relative_path(text) is ok
