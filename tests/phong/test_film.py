"""The native film (phong/film.py): a pixel reconstructed from the samples around it with a box,
tent or gaussian filter, as Mitsuba's hdrfilm weighs them; on the renderer's block layout."""
import math

import numpy as np
import pytest

from phong import film
from phong.scene import PixelFilter

TENT, GAUSS = PixelFilter("tent", radius=1.5), PixelFilter("gaussian", stddev=0.5)


def _blocks(image_of_samples, k):
    """(H k, W k, 3) -> the renderer's layout: each pixel's k x k samples contiguous, row by row."""
    hk, wk, _ = image_of_samples.shape
    h, w = hk // k, wk // k
    return image_of_samples.reshape(h, k, w, k, 3).transpose(0, 2, 1, 3, 4).reshape(-1, 3)


def test_the_weights_are_mitsubas_formulas():
    assert film.weight(TENT, [0.0, 0.75, 1.5, 2.0]) == pytest.approx([1.0, 0.5, 0.0, 0.0])
    bias = math.exp(-8.0)                                   # r = 4 stddev: exp(-r^2 / (2 s^2)) = e^-8
    assert film.weight(GAUSS, [0.0, 0.5, 2.0]) == pytest.approx([1 - bias, math.exp(-0.5) - bias, 0.0])
    assert film.weight(PixelFilter(), [0.0, 0.49, 0.5]).tolist() == [1.0, 1.0, 0.0]
    assert film.radius(GAUSS) == 2.0 and film.radius(TENT) == 1.5
    with pytest.raises(ValueError, match="filter"):
        film.radius(PixelFilter("mitchell"))


@pytest.mark.parametrize("f", [PixelFilter(), TENT, GAUSS], ids=lambda f: f.name)
def test_a_constant_image_stays_constant_to_the_border_and_the_box_is_the_block_mean(f):
    rng = np.random.default_rng(1)
    k, w, h = 4, 7, 5
    flat = np.full((h * k, w * k, 3), 0.25, np.float32)
    assert film.reconstruct(_blocks(flat, k), w, h, k, f) == pytest.approx(np.full((h, w, 3), 0.25), rel=1e-6)
    noise = rng.random((h * k, w * k, 3)).astype(np.float32)
    box = noise.reshape(h, k, w, k, 3).mean(axis=(1, 3))
    got = film.reconstruct(_blocks(noise, k), w, h, k, f)
    if f.name == "box":
        assert got == pytest.approx(box, rel=1e-6)
    else:                                                     # wider than the pixel: it blurs
        assert np.abs(got - box).max() > 0.01 and got.std() < box.std()


def test_one_bright_sample_spreads_by_the_filters_weights():
    """A single sample of value 1 at pixel (2, 2), sub-sample (0, 0) of k = 2: pixel (i, j) gets
    f(dx) f(dy) / (sum of the weights over the image), dx the sample's offset from its centre."""
    k, w, h = 2, 5, 5
    img = np.zeros((h * k, w * k, 3), np.float32)
    img[4, 4] = 1.0                                           # sample position (2.25, 2.25) pixels
    got = film.reconstruct(_blocks(img, k), w, h, k, TENT)[..., 0]
    xs = (np.arange(w * k) + 0.5) / k                         # sample positions along an axis
    for i, j in [(2, 2), (1, 2), (1, 1), (3, 2), (0, 2)]:
        norm = film.weight(TENT, xs - (i + 0.5)).sum() * film.weight(TENT, xs - (j + 0.5)).sum()
        want = film.weight(TENT, 2.25 - (i + 0.5)) * film.weight(TENT, 2.25 - (j + 0.5)) / norm
        assert got[j, i] == pytest.approx(want, rel=1e-5, abs=1e-9), (i, j)
    assert got[2, 4] == 0.0                                   # beyond the tent's 1.5 pixels
