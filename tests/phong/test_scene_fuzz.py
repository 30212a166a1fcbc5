"""Properties of the scene loader (issue 7): fed random and mutated TOML it returns a sound Scene or
raises phong.SceneError (one line, naming the file) and nothing else; `phong render` then exits 2.
Issue 27: every value of every suite scene replaced by extremes and bound neighbours
(tests/scene_mutations.py) loads soundly or is refused, and what loads renders finite and
non-negative; the shrunk failures the property found are kept as regular tests."""
import copy
import dataclasses
import datetime
import io
import math
import subprocess
import sys
import tomllib
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import phong
from phong import loader, scene
from phong.cli import main
from phong.materials import material_params, roughness_to_exponent
from phong.render import Renderer
from tests.builders import SUITE
from tests.scene_mutations import DATES, get, suite_document, suite_mutations


def examples(n):
    """Hypothesis settings for n examples; no deadline (the first call imports and compiles)."""
    return settings(max_examples=n, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- a tiny TOML writer

def _toml_str(s: str) -> str:
    out = []
    for c in s:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or c == "\x7f":
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(map(_toml_value, v)) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_str(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_dumps(doc: dict) -> str:
    """One ``"key" = value`` line per top-level key; tables inline, arrays of tables as arrays."""
    return "".join(f"{_toml_str(k)} = {_toml_value(v)}\n" for k, v in doc.items())


# --------------------------------------------------------------------------- documents and paths

@pytest.fixture(scope="module")
def base(full_scene_text):
    return tomllib.loads(full_scene_text)


@pytest.fixture(scope="module")
def scene_file(shared_scene_dir):
    return shared_scene_dir / "fuzz.toml"


def all_paths(node, prefix=()):
    """Every key / index path into a document, containers included."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield prefix + (k,)
        yield from all_paths(v, prefix + (k,))


def key_path(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def replaced(doc, path, value):
    doc = copy.deepcopy(doc)
    get(doc, path[:-1])[path[-1]] = value
    return doc


def outcome(doc, file):
    try:
        return loader.parse_scene(doc, file)
    except scene.SceneError as e:
        return e


def assert_sound(result, file):
    """A SceneError of one line naming the file, or a Scene with no NaN, no negative colour, unit directions."""
    if isinstance(result, scene.SceneError):
        text = str(result)
        assert text.startswith(f"{file}: ") and len(text.splitlines()) == 1, text
        return
    assert isinstance(result, scene.Scene)
    _walk(result)
    names = [m.name for m in result.materials]
    assert len(set(names)) == len(names) and all(o.material in names for o in result.objects)
    assert 1 <= result.camera.width <= 16384 and 1 <= result.camera.height <= 16384
    for light in result.lights:
        if isinstance(light, scene.SpotLight):
            assert 0 <= light.beam <= light.cutoff <= 90


COLOURS = {"diffuse", "specular", "ambient", "eta", "k", "intensity", "irradiance", "radiance"}
UNIT = {(scene.Camera, "up"), (scene.DirectionalLight, "direction"), (scene.AreaLight, "normal"),
        (scene.Transform, "axis")}


def _walk(obj):
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            _walk(v)
        elif isinstance(v, tuple) and v and dataclasses.is_dataclass(v[0]):
            for x in v:
                _walk(x)
        elif isinstance(v, float) or (isinstance(v, tuple) and v and isinstance(v[0], float)):
            xs = v if isinstance(v, tuple) else (v,)
            assert all(math.isfinite(x) for x in xs), (type(obj).__name__, f.name, v)
            if f.name in COLOURS:
                assert min(xs) >= 0, (f.name, v)
            if (type(obj), f.name) in UNIT or (isinstance(obj, scene.Object) and f.name == "normal"):
                assert math.isclose(math.hypot(*xs), 1.0, rel_tol=1e-9), (f.name, v)


# --------------------------------------------------------------------------- garbage

EXTREMES = st.sampled_from([0, -1, 1, 2 ** 63 - 1, -2 ** 63, 10 ** 400, -10 ** 400, 1e308, -1e308, 5e-324, -0.0,
                            math.nan, math.inf, -math.inf])
WORDS = st.sampled_from(["", "phong", "diffuse", "sphere", "mesh", "plane", "point", "spot", "area", "disk", "Au",
                         "red-plastic", "meshes/tetra.obj", "meshes", "\u00e9\u4e2d\U0001f600", "a\nb", "\u2028"])
SCALARS = st.one_of(EXTREMES, EXTREMES, st.booleans(), st.integers(), st.floats(), st.text(max_size=12), WORDS, WORDS,
                    st.sampled_from(DATES))
KNOWN = {"name", "description", "version", "camera", "render", "reference", "effects", "material", "object",
         "light", "ambient", "transform", "translate", "rotate", "axis", "angle", "scale", "type", "file"} | {
    f.name for cls in (scene.Camera, scene.RenderSettings, scene.ReferenceSettings, scene.EffectOverrides,
                       scene.ShadowSettings, scene.Material, scene.Object, scene.PointLight, scene.DirectionalLight,
                       scene.SpotLight, scene.AreaLight, scene.Ambient)
    for f in dataclasses.fields(cls)}
KEYS = st.one_of(st.sampled_from(sorted(KNOWN)), st.text(max_size=8))
GARBAGE = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(KEYS, inner, max_size=4),
                       max_leaves=8)
NEW_KEYS = st.text(min_size=1, max_size=10).filter(lambda k: k not in KNOWN)
# Wrong for every key of the format: not finite, beyond float or |x| > 1e30, not a TOML type any key takes.
BAD = [math.nan, math.inf, -math.inf, 10 ** 400, -10 ** 400, 1e308, -1e308, DATES[0]]


@st.composite
def mutated(draw, doc):
    """``doc`` after 1 to 4 edits: delete a key or item, replace it with garbage, add a key or item."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 4))):
        paths = list(all_paths(doc))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, last = get(doc, path[:-1]), path[-1]
        op = draw(st.sampled_from(["delete", "replace", "replace", "add", "empty"]))
        if op == "delete":
            del parent[last]
        elif op == "replace":
            parent[last] = draw(GARBAGE)
        elif op == "empty":
            parent[last] = draw(st.sampled_from([[], {}, "", 0]))
        elif isinstance(parent[last], dict):
            parent[last][draw(KEYS)] = draw(GARBAGE)
        elif isinstance(parent[last], list):
            parent[last].insert(draw(st.integers(0, len(parent[last]))), draw(GARBAGE))
        elif isinstance(parent, dict):
            parent[draw(KEYS)] = draw(GARBAGE)
        else:
            parent.append(draw(GARBAGE))
    return doc


# --------------------------------------------------------------------------- the loader

def test_writer_round_trips(base):
    assert tomllib.loads(toml_dumps(base)) == base


def test_every_bad_node_is_named_by_its_key_path(base, scene_file):
    """Exhaustive: each key, item and table of the full scene, replaced by each BAD value, is refused
    with exactly its own key path."""
    assert loader.parse_scene(copy.deepcopy(base), scene_file)
    wrong = []
    paths = list(all_paths(base))
    assert len(paths) > 150
    for path in paths:
        for bad in BAD:
            e = outcome(replaced(base, path, bad), scene_file)
            if not isinstance(e, scene.SceneError) or e.key != key_path(path):
                wrong.append((key_path(path), bad, e if isinstance(e, scene.SceneError) else "accepted"))
    assert wrong == []


def test_every_table_names_an_unknown_key_on_one_line(base, scene_file):
    """Exhaustive: a key with line breaks added to each table is named, escaped, on one line."""
    tables = [()] + [p for p in all_paths(base) if isinstance(get(base, p), dict)]
    assert len(tables) > 20
    for path in tables:
        doc = copy.deepcopy(base)
        get(doc, path)["x\ny\u2028z"] = 1
        e = outcome(doc, scene_file)
        assert isinstance(e, scene.SceneError) and e.key == key_path(path + ("x\ny\u2028z",)), path
        assert str(e) == f"{scene_file}: {key_path(path + ('x',))}\\ny\\u2028z: unknown key"


@examples(100)
@given(data=st.data())
def test_an_unknown_key_anywhere_is_named(base, scene_file, data):
    tables = [()] + [p for p in all_paths(base) if isinstance(get(base, p), dict)]
    path, key = data.draw(st.sampled_from(tables)), data.draw(NEW_KEYS)
    doc = copy.deepcopy(base)
    get(doc, path)[key] = data.draw(GARBAGE)
    e = outcome(doc, scene_file)
    assert isinstance(e, scene.SceneError), "an unknown key was accepted"
    assert (e.key, e.detail) == (key_path(path + (key,)), "unknown key")


@examples(200)
@given(data=st.data())
def test_mutated_documents_give_a_scene_or_a_scene_error(base, scene_file, data):
    doc = data.draw(mutated(base))
    result = outcome(doc, scene_file)
    assert_sound(result, scene_file)
    scene_file.write_text(toml_dumps(doc))                       # the same document through a file
    try:
        again = phong.load_scene(scene_file)
    except scene.SceneError as e:
        again = e
    assert type(again) is type(result) and str(again) == str(result)


@examples(100)
@given(doc=st.dictionaries(KEYS, GARBAGE, max_size=8))
def test_random_documents(scene_file, doc):
    assert_sound(outcome(doc, scene_file), scene_file)


@examples(100)
@given(doc=st.fixed_dictionaries({"camera": GARBAGE, "material": st.lists(GARBAGE, max_size=3),
                                  "object": st.lists(st.dictionaries(KEYS, GARBAGE, max_size=6), max_size=3),
                                  "light": st.lists(st.dictionaries(KEYS, GARBAGE, max_size=6), max_size=3)}))
def test_random_documents_with_the_right_tables(scene_file, doc):
    assert_sound(outcome(doc, scene_file), scene_file)


def _load(file, content: bytes):
    file.write_bytes(content)
    try:
        return phong.load_scene(file)
    except scene.SceneError as e:
        return e


@examples(100)
@given(text=st.text(max_size=200))
def test_random_text(scene_file, text):
    assert_sound(_load(scene_file, text.encode("utf-8", "surrogatepass")), scene_file)


@examples(50)
@given(content=st.binary(max_size=200))
def test_random_bytes(scene_file, content):
    assert_sound(_load(scene_file, content), scene_file)


@examples(40)
@given(kind=st.sampled_from(["array", "table", "integer", "float"]), n=st.integers(1, 6000))
def test_pathological_toml(scene_file, kind, n):
    """Deep nesting (RecursionError in tomllib) and integers of thousands of digits (ValueError in int())."""
    text = {"array": "a = " + "[" * n + "]" * n, "table": "a = " + "{b = " * n + "1" + "}" * n,
            "integer": "[camera]\nfov = 1" + "0" * n, "float": "[camera]\nfov = 0." + "0" * n + "1"}[kind]
    assert_sound(_load(scene_file, text.encode()), scene_file)


@examples(150)
@given(data=st.data())
def test_mutated_text(full_scene_text, scene_file, data):
    """The full scene file with a few characters deleted, inserted or replaced."""
    text = full_scene_text
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(text)))
        c = data.draw(st.sampled_from(list('[]{}=",.#\n -+e0123456789xnaif\'\x00\u00e9')))
        op = data.draw(st.sampled_from(["delete", "insert", "replace"]))
        text = text[:i] + (c if op != "delete" else "") + text[i + (op != "insert"):]
    assert_sound(_load(scene_file, text.encode("utf-8", "surrogatepass")), scene_file)


# --------------------------------------------------------------------------- the command line

@st.composite
def refused_documents(draw, doc):
    """A mutated document that is certainly refused: edits, then one node replaced by a bad value."""
    doc = draw(mutated(doc))
    paths = list(all_paths(doc))
    if paths:
        return replaced(doc, draw(st.sampled_from(paths)), draw(st.sampled_from(BAD)))
    return {"camera": math.nan}


def _cli_case(doc, folder: Path):
    """Writes the document; returns (scene file, output path, the message the loader gives)."""
    file = folder / "cli-fuzz.toml"
    file.write_text(toml_dumps(doc))
    expected = outcome(doc, file)
    assert isinstance(expected, scene.SceneError)
    return file, folder / "cli-out" / "img.png", f"phong: error: {expected}\n"


@examples(25)
@given(data=st.data())
def test_cli_in_process_refuses_mutated_files(base, shared_scene_dir, data):
    file, out, message = _cli_case(data.draw(refused_documents(base)), shared_scene_dir)
    err, stdout = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(stdout):
        rc = main(["render", str(file), "-o", str(out)])
    assert (rc, err.getvalue(), stdout.getvalue()) == (2, message, "")
    assert not out.parent.exists()


@examples(4)
@given(data=st.data())
def test_cli_subprocess_refuses_mutated_files(base, shared_scene_dir, data):
    file, out, message = _cli_case(data.draw(refused_documents(base)), shared_scene_dir)
    script = Path(sys.executable).with_name("phong")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "phong.cli"]
    p = subprocess.run([*command, "render", str(file), "-o", str(out)], capture_output=True, text=True, timeout=60)
    assert (p.returncode, p.stderr, p.stdout) == (2, message, "")
    assert not out.parent.exists()


# --------------------------------------------------------------------------- every key of every suite scene

#: keys that do not change a native 32 x 32 frame (it is rendered at that size)
NOT_RENDERED = {"name", "description", "version", "reference", ("camera", "width"), ("camera", "height")}


def changes_the_render(paths) -> bool:
    return not all(p[0] in NOT_RENDERED or tuple(p[:2]) in NOT_RENDERED for p in paths)


def affordable(result: scene.Scene) -> bool:
    """A 32 x 32 frame in well under a second: no shadow map beyond 512 texels, no primitive beyond
    20 * 4^5 triangles (those limits cost time, not precision, and have tests of their own)."""
    s = result.shadows
    return s.resolution <= 512 and s.area_resolution <= 512 and all(
        o.subdivisions <= 5 for o in result.objects if o.shape != "mesh")


_RENDERED: dict = {}


def native_frame(result: scene.Scene) -> np.ndarray:
    """The scene at 32 x 32 (area lights at 4 samples), once per distinct Scene."""
    if result not in _RENDERED:
        _RENDERED[result] = Renderer(result, area_samples=4).render(width=32, height=32).image
    return _RENDERED[result]


def assert_renders(result):
    image = native_frame(result)
    assert image.shape == (32, 32, 3)
    assert np.isfinite(image).all() and image.min() >= 0.0


@examples(3000)
@given(case=suite_mutations())
def test_every_value_of_every_suite_scene_loads_soundly(case):
    """Load only: a Scene that is sound, or one line naming the file; thousands of edits in seconds."""
    file, doc, _ = case
    assert_sound(outcome(doc, file), file)


@examples(400)
@given(case=suite_mutations(numbers_only=True))
def test_every_suite_scene_that_loads_renders_finite(case):
    """Where an edited suite scene loads and the edit can change the frame, it renders at 32 x 32,
    finite and non-negative, without an exception."""
    file, doc, keys = case
    result = outcome(doc, file)
    assert_sound(result, file)
    if isinstance(result, scene.Scene) and changes_the_render(keys) and affordable(result):
        assert_renders(result)


# --------------------------------------------------------------------------- the failures it found, kept

def _edited(name: str, path, value):
    """A suite scene's file and document with ``value`` at ``path`` (or, for a dict of paths, each)."""
    file = SUITE / name
    doc = copy.deepcopy(suite_document(file))
    for p, v in (value.items() if isinstance(value, dict) else [(path, value)]):
        get(doc, p[:-1])[p[-1]] = v
    return file, doc


@pytest.mark.parametrize("name, path, value, key, detail", [
    # 2 / (a * a) - 2 divided by an a^2 that underflowed to 0 (the issue's ZeroDivisionError)
    ("point-roughplastic.toml", ("material", 1, "alpha"), 1e-320, "material[1].alpha",
     "expected a roughness in [0.0015, 1] (its Phong exponent 2 / a^2 - 2 at most 1e6), got 1e-320"),
    ("point-roughplastic.toml", ("material", 1, "alpha"), 5e-324, "material[1].alpha", "got 5e-324"),
    # a^2 = 1e-90: an exponent of 2e90, infinite in float32
    ("point-roughconductor.toml", ("material", 1, "alpha"), 1e-45, "material[1].alpha", "got 1e-45"),
    ("glass-spot.toml", ("material", 2, "alpha"), 0.0014999999999999998, "material[2].alpha", "[0.0015, 1]"),
    # tan(fov / 2) of a denormal fov is 0: 1 / tan_y divided by zero in phong.camera
    ("point-roughplastic.toml", ("camera", "fov"), 5e-324, "camera.fov",
     "expected a field of view >= 0.01 degrees (tan(fov / 2) and its reciprocal in float32), got 5e-324"),
    # a spot's shadow map of a denormal cutoff (and beam): tan(cutoff) = 0, divided by in phong.camera
    ("spot-diffuse.toml", None, {("light", 0, "cutoff"): 5e-324, ("light", 0, "beam"): 5e-324}, "light[0].cutoff",
     "expected a cutoff >= 0.01 degrees (the shadow map's view of tan(cutoff) in float32), got 5e-324"),
    # the dipole's F_dr reaches 1 at ior 3.848: A = (1 + F_dr) / (1 - F_dr) overflows math.exp
    ("milk-skin-area.toml", ("material", 1, "ior"), 3.9, "material[1].ior",
     "expected ior <= 3 for a dielectric with an interior medium (the dipole's diffuse Fresnel fit), got 3.9"),
    ("milk-skin-area.toml", ("material", 2, "ior"), 10.0, "material[2].ior", "got 10.0"),
    # Mitsuba's diffuse and roughplastic refuse a reflectance above 1 (a RuntimeError from its parser)
    ("ambient-occlusion.toml", ("material", 0, "diffuse"), 2.9999999999999996, "material[0].diffuse",
     "expected an albedo in [0, 1], got 2.9999999999999996"),
    ("point-roughplastic.toml", ("material", 1, "diffuse"), [0.5, 1.0000000000000002, 0.5], "material[1].diffuse[1]",
     "expected an albedo in [0, 1], got 1.0000000000000002"),
    # the Mitsuba reference squared a radiance of 3.5e28 (the second moment): NaN / Inf in 26 pixels
    ("sphere-point.toml", ("light", 0, "intensity"), 1e30, "light[0].intensity",
     "expected at most 3.79e+17 with material 'red-plastic' (its peak reflectance 2.64/sr times this stays within "
     "1e18 W/m^2/sr, whose square float32 holds), got 1e+30"),
    ("sphere-point.toml", ("material", 0, "diffuse"), 1e30, "light[0].intensity",
     "expected at most 1e-12 with material 'red-plastic'"),
])
def test_found_by_the_fuzz_refused_with_the_key_and_the_range(name, path, value, key, detail):
    file, doc = _edited(name, path, value)
    e = outcome(doc, file)
    assert isinstance(e, scene.SceneError) and e.key == key and detail in e.detail, e


@pytest.mark.parametrize("name, path, value", [
    ("point-roughplastic.toml", ("material", 1, "alpha"), scene.MIN_ROUGHNESS),
    ("point-roughconductor.toml", ("material", 1, "alpha"), scene.MIN_ROUGHNESS),
    ("point-roughplastic.toml", ("camera", "fov"), scene.MIN_FOV),
    ("spot-diffuse.toml", None, {("light", 0, "cutoff"): scene.MIN_CUTOFF, ("light", 0, "beam"): 0.0}),
    ("milk-skin-area.toml", ("material", 1, "ior"), scene.MAX_MEDIUM_IOR),
    # found by the fuzz: the only material black, so the radiance bound MAX_RADIANCE / peak divided by 0
    ("hard/spot-narrow.toml", ("material", 0, "diffuse"), 0),
])
def test_the_bounds_themselves_load_and_render_finite(name, path, value):
    file, doc = _edited(name, path, value)
    s = loader.parse_scene(doc, file)
    assert all(0.0 <= p.alpha <= scene.MAX_EXPONENT for p in material_params(s).values())
    assert_renders(s)


def test_a_roughness_below_the_bound_made_in_code_maps_to_the_largest_exponent():
    assert roughness_to_exponent(1e-320) == roughness_to_exponent(0.0) == scene.MAX_EXPONENT
    assert roughness_to_exponent(scene.MIN_ROUGHNESS) == 2.0 / scene.MIN_ROUGHNESS ** 2 - 2.0 < scene.MAX_EXPONENT
    assert roughness_to_exponent(0.1) == 2.0 / (0.1 * 0.1) - 2.0 and roughness_to_exponent(1.0) == 0.0


def test_phong_render_of_the_issues_scene_exits_2_naming_the_key(tmp_path, capsys):
    """The issue's case as a user meets it: a suite scene with alpha = 1e-320, through `phong render`."""
    text = (SUITE / "point-roughplastic.toml").read_text()
    assert "alpha = 0.15\n" in text
    file = tmp_path / "denormal-alpha.toml"
    file.write_text(text.replace("alpha = 0.15\n", "alpha = 1e-320\n"))
    rc = main(["render", str(file), "-o", str(tmp_path / "out" / "a.png")])
    assert (rc, capsys.readouterr().err) == (2, f"phong: error: {file}: material[1].alpha: expected a roughness in "
                                                f"[0.0015, 1] (its Phong exponent 2 / a^2 - 2 at most 1e6), got "
                                                f"1e-320\n")
    assert not (tmp_path / "out").exists()
