"""References that stop when they are precise enough (validation/mitsuba/auto_spp.py): the batches,
Chan's merge, and on a tiny scene the rule itself: it stops at a batch boundary once the agreement
test detects a 2 % change of kd with power 0.99, the test then does catch it, and a small max_spp
stops it first and says so."""
import numpy as np
import pytest

import phong
from tests.builders import DIFFUSE, make_scene
from validation.measure import agreement, power
from validation.mitsuba import auto_spp
from validation.mitsuba.reference import render_reference


def test_batches_double_the_spp_up_to_the_cap():
    b = auto_spp.batches(16384)
    assert b[:4] == [64, 64, 128, 256] and sum(b) == 16384
    assert list(np.cumsum(b)) == [64 * 2 ** i for i in range(len(b))]
    assert auto_spp.batches(100) == [64, 36] and auto_spp.batches(10) == [10]


def test_chan_merge_is_the_pooled_mean_and_variance():
    rng = np.random.default_rng(0)
    x = rng.lognormal(0.0, 1.0, (1000, 2, 2, 3)) + 1e4       # a large mean: M2 - M1^2 would cancel
    parts = [x[:64], x[64:128], x[128:400], x[400:]]
    total = None
    for p in parts:                                        # each part as one film pass: m1, m2
        one = auto_spp.Moments.of_pass(len(p), p.mean(axis=0), (p * p).mean(axis=0))
        exact = auto_spp.Moments(len(p), p.mean(axis=0), ((p - p.mean(axis=0)) ** 2).sum(axis=0))
        assert np.allclose(one.mean, exact.mean) and np.allclose(one.m2, exact.m2, rtol=1e-4)
        total = exact if total is None else total.merge(exact)
    assert total.n == 1000
    assert np.allclose(total.mean, x.mean(axis=0), rtol=1e-14)
    assert np.allclose(total.stderr, x.std(axis=0, ddof=1) / np.sqrt(1000), rtol=1e-10)


@pytest.fixture(scope="module")
def ambient():
    # only ambient light on a Lambertian sphere: every pixel is ka La, ka = kd (kd-proportional), and
    # Mitsuba's environment sampling is noisy enough that 64 spp do not suffice at 16 x 16 px
    return make_scene(lights=[], ambient=[0.5, 0.7, 0.9], material=DIFFUSE, size=16)


@pytest.fixture(scope="module")
def auto(ambient):
    return render_reference(ambient, cache=False)


def test_auto_stops_at_a_batch_boundary_once_precise_enough(ambient, auto):
    assert ambient.reference.auto and ambient.reference.max_spp == 16384
    p = auto.precision
    boundaries = list(np.cumsum(auto_spp.batches(16384)))
    assert auto.spp in boundaries and 64 < auto.spp < 16384, p
    assert p["rule"] == "auto" and not p["capped"] and p["message"] == "" and p["spp"] == auto.spp
    assert p["reached"] >= power.POWER > p["steps"][-2][1], p          # the batch before was not enough
    assert [s[0] for s in p["steps"]] == boundaries[:len(p["steps"])]
    assert 20 < p["pixels"] < 16 * 16
    # over the agreement test's own tested pixels (the native buffers) the power is as high
    assert power.power_of(auto.mean, auto.stderr, _foreground(ambient)) >= power.POWER


def _foreground(scene):
    b = phong.render(scene, supersample=8, buffers=True).buffers
    return (b["object"] >= 0) & ~b["silhouette"]


def test_the_agreement_test_then_catches_two_percent_of_kd(scenes, ambient, auto):
    right = phong.render(ambient, shading="phong", model="physical", supersample=8, buffers=True)
    m = ambient.materials[0]
    wrong_scene = scenes.with_material(ambient, diffuse=tuple(1.02 * c for c in m.diffuse))
    wrong = phong.render(wrong_scene, shading="phong", model="physical", supersample=8, buffers=True)
    assert agreement.agreement_of(right, auto).passed
    assert not agreement.agreement_of(wrong, auto).passed


def test_the_cap_stops_it_and_says_so(ambient, auto):
    capped = render_reference(ambient, cache=False, max_spp=100)
    p = capped.precision
    assert capped.spp == 100 and p["capped"] and p["reached"] < power.POWER
    assert [s[0] for s in p["steps"]] == [64, 100]
    assert "max_spp = 100" in p["message"] and "power" in p["message"]


def test_cache_key_holds_the_policy_and_the_spp_reached(ambient, auto, isolated_cache):
    first = render_reference(ambient, max_spp=128)
    again = render_reference(ambient, max_spp=128)
    assert again.cached and again.key == first.key and again.precision == first.precision
    assert np.array_equal(again.mean, first.mean)
    # the image's key is the cache key and the spp reached; another cap is another entry
    assert render_reference(ambient, max_spp=256).key != first.key
    fixed = render_reference(ambient, spp=first.spp)
    assert fixed.key != first.key and fixed.precision is None
