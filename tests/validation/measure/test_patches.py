"""validation.measure.patches: the interior of an object, its mean colour, CIEDE2000 of means."""
from __future__ import annotations

from types import SimpleNamespace

import colour
import numpy as np
import pytest

from validation.measure import metrics, patches


def test_interior_drops_the_edge_pixels():
    ids = np.full((6, 8), -1)
    ids[1:5, 1:4] = 0          # a 4 x 3 block: its interior is 2 x 1
    ids[1:5, 4:7] = 1
    m = patches.interior(ids, 0)
    assert m.sum() == 2 and m[2, 2] and m[3, 2]
    assert patches.interior(ids, 1).sum() == 2


def _scene(n):
    objs = [SimpleNamespace(name=f"o{i}", material="m") for i in range(n)]
    return SimpleNamespace(objects=objs, material=lambda name: SimpleNamespace(diffuse=(0.5, 0.5, 0.5)))


def test_the_colour_of_an_object_is_the_mean_over_its_interior():
    ids = np.full((8, 16), -1)
    ids[:, :8], ids[:, 8:] = 0, 1
    truth = np.zeros((8, 16, 3), np.float32)
    truth[:, :8], truth[:, 8:] = (0.2, 0.1, 0.05), (0.8, 0.8, 0.8)
    other = truth.copy()
    other[:, :8] = (0.25, 0.1, 0.05)
    other[0, 0] = (100.0, 0.0, 0.0)            # an edge pixel: not in the interior, not in the mean
    rng = np.random.default_rng(1)
    noisy = truth + rng.normal(0, 0.01, truth.shape).astype(np.float32) * (ids >= 0)[..., None]
    renders = {"truth": SimpleNamespace(image=truth), "other": SimpleNamespace(image=other),
               "noisy": SimpleNamespace(image=np.maximum(noisy, 0)), "twice": SimpleNamespace(image=truth / 2)}
    out = patches.object_colours(_scene(2), renders, ["truth", "other", "noisy", "twice"], ids,
                                 scales={"twice": 2.0})
    o0, o1 = out["objects"]
    assert o0["pixels"] == 6 * 6 and o0["rgb"]["other"] == pytest.approx([0.25, 0.1, 0.05])
    k = metrics.ciede2000_exposure(truth)
    cs = colour.RGB_COLOURSPACES["sRGB"]

    def lab(c):
        return colour.XYZ_to_Lab(colour.RGB_to_XYZ(np.asarray(c) * k, cs, apply_cctf_decoding=False), cs.whitepoint)
    expected = colour.delta_E(lab((0.25, 0.1, 0.05)), lab((0.2, 0.1, 0.05)), method="CIE 2000")
    assert o0["ciede2000"]["other"] == pytest.approx(expected, rel=1e-5) and expected > 1
    assert o1["ciede2000"]["other"] == 0.0 and o0["ciede2000"]["twice"] == pytest.approx(0.0, abs=1e-4)
    per_pixel = metrics.ciede2000(renders["noisy"].image, truth, exposure=k)[2][patches.interior(ids, 0)].mean()
    assert o0["ciede2000"]["noisy"] < per_pixel / 3, "the mean takes the noise out"
    assert out["pair"]["truth"] == pytest.approx(colour.delta_E(lab((0.2, 0.1, 0.05)), lab((0.8, 0.8, 0.8)),
                                                                method="CIE 2000"), rel=1e-5)
