"""A partly hidden tip's centre from the outline arcs that fit a disk of known radius."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handposture.tip_circle import blob_outline
from handposture.tip_ransac import known_radius_centre


def _disk(centre, radius, cut=None, size=48):
    """A filled disk (uint8 mask), optionally with the half-plane ``n . (p - c) > offset`` removed
    (a finger's straight cut across it)."""
    yy, xx = np.mgrid[:size, :size].astype(float)
    inside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= radius ** 2
    if cut is not None:
        n, offset = np.asarray(cut[0], float), cut[1]
        inside &= n[0] * (xx - centre[0]) + n[1] * (yy - centre[1]) <= offset
    return inside.astype(np.uint8)


@pytest.mark.parametrize("direction, offset", [((1.0, 0.0), 0.0), ((0.6, 0.8), -2.0), ((-0.8, 0.6), 3.0)])
def test_a_disk_cut_by_a_finger_is_centred_on_its_arc_not_its_centroid(direction, offset):
    """A disk of radius 9 px with up to two thirds cut off by a straight edge: the centre found with
    the known radius is within 0.6 px of the true one, while the visible part's centroid is 2-5 px
    off (the error the tracker had: 0.4-0.6 radii)."""
    centre, r = np.array([23.3, 24.6]), 9.0
    mask = _disk(centre, r, (direction, offset))
    m = cv2.moments(mask, binaryImage=True)
    centroid = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
    assert np.linalg.norm(centroid - centre) > 2.0
    outline = blob_outline(mask.copy(), centroid)[1]
    found = known_radius_centre(outline, r - 0.5, centroid)
    assert found is not None
    assert np.linalg.norm(found - centre) < 0.6


def test_whole_disk_and_refusals():
    """A whole disk is centred; a radius far too small for the blob, or too few points, gives None."""
    centre, r = np.array([20.0, 21.0]), 8.0
    mask = _disk(centre, r)
    outline = blob_outline(mask.copy(), centre)[1]
    assert np.linalg.norm(known_radius_centre(outline, r - 0.5, centre) - centre) < 0.5
    assert known_radius_centre(outline, 3.0, centre) is None      # the blob is not inside such a disk
    assert known_radius_centre(outline[:5], r - 0.5, centre) is None
    assert known_radius_centre(outline, float("nan"), centre) is None
