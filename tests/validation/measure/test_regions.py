"""Regions from the native buffers: priority, disjointness, missing buffers, the shadow region."""
import numpy as np
import pytest

from validation.measure import regions

EXPECTED = {
    "background": [(0, 0)],
    "silhouette": [(0, 1)],
    "unlit": [(0, 2), (1, 2)],
    "highlight": [(0, 3), (1, 3)],
    "grazing": [(1, 0)],
    "rest": [(1, 1)],
}


def test_regions_priority_disjoint_and_covering(region_buffers):
    masks = regions.regions(region_buffers)
    assert list(masks) == list(regions.REGIONS)
    for name, pixels in EXPECTED.items():
        assert sorted(map(tuple, np.argwhere(masks[name]).tolist())) == pixels, name
    stack = np.stack(list(masks.values()))
    assert (stack.sum(axis=0) == 1).all()  # disjoint and covering


def test_a_silhouette_pixel_whose_centre_misses_is_a_silhouette_not_background(region_buffers):
    """The order of assignment is not the order of REGIONS (the REGIONS comment): silhouette first."""
    sil = region_buffers["silhouette"].copy()
    sil[0, 0] = True                                   # (0, 0): object == -1 at its centre
    masks = regions.regions({**region_buffers, "silhouette": sil})
    assert list(masks) == list(regions.REGIONS)
    assert masks["silhouette"][0, 0] and not masks["background"].any()


def test_regions_missing_buffers(region_buffers):
    b = dict(region_buffers)
    for k in ("shadow", "n_dot_s", "object"):
        del b[k]
    masks = regions.regions(b)
    assert list(masks) == ["silhouette", "unlit", "highlight", "rest"]
    # without "object", (0,0) is foreground with no direct light: unlit; without "shadow", (0,2)
    # is lit, and without "n_dot_s", (0,2) and (1,0) are rest
    assert sorted(map(tuple, np.argwhere(masks["unlit"]).tolist())) == [(0, 0), (1, 2)]
    assert sorted(map(tuple, np.argwhere(masks["rest"]).tolist())) == [(0, 2), (1, 0), (1, 1)]
    with pytest.raises(ValueError, match=r"buffers\['n_dot_s'\]"):
        regions.regions({**region_buffers, "n_dot_s": np.zeros((3, 4), np.float32)})


def test_shadow_region_from_either_renderer():
    """shadow = foreground & (native shadow buffer > 0.05 | Mitsuba darker than the unshadowed
    native image by more than 10 % plus 4 standard errors)."""
    obj = np.array([[0, 0, 0, -1]])
    shadow = np.array([[0.0, 0.5, 0.0, 0.9]], np.float32)
    unshadowed = np.full((1, 4, 3), 1.0, np.float32)
    m3 = np.array([[[1.0] * 3, [1.0] * 3, [0.5] * 3, [0.0] * 3]], np.float32)
    s3 = np.full((1, 4, 3), 0.01, np.float32)
    got = regions.shadow_region({"object": obj, "shadow": shadow}, unshadowed, m3, s3)
    assert got.tolist() == [[False, True, True, False]]
    s3[0, 2] = 0.2                     # Mitsuba's dip within 4 standard errors: not a shadow
    assert regions.shadow_region({"object": obj, "shadow": shadow}, unshadowed, m3, s3).tolist() == \
        [[False, True, False, False]]
