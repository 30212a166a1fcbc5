"""A hundred malformed or hostile Mitsuba XML scenes through ``phong-validate run``: bad tags, missing
files, includes that loop, absolute and ``..`` paths, huge films, NaN / Inf and non-numbers in every
value the native side reads, plugins it cannot draw. Each gives exit status 2 with one line on stderr
that names the file, and writes nothing (the output folder is never created; the tree is unchanged).
They fail while loading, before anything renders, so the hundred take seconds."""
import pytest

from tests.validation.mitsuba.xml_scenes import small_scene, write
from validation.commands import main as phong_validate

#: (slot, the small scene's text to replace): every number the translation reads
SLOTS = [
    ("radius", '<default name="r" value="0.5"/>', '<default name="r" value="{v}"/>'),
    ("center", '<point name="center" x="0" y="0.5" z="0"/>', '<point name="center" x="{v}" y="0.5" z="0"/>'),
    ("light position", '<point name="position" x="1" y="3" z="2"/>', '<point name="position" x="1" y="{v}" z="2"/>'),
    ("intensity", '<rgb name="intensity" value="8"/>', '<rgb name="intensity" value="{v}"/>'),
    ("reflectance", '<rgb name="reflectance" value="0.6, 0.2, 0.1"/>',
     '<rgb name="reflectance" value="{v}, 0.2, 0.1"/>'),
    ("fov", '<float name="fov" value="40"/>', '<float name="fov" value="{v}"/>'),
    ("width", '<integer name="width" value="24"/>', '<integer name="width" value="{v}"/>'),
    ("spp", '<default name="spp" value="16"/>', '<default name="spp" value="{v}"/>'),
    ("scale", '<scale value="3"/>', '<scale value="{v}"/>'),
    ("lookat", 'origin="0, 1, 5"', 'origin="0, {v}, 5"'),
    ("target", 'target="0, 0, 0"', 'target="{v}, 0, 0"'),
    ("height", '<integer name="height" value="16"/>', '<integer name="height" value="{v}"/>'),
    ("rotate", '<rotate x="1" angle="-90"/>', '<rotate x="1" angle="{v}"/>'),
    ("plastic ior", '<rgb name="diffuse_reflectance" value="0.5"/>',
     '<rgb name="diffuse_reflectance" value="0.5"/><float name="int_ior" value="{v}"/>'),
]
BAD_NUMBERS = {
    "radius": ["nan", "inf", "-inf", "abc", "1e400"],
    "center": ["nan", "inf", "abc", "1e300"],
    "light position": ["nan", "-inf", "abc", "1e13"],
    "intensity": ["nan", "inf", "abc"],
    "reflectance": ["nan", "inf", "x"],
    "fov": ["nan", "inf", "0", "-10", "180", "abc"],
    "width": ["0", "-5", "100000", "1e9", "abc", "16385"],
    "spp": ["0", "-1", "abc", "1e3", "99999999999"],
    "scale": ["nan", "inf", "abc", "0"],
    "lookat": ["nan", "inf", "abc"],
    "target": ["nan", "abc"],
    "height": ["0", "-1", "abc", "16385"],
    "rotate": ["nan", "inf", "abc"],
    "plastic ior": ["nan", "inf", "0.5", "1", "abc", "11"],
}


def _structural(folder):
    """(name, file text) of the cases that are not a bad number."""
    s = small_scene()
    shape = '<shape type="{t}"><string name="filename" value="{f}"/></shape>'
    cases = [
        ("empty", ""),
        ("not xml", "\x00\x01 binary"),
        ("unclosed", s[: len(s) // 2]),
        ("unknown tag", s.replace("</scene>", "<foo/></scene>")),
        ("wrong root", s.replace("<scene", "<notscene").replace("</scene>", "</notscene>")),
        ("no version", s.replace(' version="3.0.0"', "")),
        ("future version", s.replace('version="3.0.0"', 'version="9.0.0"')),
        ("undefined parameter", s.replace('value="$r"', 'value="$nothing"')),
        ("unknown attribute", s.replace('<float name="radius"', '<float bogus="1" name="radius"')),
        ("duplicate id", s.replace('id="floor"', 'id="red"')),
        ("broken ref", s.replace('<ref id="red"/>', '<ref id="blue"/>')),
        ("no sensor", s.replace(s[s.index("<sensor"):s.index("</sensor>") + 9], "")),
        ("no shapes", small_scene().split("<bsdf")[0] + '<emitter type="constant"/></scene>'),
        ("radiancemeter", s.replace('"perspective"', '"radiancemeter"')),   # orthographic is drawn now
        ("unknown shape", s.replace('type="sphere"', 'type="teacup"')),
        ("unknown bsdf", s.replace('type="diffuse" id="red"', 'type="velvetish" id="red"')),
        ("hair bsdf", s.replace('type="diffuse" id="red"', 'type="hair" id="red"')),
        ("unknown emitter", s.replace('type="point"', 'type="laser"')),
        ("unknown texture", s.replace('<rgb name="reflectance" value="0.6, 0.2, 0.1"/>',
                                      '<texture type="noise" name="reflectance"/>')),
        ("roughness 0", s.replace('<bsdf type="plastic">',
                                  '<bsdf type="roughplastic"><float name="alpha" value="0"/>')),
        ("bad distribution", s.replace('<bsdf type="plastic">',
                                       '<bsdf type="roughplastic"><string name="distribution" value="cauchy"/>')),
        ("unknown ior name", s.replace('<bsdf type="plastic">', '<bsdf type="plastic"><string name="int_ior" '
                                                                'value="unobtainium"/>')),
        ("unknown conductor", s.replace('<bsdf type="plastic">',
                                        '<bsdf type="conductor"><string name="material" value="Kryptonite"/>')),
        ("missing obj", s.replace("</scene>", shape.format(t="obj", f="nope.obj") + "</scene>")),
        ("missing ply", s.replace("</scene>", shape.format(t="ply", f="meshes/nope.ply") + "</scene>")),
        ("absolute missing", s.replace("</scene>", shape.format(t="ply", f="/nonexistent/x.ply") + "</scene>")),
        ("absolute not a mesh", s.replace("</scene>", shape.format(t="ply", f=str(folder / "notes.txt")) +
                                          "</scene>")),
        ("dotdot missing", s.replace("</scene>", shape.format(t="obj", f="../../../../../nope.obj") + "</scene>")),
        ("dotdot not a mesh", s.replace("</scene>", shape.format(t="obj", f="../notes.txt") + "</scene>")),
        ("missing texture", s.replace('<rgb name="reflectance" value="0.6, 0.2, 0.1"/>',
                                      '<texture type="bitmap" name="reflectance"><string name="filename" '
                                      'value="nope.png"/></texture>')),
        ("missing envmap", s.replace("</scene>", '<emitter type="envmap"><string name="filename" '
                                                 'value="/nonexistent/sky.exr"/></emitter></scene>')),
        ("missing include", s.replace("</scene>", '<include filename="nope.xml"/></scene>')),
        ("self include", s.replace("</scene>", '<include filename="self include.xml"/></scene>')),
        ("include loop", s.replace("</scene>", '<include filename="loop-b.xml"/></scene>')),
        ("dotdot include", s.replace("</scene>", '<include filename="../../../../nope.xml"/></scene>')),
        ("instance without group", s.replace("</scene>", '<shape type="instance"/></scene>')),
        ("fov and focal length", s.replace('<float name="fov" value="40"/>', '<float name="fov" value="40"/>'
                                                                             '<string name="focal_length" '
                                                                             'value="50mm"/>')),
        ("bad fov_axis", s.replace('value="x"', 'value="z"')),
        ("spot cutoff nan", s.replace("</scene>", '<emitter type="spot"><float name="cutoff_angle" value="nan"/>'
                                                  '</emitter></scene>')),
        ("spot cutoff 100", s.replace("</scene>", '<emitter type="spot"><float name="cutoff_angle" value="100"/>'
                                                  '</emitter></scene>')),
        ("directional zero", s.replace("</scene>", '<emitter type="directional"><vector name="direction" x="0" '
                                                   'y="0" z="0"/></emitter></scene>')),
        ("directional nan", s.replace("</scene>", '<emitter type="directional"><vector name="direction" x="nan" '
                                                  'y="0" z="1"/></emitter></scene>')),
        ("secret as ply", s.replace("</scene>", shape.format(t="ply", f=str(folder / "secret.txt")) + "</scene>")),
        ("secret as obj", s.replace("</scene>", shape.format(t="obj", f=str(folder / "secret.txt")) + "</scene>")),
        ("secret as bitmap", s.replace('<rgb name="reflectance" value="0.6, 0.2, 0.1"/>',
                                       '<texture type="bitmap" name="reflectance"><string name="filename" '
                                       f'value="{folder / "secret.txt"}"/></texture>')),
        ("crop window", s.replace('<rfilter type="box"/>', '<rfilter type="box"/><integer name="crop_width" '
                                                          'value="8"/>')),
        ("nan matrix", s.replace('<rotate x="1" angle="-90"/>', '<matrix value="1 0 0 nan 0 1 0 0 0 0 1 0 0 0 0 1"/>')),
    ]
    return cases


def _cases(folder):
    s = small_scene()
    out = []
    for slot, old, new in SLOTS:
        assert old in s, slot
        for v in BAD_NUMBERS[slot]:
            out.append((f"{slot} {v}", s.replace(old, new.format(v=v))))
    return out + _structural(folder)


def _tree(root):
    return {p.relative_to(root).as_posix() for p in root.rglob("*")}


def test_a_hundred_hostile_xml_scenes_exit_2_with_one_line_and_write_nothing(tmp_path, capfd):
    folder = tmp_path / "scenes" / "inner"
    folder.mkdir(parents=True)
    (tmp_path / "scenes" / "notes.txt").write_text("not a mesh\n")
    (folder / "notes.txt").write_text("not a mesh\n")
    (folder / "secret.txt").write_text("password=hunter2 s3cr3t\n")
    write(folder, "loop-b.xml", '<scene version="3.0.0"><include filename="include loop.xml"/></scene>')
    cases = _cases(folder)
    assert len(cases) >= 100
    files = [write(folder, f"{name}.xml", text) for name, text in cases]
    capfd.readouterr()
    before = _tree(tmp_path)
    for (name, _), f in zip(cases, files, strict=True):
        out = tmp_path / "out" / name
        status = phong_validate(["run", str(f), "-o", str(out), "--spp", "4", "--timing-runs", "1"])
        err = capfd.readouterr().err
        lines = [line for line in err.splitlines() if line.strip()]
        assert status == 2, (name, err)
        assert len(lines) == 1 and lines[0].startswith("phong-validate: error: "), (name, err)
        assert f.name in lines[0], (name, lines[0])
        assert "hunter2" not in err and "s3cr3t" not in err, (name, err)     # a file's bytes never echoed
        assert not out.exists(), name
    assert _tree(tmp_path) == before


def test_skip_unsupported_renders_the_rest_only_for_what_it_can_leave_out(tmp_path):
    """--skip-unsupported leaves out an unknown BSDF's shape; a sensor the native side has not is
    still refused (there is nothing left to render)."""
    from validation.mitsuba import xml_scene
    s = small_scene()
    f = write(tmp_path, "hair.xml", s.replace('type="diffuse" id="red"', 'type="hair" id="red"'))
    scene = xml_scene.load_xml(f, skip_unsupported=True)
    assert [o.name.split(" ")[0] for o in scene.objects] == ["shape[id=floor]"]
    g = write(tmp_path, "meter.xml", s.replace('"perspective"', '"radiancemeter"'))
    with pytest.raises(ValueError, match="radiancemeter"):
        xml_scene.load_xml(g, skip_unsupported=True)
