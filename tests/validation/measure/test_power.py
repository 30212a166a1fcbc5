"""The agreement test's power against a 2 % change of kd (validation/measure/power.py): its pieces
against the test's own numbers, and the power it predicts against the rate at which the real test
(validation/measure/agreement.py) fails a 2 % brighter image in simulation."""
import numpy as np
import pytest

from validation.measure import agreement, power


def test_pieces_are_the_agreement_tests_own():
    truth = np.full((40, 50, 3), 0.5, np.float32)
    a = agreement.agreement(truth, truth, truth * 0.01)
    assert power.z_critical(a.pixels_tested) == pytest.approx(a.z_critical, rel=1e-12)
    # f0: the fewest failed pixels that fail the image (fraction passed < 99.75 %)
    assert power.failures_needed(2000) == 6 and power.failures_needed(9216) == 24 and power.failures_needed(100) == 1
    for n in (100, 2000):
        f0 = power.failures_needed(n)
        assert 1 - (f0 - 1) / n >= agreement.REQUIRED > 1 - f0 / n


def test_power_at_the_level_is_the_target():
    n = 24 * 24
    m = np.full((24, 24, 3), 2.0)
    fg = np.ones((24, 24), bool)
    lv = power.level(n)
    assert 0.005 < lv < 0.02
    assert power.power_of(m, m * lv, fg) == pytest.approx(power.POWER, abs=1e-6)
    assert power.power_of(m, m * lv * 0.9, fg) > power.POWER > power.power_of(m, m * lv * 1.1, fg)
    # a black pixel with no spread cannot fail; an empty foreground has no power
    assert power.power_of(np.zeros_like(m), np.zeros_like(m), fg) == 0.0
    assert power.power_of(m, m * lv, np.zeros_like(fg)) == 0.0


def test_predicted_power_matches_the_real_test():
    """Simulated references of a known image: the share of them against which the agreement test
    fails the 2 % brighter image is the power predicted (binomial error of 400 trials: 0.025)."""
    rng = np.random.default_rng(3)
    h = w = 16
    truth = rng.uniform(0.2, 1.0, (h, w, 3))
    fg = np.ones((h, w), bool)
    for rel in (0.6, 1.0, 1.6):
        stderr = truth * power.level(h * w) * rel
        predicted = power.power_of(truth, stderr, fg)
        fails = 0
        for _ in range(400):
            mean = truth + rng.standard_normal(truth.shape) * stderr
            fails += not agreement.agreement(truth * 1.02, mean, stderr).passed
        assert fails / 400 == pytest.approx(predicted, abs=0.08), (rel, predicted)
    assert predicted < 0.5     # the last case is well below the target: the check has teeth


def test_summary():
    m = np.full((8, 8, 3), 1.0)
    s = m * 0.001
    s[0, 0] = 0.5                                   # one noisy pixel
    d = power.summary(m, s, np.ones((8, 8), bool))
    assert d["pixels"] == 64 and d["target"] == power.POWER and d["reached"] == pytest.approx(1.0)
    assert d["at_level"] == pytest.approx(63 / 64) and d["median_relative_error"] == pytest.approx(0.001)
