"""Statistics of timing samples: the robust summaries every timing of the harness is reported and
judged with (the ladder's effect costs, the benchmark, the history's series and its compare).

Frame times on a shared machine have heavy tails (a quarter of the frames or more can be several
times slower), so a timing is summarised by order statistics, never by a mean:

    median(x)                       the middle sample (the mean of the two middle ones for even n)
    mad(x)                          the median absolute deviation, median |x_i - median(x)|: unscaled,
                                    in the samples' unit
    scaled_mad(x)                   MAD_TO_SIGMA * mad(x): the standard deviation of a normal whose
                                    samples these would be
    relative_mad(x)                 mad(x) / median(x): the samples' relative spread (inf where the
                                    median is not positive)
    quartiles(x)                    (q25, q75), numpy's linear interpolation between order statistics
    median_and_stderr(x)            (median, its standard error, q25, q75): the standard error of a
                                    median, MEDIAN_STDERR * scaled_mad / sqrt(n)
    median_and_stderr_rows(X)       the same of each row of a 2-D array at once (the same values)

``mad`` and ``scaled_mad`` take the centre to measure from where the caller has its own (the
median of :func:`median_and_stderr` is numpy's 50th percentile).
"""
from __future__ import annotations

import math
import statistics

import numpy as np

__all__ = ["MAD_TO_SIGMA", "MEDIAN_STDERR", "median", "mad", "scaled_mad", "relative_mad", "quartiles",
           "median_and_stderr", "median_and_stderr_rows"]

#: sigma of a normal per median absolute deviation (1 / Phi^-1(3/4))
MAD_TO_SIGMA = 1.4826
#: the standard error of a normal sample's median per sigma / sqrt(n) (sqrt(pi / 2))
MEDIAN_STDERR = 1.2533


def median(xs) -> float:
    """The median of the samples."""
    return float(statistics.median(xs))


def mad(xs, center: float | None = None) -> float:
    """The median absolute deviation of the samples from ``center`` (default: their median), unscaled."""
    m = statistics.median(xs) if center is None else center
    return float(statistics.median(abs(x - m) for x in xs))


def scaled_mad(xs, center: float | None = None) -> float:
    """The median absolute deviation scaled to a normal's standard deviation: MAD_TO_SIGMA * mad."""
    return MAD_TO_SIGMA * mad(xs, center)


def relative_mad(xs) -> float:
    """The relative spread of the samples: their median absolute deviation over their median
    (inf where the median is not positive: no spread can be told then)."""
    m = statistics.median(xs)
    return statistics.median(abs(x - m) for x in xs) / m if m > 0 else math.inf


def quartiles(xs) -> tuple[float, float]:
    """(25th, 75th percentile) of the samples (numpy's linear interpolation), float64."""
    q25, q75 = np.percentile(np.asarray(xs, dtype=np.float64), [25, 75])
    return float(q25), float(q75)


def median_and_stderr(samples) -> tuple[float, float, float, float]:
    """(median, its standard error, q25, q75) of the samples: the standard error of a median,
    MEDIAN_STDERR * sigma / sqrt(n), with sigma the scaled MAD (robust where a share of the frames
    is several times slower, which would blow an interquartile estimate of sigma up)."""
    x = np.asarray(samples, np.float64)
    q25, med, q75 = (float(v) for v in np.percentile(x, [25, 50, 75]))
    return med, MEDIAN_STDERR * scaled_mad(x, med) / math.sqrt(x.size), q25, q75


def median_and_stderr_rows(samples) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`median_and_stderr` of each row of a (groups, n) array, as four arrays: the same
    operations row by row (numpy's percentiles; the MAD's median of an even n the mean of the two
    middle values, as statistics.median takes it), so the same float64 values, for a whole history's
    timings at once."""
    x = np.asarray(samples, np.float64)
    q25, med, q75 = np.percentile(x, [25, 50, 75], axis=1)
    mad_ = np.median(np.abs(x - med[:, None]), axis=1)
    return med, MEDIAN_STDERR * (MAD_TO_SIGMA * mad_) / math.sqrt(x.shape[1]), q25, q75
