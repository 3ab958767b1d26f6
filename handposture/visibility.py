"""How much of each fingertip and palm marker the synthetic camera sees: the ground-truth visibility.

The visibility of a sphere is the fraction of the pixels of its projected disk, drawn alone exactly
as the renderer draws its label disk, that carry its label in the final label image:

.. math::

    v = \\min\\left(1, \\frac{|\\{p \\in D : L(p) = \\ell\\}|}{|D|}\\right),

with ``D`` the disk's pixels, ``L`` the label image and ``ell`` the sphere's label. Only the disk's own
label item and the items drawn after it can decide ``L`` inside ``D`` (the disk overwrites whatever
was drawn before it, and no other item writes ``ell``), so the label image is needed only for those
items, and only where they overlap the disk's window: :func:`label_items_for_visibility` picks them,
which gives the same ``v`` as the full label image at a fraction of the drawing.
"""

from __future__ import annotations

import cv2
import numpy as np

from .model import FINGER_NAMES
from .raster import SCALE, SHIFT, DrawItem, DrawKind, GloveOutlines

#: Keys of :attr:`TrackFrame.visible`, fingertips then palm markers.
VISIBILITY_KEYS: tuple[str, ...] = FINGER_NAMES + ("palm0", "palm1", "palm2")

#: A tip seen over less than this fraction of its disk is listed as occluded (data README).
OCCLUSION_THRESHOLD = 0.3

_MARGIN_PX = 2  # added around the outline boxes: rounding of OpenCV's fixed-point rasteriser


def _disk_origin(centre_px: np.ndarray, radius_px: float) -> tuple[int, int, int, int, int, int] | None:
    """Fixed-point centre and radius, half-size and top-left pixel of the disk's window."""
    if not np.all(np.isfinite(centre_px)) or not np.isfinite(radius_px):
        return None
    cx, cy = int(round(centre_px[0] * SCALE)), int(round(centre_px[1] * SCALE))
    rr = int(round(radius_px * SCALE))
    half = int(np.ceil(radius_px)) + 2
    return cx, cy, rr, half, (cx >> SHIFT) - half, (cy >> SHIFT) - half


def disk_window(centre_px: np.ndarray, radius_px: float) -> tuple[int, int, int, int] | None:
    """Inclusive pixel box ``(x0, y0, x1, y1)`` that :func:`disk_fraction` reads; ``None`` when the
    disk is not finite (its fraction is 0)."""
    origin = _disk_origin(centre_px, radius_px)
    if origin is None:
        return None
    half, ox, oy = origin[3], origin[4], origin[5]
    return ox, oy, ox + 2 * half, oy + 2 * half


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


def _circle_box(circle) -> tuple[int, int, int, int]:
    (cx, cy), r = circle
    return ((cx - r) >> SHIFT) - _MARGIN_PX, ((cy - r) >> SHIFT) - _MARGIN_PX, \
        ((cx + r) >> SHIFT) + _MARGIN_PX, ((cy + r) >> SHIFT) + _MARGIN_PX


def _outline_boxes(items: list[DrawItem], outlines: GloveOutlines) -> np.ndarray:
    """(N, 4) int64 inclusive pixel boxes ``(x0, y0, x1, y1)`` of the label outline of each item."""
    kinds = np.array([it.kind for it in items], np.int64)
    index = np.array([it.index for it in items], np.int64)
    boxes = np.empty((len(items), 4), np.int64)
    pieces = kinds == DrawKind.PIECE
    if np.any(pieces):
        outer = outlines.piece_polygons[index[pieces], 0].astype(np.int64)  # (n, 2K, 2)
        boxes[pieces, :2] = (outer.min(axis=1) >> SHIFT) - _MARGIN_PX
        boxes[pieces, 2:] = (outer.max(axis=1) >> SHIFT) + _MARGIN_PX
    for n in np.flatnonzero(~pieces):
        if kinds[n] == DrawKind.PALM:
            corners = np.concatenate(outlines.palm_polygons).reshape(-1, 2).astype(np.int64)
            boxes[n, :2] = (corners.min(axis=0) >> SHIFT) - _MARGIN_PX
            boxes[n, 2:] = (corners.max(axis=0) >> SHIFT) + _MARGIN_PX
        else:
            circles = outlines.tip_circles if kinds[n] == DrawKind.TIP else outlines.marker_circles
            boxes[n] = _circle_box(circles[index[n]][0])
    return boxes


def label_items_for_visibility(items: list[DrawItem], outlines: GloveOutlines,
                               windows: dict[tuple[DrawKind, int], tuple[int, int, int, int] | None]
                               ) -> list[DrawItem]:
    """The items, in draw order, whose labels decide the visibility of the spheres in ``windows``.

    Parameters
    ----------
    items:
        The sorted draw list.
    outlines:
        The outlines the items refer to.
    windows:
        ``{(kind, index): disk_window(...)}`` of the tips and markers whose visibility is wanted.

    Returns
    -------
    list of DrawItem
        Each sphere's own item and every later item whose outline box overlaps its window: drawing
        these alone into an empty label image gives every wanted :func:`disk_fraction` exactly.
    """
    if not items:
        return []
    boxes = _outline_boxes(items, outlines)
    order = np.arange(len(items))
    needed = np.zeros(len(items), bool)
    for d, item in enumerate(items):
        is_disk = item.kind in (DrawKind.TIP, DrawKind.MARKER)
        window = windows.get((item.kind, item.index)) if is_disk else None
        if window is None:
            continue
        x0, y0, x1, y1 = window
        needed[d] = True
        needed |= ((order > d) & (boxes[:, 0] <= x1) & (boxes[:, 2] >= x0)
                   & (boxes[:, 1] <= y1) & (boxes[:, 3] >= y0))
    return [item for item, keep in zip(items, needed, strict=True) if keep]
