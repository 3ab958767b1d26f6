"""The attachment direction of a finger at its tip: a dark phalanx leaving a coloured disk at a known
angle on a light background is found at that angle; against the dark hand there is no direction."""

import math

import cv2
import numpy as np
import pytest

from handposture.finger_direction import attachment_direction, direction_log_likelihood


def _tip(angle, background=170, r=10.0, w=6.0):
    img = np.full((80, 80), background, np.uint8)
    c = np.array([40.3, 39.6])
    end = c + 40 * np.array([math.cos(angle), math.sin(angle)])
    cv2.line(img, tuple(np.round(c * 16).astype(int)), tuple(np.round(end * 16).astype(int)), 25,
             int(round(2 * w)), cv2.LINE_AA, 4)
    cv2.circle(img, tuple(np.round(c * 16).astype(int)), int(r * 16), 200, -1, cv2.LINE_AA, 4)
    return img, c, r, w


@pytest.mark.parametrize("angle", [0.3, 1.9, -2.5, 3.1])
def test_the_phalanx_direction_is_found(angle):
    img, c, r, w = _tip(angle)
    got = attachment_direction(img, c, r, w, dark_value=80.0)
    assert got is not None
    assert abs((got - angle + math.pi) % (2 * math.pi) - math.pi) < 0.05


def test_no_direction_against_the_dark_hand_or_without_a_finger():
    img, c, r, w = _tip(0.7, background=30)
    assert attachment_direction(img, c, r, w, dark_value=80.0) is None
    bare = np.full((80, 80), 170, np.uint8)
    cv2.circle(bare, (40, 40), 10, 200, -1)
    assert attachment_direction(bare, np.array([40.0, 40.0]), 10.0, 6.0, dark_value=80.0) is None


def test_log_likelihood_wraps_around():
    assert direction_log_likelihood(np.array([math.pi - 0.01]), -math.pi + 0.01)[0] == pytest.approx(
        direction_log_likelihood(np.array([0.02]), 0.0)[0])


def test_log_likelihood_is_the_student_t_heavy_tailed_and_ordered():
    """The Student-t density of NU degrees of freedom and scale SIGMA_RAD (scipy's, less its peak):
    a far candidate costs a few nats, not the Gaussian's tens, and the nearer of two far candidates
    still scores higher."""
    from scipy.stats import t as student_t

    from handposture.finger_direction import NU, SIGMA_RAD

    d = np.array([0.0, 0.05, 0.12, 0.36, 0.5, 1.0, 2.5])
    expected = student_t.logpdf(d, NU, scale=SIGMA_RAD) - student_t.logpdf(0.0, NU, scale=SIGMA_RAD)
    got = direction_log_likelihood(d + 0.3, 0.3)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert np.all(np.diff(got) < 0)
    assert got[4] > -4.0 and -0.5 * (0.5 / SIGMA_RAD) ** 2 < -8.0  # 0.5 rad off: -3.8 nats, not -8.7
    assert got[5] > -7.0 and -0.5 * (1.0 / SIGMA_RAD) ** 2 < -30.0  # 1 rad off: -6.4 nats, not -34.7
