"""Rasterisation of the synthetic glove: outlines in fixed point, the draw list, colour and label images.

Everything is drawn with OpenCV's filled polygons and circles in fixed point with :data:`SHIFT`
fractional bits (a coordinate ``x`` px is the integer ``round(x 2^SHIFT)``):

- a capsule piece from ``a`` to ``b`` (pixels) of projected radii ``r_a, r_b`` is the stadium
  ``{b + r_b (rho_b cos(theta) d + sin(theta) n)} U {a - r_a (rho_a cos(theta) d + sin(theta) n)}``
  for ``theta`` in ``[-pi/2, pi/2]`` (:data:`HALF_DISK_VERTICES` vertices per half), with ``d`` the
  unit image direction from ``a`` to ``b``, ``n`` its normal and ``rho = 1`` at a round end (a phalanx
  end), 0 at a flat inner cut. Three nested layers of scales 1, 0.68, 0.32 are shifted towards the
  bright side by 0, 0.25 and 0.5 times the mean radius;
- a sphere is four nested disks of scales 1, 0.72, 0.42, 0.16 shifted by 0, 0.22, 0.40, 0.55 times its
  radius towards its bright side.

The draw list holds one :class:`DrawItem` per piece, fingertip, marker and one for the palm, sorted by
:class:`DrawGroup` then far to near. The label image draws the outer outline of each item, with
:data:`LABEL_GLOVE` for pieces and palm, ``LABEL_TIP0 + i`` for fingertip ``i`` and ``LABEL_MARKER0 + k``
for marker ``k``. The visibility of a disk is the fraction of its pixels (drawn alone) carrying its
label in the final label image.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import cv2
import numpy as np

#: Label image values.
LABEL_BACKGROUND = 0
LABEL_GLOVE = 1
LABEL_TIP0 = 2  # thumb; +i for finger i
LABEL_MARKER0 = 7  # palm0; +k for marker k

SHIFT = 4  # sub-pixel bits of the OpenCV drawing calls
SCALE = float(1 << SHIFT)
HALF_DISK_VERTICES = 7  # vertices per half disk of a stadium

_CAPSULE_SCALES = np.array([1.0, 0.68, 0.32])
_CAPSULE_OFFSETS = np.array([0.0, 0.25, 0.5])
_SPHERE_SCALES = np.array([1.0, 0.72, 0.42, 0.16])
_SPHERE_OFFSETS = np.array([0.0, 0.22, 0.4, 0.55])
_THETA = np.linspace(-np.pi / 2, np.pi / 2, HALF_DISK_VERTICES)
_COS_THETA, _SIN_THETA = np.cos(_THETA), np.sin(_THETA)


class DrawKind(IntEnum):
    """What a draw item draws."""

    PIECE = 0  # a capsule piece of a phalanx
    TIP = 1  # a fingertip sphere
    PALM = 2  # the visible faces of the palm slab
    MARKER = 3  # a palm marker sphere


class DrawGroup(IntEnum):
    """Where a draw item lies with respect to the palm, which splits the painter's order."""

    BEHIND_PALM = 0
    PALM = 1
    IN_FRONT = 2


class DrawItem(NamedTuple):
    """One entry of the draw list, sorted by ``(group, neg_depth_m)``: far to near within a group."""

    group: DrawGroup
    neg_depth_m: float  # minus the depth of the item's centre, metres
    kind: DrawKind
    index: int  # piece, finger or marker index (0 for the palm)


@dataclass(frozen=True)
class GloveOutlines:
    """The fixed-point outlines and colours of everything the draw list refers to.

    Attributes
    ----------
    piece_polygons:
        (P, 3, 2K, 2) int32 stadia, outer layer first.
    piece_colours:
        [P][3] BGR of the layers.
    tip_circles, marker_circles:
        [N][4] of ``((cx, cy), r)`` integer disks, outer layer first.
    tip_colours, marker_colours:
        [N][4] BGR of the layers.
    palm_polygons:
        Integer polygons of the visible palm faces (empty when the palm is not drawn).
    palm_colours:
        BGR of each visible palm face.
    """

    piece_polygons: np.ndarray
    piece_colours: list
    tip_circles: list
    tip_colours: list
    marker_circles: list
    marker_colours: list
    palm_polygons: list
    palm_colours: list


def stadium_polygons(uv_a: np.ndarray, uv_b: np.ndarray, radius_a_px: np.ndarray, radius_b_px: np.ndarray,
                     bright: np.ndarray, round_ends: np.ndarray) -> np.ndarray:
    """Fixed-point outlines (P, 3, 2K, 2) int32 of the three layers of capsule pieces.

    Parameters
    ----------
    uv_a, uv_b:
        (P, 2) projected piece ends, pixels.
    radius_a_px, radius_b_px:
        (P,) projected radii at the ends.
    bright:
        (P, 3) bright-side normals (camera frame); their image part, made perpendicular to the piece,
        is the direction the inner layers shift to.
    round_ends:
        (P, 2) 1.0 at a round end, 0.0 at a flat cut.
    """
    d2 = uv_b - uv_a
    l2 = np.linalg.norm(d2, axis=-1, keepdims=True)
    dhat = np.where(l2 > 1e-9, d2 / np.maximum(l2, 1e-9), np.array([1.0, 0.0]))
    nhat = np.stack([-dhat[:, 1], dhat[:, 0]], -1)
    e2 = bright[:, :2] - np.sum(bright[:, :2] * dhat, -1, keepdims=True) * dhat  # bright side, image
    ct, st = _COS_THETA, _SIN_THETA
    rr_a = radius_a_px[:, None] * _CAPSULE_SCALES[None, :]  # (P, L)
    rr_b = radius_b_px[:, None] * _CAPSULE_SCALES[None, :]
    shift = (0.5 * (radius_a_px + radius_b_px))[:, None, None] * _CAPSULE_OFFSETS[None, :, None] \
        * e2[:, None, :]  # (P, L, 2)
    ca = (uv_a[:, None, :] + shift)[:, :, None, :]
    cb = (uv_b[:, None, :] + shift)[:, :, None, :]
    dd, nn = dhat[:, None, None, :], nhat[:, None, None, :]
    # Round ends only at the ends of a phalanx; cuts inside a phalanx are flat, so no seam shows.
    round_a = round_ends[:, 0, None, None, None]
    round_b = round_ends[:, 1, None, None, None]
    cap_b = cb + rr_b[..., None, None] * (round_b * ct[:, None] * dd + st[:, None] * nn)
    cap_a = ca - rr_a[..., None, None] * (round_a * ct[:, None] * dd + st[:, None] * nn)
    polys = np.concatenate([cap_b, cap_a], axis=2)  # (P, L, 2K, 2)
    return np.round(np.nan_to_num(polys) * SCALE).astype(np.int32)


def sphere_circles(uv_px: np.ndarray, radius_px: np.ndarray, bright_px: np.ndarray) -> list:
    """Integer ``((cx, cy), r)`` of the 4 layers of each sphere (the first is also its label disk)."""
    cc = uv_px[:, None, :] + _SPHERE_OFFSETS[None, :, None] * radius_px[:, None, None] * bright_px[:, None, :]
    ci = np.round(np.nan_to_num(cc) * SCALE).astype(np.int64).tolist()
    ri = np.round(np.nan_to_num(_SPHERE_SCALES[None, :] * radius_px[:, None]) * SCALE)
    ri = ri.astype(np.int64).tolist()
    return [[(tuple(ci[n][j]), ri[n][j]) for j in range(4)] for n in range(len(uv_px))]


def sort_draw_list(items: list[DrawItem]) -> list[DrawItem]:
    """The painter's order: by group, then far to near (a stable sort: ties keep their order)."""
    return sorted(items, key=lambda it: (it.group, it.neg_depth_m))


def draw_colour(image: np.ndarray, items: list[DrawItem], outlines: GloveOutlines, line_type: int) -> None:
    """Draw every item's layers into the colour image (in place), in the order of ``items``."""
    o = outlines
    for item in items:
        kind, idx = item.kind, item.index
        if kind == DrawKind.PIECE:
            polygons, colours = o.piece_polygons[idx], o.piece_colours[idx]
            for j in range(3):
                cv2.fillConvexPoly(image, polygons[j], colours[j], line_type, SHIFT)
        elif kind == DrawKind.PALM:
            for poly, colour in zip(o.palm_polygons, o.palm_colours, strict=True):
                cv2.fillConvexPoly(image, poly, colour, line_type, SHIFT)
        else:
            circles, colours = ((o.tip_circles[idx], o.tip_colours[idx]) if kind == DrawKind.TIP
                                else (o.marker_circles[idx], o.marker_colours[idx]))
            for j in range(4):
                cv2.circle(image, circles[j][0], circles[j][1], colours[j], -1, line_type, SHIFT)


def draw_labels(labels: np.ndarray, items: list[DrawItem], outlines: GloveOutlines) -> None:
    """Draw every item's outer outline into the label image (in place), in the order of ``items``."""
    o = outlines
    for item in items:
        kind, idx = item.kind, item.index
        if kind == DrawKind.PIECE:
            cv2.fillConvexPoly(labels, o.piece_polygons[idx, 0], LABEL_GLOVE, cv2.LINE_8, SHIFT)
        elif kind == DrawKind.PALM:
            for poly in o.palm_polygons:
                cv2.fillConvexPoly(labels, poly, LABEL_GLOVE, cv2.LINE_8, SHIFT)
        elif kind == DrawKind.TIP:
            centre, radius = o.tip_circles[idx][0]
            cv2.circle(labels, centre, radius, LABEL_TIP0 + idx, -1, cv2.LINE_8, SHIFT)
        else:
            centre, radius = o.marker_circles[idx][0]
            cv2.circle(labels, centre, radius, LABEL_MARKER0 + idx, -1, cv2.LINE_8, SHIFT)
