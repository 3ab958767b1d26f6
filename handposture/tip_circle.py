"""A fingertip's image centre and radius from the unoccluded arc of its disk.

A fingertip sphere is often partly hidden by its own finger (the last phalanx, nearer the camera
when the finger points at it) or by another finger, so the centroid of its visible pixels is pulled
away from the projected centre by up to a third of the radius. The visible outline, though, is an
arc of the projected disk wherever the tip is seen against something else than the dark glove: the
boundary pixels whose outside neighbour (two pixels along the outward direction) is glove-dark (or
the tip itself) are occlusion edges and are dropped, with a few outline points on either side,
where the edge bends and blurs into the occluder. Each remaining boundary pixel is moved to the
sub-pixel edge along its outward direction ``n``: where the saturation ``S(p + t n)``, sampled at
``t = -2..2`` pixels, crosses halfway between its inside and outside levels (the tip is saturated,
the background much less; an anti-aliased or blurred edge is located at its middle, not at the
mask's threshold).
A circle is fitted to these edge points by algebraic least squares (Kasa): with
``z_i = u_i^2 + v_i^2``,

.. math::

    \\min_{a, b, c} \\sum_i (z_i + a u_i + b v_i + c)^2, \\qquad
    u_0 = -a/2, \\quad v_0 = -b/2, \\quad r = \\sqrt{u_0^2 + v_0^2 - c}.

The fit is kept when its arc spans at least :data:`MIN_ARC_DEG` around the fitted centre and its
radius is within a plausible range of the blob's; otherwise the blob's centroid stands.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

#: Least angular span of the unoccluded boundary points around the fitted centre, degrees.
MIN_ARC_DEG = 150.0

#: Least number of unoccluded boundary points for a fit.
MIN_POINTS = 10

#: A boundary pixel is free when its outside neighbours at these distances (pixels, outward) are
#: neither glove-dark nor the tip itself (a probe at 4 px as well was tried: it kept fewer arcs).
PROBE_STEPS_PX = (2.0,)

#: Boundary pixels this close (in outline steps) to an occluded one are dropped too: the edge bends
#: and blurs into the occluder there.
OCCLUSION_MARGIN_PTS = 3


def _away_from_occlusion(free: np.ndarray, margin: int) -> np.ndarray:
    """``free`` (a closed outline's flags) with ``margin`` points on each side of every non-free
    point cleared as well (a circular dilation of the non-free points by ``margin``)."""
    if margin <= 0 or free.all() or not free.any():
        return free
    blocked = (~free).astype(np.int32)
    padded = np.concatenate([blocked[-margin:], blocked, blocked[:margin]])
    near = np.convolve(padded, np.ones(2 * margin + 1, np.int32), mode="valid")
    return free & (near == 0)


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Algebraic (Kasa) circle through ``points`` (n, 2): ``(centre (2,), radius)``, or None."""
    p = np.asarray(points, float)
    if len(p) < 3:
        return None
    mean = p.mean(axis=0)
    q = p - mean  # centred for conditioning
    A = np.column_stack([q, np.ones(len(q))])
    z = -(q * q).sum(axis=1)
    # Normal equations (3 x 3, well conditioned once centred): a tenth of lstsq's time.
    try:
        sol = np.linalg.solve(A.T @ A, A.T @ z)
    except np.linalg.LinAlgError:
        return None
    centre = -0.5 * sol[:2]
    r2 = float(centre @ centre - sol[2])
    if not math.isfinite(r2) or r2 <= 0:
        return None
    return centre + mean, math.sqrt(r2)


def arc_span_deg(points: np.ndarray, centre: np.ndarray) -> float:
    """Angular span (degrees) covered by ``points`` around ``centre``: 360 minus the largest gap."""
    d = np.asarray(points, float) - centre
    ang = np.sort(np.arctan2(d[:, 1], d[:, 0]))
    if len(ang) < 2:
        return 0.0
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * math.pi]))
    return math.degrees(2 * math.pi - float(gaps.max()))


def subpixel_edges(points: np.ndarray, normals: np.ndarray, saturation: np.ndarray) -> np.ndarray:
    """``points`` (n, 2) moved along their unit ``normals`` (n, 2) to where ``saturation`` (H, W)
    crosses halfway between its values 2 px inside and 2 px outside (bilinear samples at
    ``t = -2..2``; a point with no crossing, or too little contrast, stays where it is)."""
    t = np.arange(-2.0, 2.5, 1.0)
    xy = points[:, None, :] + t[None, :, None] * normals[:, None, :]  # (n, 5, 2)
    maps = xy.astype(np.float32)
    prof = cv2.remap(saturation.astype(np.float32), maps[..., 0], maps[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)  # (n, 5)
    inner, outer = prof[:, 0], prof[:, -1]
    level = 0.5 * (inner + outer)
    # The first step j with p_j >= level > p_{j+1}, crossed by linear interpolation.
    crosses = (prof[:, :-1] >= level[:, None]) & (prof[:, 1:] < level[:, None])
    has = crosses.any(axis=1) & (inner - outer > 20.0)
    j = np.argmax(crosses, axis=1)
    rows = np.arange(len(points))
    p0, p1 = prof[rows, j], prof[rows, j + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        step = t[j] + (p0 - level) / (p0 - p1)
    out = points.copy()
    out[has] = points[has] + step[has, None] * normals[has]
    return out


def _blob_outline(mask: np.ndarray, centroid: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The connected component of ``mask`` under the centroid (uint8 0/1) and its longest outer
    contour (N, 2) in patch pixels; None when the centroid is off the patch or off the mask."""
    h, w = mask.shape
    n, labels = cv2.connectedComponents(mask, connectivity=8)
    cu, cv = int(round(float(centroid[0]))), int(round(float(centroid[1])))
    if n <= 1 or not (0 <= cu < w and 0 <= cv < h):
        return None
    lab = labels[cv, cu]
    if lab == 0:
        return None
    comp = (labels == lab).astype(np.uint8)
    contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    return comp, max(contours, key=len).reshape(-1, 2).astype(float)


def _free_outline(pts: np.ndarray, unit: np.ndarray, comp: np.ndarray, value: np.ndarray,
                  dark_value: float) -> np.ndarray:
    """(N,) bool: outline points whose outward probes at :data:`PROBE_STEPS_PX` (along ``unit``, away
    from the centroid) all land inside the patch, off the blob and brighter than ``dark_value``."""
    h, w = comp.shape
    free = np.ones(len(pts), bool)
    for step in PROBE_STEPS_PX:
        probe = np.round(pts + step * unit).astype(int)
        inside = (probe[:, 0] >= 0) & (probe[:, 0] < w) & (probe[:, 1] >= 0) & (probe[:, 1] < h)
        if inside.all():  # the usual case: no subset to gather and scatter
            pu, pv = probe[:, 0], probe[:, 1]
            free &= (value[pv, pu] > dark_value) & (comp[pv, pu] == 0)
            continue
        ok = inside.copy()
        pu, pv = probe[inside, 0], probe[inside, 1]
        ok[inside] = (value[pv, pu] > dark_value) & (comp[pv, pu] == 0)
        free &= ok
    return free


def unoccluded_circle(mask: np.ndarray, value: np.ndarray, dark_value: float,
                      centroid: np.ndarray, blob_radius: float,
                      saturation: np.ndarray | None = None) -> tuple[np.ndarray, float] | None:
    """The tip disk fitted to the unoccluded outline of its blob.

    Parameters
    ----------
    mask:
        (H, W) uint8, the tip's colour mask in a patch around the blob (non-zero: tip pixels).
    value:
        (H, W) uint8, the patch's V channel (brightness).
    dark_value:
        Outside neighbours at or below this value are glove: the boundary there is an occlusion.
    centroid, blob_radius:
        The blob's centroid in patch coordinates and its equivalent radius ``sqrt(area / pi)``.
    saturation:
        (H, W) uint8, the patch's S channel, for the sub-pixel edges (None: the pixel outline, and
        half a pixel added to the radius).

    Returns
    -------
    ``(centre (2,), radius)`` in patch coordinates, or None when the arc is too short.
    """
    outline = _blob_outline(mask, centroid)
    if outline is None:
        return None
    comp, pts = outline
    out = pts - centroid
    norm = np.sqrt(np.add.reduce(out * out, axis=1, keepdims=True))  # np.linalg.norm's operations
    unit = out / np.maximum(norm, 1e-9)
    free = _away_from_occlusion(_free_outline(pts, unit, comp, value, dark_value), OCCLUSION_MARGIN_PTS)
    keep = pts[free]
    if len(keep) < MIN_POINTS:
        return None
    if saturation is not None:
        keep = subpixel_edges(keep, unit[free], saturation)
    fit = fit_circle(keep)
    if fit is None:
        return None
    centre, radius = fit
    if saturation is None:
        radius += 0.5
    if not 0.8 * blob_radius <= radius <= 2.0 * blob_radius + 1.0:
        return None
    off = centre - centroid
    if math.sqrt(off.dot(off)) > radius:  # np.linalg.norm of a vector: sqrt(x . x)
        return None
    if arc_span_deg(keep, centre) < MIN_ARC_DEG:
        return None
    return centre, radius
