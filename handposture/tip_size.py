"""The apparent size of a tip sphere as a measurement of its distance along the line of sight.

One tip cue leaves the finger a family of postures whose tips lie along its line of sight, 12 to 47 mm
of it. The sphere's image shrinks as it moves away: a sphere of radius ``R`` at distance ``D`` from the
optical centre subtends a cone of half-angle ``alpha``, ``sin(alpha) = R / D``, and its image has the
radius

.. math::

    r(D) = g \\tan\\alpha = \\frac{g}{\\sqrt{D^2 / R^2 - 1}},

with ``g`` a factor of the line of sight alone: ``f`` on the optical axis, about
``f (1 / cos(theta) + 1 / cos^2(theta)) / 2`` at the angle ``theta`` off it (the image is an ellipse of
semi-axes ``f tan(alpha) / cos(theta)`` across and ``f tan(alpha) / cos^2(theta)`` along the radial
direction, and a circle fitted to it has about their mean), times the lens distortion's local scale.
Every candidate of a tip's family lies on the same line of sight, so ``g`` is computed once per tip and
frame (:func:`sphere_gain`), by projecting the sphere's silhouette at one distance with the camera,
distortion included.

The measured radius (``Blob.edge_radius_px``: a disk fitted to the sub-pixel edges of a tip seen
whole) is not the geometric one: blur, the shading of the sphere's limb and the colour threshold move
the edge (on the project's renderer by +6 % at 8 px, varying by about 1 % between sequences; on
another renderer by 20 %). So the model is

.. math::

    r_{meas} = \\kappa\\, r(D) + \\varepsilon,

with the scale ``kappa`` calibrated online (:class:`SizeScale`): the median of
``r_meas / r(D_hat)`` over the recent tips, ``D_hat`` each tip's distance as the tracker chooses it
without the size term, so that no tip calibrates on its own size. Along a family
the size gives the log-likelihood (Student-t, ``nu`` :data:`NU`, scale ``sigma = s kappa r(D)``, ``s``
:data:`SIGMA_REL`; heavy-tailed for a blurred or partly hidden tip the fit took as whole):

.. math::

    \\log L(D) = -\\frac{\\nu + 1}{2}
        \\log\\Big(1 + \\frac{(r_{meas} - \\kappa\\, r(D))^2}{\\nu \\sigma^2}\\Big).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Callable

import numpy as np

from .camera import PinholeCamera

#: Relative standard deviation of a measured tip radius about ``kappa r(D)``: the spread of
#: ``r_meas / r(D)`` within a sequence (MAD 0.95 % on 30 grasp demonstrations, 1.4 % as a standard
#: deviation) and the calibration's own error (0.5-1.4 %). On those demonstrations the visible tips'
#: distance errors with 1.6 % and 2.5 % (median / p90 of the tips seen whole): 5.0 / 19.5 and
#: 4.5 / 18.6 mm (4.98 / 31.9 without the size term).
SIGMA_REL = 0.025

#: Degrees of freedom of the Student-t likelihood.
NU = 3.0

#: Recent calibration samples kept (bounded memory) and the least number before the scale is used.
CALIBRATION_WINDOW = 300
CALIBRATION_MIN_SAMPLES = 20

#: Silhouette points projected by :func:`sphere_gain`.
SILHOUETTE_POINTS = 16

#: Least gap between the blobs of two tips for either one's fitted disk to be its apparent size (px).
CLEARANCE_PX = 3.0


#: The silhouette's angles, their cosines and sines (SILHOUETTE_POINTS, 1), computed once.
_PHI = np.linspace(0.0, 2 * math.pi, SILHOUETTE_POINTS, endpoint=False)
_COS_PHI, _SIN_PHI = np.cos(_PHI)[:, None], np.sin(_PHI)[:, None]


def _silhouette(ray_camera: np.ndarray, radius_m: float, distance_m: float) -> np.ndarray:
    """The :data:`SILHOUETTE_POINTS` points (S, 3) of the circle of tangency of :func:`sphere_gain`:
    ``c + rho (cos(phi) u + sin(phi) v)`` with ``u = d x e / |d x e|`` (``e`` the Y axis, or X when
    ``d`` is near Y) and ``v = d x u``, the cross products written out as ``numpy.cross`` computes them
    (``(a x b)_i = a_j b_k - a_k b_j``)."""
    d = np.asarray(ray_camera, float)
    d = d / np.linalg.norm(d)
    R, D = float(radius_m), float(distance_m)
    dx, dy, dz = d.tolist()
    ex, ey, ez = (0.0, 1.0, 0.0) if abs(dy) < 0.9 else (1.0, 0.0, 0.0)
    u = np.array([dy * ez - dz * ey, dz * ex - dx * ez, dx * ey - dy * ex])
    u /= np.linalg.norm(u)
    ux, uy, uz = u.tolist()
    v = np.array([dy * uz - dz * uy, dz * ux - dx * uz, dx * uy - dy * ux])
    centre = D * (1.0 - R * R / (D * D)) * d
    rho = R * math.sqrt(1.0 - R * R / (D * D))
    return centre + rho * (_COS_PHI * u + _SIN_PHI * v)


def sphere_gains(camera: PinholeCamera, rays_camera: np.ndarray, radius_m: float,
                 distance_m: float) -> np.ndarray:
    """:func:`sphere_gain` (n,) of the unit lines of sight ``rays_camera`` (n, 3), their silhouettes
    projected in one call (the projection is point by point: the same numbers)."""
    R, D = float(radius_m), float(distance_m)
    rays = np.asarray(rays_camera, float).reshape(-1, 3)
    if len(rays) == 0:
        return np.empty(0)
    uv = camera.project(np.stack([_silhouette(ray, R, D) for ray in rays]))  # (n, S, 2)
    out = np.empty(len(rays))
    for k, ring in enumerate(uv):
        r_px = float(np.mean(np.linalg.norm(ring - ring.mean(axis=0), axis=1)))
        out[k] = r_px * math.sqrt(D * D / (R * R) - 1.0)
    return out


def sphere_gain(camera: PinholeCamera, ray_camera: np.ndarray, radius_m: float,
                distance_m: float) -> float:
    """The factor ``g`` of the module docstring for the unit line of sight ``ray_camera`` (3,).

    The sphere at ``distance_m`` along the ray has its silhouette on the circle of tangency, centre
    ``c = D (1 - R^2 / D^2) d`` and radius ``rho = R sqrt(1 - R^2 / D^2)`` about ``d``; its
    :data:`SILHOUETTE_POINTS` points are projected with ``camera`` (distortion included) and the
    image radius is their mean distance from their centroid, so ``g = r sqrt(D^2 / R^2 - 1)``.
    """
    return float(sphere_gains(camera, np.asarray(ray_camera, float)[None], radius_m, distance_m)[0])


def apparent_radius_px(gain: float, distance_m: np.ndarray, radius_m: float) -> np.ndarray:
    """``r(D) = g / sqrt(D^2 / R^2 - 1)`` (pixels); NaN at ``D <= R`` (inside the sphere)."""
    D = np.asarray(distance_m, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(D > radius_m, gain / np.sqrt(D * D / (radius_m * radius_m) - 1.0), np.nan)


def size_log_likelihood(measured_px: float, predicted_px: np.ndarray, scale: float) -> np.ndarray:
    """``log L`` of the module docstring for candidates of geometric radius ``predicted_px``; 0 where
    a prediction is not finite (the term then says nothing)."""
    pred = scale * np.asarray(predicted_px, float)
    with np.errstate(invalid="ignore"):
        z2 = (measured_px - pred) ** 2 / (NU * (SIGMA_REL * pred) ** 2)
        out = -0.5 * (NU + 1.0) * np.log1p(z2)
    return np.where(np.isfinite(out), out, 0.0)


class SizeScale:
    """The online calibration of ``kappa`` (module docstring): the median of the ratios
    ``r_meas / r(D_hat)`` of the last :data:`CALIBRATION_WINDOW` tips seen whole, ``D_hat`` each tip's
    distance as the tracker chooses it without the size term (so that no tip calibrates on its own
    size). The median is robust to the tips whose choice is wrong, and to a partly hidden tip taken as
    whole.

    Measured on 30 grasp demonstrations before choosing it: the median at the tracker's choice is
    within 0.5-1.4 % of the true scale, where the marginal likelihood over each family (weighted by the
    other evidence) was 1-5 % high, the families' mean along the line of sight favouring far tips.

    >>> scale = SizeScale(min_samples=3)
    >>> for ratio in (1.05, 1.07, 1.30):
    ...     scale.add(ratio)
    >>> scale.value
    1.07
    """

    def __init__(self, window: int = CALIBRATION_WINDOW, min_samples: int = CALIBRATION_MIN_SAMPLES):
        self.min_samples = int(min_samples)
        self._ratios: deque[float] = deque(maxlen=int(window))  # in the order they came
        self._sorted: list[float] = []  # the same ratios, sorted (kept so as each is added)

    def reset(self) -> None:
        self._ratios.clear()
        self._sorted.clear()

    def add(self, ratio: float) -> None:
        """Add one ratio (non-finite and non-positive ones are ignored); the oldest leaves a full window."""
        if not (math.isfinite(ratio) and ratio > 0) or self._ratios.maxlen == 0:
            return
        if len(self._ratios) == self._ratios.maxlen:
            del self._sorted[bisect.bisect_left(self._sorted, self._ratios[0])]
        self._ratios.append(float(ratio))
        bisect.insort(self._sorted, float(ratio))

    @property
    def samples(self) -> int:
        return len(self._ratios)

    @property
    def value(self) -> float | None:
        """The median ratio, or None before ``min_samples`` samples: the middle one of the sorted ratios,
        or the mean ``(a + b) / 2`` of the middle two (as ``numpy.median``)."""
        n = len(self._sorted)
        if n < self.min_samples:
            return None
        if n == 0:  # min_samples 0: numpy's median of nothing (NaN, with its warning)
            return float(np.median(np.empty(0)))
        return self._sorted[n // 2] if n % 2 else (self._sorted[n // 2 - 1] + self._sorted[n // 2]) / 2


class TipSizeTerm:
    """The apparent size as the tracker uses it: which tips are measured, the size's log-likelihood
    along index..little's families and at the thumb's candidates, and the online scale
    (:class:`SizeScale`, kept across losses of the hand: it belongs to the camera and the glove)."""

    def __init__(self, camera: PinholeCamera, tip_radius_m: float):
        self.camera = camera
        self.radius_m = float(tip_radius_m)
        self.scale = SizeScale()

    def inputs(self, cues, rays: np.ndarray, distance_m: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Each tip's measured radius (5,) and its line of sight's gain ``g`` (5,) (at ``distance_m``,
        the wrist's: ``g`` barely depends on it), NaN where not measured; None when the cues carry no
        sizes. A tip whose blob comes within :data:`CLEARANCE_PX` of another tip's (a pinch) may be
        hidden in part by it: its outline there is the other sphere's, and it is not measured."""
        edge = cues.edge_radius_px
        if edge is None:
            return None
        measured = np.where(cues.tip_seen, np.asarray(edge[3:], float), np.nan)
        uv, rad = cues.tip_uv_px, cues.radius_px[3:]
        gap = np.linalg.norm(uv[:, None] - uv[None], axis=2) - rad[:, None] - rad[None] - CLEARANCE_PX
        np.fill_diagonal(gap, np.inf)
        measured = np.where(np.any(gap < 0, axis=1), np.nan, measured)
        gain = np.full(5, np.nan)
        rows = np.isfinite(measured)
        gain[rows] = sphere_gains(self.camera, rays[rows], self.radius_m, distance_m)
        return measured, gain

    def family_scores(self, lam: np.ndarray, sizes, seen: np.ndarray, score: np.ndarray,
                      margin: np.ndarray) -> np.ndarray | None:
        """``log L`` (4, K) of index..little's candidate distances ``lam`` (None when no tip is
        measured or the scale is not yet calibrated; unreachable candidates, ``margin < 0``, get the
        row's least, so none gains on a reachable one by its size); then each measured tip adds the
        scale sample at the candidate ``score`` (the fit's score without the size) chooses."""
        if sizes is None:
            return None
        measured, gain = sizes
        rows = np.nonzero(seen & np.isfinite(measured))[0]
        if rows.size == 0:
            return None
        scale = self.scale.value
        out = np.zeros(lam.shape) if scale is not None else None
        ratios = []
        for i in rows:
            predicted = apparent_radius_px(gain[i], lam[i], self.radius_m)
            if out is not None:
                ll = size_log_likelihood(float(measured[i]), predicted, scale)
                out[i] = np.where(margin[i] >= 0, ll, ll.min())
            ratios.append(float(measured[i]) / float(predicted[int(np.argmax(score[i]))]))
        for ratio in ratios:  # after this frame's terms: no tip calibrates its own
            self.scale.add(ratio)
        return out

    def point_loglik(self, measured_px: float, gain: float) -> Callable[[np.ndarray], np.ndarray] | None:
        """``distances (S,) -> log L (S,)`` for one tip, or None when it is not measured or the scale
        not yet calibrated."""
        scale = self.scale.value
        if scale is None or not (math.isfinite(measured_px) and math.isfinite(gain)):
            return None
        return lambda d: size_log_likelihood(measured_px, apparent_radius_px(gain, d, self.radius_m), scale)
