"""Smooth, seeded hand motions for the synthetic glove camera.

A :class:`Sequence` is a posture per frame: wrist rotations ``(N, 3, 3)``, wrist translations
``(N, 3)`` (``p_camera = R p_hand + t``, metres) and finger angles ``(N, 5, 3)`` (``q0, q1, q2`` per
finger, thumb to little, radians). :func:`make_sequence` builds one of :data:`SEQUENCE_KINDS`:

``fist``
    The fingers close into a fist and open again, the little finger leading slightly.
``pinch``
    Thumb and index tips move until their spheres touch, then part.
``wave``
    The wrist turns back and forth about the middle finger's axis (the line through the wrist
    centre C and the middle knuckle O), so that near fingers hide far ones.
``wander``
    Random smooth wrist and finger motion.

Every motion is a sum of sinusoids or a raised-cosine blend between two postures, so it is smooth
(bounded second differences) and, by construction, inside the model's joint limits. The base wrist
pose shows the back of the hand to the camera with the fingers up; the whole sequence is then shifted
(one constant translation) so that every finger point and marker projects inside the image.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from . import so3
from .camera import PinholeCamera
from .errors import HandPostureError
from .kinematics import finger_points_hand, hand_points_camera, hand_points_hand
from .model import HandModel
from .posture import HandPosture, WristPose
from .values import freeze

#: Kinds accepted by :func:`make_sequence`.
SEQUENCE_KINDS: tuple[str, ...] = ("fist", "pinch", "wave", "wander")

#: Hand frame axes expressed in the camera frame for the base view: fingers (X) up the image,
#: palm normal (Y) away from the camera so the back of the hand with its markers faces it, Z = X x Y
#: (thumb side) to the image left. Columns are X, Y, Z.
BASE_VIEW_ROTATION = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class Sequence:
    """Postures of a motion, one per frame.

    Attributes
    ----------
    kind:
        One of :data:`SEQUENCE_KINDS` (or free text for hand-made sequences).
    fps:
        Frames per second; frame ``i`` is at ``i / fps`` seconds.
    rotations:
        Wrist rotations, shape (N, 3, 3).
    translations_m:
        Wrist translations, shape (N, 3), metres.
    angles_rad:
        Finger angles ``(q0, q1, q2)``, shape (N, 5, 3), radians.
    """

    kind: str
    fps: float
    rotations: np.ndarray
    translations_m: np.ndarray
    angles_rad: np.ndarray

    def __post_init__(self):
        R = np.array(self.rotations, dtype=float)
        t = np.array(self.translations_m, dtype=float)
        q = np.array(self.angles_rad, dtype=float)
        n = R.shape[0] if R.ndim == 3 else -1
        if R.shape != (n, 3, 3) or t.shape != (n, 3) or q.shape != (n, 5, 3) or n < 1:
            raise HandPostureError(f"a sequence needs rotations (N, 3, 3), translations (N, 3) and angles "
                                   f"(N, 5, 3) with N >= 1; got {R.shape}, {t.shape}, {q.shape}")
        if not self.fps > 0:
            raise HandPostureError(f"fps must be positive, got {self.fps}")
        for name, value in (("rotations", R), ("translations_m", t), ("angles_rad", q)):
            object.__setattr__(self, name, freeze(value))

    def __len__(self) -> int:
        return self.rotations.shape[0]

    def time_s(self, index: int) -> float:
        return index / self.fps

    def posture(self, index: int) -> HandPosture:
        """The posture of frame ``index``."""
        return HandPosture(WristPose(self.rotations[index], self.translations_m[index]),
                           self.angles_rad[index])

    def postures(self) -> Iterator[HandPosture]:
        for i in range(len(self)):
            yield self.posture(i)

    def points_camera(self, model: HandModel) -> tuple[np.ndarray, np.ndarray]:
        """Finger points (N, 5, 4, 3) and palm markers (N, 3, 3) in the camera frame."""
        return hand_points_camera(model, self.rotations, self.translations_m, self.angles_rad)


# ---------------------------------------------------------------------- maths helpers
def rotation_from_vector(rotvec: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) to matrices (..., 3, 3): :func:`handposture.so3.exp` (Rodrigues).

    ``R = I + sin(a) K + (1 - cos(a)) K^2`` with ``a = |w|`` and ``K`` the cross-product matrix of
    ``w / a``. Kept as the name the sequences and the tests use.
    """
    return so3.exp(rotvec)


def _raised_cosine(t_s: np.ndarray, period_s: float, phase_s: float = 0.0) -> np.ndarray:
    """``(1 - cos(2 pi (t - phase) / T)) / 2``: 0 at t = phase, 1 half a period later."""
    return 0.5 * (1.0 - np.cos(2.0 * np.pi * (t_s - phase_s) / period_s))


def _smooth_noise(rng: np.random.Generator, t_s: np.ndarray, shape: tuple[int, ...],
                  min_period_s: float, n_terms: int = 3) -> np.ndarray:
    """Sums of ``n_terms`` random sinusoids in [-1, 1], shape (N, *shape).

    Periods lie between ``min_period_s`` and ``3 min_period_s``; weights sum to 1 so the result
    never leaves [-1, 1].
    """
    periods = rng.uniform(min_period_s, 3.0 * min_period_s, size=(n_terms,) + shape)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(n_terms,) + shape)
    weights = rng.uniform(0.3, 1.0, size=(n_terms,) + shape)
    weights /= weights.sum(axis=0, keepdims=True)
    tt = t_s.reshape((-1,) + (1,) * (len(shape) + 1))
    return np.sum(weights * np.sin(2.0 * np.pi * tt / periods + phases), axis=1)


def _cycle_period(duration_s: float, nominal_s: float, minimum_s: float) -> float:
    """A period near ``nominal_s`` fitting a whole number of cycles in the sequence, >= ``minimum_s``."""
    cycles = max(1, round(duration_s / nominal_s))
    return max(duration_s / cycles, minimum_s)


def _limits(model: HandModel) -> tuple[np.ndarray, np.ndarray]:
    return model.lower_rad, model.upper_rad


def _clip_angles(model: HandModel, q: np.ndarray) -> np.ndarray:
    lo, hi = _limits(model)
    return np.clip(q, lo, hi)


def _open_hand(model: HandModel, rng: np.random.Generator) -> np.ndarray:
    """A relaxed open hand: rest abduction, slight flexion, shape (5, 3)."""
    lo, hi = _limits(model)
    q = model.rest_rad.copy()
    q[:, 1] = np.radians(rng.uniform(3.0, 12.0, size=5))
    q[:, 2] = np.radians(rng.uniform(3.0, 12.0, size=5))
    return np.clip(q, lo, hi)


def _fist(model: HandModel, rng: np.random.Generator) -> np.ndarray:
    """A closed fist within the limits, shape (5, 3)."""
    lo, hi = _limits(model)
    q = model.rest_rad.copy()
    q[1:, 1] = np.radians(rng.uniform(78.0, 88.0, size=4))
    q[1:, 2] = np.radians(rng.uniform(90.0, 105.0, size=4))
    q[0, 0] = lo[0, 0] + 0.6 * (hi[0, 0] - lo[0, 0])
    q[0, 1] = lo[0, 1] + rng.uniform(0.35, 0.5) * (hi[0, 1] - lo[0, 1])
    q[0, 2] = lo[0, 2] + rng.uniform(0.6, 0.8) * (hi[0, 2] - lo[0, 2])
    return np.clip(q, lo, hi)


def pinch_angles(model: HandModel, rng: np.random.Generator | None = None,
                 gap_m: float | None = None) -> np.ndarray:
    """Thumb and index angles whose tips are ``gap_m`` apart (default: the spheres touch).

    A grid search over both fingers' joint ranges followed by a shrinking random local search, all
    inside the limits. Returns the (5, 3) angles of an open hand with thumb and index replaced.

    Raises
    ------
    HandPostureError
        If the model cannot bring the two tips within 5 mm of the requested gap.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    gap = 2.0 * model.tip_radius_m if gap_m is None else float(gap_m)
    lo, hi = _limits(model)
    thumb, index = model.fingers[0], model.fingers[1]

    def grid(i, n):
        axes = [np.linspace(lo[i, k], hi[i, k], n) for k in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    gt, gi = grid(0, 9), grid(1, 9)
    tips_t = finger_points_hand(thumb, gt)[:, 3]
    tips_i = finger_points_hand(index, gi)[:, 3]
    dist = np.linalg.norm(tips_t[:, None, :] - tips_i[None, :, :], axis=-1)
    # Prefer postures away from the limits and a moderately bent index (a natural pinch).
    mid_t = (lo[0] + hi[0]) / 2
    mid_i = (lo[1] + hi[1]) / 2
    reg = 0.002 * (np.sum(((gt - mid_t) / (hi[0] - lo[0] + 1e-9)) ** 2, axis=1)[:, None]
                   + np.sum(((gi - mid_i) / (hi[1] - lo[1] + 1e-9)) ** 2, axis=1)[None, :])
    cost = np.abs(dist - gap) + reg
    flat = cost.ravel()
    best = np.argpartition(flat, 8)[:8]
    best = best[np.argsort(flat[best])]  # the 8 cheapest, in order (as a full argsort would give)
    pick = best[rng.integers(len(best))]
    x = np.concatenate([gt[pick // len(gi)], gi[pick % len(gi)]])

    def f(v):
        pt = finger_points_hand(thumb, v[..., :3])[..., 3, :]
        pi = finger_points_hand(index, v[..., 3:])[..., 3, :]
        return np.abs(np.linalg.norm(pt - pi, axis=-1) - gap)

    lo6 = np.concatenate([lo[0], lo[1]])
    hi6 = np.concatenate([hi[0], hi[1]])
    step = (hi6 - lo6) / 8.0
    fx = f(x)
    for _ in range(60):
        cand = np.clip(x + rng.normal(size=(64, 6)) * step, lo6, hi6)
        fc = f(cand)
        j = int(np.argmin(fc))
        if fc[j] < fx:
            x, fx = cand[j], fc[j]
        else:
            step *= 0.7
    if fx > 5e-3:
        raise HandPostureError(f"hand model '{model.name}': thumb and index tips cannot meet within "
                               f"the joint limits (closest {1000 * fx:.1f} mm from touching)")
    q = _open_hand(model, rng)
    q[0], q[1] = x[:3], x[3:]
    return q


# ---------------------------------------------------------------------- wrist placement
def _base_wrist(model: HandModel, camera: PinholeCamera, rng: np.random.Generator,
                tilt_deg: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """A base wrist pose: back of the hand to the camera, fingers up, randomly tilted, centred."""
    tilt = rotation_from_vector(np.radians(rng.uniform(-tilt_deg, tilt_deg, size=3)))
    R = tilt @ BASE_VIEW_ROTATION
    depth = rng.uniform(0.34, 0.46) * camera.fx / 620.0
    centre_hand = np.array([0.09, 0.0, -0.005])  # about the middle of an open hand in Rc
    target = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.02), depth])
    return R, target - R @ centre_hand


def _keep_in_view(model: HandModel, camera: PinholeCamera, R: np.ndarray, t: np.ndarray,
                  q: np.ndarray, margin_px: float = 12.0) -> np.ndarray:
    """Shift every translation by one constant so that all points project inside the image.

    First centre the sequence's projected bounding box, then push the hand away from the camera in
    10 % steps while any point is outside the margin. Returns the new translations (N, 3).
    """
    t = np.array(t, dtype=float)
    for _ in range(25):
        fingers, markers = hand_points_camera(model, R, t, q)
        pts = np.concatenate([fingers.reshape(len(t), -1, 3), markers], axis=1)
        uv = camera.project(pts)
        if np.all(pts[..., 2] > 0.05) and np.all(camera.in_image(uv, margin_px)):
            return t
        lo, hi = np.nanmin(uv.reshape(-1, 2), 0), np.nanmax(uv.reshape(-1, 2), 0)
        centre_px = (lo + hi) / 2
        z = float(np.median(pts[..., 2]))
        shift = np.array([(camera.cx - centre_px[0]) * z / camera.fx,
                          (camera.cy - centre_px[1]) * z / camera.fy, 0.0])
        t = t + shift
        fingers, markers = hand_points_camera(model, R, t, q)
        pts = np.concatenate([fingers.reshape(len(t), -1, 3), markers], axis=1)
        if np.all(camera.in_image(camera.project(pts), margin_px)):
            return t
        # Push away along the line of sight of the sequence's mean position.
        mean = t.mean(axis=0)
        t = t + 0.1 * mean
    raise HandPostureError("cannot keep the hand in view of this camera; use a wider field of view "
                           "or a larger image")


# ---------------------------------------------------------------------- kinds
def _fist_sequence(model, camera, t_s, rng):
    n = len(t_s)
    period = _cycle_period(t_s[-1] + 1.0 / max(n, 1), 3.0, 1.5) if n > 1 else 3.0
    q_open, q_fist = _open_hand(model, rng), _fist(model, rng)
    lag = np.array([0.0, 0.06, 0.03, 0.0, -0.03]) * period  # little leads, index follows
    s = _raised_cosine(t_s[:, None] + lag[None, :], period)  # (N, 5)
    q = q_open + s[..., None] * (q_fist - q_open)
    R0, t0 = _base_wrist(model, camera, rng)
    drift = _smooth_noise(rng, t_s, (3,), 2.5 * period)
    R = rotation_from_vector(np.radians(8.0) * drift) @ R0
    t = t0 + 0.01 * _smooth_noise(rng, t_s, (3,), 2.5 * period)
    return R, t, q


def _pinch_sequence(model, camera, t_s, rng):
    n = len(t_s)
    period = _cycle_period(t_s[-1] + 1.0 / max(n, 1), 2.5, 1.5) if n > 1 else 2.5
    q_pinch = pinch_angles(model, rng)
    q_open = _open_hand(model, rng)
    q_open[2:] = q_pinch[2:]
    s = _raised_cosine(t_s, period, phase_s=0.0)[:, None, None]
    q = q_open + s * (q_pinch - q_open)
    R0, t0 = _base_wrist(model, camera, rng)
    # Turn the hand a little about X so the thumb-index gap is seen from the side.
    R0 = R0 @ rotation_from_vector(np.array([np.radians(rng.uniform(40.0, 60.0)), 0.0, 0.0]))
    drift = _smooth_noise(rng, t_s, (3,), 2.5 * period)
    R = rotation_from_vector(np.radians(6.0) * drift) @ R0
    t = t0 + 0.008 * _smooth_noise(rng, t_s, (3,), 2.5 * period)
    return R, t, q


def middle_finger_axis_hand(model: HandModel, angles_rad: np.ndarray) -> np.ndarray:
    """Unit direction, in the hand frame, from the wrist centre C to the middle finger's knuckle O."""
    o = hand_points_hand(model, np.asarray(angles_rad, float))[..., 2, 0, :]
    return o / np.linalg.norm(o, axis=-1, keepdims=True)


def _wave_sequence(model, camera, t_s, rng):
    n = len(t_s)
    period = _cycle_period(t_s[-1] + 1.0 / max(n, 1), 3.0, 1.5) if n > 1 else 3.0
    lo, hi = _limits(model)
    q0 = _open_hand(model, rng)
    wiggle = _smooth_noise(rng, t_s, (5,), period)
    q = np.repeat(q0[None], n, axis=0)
    q[:, :, 1:] = q[:, :, 1:] + np.radians(6.0) * (0.5 + 0.5 * wiggle)[..., None]
    q = np.clip(q, lo, hi)
    q[:, 2, 0] = q0[2, 0]  # the middle finger's abduction fixes the axis: keep it constant
    axis_h = middle_finger_axis_hand(model, q0)
    amplitude = np.radians(rng.uniform(60.0, 80.0))
    theta = amplitude * np.sin(2.0 * np.pi * t_s / period + rng.uniform(-0.3, 0.3))
    R0, t0 = _base_wrist(model, camera, rng, tilt_deg=15.0)
    R = R0 @ rotation_from_vector(theta[:, None] * axis_h[None, :])
    t = np.repeat(t0[None], n, axis=0)
    return R, t, q


def _wander_sequence(model, camera, t_s, rng):
    lo, hi = _limits(model)
    mid = (lo + hi) / 2
    # Fingers: abduction about rest; flexion mostly open (2 % to 54 % of the range), so tips are
    # seen most of the time and hidden now and then (seen from the back, a bent finger hides its tip).
    centre = mid.copy()
    centre[:, 0] = model.rest_rad[:, 0]
    reach = np.minimum(centre - lo, hi - centre) * 0.85
    centre[:, 1:] = lo[:, 1:] + 0.28 * (hi - lo)[:, 1:]
    reach[:, 1:] = 0.26 * (hi - lo)[:, 1:]
    q = centre + reach * _smooth_noise(rng, t_s, (5, 3), 1.2)
    R0, t0 = _base_wrist(model, camera, rng, tilt_deg=10.0)
    w = np.radians(35.0) * _smooth_noise(rng, t_s, (3,), 2.0)
    R = rotation_from_vector(w) @ R0
    t = t0 + np.array([0.05, 0.04, 0.06]) * _smooth_noise(rng, t_s, (3,), 2.5)
    return R, t, _clip_angles(model, q)


_KINDS = {"fist": _fist_sequence, "pinch": _pinch_sequence, "wave": _wave_sequence,
          "wander": _wander_sequence}


def make_sequence(kind: str, model: HandModel, camera: PinholeCamera, frames: int, seed: int = 0,
                  fps: float = 30.0) -> Sequence:
    """A seeded, smooth motion of ``frames`` frames kept in view of ``camera``.

    Parameters
    ----------
    kind:
        One of :data:`SEQUENCE_KINDS`.
    model, camera:
        The hand model (lengths, limits) and the camera that must see the hand.
    frames:
        Number of frames, >= 1.
    seed:
        Seed of every random choice; the same seed gives the same sequence.
    fps:
        Frames per second (motion speeds are in seconds, so a higher rate samples the same motion
        more finely).

    Raises
    ------
    HandPostureError
        For an unknown kind, a non-positive frame count or frame rate.
    """
    if kind not in _KINDS:
        raise HandPostureError(f"unknown sequence kind '{kind}'; choose one of {', '.join(SEQUENCE_KINDS)}")
    if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or frames < 1:
        raise HandPostureError(f"the number of frames must be a positive integer, got {frames!r}")
    if not (isinstance(fps, int | float) and np.isfinite(fps) and fps > 0):
        raise HandPostureError(f"fps must be a positive number, got {fps!r}")
    rng = np.random.default_rng([int(seed), SEQUENCE_KINDS.index(kind)])
    t_s = np.arange(int(frames)) / float(fps)
    R, t, q = _KINDS[kind](model, camera, t_s, rng)
    q = _clip_angles(model, q)
    t = _keep_in_view(model, camera, R, t, q)
    return Sequence(kind, float(fps), R, t, q)


__all__ = ["SEQUENCE_KINDS", "Sequence", "make_sequence", "pinch_angles", "rotation_from_vector",
           "middle_finger_axis_hand", "BASE_VIEW_ROTATION"]
