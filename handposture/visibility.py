"""How much of each fingertip and palm marker the synthetic camera sees: the ground-truth visibility.

The visibility of a sphere is the fraction of the pixels of its projected disk, drawn alone exactly
as the renderer draws its label disk, that carry its label in the final label image:

.. math::

    v = \\min\\left(1, \\frac{|\\{p \\in D : L(p) = \\ell\\}|}{|D|}\\right),

with ``D`` the disk's pixels, ``L`` the label image and ``ell`` the sphere's label. Only the disk's own
label item and the items drawn after it can decide ``L`` inside ``D`` (the disk overwrites whatever
was drawn before it, and no other item writes ``ell``), so the label image is needed only for those
items. Any part of the draw list that holds those items, drawn in the same order, therefore gives
the same ``v``: :func:`label_items_for_visibility` keeps the list from its first sphere on.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .model import FINGER_NAMES
from .raster import SCALE, SHIFT, DrawItem, DrawKind

#: Keys of :attr:`TrackFrame.visible`, fingertips then palm markers.
VISIBILITY_KEYS: tuple[str, ...] = FINGER_NAMES + ("palm0", "palm1", "palm2")

#: A tip seen over less than this fraction of its disk is listed as occluded (data README).
OCCLUSION_THRESHOLD = 0.3

def _disk_origin(centre_px: np.ndarray, radius_px: float) -> tuple[int, int, int, int, int, int] | None:
    """Fixed-point centre and radius, half-size and top-left pixel of the disk's window."""
    u, v, radius = float(centre_px[0]), float(centre_px[1]), float(radius_px)
    if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(radius)):
        return None
    cx, cy = int(round(u * SCALE)), int(round(v * SCALE))
    rr = int(round(radius * SCALE))
    half = math.ceil(radius) + 2
    return cx, cy, rr, half, (cx >> SHIFT) - half, (cy >> SHIFT) - half


def disk_fraction(labels: np.ndarray, centre_px: np.ndarray, radius_px: float, label: int) -> float:
    """Fraction of the pixels of the disk (drawn as the renderer draws it) that carry ``label``."""
    origin = _disk_origin(centre_px, radius_px)
    if origin is None:
        return 0.0
    cx, cy, rr, half, ox, oy = origin
    patch = np.zeros((2 * half + 1, 2 * half + 1), np.uint8)
    cv2.circle(patch, (cx - (ox << SHIFT), cy - (oy << SHIFT)), rr, 1, -1, cv2.LINE_8, SHIFT)
    total = int(np.count_nonzero(patch))
    if total == 0:
        return 0.0
    h, w = labels.shape
    x0, y0 = max(ox, 0), max(oy, 0)
    x1, y1 = min(ox + 2 * half + 1, w), min(oy + 2 * half + 1, h)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    seen = int(np.count_nonzero(labels[y0:y1, x0:x1] == label))
    return min(1.0, seen / total)


def label_items_for_visibility(items: list[DrawItem]) -> list[DrawItem]:
    """The items, in draw order, whose labels are enough to give the visibility of every sphere.

    Parameters
    ----------
    items:
        The sorted draw list.

    Returns
    -------
    list of DrawItem
        The draw list from its first tip or marker on. It holds each sphere's item and every later
        item, so the fraction of each disk is the same as in the full label image: the items left out
        are drawn before every sphere, and each disk overwrites them.
    """
    for first, item in enumerate(items):
        if item.kind in (DrawKind.TIP, DrawKind.MARKER):
            return items[first:]
    return []
