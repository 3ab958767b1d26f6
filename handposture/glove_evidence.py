"""The dark glove as evidence for a wrist pose: a palm pose must lie on the glove in the image.

Three palm dots fit many wrist poses exactly (every labelling, both P3P branches, and any three
bright spots taken for dots: a pale stick of the background, grey gaps between dark fingers). The
seen tips (:mod:`handposture.palm_search`) refute most of them, but a pose can reach its tips and
still put the palm where the image shows background. The palm is a convex slab (thickness ``2 h``
about the palm plane ``Y = 0`` of the hand frame), so the image of any point inside it falls inside
its silhouette from any view, edge-on included, and that silhouette is the dark glove. The
evidence is the fraction of such interior points whose pixels are dark:

.. math::

    f = \\frac{1}{|S|} \\sum_{s \\in S} \\Big[\\min_{|\\delta|_\\infty \\le k} V(\\pi(R s + t) + \\delta)
        \\le V_{dark}\\Big],

with ``S`` the points of :func:`palm_interior_points` whose pixels are inside the image and clear of
the dots (a dot lies on the back of the hand and covers the points behind it), ``V = max(B, G, R)``,
``k`` = :data:`SLACK_PX` (a pose a few millimetres off, edge-on, stays on the glove) and ``V_dark``
the colour model's glove threshold (:attr:`handposture.color_model.CueColors.dark_value`, adapted to
the scene's exposure). A true pose gives ``f = 1`` on every sequence of the project's and of another
renderer's; a pose on the background gives ``f ~ 0``. The penalty

.. math::

    P(f) = w \\, \\max(0, f_0 - f) / f_0

(:data:`PENALTY_WEIGHT` ``w``, :data:`MIN_FRACTION` ``f_0``) is added to a hypothesis's score; with
fewer than :data:`MIN_POINTS` usable points (a hand at the image border) there is no evidence and no
penalty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import PinholeCamera
from .kinematics import hand_points_hand
from .model import HandModel

#: Half-width of the neighbourhood whose darkest pixel is tested, pixels.
SLACK_PX = 1

#: Fraction of dark interior points below which a pose is penalised.
MIN_FRACTION = 0.9

#: Penalty of a pose with no dark interior point (above the acquisition's acceptance score).
PENALTY_WEIGHT = 30.0

#: Fewest usable interior points for any evidence.
MIN_POINTS = 4

#: Interior points closer to a dot's image than this many dot radii (plus one pixel) are not used.
DOT_CLEARANCE = 1.6


def palm_interior_points(model: HandModel) -> np.ndarray:
    """Points (12, 3) inside the palm, in the hand frame, on its mid-plane ``Y = 0``.

    The centroid ``c`` of the dot triangle and the points 35 % of the way from it to the edges'
    midpoints ``m_ij`` (a dot may sit near the palm's edge), and for each finger index to little
    two points between the wrist and its knuckle at rest abduction, ``(0.7 x_k, 0, 0.4 z_k)`` and
    ``(0.45 x_k, 0, 0.3 z_k)`` with ``(x_k, z_k)`` the knuckle. All lie inside the palm of any
    hand model whose dots are on the back of the hand (``tests/test_glove_evidence.py`` checks
    them against the renderer's palm slab from the lower abduction limits to halfway to the upper).
    """
    dots = np.array(model.markers_hand_m, dtype=float)
    dots[:, 1] = 0.0
    centre = dots.mean(axis=0)
    edges = ((0, 1), (1, 2), (0, 2))
    points = [centre] + [centre + 0.35 * ((dots[i] + dots[j]) / 2 - centre) for i, j in edges]
    knuckles = hand_points_hand(model, model.rest_rad)[1:, 0]
    for x, _, z in knuckles:
        points.append((0.7 * x, 0.0, 0.4 * z))
        points.append((0.45 * x, 0.0, 0.3 * z))
    return np.array(points, dtype=float)


@dataclass(frozen=True)
class GloveView:
    """One frame seen as glove or not: the image and the scene's glove threshold.

    Attributes
    ----------
    image_bgr:
        The frame (H, W, 3) uint8, not copied.
    dark_value:
        ``V`` at or below which a pixel is glove.
    """

    image_bgr: np.ndarray
    dark_value: float

    def dark(self, uv_px: np.ndarray) -> np.ndarray:
        """Whether the darkest pixel within :data:`SLACK_PX` of each ``uv_px`` (n, 2; inside the
        image by that margin) is glove."""
        p = np.rint(uv_px).astype(np.intp)
        k = SLACK_PX
        offsets = np.arange(-k, k + 1)
        ys = p[:, 1, None, None] + offsets[None, :, None]
        xs = p[:, 0, None, None] + offsets[None, None, :]
        value = self.image_bgr[ys, xs].max(axis=-1)  # (n, 2k+1, 2k+1)
        return value.reshape(len(p), -1).min(axis=1) <= self.dark_value


def glove_fraction(camera: PinholeCamera, model: HandModel, interior_hand_m: np.ndarray,
                   rotation: np.ndarray, translation_m: np.ndarray, view: GloveView) -> float:
    """``f`` of the module docstring for the wrist pose ``(rotation, translation_m)``; NaN with
    fewer than :data:`MIN_POINTS` usable points."""
    R, t = np.asarray(rotation, float), np.asarray(translation_m, float)
    n = len(interior_hand_m)
    points = np.concatenate([interior_hand_m, model.markers_hand_m]) @ R.T + t  # one projection
    if points[:, 2].min() <= 0:
        return math.nan
    uv = camera.project(points)
    uv, dots_uv = uv[:n], uv[n:]
    clearance = DOT_CLEARANCE * camera.fx * model.marker_radius_m / points[n:, 2] + 1.0
    h, w = view.image_bgr.shape[:2]
    k = SLACK_PX
    usable = ((uv[:, 0] >= k) & (uv[:, 0] <= w - 1 - k) & (uv[:, 1] >= k) & (uv[:, 1] <= h - 1 - k))
    gap2 = ((uv[:, None, :] - dots_uv[None]) ** 2).sum(axis=2)
    usable &= (gap2 > clearance[None, :] ** 2).all(axis=1)  # NaN pixels compare False: unusable
    if np.count_nonzero(usable) < MIN_POINTS:
        return math.nan
    return float(np.mean(view.dark(uv[usable])))


def glove_penalty(fraction: float) -> float:
    """``P(f)`` of the module docstring (0 without evidence)."""
    if not math.isfinite(fraction):
        return 0.0
    return PENALTY_WEIGHT * max(0.0, MIN_FRACTION - fraction) / MIN_FRACTION
