"""Two saturated palm dots that touch are split at the waist of their shape; one dot, a crescent
(a dot partly hidden) and an ellipse are not."""

import numpy as np
import pytest

from handposture.white_dots import shape_cores


def _disks(shape, disks):
    ys, xs = np.mgrid[: shape[0], : shape[1]]
    out = np.zeros(shape, bool)
    for cx, cy, r in disks:
        out |= (xs - cx) ** 2 + (ys - cy) ** 2 <= r * r
    return out


@pytest.mark.parametrize("gap", [1.4, 1.6, 1.8])
def test_two_touching_disks_give_their_centres(gap):
    r = 5.0
    a, b = (12.0, 10.0), (12.0 + gap * r, 11.0)
    cores = shape_cores(_disks((22, 34), [(*a, r), (*b, r)]))
    assert cores is not None and len(cores) == 2
    cores = cores[np.argsort(cores[:, 0])]
    np.testing.assert_allclose(cores, [a, b], atol=1.0)


def test_one_disk_a_crescent_and_an_ellipse_stay_whole():
    assert shape_cores(_disks((22, 22), [(11.0, 11.0, 6.0)])) is None
    crescent = _disks((24, 24), [(12.0, 12.0, 7.0)]) & ~_disks((24, 24), [(15.5, 12.0, 6.0)])
    assert shape_cores(crescent) is None
    ys, xs = np.mgrid[:24, :36]
    assert shape_cores(((xs - 18) / 12.0) ** 2 + ((ys - 12) / 6.0) ** 2 <= 1.0) is None
    assert shape_cores(np.zeros((10, 10), bool)) is None
