"""Wrist pose from the three palm dots (DeMenthon and Davis 1990, orthoperspective), refined exactly.

Orthoperspective approximation
------------------------------
Let ``M_0, M_1, M_2`` be the markers in the hand frame and ``m_i`` their undistorted normalised image
points. Turn the camera about its centre by ``R_v`` so that the line of sight of ``m_0`` becomes the
optical axis, and re-project: ``m_i' = pi(R_v (m_i, 1))``, so that ``m_0' = 0``. Under scaled
orthographic projection about ``M_0`` in this turned camera,

.. math::

    m_i' = s \\, [r_1; r_2] (M_i - M_0), \\qquad i = 1, 2,

with ``r_1, r_2`` the first two rows of the turned rotation and ``s = 1 / Z_0``. With ``a = M_1 - M_0``,
``b = M_2 - M_0`` and ``n`` the unit normal of their plane, write ``I = s r_1 = I_0 + \\lambda n`` and
``J = s r_2 = J_0 + \\mu n`` where ``I_0, J_0`` are the in-plane solutions of ``I.a = x_1', I.b = x_2'``
(likewise ``J``). ``|I| = |J|`` and ``I.J = 0`` give

.. math::

    (\\lambda + i \\mu)^2 = |J_0|^2 - |I_0|^2 - 2 i\\, I_0 . J_0,

whose two square roots are the two (mirror) solutions. Then ``s = |I|``, ``r_3 = r_1 \\times r_2``,
``Z_0 = 1 / s``, and back in the camera frame ``R = R_v^T R'``, ``t = R_v^T ((0, 0, Z_0) - R' M_0)``.

Exact refinement
----------------
Each approximate pose is refined by Newton steps on the six equations ``pi(R M_i + t) = m_i``
(six unknowns: a rotation increment ``R <- exp([w]_x) R`` and ``t``), with
``d p / d w = -[R M]_x``, ``d p / d t = I`` and ``d pi / d p = [[1/z, 0, -x/z^2], [0, 1/z, -y/z^2]]``.
The refined poses are exact perspective solutions (those of ``cv2.solveP3P`` nearest the
approximations), so the pose is right at short range too.

Choosing
--------
Between the solutions: the one whose rotation is nearest the previous (predicted) orientation, or,
without history, the one under which the seen fingertips' lines of sight pass nearest positions the
fingers can reach (:func:`tip_consistency`).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from . import so3
from .camera import PinholeCamera
from .errors import TrackingError
from .kinematics import finger_points_hand
from .model import HandModel
from .posture import WristPose


@dataclass(frozen=True)
class PalmPoseSolution:
    """One solution of the palm's three-point pose.

    Attributes
    ----------
    pose:
        The refined (exact perspective) wrist pose.
    approximate:
        The orthoperspective pose it was refined from.
    residual_px:
        RMS reprojection error of the three markers under ``pose``, pixels (0 for exact solutions).
    """

    pose: WristPose
    approximate: WristPose
    residual_px: float


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _align_to_axis(d) -> np.ndarray:
    """Rotation ``R_v`` with ``R_v d / |d| = (0, 0, 1)`` (the smallest such rotation, Rodrigues)."""
    n = math.sqrt(_dot(d, d))
    dx, dy, dz = d[0] / n, d[1] / n, d[2] / n
    # axis = d x z = (dy, -dx, 0), sin = |axis|, cos = dz
    s = math.hypot(dx, dy)
    if s < 1e-15:
        return np.eye(3) if dz > 0 else np.diag([1.0, -1.0, -1.0])
    K = so3.skew((dy / s, -dx / s, 0.0))
    return np.eye(3) + s * K + (1.0 - dz) * (K @ K)


def orthoperspective_poses(markers_hand_m: np.ndarray, xy_normalized: np.ndarray) -> list[WristPose]:
    """The two orthoperspective poses (DeMenthon and Davis 1990) of three points.

    Parameters
    ----------
    markers_hand_m:
        Shape (3, 3), model points in the hand frame (rows ``M_0, M_1, M_2``).
    xy_normalized:
        Shape (3, 2), their undistorted normalised image coordinates.

    Returns
    -------
    list of WristPose
        The two mirror solutions (equal when the triangle is seen face on).
    """
    R_list, t_list = _orthoperspective(np.asarray(markers_hand_m, float), np.asarray(xy_normalized, float))
    return [WristPose(R, t) for R, t in zip(R_list, t_list, strict=True)]


def _orthoperspective(M: np.ndarray, m: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    rays = np.ones((3, 3))
    rays[:, :2] = m
    Rv = _align_to_axis(rays[0].tolist())
    turned = (rays @ Rv.T).tolist()
    if any(z <= 0 for _, _, z in turned):
        raise TrackingError("palm dots are too far apart in the image for a three-point pose")
    u0, v0 = turned[0][0] / turned[0][2], turned[0][1] / turned[0][2]
    mp = [(x / z - u0, y / z - v0) for x, y, z in turned]  # m_i', so that m_0' = 0
    a = (M[1] - M[0]).tolist()
    b = (M[2] - M[0]).tolist()
    n = _cross(a, b)
    n_norm = math.sqrt(_dot(n, n))
    if n_norm < 1e-12:
        raise TrackingError("palm markers are collinear; the hand model's palm.markers must form a triangle")
    n = (n[0] / n_norm, n[1] / n_norm, n[2] / n_norm)
    # In-plane solutions: I0 = alpha a + beta b with I0.a = x1, I0.b = x2 (Gram system).
    gaa, gab, gbb = _dot(a, a), _dot(a, b), _dot(b, b)
    det = gaa * gbb - gab * gab

    def in_plane(v1: float, v2: float):
        al = (gbb * v1 - gab * v2) / det
        be = (gaa * v2 - gab * v1) / det
        return (al * a[0] + be * b[0], al * a[1] + be * b[1], al * a[2] + be * b[2])

    I0 = in_plane(mp[1][0], mp[2][0])
    J0 = in_plane(mp[1][1], mp[2][1])
    root = cmath.sqrt(complex(_dot(J0, J0) - _dot(I0, I0), -2.0 * _dot(I0, J0)))
    R_out, t_out = [], []
    for sign in (1.0, -1.0):
        lam, mu = sign * root.real, sign * root.imag
        I = (I0[0] + lam * n[0], I0[1] + lam * n[1], I0[2] + lam * n[2])
        J = (J0[0] + mu * n[0], J0[1] + mu * n[1], J0[2] + mu * n[2])
        nI, nJ = math.sqrt(_dot(I, I)), math.sqrt(_dot(J, J))
        s = 0.5 * (nI + nJ)
        if s <= 0:
            raise TrackingError("degenerate palm dot image (all three dots at one place)")
        r1 = (I[0] / nI, I[1] / nI, I[2] / nI)
        k = _dot(J, r1)
        r2 = (J[0] - k * r1[0], J[1] - k * r1[1], J[2] - k * r1[2])
        n2 = math.sqrt(_dot(r2, r2))
        r2 = (r2[0] / n2, r2[1] / n2, r2[2] / n2)
        Rt = np.array([r1, r2, _cross(r1, r2)])
        R = Rv.T @ Rt
        t = Rv.T @ (np.array([0.0, 0.0, 1.0 / s]) - Rt @ M[0])
        R_out.append(R)
        t_out.append(t)
    return R_out, t_out


def refine_pose(markers_hand_m: np.ndarray, xy_normalized: np.ndarray, rotation: np.ndarray,
                translation_m: np.ndarray, iterations: int = 8, tol: float = 1e-11
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """Newton refinement of one pose on the exact perspective model (see the module docstring).

    Parameters
    ----------
    markers_hand_m, xy_normalized:
        Shapes (3, 3) and (3, 2).
    rotation, translation_m:
        Starting pose, shapes (3, 3) and (3,).

    Returns
    -------
    rotation, translation_m, residual:
        Refined pose and the RMS residual in normalised image units (``inf`` if a point ends up
        behind the camera).
    """
    M = np.asarray(markers_hand_m, float).tolist()
    m = np.asarray(xy_normalized, float).tolist()
    R = np.asarray(rotation, float).tolist()
    t = np.asarray(translation_m, float).tolist()
    # Plain floats: for three points, Python arithmetic beats NumPy's per-call overhead.
    points = list(zip(M, m, strict=True))
    for _ in range(iterations):
        rows, rhs = [], []
        worst = 0.0
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        tx, ty, tz = t
        for (X, Y, Z), (mx, my) in points:
            a = r00 * X + r01 * Y + r02 * Z
            b = r10 * X + r11 * Y + r12 * Z
            c = r20 * X + r21 * Y + r22 * Z
            z = c + tz
            if z <= 1e-9:
                return np.array(R), np.array(t), math.inf
            iz = 1.0 / z
            x, y = (a + tx) * iz, (b + ty) * iz
            ru, rv = x - mx, y - my
            worst = max(worst, abs(ru), abs(rv))
            rows.append([-x * b * iz, (c + x * a) * iz, -b * iz, iz, 0.0, -x * iz])
            rows.append([-(c + y * b) * iz, y * a * iz, a * iz, 0.0, iz, -y * iz])
            rhs += [-ru, -rv]
        if worst < tol:
            break
        try:
            step = np.linalg.solve(np.array(rows), np.array(rhs)).tolist()
        except np.linalg.LinAlgError:
            return np.array(R), np.array(t), math.inf
        R = _rotate(step[0], step[1], step[2], R)
        t = [tx + step[3], ty + step[4], tz + step[5]]
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tx, ty, tz = t
    sq = 0.0
    for (X, Y, Z), (mx, my) in points:
        z = r20 * X + r21 * Y + r22 * Z + tz
        if z <= 0:
            return np.array(R), np.array(t), math.inf
        x = (r00 * X + r01 * Y + r02 * Z + tx) / z
        y = (r10 * X + r11 * Y + r12 * Z + ty) / z
        sq += (x - mx) ** 2 + (y - my) ** 2
    U, _, Vt = np.linalg.svd(np.array(R))
    return U @ Vt, np.array(t), math.sqrt(sq / len(M))


def _rotate(wx: float, wy: float, wz: float, R: list[list[float]]) -> list[list[float]]:
    """``exp([w]_x) R`` by Rodrigues' formula, on lists: the scalar form of :func:`handposture.so3.exp`
    for the Newton loop above, where plain floats beat NumPy's per-call overhead for one 3-vector."""
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-300:
        return R
    kx, ky, kz = wx / angle, wy / angle, wz / angle
    s, c = math.sin(angle), 1.0 - math.cos(angle)
    E = [[1 - c * (ky * ky + kz * kz), -s * kz + c * kx * ky, s * ky + c * kx * kz],
         [s * kz + c * kx * ky, 1 - c * (kx * kx + kz * kz), -s * kx + c * ky * kz],
         [-s * ky + c * kx * kz, s * kx + c * ky * kz, 1 - c * (kx * kx + ky * ky)]]
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    return [[e0 * r00 + e1 * r10 + e2 * r20, e0 * r01 + e1 * r11 + e2 * r21, e0 * r02 + e1 * r12 + e2 * r22]
            for e0, e1, e2 in E]


def palm_pose_solutions(camera: PinholeCamera, markers_hand_m: np.ndarray, palm_uv_px: np.ndarray,
                        previous: WristPose | None = None, jump_deg: float = 5.0) -> list[PalmPoseSolution]:
    """Solutions of the wrist pose from the three palm dots (pixels, (3, 2), model order).

    Without ``previous``: both orthoperspective poses, each refined on the exact perspective model
    (solutions behind the camera are dropped; two that refine to the same pose are kept once).

    With ``previous`` (the predicted pose while tracking): Newton from ``previous`` itself, which
    converges to the solution continuous with the motion. This matters near the degenerate views
    where P3P solutions crowd together: there Newton from an orthoperspective approximation can
    land on a neighbouring solution a degree away. If that refinement fails (diverges, or lands
    more than ``jump_deg`` away), the two approximations are refined as without history, and all
    solutions are returned nearest ``previous`` first.
    """
    uv = np.asarray(palm_uv_px, float)
    if uv.shape != (3, 2) or not np.all(np.isfinite(uv)):
        raise TrackingError("three seen palm dots are needed for the wrist pose")
    M = np.asarray(markers_hand_m, float)
    xy = camera.pixel_to_normalized(uv)
    out: list[PalmPoseSolution] = []

    def add(R0, t0, Ra, ta):
        R, t, res = refine_pose(M, xy, R0, t0)
        if not math.isfinite(res) or t[2] <= 0 or res * camera.fx > 1.0:
            return
        if any(_angle_between(o.pose.rotation, R) < 1e-5 for o in out):
            return
        out.append(PalmPoseSolution(WristPose(R, t), WristPose(Ra, ta), res * camera.fx))

    if previous is not None:
        add(previous.rotation, previous.translation_m, previous.rotation, previous.translation_m)
        if out and _angle_between(previous.rotation, out[0].pose.rotation) <= math.radians(jump_deg):
            return out
    R_list, t_list = _orthoperspective(M, xy)
    for R0, t0 in zip(R_list, t_list, strict=True):
        add(R0, t0, R0, t0)
    if previous is not None:
        out.sort(key=lambda s: _angle_between(previous.rotation, s.pose.rotation))
    if not out:
        raise TrackingError("no wrist pose in front of the camera fits the palm dots")
    return out


def _angle_between(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Geodesic angle (radians) between two rotations: :func:`handposture.so3.angle` as a float."""
    return float(so3.angle(Ra, Rb))


# ---------------------------------------------------------------------- choosing
class ReachSamples:
    """Sampled fingertip positions each finger can reach, in the hand frame (for disambiguation)."""

    def __init__(self, model: HandModel, n: int = 10):
        self.points = []
        for f in model.fingers:
            lo, hi = f.lower_rad, f.upper_rad
            grids = np.meshgrid(*[np.linspace(lo[k], hi[k], n) for k in range(3)], indexing="ij")
            q = np.stack([g.ravel() for g in grids], axis=-1)
            self.points.append(finger_points_hand(f, q)[:, 3, :])
        self.points = np.stack(self.points)  # (5, n^3, 3)
        self.squared_norms = np.einsum("fpk,fpk->fp", self.points, self.points)  # (5, n^3)
        self._subset: tuple[bytes, np.ndarray, np.ndarray] | None = None

    def of(self, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``points`` (S, n^3, 3) and ``squared_norms`` (S, n^3) of the fingers ``seen`` (5,) bool.

        The selection of the last mask is kept: a frame scores all its poses with one mask.
        """
        key = seen.tobytes()
        if self._subset is None or self._subset[0] != key:
            self._subset = (key, self.points[seen], self.squared_norms[seen])
        return self._subset[1], self._subset[2]


def tip_consistency(samples: ReachSamples, camera: PinholeCamera, pose: WristPose,
                    tip_uv_px: np.ndarray, tip_seen: np.ndarray, tip_rays: np.ndarray | None = None) -> float:
    """Sum over seen tips of the distance (m) from the tip's line of sight to the finger's reach.

    The line of sight of tip ``k`` through the optical centre, expressed in the hand frame, is
    compared with the sampled reachable tips of finger ``k``; a wrong wrist pose puts the lines far
    from where the fingers can be. ``tip_rays`` (5, 3), when given, are the tips' lines of sight
    already computed (:meth:`PinholeCamera.lines_of_sight` of ``tip_uv_px``).
    """
    seen = np.asarray(tip_seen, bool)
    if not np.any(seen):
        return 0.0
    d_cam = (camera.lines_of_sight(np.asarray(tip_uv_px, float)[seen]) if tip_rays is None
             else tip_rays[seen])  # (S, 3)
    R, t = pose.rotation, pose.translation_m
    origin = R.T @ (-t)  # optical centre in the hand frame
    d = d_cam @ R  # R^T d for each row
    # With p = s - o (s a sampled tip, o the optical centre) and the unit direction d:
    # along = p.d = s.d - o.d and |perp|^2 = |p|^2 - along^2 = |s|^2 - 2 s.o + |o|^2 - along^2,
    # from one product of the samples with [d, o] (no (S, P, 3) temporaries).
    points, squared_norms = samples.of(seen)
    d_o = np.empty(d.shape + (2,))  # (S, 3, 2): [d, o] for each seen tip
    d_o[..., 0], d_o[..., 1] = d, origin
    sd_so = points @ d_o  # (S, P, 2)
    along = sd_so[..., 0] - (d @ origin)[:, None]
    perp2 = squared_norms - 2.0 * sd_so[..., 1] + float(origin @ origin) - along * along
    dist = np.sqrt(np.maximum(perp2, 0.0)) + np.where(along > 0, 0.0, 1.0)
    return float(np.sum(np.min(dist, axis=1)))


def choose_solution(solutions: list[PalmPoseSolution], previous_rotation: np.ndarray | None = None,
                    tip_scores: list[float] | None = None) -> int:
    """Index of the solution nearest ``previous_rotation``, else with the best tip score, else the first."""
    if previous_rotation is not None and len(solutions) > 1:
        angles = [_angle_between(previous_rotation, s.pose.rotation) for s in solutions]
        return int(np.argmin(angles))
    if tip_scores is not None and len(solutions) > 1:
        return int(np.argmin(tip_scores))
    return 0

