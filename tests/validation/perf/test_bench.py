"""``phong-validate bench``: llvmpipe and the native renderer draw the same frame; the command runs
end to end; without EGL it says what to install and exits 2. Speed is only reported, never asserted."""
from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

import phong
from validation.commands import main as phong_validate
from validation.perf import bench

SIZE = 128
MESH = "icosphere-3"   # 1,280 triangles, ~3.5 pixels on a side at 128 x 128

# Where the two images may differ, and by how much. Inside a triangle both evaluate the same
# float32 formulas, so they agree to ~1e-6. Pixels whose centre lies within a snapping step of an
# edge can go to the other triangle (or, on the silhouette, to the background): the native
# rasterizer snaps vertices to 1/16 pixel, llvmpipe to 1/256, and their tie rules differ. A pixel
# that changes triangles changes colour by the jump between neighbouring faces in flat shading,
# but hardly at all in Gouraud and Phong shading (the colour is continuous across a shared edge),
# where only silhouette pixels (background against surface) count. With ~960 visible edges of
# ~3.5 px, pixels within 1/32 px of an edge are ~1.3% of the image; we allow 2% for flat shading
# and 0.5% for Gouraud and Phong (the silhouette, 2 pi 52 px long, has ~20 such pixels: 0.13%).
MAX_SHARE = {"flat": 0.02, "gouraud": 0.005, "phong": 0.005}
MAX_MEAN = {"flat": 1e-3, "gouraud": 2e-4, "phong": 2e-4}


@pytest.fixture(scope="module")
def gl():
    try:
        g = bench.Llvmpipe()
    except bench.BenchError as e:
        pytest.skip(f"no llvmpipe here: {e}")
    yield g
    g.close()


@pytest.fixture(scope="module")
def frames(gl):
    """(native image, llvmpipe image) per shading, for the icosphere and the quad."""
    out = {}
    for mesh in (MESH, "quad"):
        scene = bench.bench_scene(mesh, SIZE)
        renderer = phong.Renderer(scene)
        glmesh = gl.upload(scene)
        for shading in bench.SHADINGS:
            native = renderer.render(shading, "classic").image
            image, t_draw, t_all = gl.render(glmesh, shading)
            out[mesh, shading] = (native, np.array(image))
        gl.release(glmesh)
    return out


TEXTURED = ("quad-tex256", "icosphere-3-tex64")    # the bench's textured cases, small


@pytest.fixture(scope="module")
def textured_frames(gl):
    """(native image, llvmpipe image) per shading of the textured quad and icosphere, and the
    untextured quad's native image."""
    out = {}
    for mesh in TEXTURED:
        scene = bench.bench_scene(mesh, SIZE)
        renderer = phong.Renderer(scene)
        glmesh = gl.upload(scene)
        assert glmesh.uv is not None and len(renderer.dev.textures) == 1
        for shading in bench.SHADINGS:
            image, _, _ = gl.render(glmesh, shading)
            out[mesh, shading] = (renderer.render(shading, "classic").image, np.array(image))
        gl.release(glmesh)
    out["plain"] = phong.Renderer(bench.bench_scene("quad", SIZE)).render("phong", "classic").image
    return out


@pytest.mark.parametrize("shading", bench.SHADINGS)
def test_textured_quad_agrees_with_llvmpipes_sampler_everywhere(textured_frames, shading):
    """A 256^2 texture over the full-screen quad, bilinear: llvmpipe's sampler2D (GL_LINEAR) and
    Dr.Jit's Texture2f give the same texels at every pixel (within float precision of the filter
    weights), and the texture shows (the frame is not the untextured one)."""
    native, gl_image = textured_frames["quad-tex256", shading]
    c = bench.compare_images(native, gl_image)
    assert c["max_abs"] < 1e-3 and c["pixels_over_1_255"] == 0, c
    plain = textured_frames["plain"]
    assert np.abs(textured_frames["quad-tex256", "phong"][0] - plain).mean() > 0.02
    assert native.max() < 1.0


@pytest.mark.parametrize("shading", bench.SHADINGS)
def test_textured_icosphere_agrees_with_llvmpipe(textured_frames, shading):
    """The UV-mapped icosphere (longitude / latitude, split at its seam): the images agree as the
    untextured icosphere's do (the same edge tolerances)."""
    native, gl_image = textured_frames["icosphere-3-tex64", shading]
    covered = (native.max(-1) > 0).mean()
    assert 0.35 < covered < 0.75
    c = bench.compare_images(native, gl_image)
    assert c["mean_abs"] < MAX_MEAN[shading], c
    assert c["share_over_1_255"] < MAX_SHARE[shading], c


def test_texture_names_and_the_bench_texture():
    assert bench.texture_of("icosphere-6-tex1024") == ("icosphere-6", 1024)
    assert bench.texture_of("quad-tex2048") == ("quad", 2048) and bench.texture_of("quad") == ("quad", None)
    assert bench.mesh_triangles("icosphere-6-tex1024") == 81920 and bench.mesh_triangles("quad-tex8") == 2
    with pytest.raises(ValueError, match="-tex<texels>"):
        bench.subdivisions_of("cube-tex8")
    t = bench.bench_texture(16)
    assert (t.width, t.height, t.filter, t.wrap) == (16, 16, "bilinear", "repeat")
    green = bench.texture_image(256)[0, :8, 1].astype(int)
    # along a row green's wave is constant: what changes is the checker of 2 x 2-texel cells, 0.1 (26 / 255)
    assert green.tolist() == [green[0]] * 2 + [green[0] + 26] * 2 + [green[0]] * 2 + [green[0] + 26] * 2


def test_the_gl_side_is_llvmpipe(gl):
    assert "llvmpipe" in gl.renderer.lower()


@pytest.mark.parametrize("shading", bench.SHADINGS)
def test_llvmpipe_and_native_images_agree(frames, shading):
    native, gl_image = frames[MESH, shading]
    assert native.shape == gl_image.shape == (SIZE, SIZE, 3)
    covered = (native.max(-1) > 0).mean()
    assert 0.35 < covered < 0.75, "the sphere should fill about half the image"
    c = bench.compare_images(native, gl_image)
    assert c["mean_abs"] < MAX_MEAN[shading], c
    assert c["share_over_1_255"] < MAX_SHARE[shading], c
    # the orientation matches: the lit side (light up and to the right) is the same on both
    top_right = gl_image[: SIZE // 2, SIZE // 2:].mean()
    bottom_left = gl_image[SIZE // 2:, : SIZE // 2].mean()
    assert top_right > 2 * bottom_left


@pytest.mark.parametrize("shading", bench.SHADINGS)
def test_full_screen_quad_agrees_everywhere(frames, shading):
    native, gl_image = frames["quad", shading]
    assert (native.max(-1) > 0).all() and (gl_image.max(-1) > 0).all(), "the quad covers every pixel"
    c = bench.compare_images(native, gl_image)
    assert c["max_abs"] < 1e-3 and c["pixels_over_1_255"] == 0, c


def _finite_positive(x):
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_quick_json_end_to_end(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = phong_validate(["bench", "--quick", "--json", str(out)])
    captured = capsys.readouterr()
    if rc == 2 and "install" in captured.err:
        pytest.skip(f"no llvmpipe here: {captured.err.strip()}")
    assert rc == 0, captured.err
    assert "native / llvmpipe" in captured.out
    r = json.loads(out.read_text())
    assert "llvmpipe" in r["environment"]["llvmpipe"]["renderer"].lower()
    meshes = list(bench.QUICK.meshes)
    assert set(r["ratios"]) == set(bench.SHADINGS)
    for shading in bench.SHADINGS:
        assert set(r["ratios"][shading]) == set(meshes)
        assert all(_finite_positive(v) for v in r["ratios"][shading].values())
    assert len(r["cases"]) == len(meshes) * 3
    for c in r["cases"]:
        n, g = c["native"], c["llvmpipe"]
        assert len(n["frames_s"]) == len(g["frames_s"]) == bench.QUICK.frames
        for v in (n["median_s"], g["median_s"], g["median_no_readback_s"], c["ratio"], n["first_frame_s"]):
            assert _finite_positive(v)
        for name in bench.PASSES:
            assert _finite_positive(n["breakdown_s"][name]), (name, n["breakdown_s"])
        im = c["image"]
        for k in ("mean_abs", "max_abs", "share_over_1_255"):
            assert math.isfinite(im[k]) and im[k] >= 0
        assert im["share_over_1_255"] < 0.02
        assert _finite_positive(n["memory"]["peak_rss_mib"]) and _finite_positive(n["memory"]["drjit_watermark_mib"])
    for axis, key in (("pixels", "pixels"), ("triangles", "triangles")):
        e = r["scaling"][axis]
        assert len(e["points"]) >= 3
        xs = [p[key] for p in e["points"]]
        assert xs == sorted(xs) and len(set(xs)) == len(xs)
        for p in e["points"]:
            assert _finite_positive(p["native_s"]) and _finite_positive(p["llvmpipe_s"])
        for side in ("native", "llvmpipe"):
            assert math.isfinite(e[f"exponent_{side}"]) and e[f"exponent_{side}"] > 0
    assert _finite_positive(r["memory"]["native_peak_rss_mib"])
    # the memory floor: the frame's 20 bytes a pixel at the copy bandwidth measured in this run
    bw = r["bandwidth"]
    assert _finite_positive(bw["bytes_per_s"]) and bw["bytes"] == bench.QUICK.bandwidth_mib * 2 ** 20
    for c in r["cases"]:
        f = c["floor"]
        assert f["bytes"] == c["size"] ** 2 * 20
        assert f["seconds"] == pytest.approx(f["bytes"] / bw["bytes_per_s"], rel=1e-12)
        assert f["native_over_floor"] == pytest.approx(c["native"]["median_s"] / f["seconds"], rel=1e-12)
        assert f["meets_target"] == (f["native_over_floor"] <= 5)
        assert c["meets_target"] == (c["ratio"] <= 0.5)
    assert r["target"]["met"] == all(c["meets_target"] for c in r["cases"])
    ft = r["floor_target"]
    assert ft["ratio"] == 5 and ft["cases"] == len(r["cases"])
    above = {(c["mesh"], c["shading"]) for c in r["cases"] if c["floor"]["native_over_floor"] > 5}
    assert {(m["mesh"], m["shading"]) for m in ft["missed"]} == above and ft["met"] == (not above)
    for m in ft["missed"]:
        assert set(m["passes_s"]) == set(bench.PASSES) - {"total"}
        assert list(m["passes_s"].values()) == sorted(m["passes_s"].values(), reverse=True)
        line = f"  above: {m['mesh']}, {m['shading']}, 96x96: x {m['native_over_floor']:.1f}"
        assert line in captured.out, line
    # the textured cases (a texture on the quad and on the icosphere) are cases like the others
    textured = {c["mesh"] for c in r["cases"]} & {"quad-tex256", "icosphere-3-tex64"}
    assert textured == {"quad-tex256", "icosphere-3-tex64"}
    # the fixed cost: a frame with nothing on screen, per size and shading, beside every case
    assert r["settings"]["sizes"] == [[96, 96]] and set(r["ratios_by_size"]) == {"96x96"}
    assert r["ratios_by_size"]["96x96"] == r["ratios"]
    fixed = {(f["width"], f["height"], f["shading"]): f for f in r["fixed_cost"]}
    assert set(fixed) == {(96, 96, s) for s in bench.SHADINGS}
    for c in r["cases"]:
        f = fixed[(c["width"], c["height"], c["shading"])]
        assert _finite_positive(f["native_s"]) and _finite_positive(f["llvmpipe_s"])
        assert c["fixed_cost_s"] == f["native_s"]
        la = f["native_launches"]
        assert la["total"] == sum(la["by_kind"].values()) and la["by_kind"]["JIT"] >= 1
        assert la["by_kind"].get("Compress", 0) >= 1     # the clip's compaction, whatever is on screen
        assert c["over_target_s"] == pytest.approx(c["native"]["median_s"] - 0.5 * c["llvmpipe"]["median_s"], rel=1e-12)
    missed = {(m["mesh"], m["shading"]) for m in r["target"]["missed"]}
    assert missed == {(c["mesh"], c["shading"]) for c in r["cases"] if not c["meets_target"]}
    assert "the fixed cost of a frame" in captured.out
    # frozen against traced pixel passes, alternated: both sides timed for each shading
    pairs = {(m, s) for m in ("empty", "quad") for s in bench.SHADINGS}
    assert {(z["mesh"], z["shading"]) for z in r["freeze"]} == pairs
    for z in r["freeze"]:
        assert _finite_positive(z["frozen_s"]) and _finite_positive(z["traced_s"])
        assert z["saved_s"] == pytest.approx(z["traced_s"] - z["frozen_s"], rel=1e-12)
    assert "frozen pixel passes against traced ones" in captured.out
    u = r["user_path"]
    assert (u["mesh"], u["triangles"], u["size"]) == ("icosphere-3", 1280, 96)
    assert _finite_positive(u["bench_s"]) and _finite_positive(u["ply_s"])
    assert u["ply_over_bench"] == pytest.approx(u["ply_s"] / u["bench_s"], rel=1e-12)
    assert "the user's path: 1,280 triangles from a shuffled PLY file" in captured.out
    assert r["target"]["worst"]["ratio"] == max(c["ratio"] for c in r["cases"])
    # first frames of suite scenes: the knot builds its shadow maps, the lone sphere needs none
    ff = {x["scene"]: x for x in r["suite_first_frames"]["scenes"]}
    assert set(ff) == {"sphere-point", "mesh-knot"}
    assert ff["mesh-knot"]["shadow_maps"] == "built" and _finite_positive(ff["mesh-knot"]["shadow_build_s"])
    assert ff["sphere-point"]["shadow_maps"] == "none" and ff["sphere-point"]["shadow_build_s"] is None
    for x in ff.values():
        assert x["first_total_s"] == pytest.approx(x["setup_s"] + x["first_frame_s"], rel=1e-9)
        assert x["under_limit"] == (x["first_total_s"] < 0.5) and _finite_positive(x["next_frame_s"])
        assert x["triangles"] > 5000 and (x["width"], x["height"]) == (96, 96)
    m = r["memory_case"]
    assert m["triangles"] == 5120 and m["size"] == bench.QUICK.size
    assert m["peak_rss_mib"] >= m["rss_before_mib"] > 0 and m["under_limit"] == (m["peak_rss_mib"] < 2048)
    for line in ("native / memory floor", "suite first frames", "process peak RSS", "target native <= 0.5",
                 "native / memory floor <= 5 in every case"):
        assert line in captured.out, line


def test_fit_scaling_recovers_a_linear_law():
    x = np.array([256.0, 512, 1024, 2048]) ** 2
    t = 0.004 + 2e-8 * x
    f = bench.fit_scaling(x, t)
    assert f["exponent"] == pytest.approx(1.0, abs=0.02)
    assert f["fixed_s"] == pytest.approx(0.004, rel=0.05)
    assert f["exponent_loglog"] < 1.0     # the raw slope is flattened by the fixed part
    t2 = 3e-9 * x ** 1.5
    assert bench.fit_scaling(x, t2)["exponent"] == pytest.approx(1.5, abs=0.02)


def test_missing_egl_library_exits_2_with_what_to_install(capsys):
    rc = phong_validate(["bench", "--quick", "--no-scaling", "--libegl", "/nonexistent/libEGL.so.1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "EGL" in err and "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_missing_egl_through_glcontext_variable_exits_2(monkeypatch, capsys):
    monkeypatch.setenv("GLCONTEXT_LINUX_LIBEGL", "libEGL-does-not-exist.so.9")
    rc = phong_validate(["bench", "--quick", "--no-scaling"])
    err = capsys.readouterr().err
    assert rc == 2 and "libegl-mesa0" in err


def test_missing_moderngl_exits_2_with_the_extra_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "moderngl", None)   # import moderngl -> ImportError
    rc = phong_validate(["bench", "--quick", "--no-scaling"])
    err = capsys.readouterr().err
    assert rc == 2 and "phong-validation[bench]" in err and "moderngl" in err


def test_bench_frames_at_16_9_the_quad_covers_it_and_the_empty_frame_is_black():
    """The 3840 x 2160 case's scene, small: the quad covers every pixel, the empty frame none."""
    quad = phong.Renderer(bench.bench_scene("quad", 64, 36)).render("phong", "classic")
    assert quad.image.shape == (36, 64, 3) and (quad.image.max(axis=-1) > 0).all()
    empty = phong.Renderer(bench.bench_scene(bench.EMPTY, 64, 36)).render("phong", "classic")
    assert empty.stats["screen_triangles"] == 0 or empty.stats["fragments"] == 0
    assert (empty.image == 0).all()


def test_bad_sizes_exit_2_naming_the_option(capsys):
    with pytest.raises(SystemExit) as e:
        phong_validate(["bench", "--sizes", "96x96,3840by2160"])
    assert e.value.code == 2
    assert "--sizes" in capsys.readouterr().err
