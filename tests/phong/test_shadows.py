"""Shadow maps against exact visibility (a float64 ray-sphere test), acne, peter-panning, and
the effects a scene calls for."""
from __future__ import annotations

import dataclasses

import drjit as dr
import numpy as np
import pytest
from scipy import ndimage

import phong
from phong.scene import ShadowSettings
from tests.builders import POINT, floor_light, lambertian, material, one_sphere, sphere, sphere_over_floor
from validation.stability import oracle as numpy_model

CENTRE, RADIUS = np.array([0.0, 0.8, 0.0]), 0.6


def shadow_doc(light: str, **changes):
    """tests.builders.sphere_over_floor at 96 x 72 with 1024-texel shadow maps; the area light 0.6 m
    square, 20 W/m^2/sr, 9 samples."""
    return sphere_over_floor(floor_light(light), shadows={"resolution": 1024}, **changes)


def scene_of(light: str, **shadow):
    s = phong.parse_scene(shadow_doc(light), "shadow-test.toml")
    return dataclasses.replace(s, shadows=dataclasses.replace(s.shadows, **shadow)) if shadow else s


def floor_points(scene):
    """Where each pixel's ray meets the floor y = 0 (NaN where it does not)."""
    d = numpy_model.pixel_rays(scene)
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    t = -eye[1] / np.where(d[..., 1] < 0, d[..., 1], np.nan)
    return eye + t[..., None] * d


def sphere_blocks(p, q, centre=CENTRE):
    """Does the segment p -> q (broadcast) pass through the exact sphere?"""
    d = q - p
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    d = d / length
    oc = p - centre
    b = np.sum(oc * d, -1)
    c = np.sum(oc * oc, -1) - RADIUS ** 2
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0))
    return (disc > 0) & (t > 0) & (t < length[..., 0])


def exact_shadow(scene, p):
    """Share of the light blocked at floor points p, by exact ray-sphere tests."""
    light = scene.lights[0]
    centre = np.asarray(scene.objects[0].center)
    if light.type == "directional":
        return sphere_blocks(p, p - 100 * np.asarray(light.direction), centre).astype(float)
    if light.type == "area":
        eye = np.asarray(scene.camera.eye)
        q = phong.lights.area_samples(light, eye) + eye
        return np.mean([sphere_blocks(p, qj, centre) for qj in q], axis=0)
    return sphere_blocks(p, np.asarray(light.position), centre).astype(float)


def floor_mask(scene, f):
    return f.buffers["object"] == 1


@pytest.mark.parametrize("light", ["point", "spot", "directional", "area"])
def test_shadow_boundary_within_two_pixels_of_exact_visibility(light):
    s = scene_of(light)
    f = phong.render(s, buffers=True)
    floor = floor_mask(s, f) & ~f.buffers["silhouette"]
    exact = exact_shadow(s, floor_points(s)) > 0.5
    native = f.buffers["shadow"] > 0.5
    assert exact[floor].sum() > 100          # the sphere's shadow is on screen
    wrong = floor & (exact != native)
    # every misclassified pixel lies within 2 pixels of the exact shadow's boundary
    boundary = exact ^ ndimage.binary_erosion(exact)
    near = ndimage.binary_dilation(boundary | (ndimage.binary_dilation(exact) ^ exact), iterations=2)
    assert not (wrong & ~near).any(), np.argwhere(wrong & ~near)[:5]
    # and the shadowed floor is dark: no direct light where the exact test says blocked
    if light != "area":
        inner = ndimage.binary_erosion(exact, iterations=3) & floor
        assert inner.sum() > 30 and f.image[inner].max() < 1e-6


def lit_floor(s, f):
    floor = floor_mask(s, f) & ~f.buffers["silhouette"]
    exact = exact_shadow(s, floor_points(s))
    far = ~ndimage.binary_dilation(exact > 0, iterations=3)
    return floor & far & (f.buffers["n_dot_s"] > 0.2)


def test_no_bias_shows_acne_default_bias_does_not():
    acne = scene_of("directional", bias=0.0, slope_bias=0.0, pcf=1)
    fa = phong.render(acne, buffers=True)
    lit = lit_floor(acne, fa)
    acne_share = (fa.buffers["shadow"][lit] > 0).mean()
    fd = phong.render(scene_of("directional"), buffers=True)
    clean_share = (fd.buffers["shadow"][lit_floor(scene_of("directional"), fd)] > 0).mean()
    assert lit.sum() > 1000
    assert acne_share > 0.05, acne_share       # self-shadowing speckles the lit floor
    assert clean_share < 0.002, clean_share


def contact_gap(scene, f):
    """Share of the exact umbra (inner part of the exact shadow) that the shadow map lets light
    into; and the distance from the sphere's contact point to the nearest native shadow."""
    p = floor_points(scene)
    exact = exact_shadow(scene, p) > 0.5
    floor = floor_mask(scene, f)
    umbra = ndimage.binary_erosion(exact, iterations=2) & floor
    leaked = umbra & (f.buffers["shadow"] < 0.5)
    shadowed = floor & (f.buffers["shadow"] > 0.5)
    centre = scene.objects[0].center
    contact = np.array([centre[0], 0.0, centre[2]])
    dist = np.linalg.norm(p[shadowed] - contact, axis=-1).min() if shadowed.any() else np.inf
    return leaked.sum() / umbra.sum(), dist


def test_too_much_bias_detaches_the_shadow_and_the_gap_is_measured():
    """The sphere rests on the floor (touching at the contact point): a large bias shifts the
    shadow test past the occluder near the contact, and light leaks under the sphere."""
    base = phong.parse_scene(shadow_doc("point", center=(0, 0.6, 0)), "contact.toml")
    leak_ok, gap_ok = contact_gap(base, phong.render(base, buffers=True))
    big = dataclasses.replace(base, shadows=ShadowSettings(resolution=1024, bias=400.0, slope_bias=0.0))
    leak_big, gap_big = contact_gap(big, phong.render(big, buffers=True))
    assert leak_ok < 0.02, leak_ok
    assert leak_big > 0.2, leak_big
    assert gap_big > gap_ok + 0.1, (gap_ok, gap_big)


def test_pcf_softens_the_boundary():
    hard = phong.render(scene_of("point", pcf=1, resolution=256), buffers=True).buffers["shadow"]
    soft = phong.render(scene_of("point", pcf=5, resolution=256), buffers=True).buffers["shadow"]

    def partial(shadow):
        return ((shadow > 0.05) & (shadow < 0.95)).sum()
    assert partial(soft) > 2 * max(partial(hard), 1)


def with_samples(scene, n):
    return dataclasses.replace(scene, lights=(dataclasses.replace(scene.lights[0], samples=n),))


def test_soft_shadows_emerge_as_area_samples_grow():
    one = phong.render(with_samples(scene_of("area", pcf=1), 1), buffers=True)
    many = phong.render(with_samples(scene_of("area", pcf=1), 16), buffers=True)

    def distinct(shadow):
        return len(np.unique(np.round(shadow[shadow > 0], 3)))
    assert distinct(one.buffers["shadow"]) == 1     # one sample point: a hard shadow, 0 or 1
    assert distinct(many.buffers["shadow"]) >= 10   # sixteen: a penumbra of many levels


# ------------------------------------------------------------------ effects

def single_doc(bsdf="diffuse", effects=None, **specular):
    """One sphere (kd 0.6, 5120 triangles) under a point light, 48 x 48: convex, so no shadow pass."""
    return one_sphere(material(bsdf=bsdf, diffuse=0.6, **specular), POINT, size=48, fov=35,
                      obj=sphere(radius=1, subdivisions=4), effects=effects)


def single(bsdf="diffuse", effects=None, **specular):
    return phong.parse_scene(single_doc(bsdf, effects, **specular), "single.toml")


def kernels_of(scene, **kw):
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    frame = phong.render(scene, frame=True, **kw)
    history = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    return frame, history


def test_a_single_convex_sphere_runs_no_shadow_pass():
    s = single()
    assert not phong.effects.infer(s).shadows
    f_off, k_off = kernels_of(s)
    f_on, k_on = kernels_of(single(effects={"shadows": True}))
    assert "shadows" not in f_off.timings and "shadows" in f_on.timings
    # six cube faces rasterized: each launches its own setup and span kernels
    assert len(k_on) >= len(k_off) + 12, (len(k_off), len(k_on))
    # a convex object cannot shadow itself: the same image where the light reaches (away from the
    # terminator, where the slope bias decides)
    lit = phong.render(s, buffers=True).buffers["n_dot_s"] > 0.15
    np.testing.assert_allclose(f_on.image[lit], f_off.image[lit], rtol=1e-6, atol=1e-7)


def _shade_kernel_ir(history, samples=48 * 48):
    """The shading kernel: the largest of the kernels that run once per sample (48 x 48, k = 1)."""
    jit = [k for k in history if str(k["type"]).endswith("JIT") and "ir" in k and k.get("size") == samples]
    return max(jit, key=lambda k: k.get("operation_count", 0))


def test_a_diffuse_only_scene_traces_no_specular_code():
    s = single()
    assert not phong.effects.infer(s).specular
    f_off, k_off = kernels_of(s)
    glossy = single(bsdf="phong", specular=1e-6, exponent=20)
    assert phong.effects.infer(glossy).specular
    _, k_glossy = kernels_of(glossy)
    ops_off = _shade_kernel_ir(k_off)["operation_count"]
    ops_on = _shade_kernel_ir(k_glossy)["operation_count"]
    assert ops_on > ops_off + 20, (ops_off, ops_on)   # the mirror vector, the lobe's pow, ...
    forced, _ = kernels_of(single(effects={"specular": True}))
    np.testing.assert_array_equal(forced.image, f_off.image)  # ks = 0: the term adds exactly nothing


def test_ambient_and_area_code_only_when_called_for():
    # two materials, so coefficients are gathered per object rather than folded into constants
    two = single_doc(effects={"shadows": False})
    two["material"].append(lambertian(0.3, "other"))
    two["object"].append(sphere("other", center=(3, 3, -3), radius=0.1))
    plain = phong.parse_scene(two, "single.toml")
    assert not phong.effects.infer(plain).ambient and not phong.effects.infer(plain).area
    f, hist = kernels_of(plain)
    with_ambient = phong.parse_scene({**two, "ambient": {"radiance": 0.2}}, "single.toml")
    f2, hist2 = kernels_of(with_ambient)
    assert _shade_kernel_ir(hist2)["operation_count"] > _shade_kernel_ir(hist)["operation_count"] + 3
    # where the sphere faces the camera the ambient term adds exactly ka La = 0.6 * 0.2
    facing = phong.render(plain, buffers=True).buffers["object"] == 0
    np.testing.assert_allclose((f2.image - f.image)[facing], 0.12, rtol=1e-5)


def _history(render):
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    frame = render()
    history = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    return frame, [k for k in history if str(k["type"]).endswith("JIT")]


@pytest.mark.parametrize("light", ["point", "area"])
def test_shadow_maps_are_kept_across_frames(light):
    """The first frame builds the maps; next frames of any shading, model, supersampling and size
    keep them and give exactly the image of a Renderer that builds its own; new shadow settings
    or drop_shadow_maps build them again."""
    s = scene_of(light, resolution=256, area_resolution=64)
    r = phong.Renderer(s)
    first, k_first = _history(lambda: r.render("phong", "physical", 1))
    assert first.stats["shadow_maps"] == "built" and "shadows" in first.timings
    again, k_again = _history(lambda: r.render("phong", "physical", 1))
    assert again.stats["shadow_maps"] == "kept" and "shadows" not in again.timings
    np.testing.assert_array_equal(again.image, first.image)
    # the maps' rasterization (setup, span and depth kernels of the atlas) is not launched again
    assert len(k_again) <= len(k_first) - 3, (len(k_first), len(k_again))
    for shading, model, k, size in (("gouraud", "classic", 2, None), ("flat", "physical", 1, (40, 30))):
        kept = r.render(shading, model, k, *(size or (None, None)))
        fresh = phong.Renderer(s).render(shading, model, k, *(size or (None, None)))
        assert kept.stats["shadow_maps"] == "kept" and fresh.stats["shadow_maps"] == "built"
        np.testing.assert_array_equal(kept.image, fresh.image)
    r.shadow_settings = dataclasses.replace(r.shadow_settings, resolution=128, area_resolution=32)
    rebuilt = r.render("phong", "physical", 1, buffers=True)
    assert rebuilt.stats["shadow_maps"] == "built"
    other = phong.Renderer(s, shadow_settings=r.shadow_settings).render("phong", "physical", 1, buffers=True)
    np.testing.assert_array_equal(rebuilt.image, other.image)
    assert not np.array_equal(rebuilt.buffers["shadow"], phong.render(s, buffers=True).buffers["shadow"])
    r.drop_shadow_maps()
    assert r.render("phong", "physical", 1).stats["shadow_maps"] == "built"


def test_a_scene_without_shadows_keeps_no_maps():
    f = phong.Renderer(single()).render()
    assert f.stats["shadow_maps"] == "none" and "shadows" not in f.timings


@pytest.mark.parametrize("shading", ["gouraud", "flat"])
def test_the_gouraud_and_flat_pre_passes_are_kept_until_the_maps_change(shading):
    """The per-vertex / per-triangle pass runs in the first frame of a (shading, model) only:
    the next frames, at any size and supersampling, give exactly a fresh Renderer's image and
    launch fewer kernels; new shadow settings compute it again, with the new maps' shadows."""
    doc = shadow_doc("point")
    doc["object"][1]["subdivisions"] = 6      # floor vertices and triangles inside the sphere's shadow
    s = phong.parse_scene(doc, "shadow-test.toml")
    r = phong.Renderer(s)
    r.ids_first = False      # the same walk every frame: kernel counts differ by the pre-pass only
    first = r.render(shading, "physical", 1)
    again, k_kept = _history(lambda: r.render(shading, "physical", 2, 40, 30))
    assert (first.stats["pre_pass"], again.stats["pre_pass"]) == ("computed", "kept")
    np.testing.assert_array_equal(again.image, phong.Renderer(s).render(shading, "physical", 2, 40, 30).image)
    r._kept.clear()
    recomputed, k_recomputed = _history(lambda: r.render(shading, "physical", 2, 40, 30))
    assert recomputed.stats["pre_pass"] == "computed" and len(k_recomputed) > len(k_kept)
    assert r.render(shading, "classic", 1).stats["pre_pass"] == "computed"     # another model: its own pass
    r.shadow_settings = dataclasses.replace(r.shadow_settings, bias=1e4)    # nothing shadowed
    coarse = r.render(shading, "physical", 1, buffers=True)
    assert coarse.stats["pre_pass"] == "computed"
    other = phong.Renderer(s, shadow_settings=r.shadow_settings).render(shading, "physical", 1, buffers=True)
    np.testing.assert_array_equal(coarse.image, other.image)
    shadowed = phong.render(s, shading=shading, buffers=True).buffers["shadow"]
    assert shadowed.max() > 0.5 and coarse.buffers["shadow"].max() == 0
    assert phong.Renderer(s).render("phong").stats["pre_pass"] == "none"
