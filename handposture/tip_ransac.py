"""A partly hidden fingertip's centre from the arcs of its outline that fit a disk of known radius.

A tip seen against the dark hand has no outline to call "free": every edge borders something dark,
the glove behind the sphere (its true silhouette) and a finger in front of it (an occlusion cut)
alike, so :func:`handposture.tip_circle.unoccluded_circle` finds no arc and the blob's centroid,
up to 0.6 radii off for a half-hidden tip, stands. The silhouette, though, is an arc of the disk
the tip projects to, of a radius ``r`` the tracker predicts (``f R / Z``); a finger's cut is not.
Every pair of outline points ``(p, q)`` closer than ``2 r`` fixes the two centres of radius ``r``
through them,

.. math::

    c_\\pm = m \\pm \\sqrt{r^2 - |q - p|^2 / 4}\\; n, \\qquad m = (p + q) / 2,

(``n`` the unit normal of ``q - p``); the centre kept is the one on the blob's side that the most
outline points lie on, within :data:`INLIER_PX` of the circle (a deterministic RANSAC over every
pair of :data:`CANDIDATE_POINTS` of them, scored on up to :data:`MAX_POINTS`). It is refined by
Gauss-Newton on those points, radius fixed, and kept only when its inliers span :data:`MIN_SPAN_DEG`
and the blob lies inside the disk.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .tip_circle import arc_span_deg, point_distances

#: Outline points this close to a candidate circle (pixels) are its inliers.
INLIER_PX = 0.8

#: Least angular span of the inliers around the centre, degrees.
MIN_SPAN_DEG = 100.0

#: Least share of the outline inside the disk (plus the inlier band): the blob is part of the disk.
MIN_INSIDE = 0.95

#: Most outline points whose pairs make the candidate centres (evenly sub-sampled: the pairs grow as
#: the square), and most points that score them.
CANDIDATE_POINTS = 16
MAX_POINTS = 64


@functools.cache
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``numpy.triu_indices(n, 1)``, every pair ``i < j`` of ``n`` points, made once per ``n``
    (at most :data:`CANDIDATE_POINTS`); read-only."""
    i, j = np.triu_indices(n, 1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


def _candidates(pts: np.ndarray, r: float, centroid: np.ndarray) -> np.ndarray:
    """Centres (M, 2) of radius ``r`` through every pair of ``pts``, on the centroid's side."""
    i, j = _pairs(len(pts))
    p, q = pts[i], pts[j]
    d = q - p
    half2 = 0.25 * np.einsum("ij,ij->i", d, d)
    ok = (half2 > 1.0) & (half2 < r * r)
    p, d, half2 = p[ok], d[ok], half2[ok]
    m = p + 0.5 * d
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.sqrt(4.0 * half2)[:, None]
    h = np.sqrt(r * r - half2)[:, None]
    plus, minus = m + h * n, m - h * n
    # The centre on the blob's side: nearer the centroid.
    nearer = (np.einsum("ij,ij->i", plus - centroid, plus - centroid)
              <= np.einsum("ij,ij->i", minus - centroid, minus - centroid))
    return np.where(nearer[:, None], plus, minus)


def _subsample(pts: np.ndarray, most: int) -> np.ndarray:
    """At most ``most`` of ``pts``, evenly spaced along the outline."""
    return pts if len(pts) <= most else pts[np.linspace(0, len(pts) - 1, most).astype(int)]


def _refine(pts: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Gauss-Newton on the centre: ``min sum (|p_i - c| - r)^2``, radius fixed."""
    for _ in range(8):
        d = pts - c
        n = np.sqrt(np.einsum("ij,ij->i", d, d))
        if np.any(n < 1e-9):
            break
        J = -d / n[:, None]
        JT = J.T
        try:
            step = np.linalg.solve(JT @ J, -(JT @ (n - r)))
        except np.linalg.LinAlgError:
            break
        c = c + step
        if float(step @ step) < 1e-8:
            break
    return c


def known_radius_centre(outline: np.ndarray, radius_px: float, centroid: np.ndarray) -> np.ndarray | None:
    """The centre (2,) of the disk of radius ``radius_px`` that the most of ``outline`` (N, 2) lies
    on (module docstring), or None when no arc of it is long enough."""
    if not (math.isfinite(radius_px) and radius_px > 1.5) or len(outline) < 8:
        return None
    pts = _subsample(np.asarray(outline, float), MAX_POINTS)
    r = float(radius_px)
    cands = _candidates(_subsample(pts, CANDIDATE_POINTS), r, np.asarray(centroid, float))
    if not len(cands):
        return None
    dist = point_distances(cands, pts)   # (M, N)
    score = (np.abs(dist - r) <= INLIER_PX).sum(1)
    best = int(np.argmax(score))
    inliers = pts[np.abs(dist[best] - r) <= INLIER_PX]
    c = _refine(inliers, cands[best], r)
    d_all = np.sqrt(((pts - c) ** 2).sum(-1))
    if float(np.mean(d_all <= r + INLIER_PX)) < MIN_INSIDE:
        return None
    inliers = pts[np.abs(d_all - r) <= INLIER_PX]
    if len(inliers) < 8 or arc_span_deg(inliers, c) < MIN_SPAN_DEG:
        return None
    return c
