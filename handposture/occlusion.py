"""Occluded fingertips: visibility tests of the paper (3.5) and flexion search for a missing tip.

All tests are in the camera frame, optical centre at the origin, vectorised over leading axes.

The tests (self-occlusion angle, sphere in another sphere's cone, sphere in the dihedron of a
phalanx, sphere behind the palm plate) are written out in :mod:`handposture.occlusion_geometry`;
this module keeps the model that uses them. They stay importable from here.

:func:`infer_occluded` flexes a finger whose tip was not seen from its prediction towards its
flexion limits until these tests hide the tip; the visibility table orders the fingers (seen ones
first, nearest first) so that the occluders are placed before the fingers they hide.

Most unseen tips are already hidden at their prediction (the previous frame's inferred flexion):
:meth:`OcclusionModel.infer` first tests that one candidate on plain floats, test by test with an
early exit, and accepts it only when some test hides it by a margin (:data:`CLEAR_MARGIN`) far above
rounding; otherwise all candidates go through the vectorised tests, so the result is the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinematics import finger_points_hand
from .model import HandModel
from .occlusion_geometry import (
    behind_plate,
    self_occluded,
    self_occlusion_angle,
    sphere_in_cone,
    sphere_in_dihedron,
)

__all__ = ["CLEAR_MARGIN", "OcclusionModel", "OcclusionResult", "behind_plate", "self_occluded",
           "self_occlusion_angle", "sphere_in_cone", "sphere_in_dihedron"]


#: Margin (metres or radians) by which the plain-float test of the prediction must hide the tip for
#: the vectorised search to be skipped: rounding differences between the two are ~1e-16.
CLEAR_MARGIN = 1e-9


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _clear_self(M, J2, alpha: float) -> bool:
    ux, uy, uz = M[0] - J2[0], M[1] - J2[1], M[2] - J2[2]
    cos = (ux * M[0] + uy * M[1] + uz * M[2]) / (math.sqrt(ux * ux + uy * uy + uz * uz)
                                                  * math.sqrt(_dot(M, M)) + 1e-300)
    return math.acos(min(1.0, max(-1.0, cos))) <= alpha - CLEAR_MARGIN


def _clear_cone(c, dc: float, own: float, cn, r_near: float) -> bool:
    dn = math.sqrt(_dot(cn, cn))
    if not dc > dn + CLEAR_MARGIN:
        return False
    gamma = math.acos(min(1.0, max(-1.0, _dot(c, cn) / (dc * dn + 1e-300))))
    half = math.asin(min(1.0, max(0.0, r_near / max(dn, 1e-12))))
    return gamma + own <= half - CLEAR_MARGIN


def _clear_dihedron(c, r: float, a, b, rc: float) -> bool:
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = max(math.sqrt(abx * abx + aby * aby + abz * abz), 1e-12)
    u = (abx / length, aby / length, abz / length)
    a_par, b_par, c_par = _dot(a, u), _dot(b, u), _dot(c, u)
    P = (a[0] - a_par * u[0], a[1] - a_par * u[1], a[2] - a_par * u[2])
    D = math.sqrt(_dot(P, P))
    if not D > rc + CLEAR_MARGIN:
        return False
    C = (c[0] - c_par * u[0], c[1] - c_par * u[1], c[2] - c_par * u[2])
    rho = math.sqrt(_dot(C, C))
    if not rho - r > D + CLEAR_MARGIN:
        return False
    scale = rho / max(D, 1e-12)
    if not (c_par - r >= min(a_par, b_par) * scale + CLEAR_MARGIN
            and c_par + r <= max(a_par, b_par) * scale - CLEAR_MARGIN):
        return False
    gamma = math.acos(min(1.0, max(-1.0, _dot(C, P) / (rho * D + 1e-300))))
    beta = math.asin(min(1.0, max(0.0, rc / max(D, 1e-12))))
    own = math.asin(min(1.0, max(0.0, r / max(rho, 1e-12))))
    return gamma + own <= beta - CLEAR_MARGIN


def _clear_plate(c, r: float, P) -> bool:
    """Plain-float :func:`behind_plate` of one sphere, True only when clear by the margin."""
    e1 = (P[1][0] - P[0][0], P[1][1] - P[0][1], P[1][2] - P[0][2])
    e2 = (P[2][0] - P[0][0], P[2][1] - P[0][1], P[2][2] - P[0][2])
    n = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
    norm = math.sqrt(_dot(n, n))
    if norm == 0.0:
        return False
    n = (n[0] / norm, n[1] / norm, n[2] / norm)
    denom, offset = _dot(c, n), _dot(P[0], n)
    if not abs(denom - offset) > r + CLEAR_MARGIN or abs(denom) < 1e-300:
        return False
    s = offset / denom
    if not CLEAR_MARGIN < s < 1.0 - CLEAR_MARGIN:
        return False
    X = (s * c[0], s * c[1], s * c[2])
    sign = 0.0
    for i in range(len(P)):
        Pi, Pj = P[i], P[(i + 1) % len(P)]
        E = (Pj[0] - Pi[0], Pj[1] - Pi[1], Pj[2] - Pi[2])
        m = (n[1] * E[2] - n[2] * E[1], n[2] * E[0] - n[0] * E[2], n[0] * E[1] - n[1] * E[0])
        side = _dot(X, m) - _dot(Pi, m)
        if sign == 0.0:
            sign = 1.0 if side > 0 else -1.0
        if not side * sign > CLEAR_MARGIN:
            return False
    return True


def _finger_points_camera(f, q, R, t):
    """Plain-float :func:`finger_points_hand` of one posture, then ``R p + t``: four 3-tuples."""
    d0, d1, d2, d3 = (float(v) for v in f.lengths_m)
    q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
    q3 = float(f.coupling) * q2
    if f.is_thumb:
        c1, s1 = math.cos(q1), math.sin(q1)
        a2 = d1 + d2 * math.cos(q2)
        a3 = a2 + d3 * math.cos(q2 + q3)
        b2 = d2 * math.sin(q2)
        b3 = b2 + d3 * math.sin(q2 + q3)
        local = [(d0, 0.0, 0.0)] + [(d0 + a * c1, a * s1, -b) for a, b in ((d1, 0.0), (a2, b2), (a3, b3))]
    else:
        local, x, y, phi = [(d0, 0.0, 0.0)], d0, 0.0, q1
        for d, dphi in ((d1, 0.0), (d2, q2), (d3, q3)):
            phi = phi + dphi
            x, y = x + d * math.cos(phi), y + d * math.sin(phi)
            local.append((x, y, 0.0))
    c, s = math.cos(q0), math.sin(q0)
    out = []
    for x, y, z in local:
        h = (c * x + s * z, y, -s * x + c * z)
        out.append(tuple(R[i][0] * h[0] + R[i][1] * h[1] + R[i][2] * h[2] + t[i] for i in range(3)))
    return out


def _clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``numpy.clip`` for floats (the same values, NaN kept) without its Python-level overhead."""
    return np.minimum(np.maximum(x, lo), hi)


def _behind_plate_xyz(cx: np.ndarray, cy: np.ndarray, cz: np.ndarray, radius_m: float,
                      corners_m: np.ndarray) -> np.ndarray:
    """:func:`behind_plate` of centres given as coordinate arrays; the plate's normal, offset and
    edge normals on plain floats (computed as there), the centres' part as arrays."""
    P = np.asarray(corners_m, float).tolist()
    e1 = [P[1][j] - P[0][j] for j in range(3)]
    e2 = [P[2][j] - P[0][j] for j in range(3)]
    n = np.array([e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                  e1[0] * e2[1] - e1[1] * e2[0]])
    n = (n / np.linalg.norm(n)).tolist()
    offset = P[0][0] * n[0] + P[0][1] * n[1] + P[0][2] * n[2]
    denom = cx * n[0] + cy * n[1] + cz * n[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = offset / denom
    Xx, Xy, Xz = s * cx, s * cy, s * cz
    inside = None
    sign = None
    for i in range(len(P)):
        Pi, Pj = P[i], P[(i + 1) % len(P)]
        E = [Pj[j] - Pi[j] for j in range(3)]
        m = (n[1] * E[2] - n[2] * E[1], n[2] * E[0] - n[0] * E[2], n[0] * E[1] - n[1] * E[0])
        side = (Xx * m[0] + Xy * m[1] + Xz * m[2]) - (Pi[0] * m[0] + Pi[1] * m[1] + Pi[2] * m[2])
        if sign is None:
            sign = np.sign(side)
        ok = side * sign >= 0
        inside = ok if inside is None else inside & ok
    dist_plane = np.abs(denom - offset)
    return np.isfinite(s) & (s > 0) & (s < 1) & inside & (dist_plane > radius_m)


@dataclass(frozen=True)
class OcclusionResult:
    """Angles ``(q0, q1, q2)`` of an unseen finger, and whether the model hides its tip there."""

    q_rad: np.ndarray
    hidden: bool
    flexion_step: float


class OcclusionModel:
    """Visibility table and flexion search for fingers whose tip was not seen."""

    def __init__(self, model: HandModel, steps: int = 24):
        self.model = model
        self.steps = int(steps)
        self.tip_r = model.tip_radius_m
        self.cyl_r = model.phalanx_radius_m
        self.alpha = self_occlusion_angle(self.tip_r, self.cyl_r)
        self._fractions = np.linspace(0.0, 1.0, self.steps + 1)
        self._upper = [f.upper_rad[1:] for f in model.fingers]  # flexion upper limits

    @staticmethod
    def visibility_order(tips_camera_m: np.ndarray, seen: np.ndarray) -> list[int]:
        """Fingers ordered seen first, then unseen; each group nearest the camera first."""
        depth = np.linalg.norm(np.asarray(tips_camera_m), axis=-1)
        seen = np.asarray(seen, bool)
        return sorted(range(len(seen)), key=lambda i: (not seen[i], depth[i]))

    def palm_plate(self, points_camera_m: np.ndarray, rotation: np.ndarray,
                   translation_m: np.ndarray) -> np.ndarray:
        """Palm plate corners in the camera frame: wrist sides, index and little knuckles widened."""
        w = self.cyl_r
        O_index, O_little = points_camera_m[1, 0], points_camera_m[4, 0]
        z = rotation[:, 2]
        C = translation_m
        return np.stack([C + 2 * w * z, O_index + w * z, O_little - w * z, C - 2 * w * z])

    def hidden(self, finger: int, joints_camera_m: np.ndarray, points_camera_m: np.ndarray,
               plate_m: np.ndarray) -> np.ndarray:
        """Whether the tip of ``finger`` at candidate joints (K, 4, 3) is hidden by the hand.

        ``points_camera_m`` (5, 4, 3) gives the other fingers' current points (row ``finger`` is
        ignored). The tests of :func:`self_occluded`, :func:`sphere_in_cone`,
        :func:`sphere_in_dihedron` and :func:`behind_plate`, with the same operations in the same
        order, on coordinate arrays (x, y, z apart: sums over a last axis of three are slow in
        NumPy), and the other fingers' phalanx axes computed once rather than per candidate.
        """
        r, rc = self.tip_r, self.cyl_r
        J = joints_camera_m.transpose(2, 0, 1)  # (3, K, 4)
        Mx, My, Mz = J[0, :, 3], J[1, :, 3], J[2, :, 3]
        norm_M = np.sqrt(Mx * Mx + My * My + Mz * Mz)
        # Self-occlusion angle.
        if self.alpha > 0.0:
            ux, uy, uz = Mx - J[0, :, 2], My - J[1, :, 2], Mz - J[2, :, 2]
            cos = (ux * Mx + uy * My + uz * Mz) / (np.sqrt(ux * ux + uy * uy + uz * uz) * norm_M + 1e-300)
            out = np.arccos(_clip(cos, -1.0, 1.0)) <= self.alpha
        else:
            out = np.zeros(len(Mx), bool)
        others = [k for k in range(5) if k != finger]
        Pt = points_camera_m[others].transpose(2, 0, 1)  # (3, 4, 4): xyz, finger, point
        out |= _in_other_tip_cones(Mx, My, Mz, norm_M, Pt, r)
        out |= _behind_phalanges(J, Pt, r, rc)
        out |= _behind_plate_xyz(Mx, My, Mz, r, plate_m)
        return out

    def clearly_hidden(self, finger: int, q_rad: np.ndarray, rotation: np.ndarray,
                       translation_m: np.ndarray, points_camera_m: np.ndarray) -> bool:
        """Whether :meth:`hidden` hides ``finger``'s tip at ``q_rad`` by more than :data:`CLEAR_MARGIN`.

        The same tests on plain floats, stopping at the first that hides the tip. False means
        "not clearly hidden" (let the vectorised tests decide).
        """
        R = rotation.tolist()
        t = translation_m.tolist()
        joints = _finger_points_camera(self.model.fingers[finger], q_rad, R, t)
        M = joints[3]
        r, rc = self.tip_r, self.cyl_r
        if self.alpha > 0.0 and _clear_self(M, joints[2], self.alpha):
            return True
        pts = points_camera_m.tolist()
        z = (R[0][2], R[1][2], R[2][2])
        w = rc
        O_i, O_l = pts[1][0], pts[4][0]
        plate = [tuple(t[j] + 2 * w * z[j] for j in range(3)), tuple(O_i[j] + w * z[j] for j in range(3)),
                 tuple(O_l[j] - w * z[j] for j in range(3)), tuple(t[j] - 2 * w * z[j] for j in range(3))]
        if _clear_plate(M, r, plate):
            return True
        dc = math.sqrt(_dot(M, M))
        own = math.asin(min(1.0, max(0.0, r / max(dc, 1e-12))))
        others = [k for k in range(5) if k != finger]
        if any(_clear_cone(M, dc, own, pts[k][3], r) for k in others):
            return True
        if any(_clear_dihedron(M, r, pts[k][i], pts[k][i + 1], rc) for k in others for i in range(3)):
            return True
        return any(_clear_dihedron(M, r, joints[i], joints[i + 1], rc) for i in range(2))

    def infer(self, finger: int, predicted_rad: np.ndarray, rotation: np.ndarray, translation_m: np.ndarray,
              points_camera_m: np.ndarray) -> OcclusionResult:
        """Flex ``finger`` from its prediction until its tip is hidden (first step that hides it).

        Flexion ``(q1, q2)`` moves by fractions ``s`` in [0, 1] of the way to the upper limits. If
        no step hides the tip, the prediction is kept and ``hidden`` is False.
        """
        f = self.model.fingers[finger]
        q = np.asarray(predicted_rad, float)
        if self.clearly_hidden(finger, q, rotation, translation_m, points_camera_m):
            return OcclusionResult(q.copy(), True, 0.0)
        s = self._fractions
        cand = np.repeat(q[None, :], s.size, axis=0)
        cand[:, 1:] = q[1:] + s[:, None] * (self._upper[finger] - q[1:])
        joints = finger_points_hand(f, cand) @ rotation.T + translation_m
        plate = self.palm_plate(points_camera_m, rotation, translation_m)
        hid = self.hidden(finger, joints, points_camera_m, plate)
        if not np.any(hid):
            return OcclusionResult(q, False, 0.0)
        k = int(np.argmax(hid))
        return OcclusionResult(cand[k], True, float(s[k]))


def _in_other_tip_cones(Mx, My, Mz, norm_M, Pt, r: float) -> np.ndarray:
    """(K,) :func:`sphere_in_cone` of the candidate tips ``M`` (K,) against the other four tips of
    ``Pt`` (3, 4, 4): farther than the tip and within its cone less the own angular radius."""
    Tx, Ty, Tz = Pt[0, :, 3], Pt[1, :, 3], Pt[2, :, 3]
    dn = np.sqrt(Tx * Tx + Ty * Ty + Tz * Tz)
    dc = norm_M[:, None]
    cos = (Mx[:, None] * Tx + My[:, None] * Ty + Mz[:, None] * Tz) / (dc * dn + 1e-300)
    gamma = np.arccos(_clip(cos, -1.0, 1.0))
    half = np.arcsin(_clip(r / np.maximum(dn, 1e-12), 0.0, 1.0))
    own = np.arcsin(_clip(r / np.maximum(dc, 1e-12), 0.0, 1.0))
    return np.any((dc > dn) & (gamma + own <= half), axis=1)


def _behind_phalanges(J, Pt, r: float, rc: float) -> np.ndarray:
    """(K,) :func:`sphere_in_dihedron` of the candidate tips (last point of ``J`` (3, K, 4)) against
    the other fingers' 12 phalanges (axes of ``Pt`` (3, 4, 4), once) and the own first two, (K, 14)."""
    Mx, My, Mz = J[0, :, 3], J[1, :, 3], J[2, :, 3]
    K = len(Mx)
    a = np.concatenate([np.broadcast_to(Pt[:, None, :, :3].reshape(3, 1, 12), (3, K, 12)), J[:, :, :2]],
                       axis=2)
    b = np.concatenate([np.broadcast_to(Pt[:, None, :, 1:].reshape(3, 1, 12), (3, K, 12)), J[:, :, 1:3]],
                       axis=2)
    ax, ay, az = a
    bx, by, bz = b
    abx, aby, abz = bx - ax, by - ay, bz - az
    length = np.maximum(np.sqrt(abx * abx + aby * aby + abz * abz), 1e-12)
    ux, uy, uz = abx / length, aby / length, abz / length
    a_par = ax * ux + ay * uy + az * uz
    b_par = bx * ux + by * uy + bz * uz
    Px, Py, Pz = ax - a_par * ux, ay - a_par * uy, az - a_par * uz
    D = np.sqrt(Px * Px + Py * Py + Pz * Pz)
    cx, cy, cz = Mx[:, None], My[:, None], Mz[:, None]
    c_par = cx * ux + cy * uy + cz * uz
    Cx, Cy, Cz = cx - c_par * ux, cy - c_par * uy, cz - c_par * uz
    rho = np.sqrt(Cx * Cx + Cy * Cy + Cz * Cz)
    cos = (Cx * Px + Cy * Py + Cz * Pz) / (rho * D + 1e-300)
    gamma = np.arccos(_clip(cos, -1.0, 1.0))
    D_safe = np.maximum(D, 1e-12)
    beta = np.arcsin(_clip(rc / D_safe, 0.0, 1.0))
    own = np.arcsin(_clip(r / np.maximum(rho, 1e-12), 0.0, 1.0))
    scale = rho / D_safe
    lo = np.minimum(a_par, b_par) * scale
    hi = np.maximum(a_par, b_par) * scale
    behind = (D > rc) & (gamma + own <= beta) & (rho - r > D)
    return np.any(behind & (c_par - r >= lo) & (c_par + r <= hi), axis=1)
