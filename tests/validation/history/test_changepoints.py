"""Change points on simulated series (validation.history.changepoints): the rates of false alarms
and of detection the README states, each over 1000 series of a fixed seed, and the rules around
the fit (a step that must matter, cuts, directions, bad input)."""
from __future__ import annotations

import numpy as np
import pytest

from validation.history import changepoints as C

TRIALS = 1000


def _rates(n, at, step, noise, stated, seed, **kw):
    """(found exactly at ``at`` and nowhere else, any step elsewhere) over TRIALS series."""
    rng = np.random.default_rng(seed)
    hit = false = 0
    for _ in range(TRIALS):
        y = 1.0 + rng.normal(0.0, noise, n)
        if at is not None:
            y[at:] += step
        found = [s.index for s in C.find_steps(y, np.full(n, stated), **kw)]
        hit += at is not None and found == [at]
        false += any(i != at for i in found)
    return hit / TRIALS, false / TRIALS


def test_no_false_alarm_on_eight_points_of_stated_noise():
    hit, false = _rates(8, None, 0.0, 0.003, 0.003, seed=1)
    assert false <= 0.003


def test_few_false_alarms_when_the_noise_is_three_times_the_stated_one():
    # tau (the noise the standard errors miss) absorbs most of it; measured 4.9 % over 2000
    _, false = _rates(8, None, 0.0, 0.009, 0.003, seed=2)
    assert false <= 0.08


def test_a_two_percent_step_in_noise_of_a_third_percent_is_found_where_it_is():
    hit, false = _rates(8, 4, 0.02, 0.003, 0.003, seed=3)
    assert hit >= 0.85 and false <= 0.02


def test_a_thirty_percent_slower_timing_with_five_percent_run_to_run_noise():
    # the timing rule (x 1.1 at least) on top: a stated standard error of 1 %, the real spread 5 %
    hit, false = _rates(8, 4, 0.3, 0.05, 0.01, seed=4, min_ratio=1.1)
    assert hit >= 0.75 and false <= 0.05


def test_a_step_too_small_to_matter_is_merged_away():
    y = np.array([1.0] * 5 + [1.05] * 5)
    s = np.full(10, 1e-4)
    assert [st.index for st in C.find_steps(y, s)] == [5]            # 5 %: hundreds of standard errors
    assert C.find_steps(y, s, min_ratio=1.1) == []                    # ... but within x 1.1
    assert C.find_steps(y, s, min_delta=0.1) == []


def test_steps_report_their_size_and_direction():
    y = np.array([2.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.0]) + np.array([1, -1, 1, -1, 1, -1, 1, -1]) * 0.01
    s = np.full(8, 0.01)
    (st,) = C.find_steps(y, s)
    assert st.index == 4 and st.before == pytest.approx(2.0) and st.after == pytest.approx(3.0)
    # (after - before) / sqrt(1 / W_a + 1 / W_b) with W = 4 / 0.01^2 (tau = 0: the spread is the stated one)
    assert st.sigmas == pytest.approx(1.0 / np.sqrt(2 * 0.01 ** 2 / 4), rel=1e-6)
    assert st.direction == "worse"
    (down,) = C.find_steps(y, s, up_is_worse=False)
    assert down.direction == "better"


def test_a_cut_restarts_the_series():
    y = np.array([1.0] * 4 + [2.0] * 4)
    s = np.full(8, 0.01)
    assert [st.index for st in C.segment_steps(y, s)] == [4]
    assert C.segment_steps(y, s, cuts=[4]) == []
    z = np.concatenate([y, [3.0] * 4])
    assert [st.index for st in C.segment_steps(z, np.full(12, 0.01), cuts=[4])] == [8]


def test_too_short_or_bad_series():
    assert C.find_steps([1.0, 2.0, 3.0], [0.1, 0.1, 0.1]) == []
    with pytest.raises(ValueError, match="finite"):
        C.find_steps([1.0, np.nan, 1.0, 1.0], [0.1] * 4)
    with pytest.raises(ValueError, match="one length"):
        C.find_steps([1.0, 1.0], [0.1])


def test_the_penalty_is_bic_like():
    assert C.penalty(8) == pytest.approx(16 + 2 * np.log(8))


def test_one_run_slowed_by_a_busy_machine_is_no_step():
    # one run of eight 40 % slower throughout (another process held a core), at any inner place
    rng = np.random.default_rng(8)
    false = 0
    for _ in range(TRIALS):
        y = 1.0 + rng.normal(0.0, 0.03, 8)
        y[rng.integers(1, 7)] *= 1.4
        false += bool(C.find_steps(y, np.full(8, 0.01), min_ratio=1.1))
    assert false / TRIALS <= 0.01
    # r = 0.4 against 4 x 0.01: its variance x (0.4 / 0.04)^2
    assert C.isolated([1.0, 1.0, 1.4, 1.0, 1.0], np.full(5, 1e-4))[2] == pytest.approx(100)
    assert list(C.isolated([1.0, 1.0, 1.4, 1.4, 1.4], np.full(5, 1e-4))) == [1.0] * 5     # a step: nothing isolated


def test_pelt_is_ruptures_bit_for_bit():
    """validation's own PELT against ruptures.Pelt with the same cost: the same change points on
    series with and without steps, short and up to EXACT_MAX long."""
    import ruptures

    from validation.history.changepoints import EXACT_MAX, MIN_SIZE, _WeightedL2, pelt, penalty
    rng = np.random.default_rng(7)
    for n in (4, 5, 8, 14, 40, 120, EXACT_MAX):
        for trial in range(6 if n < 100 else 2):
            y = rng.normal(0.0, 1.0, n) + np.where(np.arange(n) >= n // 2, 3.0 * (trial % 3), 0.0)
            w = 1.0 / rng.uniform(0.5, 2.0, n) ** 2
            want = ruptures.Pelt(custom_cost=_WeightedL2(w), min_size=MIN_SIZE, jump=1).fit(y).predict(
                pen=penalty(n))[:-1]
            assert pelt(y, w, penalty(n)) == list(want), (n, trial)


def test_binary_segmentation_finds_the_steps_of_a_long_series():
    """5,000 points (a history of years): the 2 % step and the 30 % step where they were planted,
    and nothing in noise as stated."""
    from validation.history.changepoints import find_steps
    rng = np.random.default_rng(3)
    n = 5000
    y = 1.0 + 0.003 * rng.standard_normal(n)
    y[2000:] *= 1.02
    y[3500:] *= 1.3
    steps = find_steps(y, np.full(n, 0.003))
    assert [st.index for st in steps] == [2000, 3500]
    assert find_steps(1.0 + 0.003 * rng.standard_normal(n), np.full(n, 0.003)) == []
