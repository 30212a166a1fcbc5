"""Suite scenes with values replaced (issue 27): every value of every scene of scenes/ and scenes/hard/
set to the extremes of its type and the neighbours of the loader's bounds, for the property tests of
the native renderer (tests/phong/test_scene_fuzz.py) and of the Mitsuba translation
(tests/validation/mitsuba/test_scene_fuzz.py)."""
import copy
import datetime
import functools
import math
import tomllib
from pathlib import Path

from hypothesis import strategies as st

from phong import scene
from tests.builders import HARD, SUITE

DATES = [datetime.datetime(1979, 5, 27, 7, 32, tzinfo=datetime.timezone.utc), datetime.date(1979, 5, 27),
         datetime.time(7, 32, 0)]


def get(doc, path):
    """The node of a document at a key / index path."""
    for p in path:
        doc = doc[p]
    return doc


SUITE_FILES = sorted(SUITE.glob("*.toml")) + sorted(HARD.glob("*.toml"))
F32_MIN, F32_MAX = 1.1754943508222875e-38, 3.4028234663852886e38
#: extremes of every type a key may meet: zeros, denormals, float32's and float64's ends, not finite,
#: beyond any integer width, other types, strings a terminal or a file system may choke on
EDGES = [0, -0.0, 5e-324, -5e-324, 1e-320, 1e-310, 1e-45, 1e-38, F32_MIN, 1e-30, 1e-12, 1e12, 1e30, 1e38, F32_MAX,
         1e308, -1e308, math.nan, math.inf, -math.inf, -1, 1, 2, 2 ** 31, 2 ** 63 - 1, 10 ** 400, True, False, "",
         "\u00e9\u4e2d\U0001f600", "\u2028", "../../x", DATES[0], [], {}]


def _neighbours(x) -> list:
    """x and the numbers next to it (an integer's +-1, a float's next doubles)."""
    if isinstance(x, int):
        return [x - 1, x, x + 1]
    return [math.nextafter(x, -math.inf), x, math.nextafter(x, math.inf)]


#: the loader's limits (phong.scene.MAX_* / MIN_*) and the implicit ones (0, 1, the angles), each with
#: its neighbours
BOUNDS = sorted({v for name in dir(scene) if name.startswith(("MAX_", "MIN_"))
                 for v in _neighbours(getattr(scene, name))} | {v for x in (0.0, 1.0, 90.0, 179.0, 0.999)
                                                                for v in _neighbours(x)})
NUMBERS = [x for x in EDGES if isinstance(x, (int, float)) and not isinstance(x, bool)] + BOUNDS


def value_paths(node, prefix=()):
    """Every path to a value of a document (not a table or an array of tables), array items included."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        if isinstance(v, dict) or (isinstance(v, list) and v and all(isinstance(x, dict) for x in v)):
            yield from value_paths(v, prefix + (k,))
        else:
            yield prefix + (k,)
            if isinstance(v, list) and len(v) <= 16:
                yield from (prefix + (k, i) for i in range(len(v)))


@functools.cache
def suite_document(file: Path) -> dict:
    return tomllib.loads(file.read_text())


def replacement(old, numbers_only=False):
    """Values to put in place of ``old``: the edges, the bounds' neighbours and, for an array, arrays
    of its length filled with one of them, huge ones and ones of another length. ``numbers_only``:
    numbers, and arrays of them of the same length (more of them load)."""
    numbers = st.sampled_from(NUMBERS)
    if numbers_only:
        return numbers.map(lambda x: [x] * len(old)) if isinstance(old, list) else numbers
    choices = [st.sampled_from(EDGES), numbers, numbers]
    if isinstance(old, list):
        choices += [numbers.map(lambda x: [x] * len(old)), numbers.map(lambda x: [x] * (len(old) + 1)),
                    st.just([1.0] * 100_000), st.lists(numbers, min_size=min(len(old), 8), max_size=min(len(old), 8))]
    return st.one_of(choices)


@st.composite
def suite_mutations(draw, files=tuple(SUITE_FILES), max_edits=2, numbers_only=False):
    """(file, document, edited key paths): a suite scene with 1 to ``max_edits`` values replaced (or,
    one time in 8, a key removed); ``numbers_only``: only numeric values, by numbers (see
    :func:`replacement`)."""
    file = draw(st.sampled_from(files))
    doc = copy.deepcopy(suite_document(file))
    keys = []
    for _ in range(draw(st.integers(1, max_edits))):
        paths = [p for p in value_paths(doc) if not numbers_only or _numeric(get(doc, p))]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        if isinstance(path[-1], str) and draw(st.integers(0, 7)) == 0:
            del get(doc, path[:-1])[path[-1]]      # a key left out: its default (beam = 0.75 cutoff, ...)
        else:
            get(doc, path[:-1])[path[-1]] = draw(replacement(get(doc, path), numbers_only))
        keys.append(path)
    return file, doc, keys


def _numeric(v) -> bool:
    number = isinstance(v, (int, float)) and not isinstance(v, bool)
    return number or (isinstance(v, list) and bool(v) and all(_numeric(x) for x in v))
