"""Fingertip centres from the unoccluded arc: the circle fit against exact circles, and a disk half
hidden by a dark finger whose centroid is pulled away while the arc fit is not."""

import cv2
import numpy as np
import pytest

from handposture.tip_circle import arc_span_deg, fit_circle, subpixel_edges, unoccluded_circle


def test_fit_circle_recovers_an_exact_circle_from_a_short_arc():
    ang = np.linspace(0.2, 1.9, 30)  # ~97 degrees of arc
    pts = np.column_stack([3.5 + 7.25 * np.cos(ang), -2.0 + 7.25 * np.sin(ang)])
    centre, r = fit_circle(pts)
    assert np.allclose(centre, [3.5, -2.0], atol=1e-9) and r == pytest.approx(7.25, abs=1e-9)
    assert arc_span_deg(pts, centre) == pytest.approx(np.degrees(1.7), abs=1e-6)


def test_subpixel_edges_find_the_middle_of_a_ramp():
    """A vertical edge from S = 200 to S = 40 between columns 9 and 11: the crossing of 120 is x = 10."""
    sat = np.tile(np.interp(np.arange(24), [9, 11], [200, 40]), (24, 1)).astype(np.uint8)
    pts = np.array([[9.0, 5.0], [9.0, 12.0]])
    out = subpixel_edges(pts, np.array([[1.0, 0.0], [1.0, 0.0]]), sat)
    assert np.allclose(out[:, 0], 10.0, atol=0.02) and np.allclose(out[:, 1], pts[:, 1])


def _half_hidden_tip(centre=(30.3, 28.7), radius=11.0):
    """A red disk on grey, its lower half covered by a dark finger (anti-aliased drawing)."""
    img = np.full((64, 64, 3), 150, np.uint8)
    s = 16
    c = (int(round(centre[0] * s)), int(round(centre[1] * s)))
    cv2.circle(img, c, int(round(radius * s)), (30, 30, 220), -1, cv2.LINE_AA, 4)
    cv2.rectangle(img, (0, 31), (63, 63), (30, 25, 25), -1)
    return img, np.array(centre)


def test_a_half_hidden_tip_is_centred_by_its_arc():
    img, centre = _half_hidden_tip()
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, (0, 80, 40), (10, 255, 255))
    mask |= cv2.inRange(hsv, (170, 80, 40), (180, 255, 255))
    ys, xs = np.nonzero(mask)
    centroid = np.array([xs.mean(), ys.mean()])
    assert np.linalg.norm(centroid - centre) > 3.0  # the visible pixels' centroid is pulled up
    fit = unoccluded_circle(mask, hsv[..., 2], 80.0, centroid, np.sqrt(len(xs) / np.pi), hsv[..., 1])
    assert fit is not None
    got, r = fit
    # cv2.circle fills the pixels whose centres lie within r, so the drawn edge is near r + 0.5.
    assert np.linalg.norm(got - centre) < 0.3 and r == pytest.approx(11.5, abs=0.35)


def test_a_tip_hidden_all_around_but_a_sliver_is_not_fitted():
    img = np.full((64, 64, 3), 30, np.uint8)  # on the glove everywhere: no free arc
    cv2.circle(img, (32, 32), 10, (30, 30, 220), -1)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, (0, 80, 40), (10, 255, 255))
    assert unoccluded_circle(mask, hsv[..., 2], 80.0, np.array([32.0, 32.0]), 10.0, hsv[..., 1]) is None
