"""White components split into the palm dots they hold (used by :func:`handposture.blobs.find_blobs`).

Seen obliquely, two palm dots can touch in the image and make one component: it is split at its
brightness maxima (each dot is a shaded sphere, brightest near its centre; :func:`white_pieces`), or,
when both are saturated, at the waist of its shape (:func:`shape_cores`). A
dot on the hand's silhouette merges with the background behind it: where the dot is brighter, its
dot-sized bright core stands out (:func:`bright_cores`); where both are saturated (an over-exposed
wall), the dot is the circle of its radius that the arcs of the outline against the glove support
(:func:`arc_dots`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .color_model import CueColors
from .tip_circle import fit_circle, point_distances


def components(mask: np.ndarray, connectivity: int):
    """``cv2.connectedComponentsWithStats`` with 16-bit labels whenever they cannot overflow.

    Same components, stats and centroids; 16-bit labels take OpenCV's sequential path, 2-3 times
    faster on the tracker's small windows. The most components a ``h x w`` mask can hold is
    ``ceil(h/2) ceil(w/2)`` (8-connectivity) or ``ceil(h w / 2)`` (4-connectivity, a checkerboard).
    """
    h, w = mask.shape[:2]
    most = ((h + 1) // 2) * ((w + 1) // 2) if connectivity == 8 else (h * w + 1) // 2
    ltype = cv2.CV_16U if most + 1 <= 65535 else cv2.CV_32S
    return cv2.connectedComponentsWithStats(mask, connectivity=connectivity, ltype=ltype)


def white_pieces(hsv: np.ndarray, labels: np.ndarray, stats: np.ndarray, centroids: np.ndarray,
                 radius: float, colors: CueColors, frame_size: tuple[int, int], least_area: float = 3.0,
                 known: dict[int, list[tuple]] | None = None) -> dict[int, list[tuple]]:
    """White components, each split into the dots it holds: by component label (in label order),
    its pieces ``(uv_local, area, w, h, box)``.

    Seen obliquely, two palm dots can touch in the image and make one component. Such a
    component has more than one brightness maximum (each dot is a shaded sphere, brightest
    near its centre): thresholds rising from the seed level to ``peak`` are tried until the
    component breaks into several cores of comparable size, far enough apart to be distinct
    dots (at least 0.6 of the distance ``2 sqrt(A / (n pi))`` of ``n`` touching disks of total
    area ``A``); the component's pixels are then shared among the cores by nearest core
    (Voronoi), so each dot gets its own centroid. ``box`` is the whole component's box (the
    dark ring a dot sits in surrounds the touching pair, not each dot).

    Components under ``least_area`` pixels (at least 3) are dropped before the loop: a whole-frame
    search finds hundreds of specks, and a component too small to be split is returned whole, so the
    caller passes the least area its scoring keeps (:func:`handposture.blobs.least_area`).
    ``known``: the pieces of components split before, by label (:func:`unchanged_pieces`), used as
    they are.
    """
    expected = np.pi * radius * radius if np.isfinite(radius) and radius > 0 else None
    st = stats.tolist()
    out = {}
    for j in (np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= max(least_area, 3.0)) + 1).tolist():
        if known is not None and j in known:
            out[j] = known[j]
        else:
            out[j] = _component_pieces(hsv, labels, j, st[j], centroids[j], radius, expected, colors,
                                       frame_size)
    return out


def _component_pieces(hsv: np.ndarray, labels: np.ndarray, j: int, stat: list, centroid: np.ndarray,
                      radius: float, expected: float | None, colors: CueColors,
                      frame_size: tuple[int, int]) -> list[tuple]:
    """The pieces of component ``j`` (its ``stat`` row and ``centroid``; see :func:`white_pieces`)."""
    x, y, w, h, area = stat[:5]
    box = (x, y, w, h)
    if area < 16 or (expected is not None and area < 1.5 * expected):
        return [(centroid, float(area), w, h, box)]
    comp = labels[y:y + h, x:x + w] == j
    val = hsv[y:y + h, x:x + w, 2]
    vals = np.where(comp, val, 0)
    peak = float(vals.max())
    # Seeds found by contrast may be darker than the scene's seed level.
    seed_v = min(colors.white_seed_value, float(val[comp].min()))
    big = expected * 4.0 if expected is not None else 0.02 * frame_size[0] * frame_size[1]
    if area > big:
        # A bright background the dot touches: the dots its outline's arcs against the glove
        # show (whatever their brightness), else the dot-sized cores brighter than the
        # background (centroids of the brightest part; coarser than a whole dot's).
        return (arc_dots(comp, val, x, y, radius, expected, colors.dark_value)
                or bright_cores(vals, x, y, seed_v, peak, expected))
    cores = _distinct_cores(vals, seed_v, peak, area)
    if cores is None:
        cores = shape_cores(comp)
    if cores is None:
        # One dot merged with a bright background it touches (on the hand's silhouette): the
        # dot its outline's arcs against the glove show, or its brighter core of a dot's
        # size; else the whole component.
        found = (arc_dots(comp, val, x, y, radius, expected, colors.dark_value)
                 or bright_cores(vals, x, y, seed_v, peak, expected)) if expected else []
        return found or [(centroid, float(area), w, h, box)]
    return _voronoi_pieces(comp, cores, x, y, box)


def unchanged_pieces(labels: np.ndarray, stats: np.ndarray, grown: np.ndarray, sub_labels: np.ndarray,
                     sub_areas: list, sub_pieces: dict[int, list[tuple]]) -> dict[int, list[tuple]]:
    """The :func:`white_pieces` of a sub-mask's components that are components of the mask too, by
    the mask's label (those of 16 pixels or more: a smaller one is its own piece, at no cost).

    ``labels``, ``stats``: the mask's labelling; ``grown``: (H, W) bool, its pixels outside the
    sub-mask; ``sub_labels``, ``sub_areas``, ``sub_pieces``: the sub-mask's labelling (of a box with
    the same top-left corner), its component areas and pieces. A component of the mask with no
    pixel in ``grown`` lies in a component of the sub-mask (it is connected there); of the same area,
    it is that component: the same pixels at the same coordinates, so the same stats, centroid and
    pieces (the window's HSV, the radius and the colours being the same).
    """
    candidates = stats[:, cv2.CC_STAT_AREA] >= 16  # a smaller component is a piece as it is, at no cost
    candidates[0] = False  # the background
    candidates[labels[grown]] = False  # the components with a pixel outside the sub-mask
    st = stats.tolist()
    known = {}
    for j in np.flatnonzero(candidates).tolist():
        x, y, w, h, area = st[j][:5]
        # A pixel of component j: in its box's top row.
        col = int(np.argmax(labels[y, x:x + w] == j))
        i = int(sub_labels[y, x + col])
        if i in sub_pieces and sub_areas[i] == area:
            known[j] = sub_pieces[i]
    return known


def _distinct_cores(vals: np.ndarray, seed_v: float, peak: float, area: int) -> np.ndarray | None:
    """Centroids (n, 2) of the first set of comparable, distinct bright cores of a component at a
    rising threshold (see :func:`white_pieces`), or None when it does not break up.

    The masks ``vals > thr`` shrink as the threshold rises (``peak >= seed_v``), so a mask of no
    more pixels than the last one is that mask again (it did not break up), and one of fewer than
    six pixels cannot hold two cores of three pixels, nor can any mask after it: neither is
    labelled."""
    previous = -1
    for frac in (0.25, 0.45, 0.6, 0.7, 0.8, 0.87):
        thr = seed_v + frac * (peak - seed_v)
        m = (vals > thr).astype(np.uint8)
        count = cv2.countNonZero(m)
        if count < 6:
            return None
        if count == previous:
            continue
        previous = count
        nc, _, cs, cc = components(m, 4)
        if nc <= 2:
            continue
        a = cs[1:, cv2.CC_STAT_AREA]
        big = np.nonzero((a >= 3) & (a >= 0.2 * a.max()))[0]
        if big.size < 2:
            continue
        c = cc[1 + big]
        d = point_distances(c, c)
        d[np.diag_indices(big.size)] = np.inf  # the smallest distance between two cores
        sep = 2.0 * np.sqrt(area / (np.pi * big.size))
        if np.min(d) >= 0.6 * sep:
            return c
    return None


#: Shape split (:func:`shape_cores`): a distance-transform maximum counts from this share of the
#: largest, and two maxima are two dots when the distance transform dips between them below this
#: share of the smaller.
SHAPE_PEAK_SHARE = 0.6
SHAPE_NECK_SHARE = 0.85

#: Share of a split component's pixels the two lobes' disks (their distance-transform radius, plus a
#: pixel) must cover.
SHAPE_COVERAGE = 0.95


def shape_cores(comp: np.ndarray) -> np.ndarray | None:
    """Centres (n, 2) of the touching disks a component's shape shows, or None for one disk.

    Two saturated dots that touch make a plateau of the same brightness: their split is in the
    shape, a waist between two round lobes. The distance transform ``D`` of the component (distance
    of each pixel to the outside) peaks at each lobe's centre with the lobe's radius; maxima of
    ``D`` over :data:`SHAPE_PEAK_SHARE` of the largest, at least the largest's value apart, are two
    lobes when ``D`` along the segment between them stays inside the component and dips below
    :data:`SHAPE_NECK_SHARE` of the smaller maximum (a pixel's quantisation keeps the waist of
    disks 1.5 radii apart at about 0.8 of their radius). A round dot has one maximum; a crescent (a
    dot partly hidden: the segment between its horns leaves it) or an ellipse (a ridge without a
    waist) stays whole, and so does a component that the two lobes' disks do not cover
    (:data:`SHAPE_COVERAGE`).
    """
    m = cv2.copyMakeBorder(comp.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    dist = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    top = float(dist.max())
    if top < 2.0:
        return None
    peaks = (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8))) & (dist >= SHAPE_PEAK_SHARE * top)
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-dist[ys, xs])
    # The two highest maxima at least ``top`` apart (greedy, in order of height: the first, then the
    # first of the rest that far from it; only these two are used).
    if order.size < 2:
        return None
    far = (xs[order] - xs[order[0]]) ** 2 + (ys[order] - ys[order[0]]) ** 2 >= top * top
    if not far.any():
        return None
    first, second = order[0], order[int(np.argmax(far))]
    ax, ay, av = float(xs[first]), float(ys[first]), float(dist[ys[first], xs[first]])
    bx, by, bv = float(xs[second]), float(ys[second]), float(dist[ys[second], xs[second]])
    t = np.linspace(0.0, 1.0, 2 + int(math.hypot(bx - ax, by - ay)))
    along = dist[np.round(ay + t * (by - ay)).astype(int), np.round(ax + t * (bx - ax)).astype(int)]
    if float(along.min()) < 1.0 or float(along.min()) >= SHAPE_NECK_SHARE * min(av, bv):
        return None  # the segment leaves the component (a crescent), or no waist
    yy, xx = np.nonzero(m)
    inside = (((xx - ax) ** 2 + (yy - ay) ** 2 <= (av + 1.0) ** 2)
              | ((xx - bx) ** 2 + (yy - by) ** 2 <= (bv + 1.0) ** 2))
    if inside.mean() < SHAPE_COVERAGE:
        return None  # not two round lobes: a crescent's horns, a ragged blob
    return np.array([[ax - 1.0, ay - 1.0], [bx - 1.0, by - 1.0]])


def _voronoi_pieces(comp: np.ndarray, cores: np.ndarray, x: int, y: int, box: tuple) -> list[tuple]:
    """The pixels of a component (boolean ``comp`` at ``(x, y)``) shared among ``cores`` by nearest
    core: one piece ``(uv_local, area, w, h, box)`` per core that gets any."""
    out = []
    ys, xs = np.nonzero(comp)
    d2 = (xs[:, None] - cores[None, :, 0]) ** 2 + (ys[:, None] - cores[None, :, 1]) ** 2
    own = np.argmin(d2, axis=1)
    for k in range(len(cores)):
        sel = own == k
        if not np.any(sel):
            continue
        px, py = xs[sel], ys[sel]
        out.append((np.array([x + px.mean(), y + py.mean()]), float(sel.sum()),
                    int(px.max() - px.min() + 1), int(py.max() - py.min() + 1), box))
    return out


def bright_cores(vals: np.ndarray, x: int, y: int, seed_v: float, peak: float,
                 expected: float | None) -> list[tuple]:
    """Dot-sized cores of a large bright region, at the lowest level that isolates some."""
    largest = 2.5 * expected if expected is not None else 400.0
    for frac in (0.45, 0.6, 0.7, 0.8, 0.87):
        m = (vals > seed_v + frac * (peak - seed_v)).astype(np.uint8)
        nc, _, cs, cc = components(m, 4)
        a, side = cs[1:, cv2.CC_STAT_AREA], np.maximum(cs[1:, cv2.CC_STAT_WIDTH], cs[1:, cv2.CC_STAT_HEIGHT])
        keep = np.flatnonzero((a >= 4) & (a <= largest) & (a >= 0.5 * np.pi * (side / 2.0) ** 2)) + 1
        found = []
        for k in keep.tolist():
            cx, cy, cw, ch, ca = cs[k, :5].tolist()
            found.append((cc[k] + [x, y], float(ca), cw, ch, (x + cx, y + cy, cw, ch)))
        if found:
            return found
    return []


def arc_dots(comp: np.ndarray, value: np.ndarray, x: int, y: int, radius: float, expected: float | None,
             dark_value: float) -> list[tuple]:
    """Dots of a white component found by the arcs of its outline that border the dark glove.

    A dot on the hand's silhouette, against a background as bright as itself (an over-exposed
    wall: both saturated), merges with it along a front no brightness threshold or opening cuts.
    Its outline against the glove is still an arc of a circle of the dot's radius ``r``: each
    outline point ``p`` whose outside neighbour (2 px along the outward normal ``n``, from the
    blurred mask's gradient) is glove-dark votes for a centre ``p - r n``; votes are gathered on a
    pixel grid (smoothed by one pixel), and a peak that at least 35 % of a full circle's outline
    supports (points within 1.5 px of radius ``r`` from it) is a dot, its centre then fitted to
    those points (Kasa) and kept when the fitted radius is within 0.75-1.3 ``r``. Straight runs (the
    silhouette's edge) spread their votes along a line and make no peak.
    """
    if expected is None or not (math.isfinite(radius) and radius >= 2.0):
        return []
    h, w = comp.shape
    mask = comp.astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return []
    pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(float)
    soft = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.5)
    gx, gy = cv2.Sobel(soft, cv2.CV_32F, 1, 0), cv2.Sobel(soft, cv2.CV_32F, 0, 1)
    iu, iv = pts[:, 0].astype(int), pts[:, 1].astype(int)
    g = np.stack([gx[iv, iu], gy[iv, iu]], axis=1).astype(float)
    norm = np.linalg.norm(g, axis=1)
    ok = norm > 1e-6
    n_out = -g[ok] / norm[ok, None]
    pts = pts[ok]
    probe = np.round(pts + 2.0 * n_out).astype(int)
    inside = (probe[:, 0] >= 0) & (probe[:, 0] < w) & (probe[:, 1] >= 0) & (probe[:, 1] < h)
    dark = np.zeros(len(pts), bool)
    dark[inside] = value[probe[inside, 1], probe[inside, 0]] <= dark_value
    pts, n_out = pts[dark], n_out[dark]
    need = 0.35 * 2 * math.pi * radius
    found = []
    while len(pts) >= need and len(found) < 3:
        votes = np.zeros((h, w), np.float32)
        centres = np.round(pts - radius * n_out).astype(int)
        keep = (centres[:, 0] >= 0) & (centres[:, 0] < w) & (centres[:, 1] >= 0) & (centres[:, 1] < h)
        np.add.at(votes, (centres[keep, 1], centres[keep, 0]), 1.0)
        votes = cv2.GaussianBlur(votes, (0, 0), 1.0)
        _, _, _, (cu, cv) = cv2.minMaxLoc(votes)
        support = np.abs(np.hypot(pts[:, 0] - cu, pts[:, 1] - cv) - radius) <= 1.5
        if support.sum() < need:
            break
        fit = fit_circle(pts[support])
        if fit is not None and 0.75 * radius <= fit[1] <= 1.3 * radius:
            (fu, fv), fr = fit
            found.append((np.array([fu + x, fv + y]), float(math.pi * fr * fr), int(2 * fr), int(2 * fr),
                          (x + int(fu - fr), y + int(fv - fr), int(2 * fr) + 1, int(2 * fr) + 1)))
        pts, n_out = pts[~support], n_out[~support]
    return found
