"""A palm dot merged with a background as bright as itself is found by its outline's arcs."""

from __future__ import annotations

import math

import cv2
import numpy as np

from handposture.blobs import arc_dots


def _scene(centre=(40.3, 31.7), radius=8.0):
    """A saturated background on the left (x < 34) and a dot of ``radius`` whose left part lies on
    it (merged along a front ~12 px tall); everything else glove-dark (value 50)."""
    value = np.full((64, 80), 50, np.uint8)
    value[:, :34] = 255
    cv2.circle(value, (int(round(centre[0] * 16)), int(round(centre[1] * 16))), int(radius * 16), 255, -1,
               cv2.LINE_8, shift=4)
    comp = value >= 200
    return comp, value


def test_merged_dot_centre_from_its_arc():
    comp, value = _scene()
    n, _ = cv2.connectedComponents(comp.astype(np.uint8))
    assert n == 2  # one component: the dot is merged with the background
    found = arc_dots(comp, value, 100, 200, 8.0, math.pi * 64, dark_value=120)
    assert len(found) == 1
    (u, v), area = found[0][0], found[0][1]
    assert math.hypot(u - 140.3, v - 231.7) < 0.5
    assert 0.75 ** 2 * math.pi * 64 <= area <= 1.3 ** 2 * math.pi * 64


def test_a_straight_edge_or_an_unknown_size_gives_no_dot():
    value = np.full((64, 80), 50, np.uint8)
    value[:, :34] = 255
    comp = value >= 200
    assert arc_dots(comp, value, 0, 0, 8.0, math.pi * 64, dark_value=120) == []
    comp, value = _scene()
    assert arc_dots(comp, value, 0, 0, float("nan"), None, dark_value=120) == []
