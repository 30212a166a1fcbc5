"""validation/timings.py: the statistics of timing samples, against values worked out by hand."""
import math

import pytest

from validation import timings

# one slow frame among five: the median and the MAD do not see it, a mean would
SAMPLES = [1.0, 2.0, 3.0, 4.0, 100.0]


def test_median_and_the_mad_ignore_a_slow_frame():
    assert timings.median(SAMPLES) == 3.0
    assert timings.mad(SAMPLES) == 1.0                   # |x - 3| = 2, 1, 0, 1, 97
    assert timings.median([1.0, 2.0, 3.0, 10.0]) == 2.5  # even n: the mean of the two middle samples
    assert timings.mad([1.0, 2.0, 3.0, 10.0]) == 1.0     # |x - 2.5| = 1.5, 0.5, 0.5, 7.5


def test_the_scaled_mad_is_a_normals_sigma_and_the_relative_one_a_share():
    assert timings.scaled_mad(SAMPLES) == 1.4826
    assert timings.mad(SAMPLES, center=0.0) == 3.0       # measured from the centre given
    assert timings.relative_mad(SAMPLES) == pytest.approx(1 / 3, rel=1e-15)
    assert timings.relative_mad([0.0, 0.0, 1.0]) == math.inf     # a median of 0 tells no spread


def test_quartiles_and_the_stderr_of_a_median():
    assert timings.quartiles(SAMPLES) == (2.0, 4.0)
    assert timings.quartiles([0.0, 1.0]) == (0.25, 0.75)          # linear between order statistics
    med, se, q25, q75 = timings.median_and_stderr(SAMPLES)
    assert (med, q25, q75) == (3.0, 2.0, 4.0)
    assert se == pytest.approx(1.2533 * 1.4826 / math.sqrt(5), rel=1e-15)


def test_the_rows_give_what_each_row_alone_gives():
    """median_and_stderr_rows of a history's groups at once: the very values of median_and_stderr
    (odd and even n, a slow frame, ties)."""
    import numpy as np
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 4, 10):
        rows = np.exp(rng.normal(-6.0, 0.3, (50, n)))
        rows[0, 0] *= 20.0
        rows[1] = rows[1, 0]
        got = timings.median_and_stderr_rows(rows)
        for k, row in enumerate(rows):
            assert tuple(float(a[k]) for a in got) == timings.median_and_stderr(list(row)), (n, k)
