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


def point_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M, N): ``|b_j - a_i| = sqrt(dx^2 + dy^2)`` for points ``a`` (M, 2) and ``b`` (N, 2), one
    coordinate at a time (the operations of ``numpy.linalg.norm`` over a length-2 axis, without the
    slow reduction over it)."""
    dx = np.subtract.outer(b[:, 0], a[:, 0]).T
    dy = np.subtract.outer(b[:, 1], a[:, 1]).T
    return np.sqrt(dx * dx + dy * dy)


def _away_from_occlusion(free: np.ndarray, margin: int) -> np.ndarray:
    """``free`` (a closed outline's flags) with ``margin`` points on each side of every non-free
    point cleared as well (a circular dilation of the non-free points by ``margin``)."""
    n_free = np.count_nonzero(free)
    if margin <= 0 or n_free == len(free) or n_free == 0:
        return free
    blocked = (~free).view(np.uint8)
    padded = np.concatenate([blocked[-margin:], blocked, blocked[:margin]])
    # One dilation of the padded ring (its ends are the wrapped neighbours; outside it nothing counts).
    near = cv2.dilate(padded[None], _dilation_kernel(margin), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return near[0, margin:-margin] == 0


def _dilation_kernel(margin: int) -> np.ndarray:
    """The (1, 2 margin + 1) kernel of :func:`_away_from_occlusion`, made once per margin."""
    kernel = _KERNELS.get(margin)
    if kernel is None:
        kernel = _KERNELS[margin] = np.ones((1, 2 * margin + 1), np.uint8)
    return kernel


_KERNELS: dict[int, np.ndarray] = {}


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Algebraic (Kasa) circle through ``points`` (n, 2): ``(centre (2,), radius)``, or None."""
    p = np.asarray(points, float)
    n = len(p)
    if n < 3:
        return None
    mean = np.add.reduce(p, axis=0) / n  # numpy.mean's operations without its dispatch
    A = np.empty((n, 3))
    q = A[:, :2]
    np.subtract(p, mean, out=q)  # centred for conditioning
    A[:, 2] = 1.0
    z = -np.add.reduce(q * q, axis=1)
    # Normal equations (3 x 3, well conditioned once centred): a tenth of lstsq's time.
    AT = A.T
    try:
        sol = np.linalg.solve(AT @ A, AT @ z).tolist()
    except np.linalg.LinAlgError:
        return None
    cu, cv = -0.5 * sol[0], -0.5 * sol[1]
    r2 = (cu * cu + cv * cv) - sol[2]
    if not math.isfinite(r2) or r2 <= 0:
        return None
    m = mean.tolist()
    return np.array([cu + m[0], cv + m[1]]), math.sqrt(r2)


def arc_span_deg(points: np.ndarray, centre: np.ndarray) -> float:
    """Angular span (degrees) covered by ``points`` around ``centre``: 360 minus the largest gap."""
    d = np.asarray(points, float) - centre
    ang = np.arctan2(d[:, 1], d[:, 0])
    if len(ang) < 2:
        return 0.0
    ang.sort()
    # The gaps between neighbours and the one across the cut at +-pi.
    gap = max(float((ang[1:] - ang[:-1]).max()), (float(ang[0]) + 2 * math.pi) - float(ang[-1]))
    return math.degrees(2 * math.pi - gap)


#: The profile's sample offsets along the normal, t = -2..2 px (subpixel_edges), as a column.
_PROFILE_T = np.arange(-2.0, 2.5, 1.0)
_PROFILE_T_COLUMN = _PROFILE_T[None, :, None]


def subpixel_edges(points: np.ndarray, normals: np.ndarray, saturation: np.ndarray) -> np.ndarray:
    """``points`` (n, 2) moved along their unit ``normals`` (n, 2) to where ``saturation`` (H, W)
    crosses halfway between its values 2 px inside and 2 px outside (bilinear samples at
    ``t = -2..2``; a point with no crossing, or too little contrast, stays where it is)."""
    maps = (points[:, None, :] + _PROFILE_T_COLUMN * normals[:, None, :]).astype(np.float32)  # (n, 5, 2)
    prof = cv2.remap(saturation.astype(np.float32), maps, None, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)  # (n, 5)
    inner, outer = prof[:, 0], prof[:, -1]
    level = 0.5 * (inner + outer)
    # The first step j with p_j >= level > p_{j+1}, crossed by linear interpolation.
    above = prof >= level[:, None]
    crosses = above[:, :-1] & (prof[:, 1:] < level[:, None])
    # A crossing at any of the four steps (their OR, without a reduction over a length-4 axis).
    crossed = (crosses[:, 0] | crosses[:, 1]) | (crosses[:, 2] | crosses[:, 3])
    rows = np.flatnonzero(crossed & (inner - outer > 20.0))
    out = points.copy()
    if not len(rows):
        return out
    j = crosses[rows].argmax(axis=1)
    flat = prof.ravel()
    at = rows * 5 + j
    p0, p1 = flat[at], flat[at + 1]
    step = _PROFILE_T[j] + (p0 - level[rows]) / (p0 - p1)  # p0 >= level > p1: no division by zero
    out[rows] = points[rows] + step[:, None] * normals[rows]
    return out


def blob_outline(mask: np.ndarray, centroid: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The connected component of ``mask`` under the centroid (uint8 0/1) and its longest outer
    contour (N, 2) in patch pixels; None when the centroid is off the patch or off the mask.

    The component is flood-filled from the centroid's pixel (8-connected, every non-zero value),
    which is the labelling's component of that pixel without labelling the rest of the patch."""
    h, w = mask.shape
    cu, cv = int(round(float(centroid[0]))), int(round(float(centroid[1])))
    if not (0 <= cu < w and 0 <= cv < h):
        return None
    seed = int(mask[cv, cu])
    if seed == 0:
        return None
    filled = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(mask, filled, (cu, cv), 0, seed - 1, 255,
                  8 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (1 << 8))
    comp = filled[1:-1, 1:-1]
    contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    return comp, max(contours, key=len).reshape(-1, 2).astype(float)


def _free_outline(pts: np.ndarray, unit: np.ndarray, comp: np.ndarray, value: np.ndarray,
                  dark_value: float) -> np.ndarray:
    """(N,) bool: outline points whose outward probes at :data:`PROBE_STEPS_PX` (along ``unit``, away
    from the centroid) all land inside the patch, off the blob and brighter than ``dark_value``.

    The test is made once per pixel of the patch, on a copy framed by ``False`` (outside the patch)
    as wide as the farthest probe reaches, then looked up at the probes."""
    h, w = comp.shape
    pad = int(math.ceil(max(PROBE_STEPS_PX))) + 1
    ok = np.zeros((h + 2 * pad, w + 2 * pad), bool)
    inner = ok[pad:pad + h, pad:pad + w]
    np.greater(value, dark_value, out=inner)
    inner &= comp == 0
    free = None
    for step in PROBE_STEPS_PX:
        probe = np.round(pts + step * unit).astype(int)
        probe += pad
        hit = ok[probe[:, 1], probe[:, 0]]
        free = hit if free is None else free & hit
    return free


def unoccluded_circle(mask: np.ndarray, value: np.ndarray, dark_value: float,
                      centroid: np.ndarray, blob_radius: float,
                      saturation: np.ndarray | None = None,
                      outline: tuple[np.ndarray, np.ndarray] | None = None
                      ) -> tuple[np.ndarray, float] | None:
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
    outline:
        :func:`blob_outline` of ``mask`` and ``centroid`` when the caller has it (None: computed here).

    Returns
    -------
    ``(centre (2,), radius)`` in patch coordinates, or None when the arc is too short.
    """
    if outline is None:
        outline = blob_outline(mask, centroid)
    if outline is None:
        return None
    comp, pts = outline
    out = pts - centroid
    norm = np.sqrt(np.add.reduce(out * out, axis=1, keepdims=True))  # np.linalg.norm's operations
    unit = out / np.maximum(norm, 1e-9)
    free = _free_outline(pts, unit, comp, value, dark_value)
    if np.count_nonzero(free) < MIN_POINTS:  # the margin only takes points away
        return None
    free = _away_from_occlusion(free, OCCLUSION_MARGIN_PTS)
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
