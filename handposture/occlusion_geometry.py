"""Visibility tests of a fingertip sphere against the hand (section 3.5 of the paper), vectorised.

All tests are in the camera frame, optical centre at the origin, vectorised over leading axes.

Self-occlusion angle
    A tip sphere (radius ``r_s``) ends its distal phalanx, a cylinder of radius ``r_c >= r_s``
    along ``u = M - J2``. Seen from behind the phalanx, the sphere hides behind the cylinder's end
    disk when the angle between the line of sight ``M`` and ``u`` is at most
    ``alpha = arccos(r_s / r_c)`` (the end disk, foreshortened by ``cos``, still covers the sphere's
    radius).
Sphere in another sphere's cone
    Sphere ``(c, r)`` is hidden by a nearer sphere ``(c', r')`` when it lies inside the cone from the
    optical centre tangent to ``(c', r')``: ``angle(c, c') + asin(r / |c|) <= asin(r' / |c'|)`` and
    ``|c| > |c'|``.
Sphere in the dihedron of a phalanx
    The two planes through the optical centre tangent to a phalanx cylinder (axis ``a -> b``,
    radius ``r_c``) contain its direction ``u``. Across ``u``, the axis lies at distance ``D`` from
    the centre and the planes make the half-angle ``beta = asin(r_c / D)`` with it; a sphere whose
    cross-section angle ``gamma`` from the axis satisfies ``gamma + asin(r / rho) <= beta`` (``rho``
    its cross-section distance), that lies behind (``rho - r > D``) and within the phalanx's
    extent along ``u`` scaled by ``rho / D``, is hidden.
Palm
    In addition to the paper's tests, the palm is a plate (the wrist centre and the index and little
    knuckles, widened by the phalanx radius): a sphere whose line of sight crosses it in front of
    the sphere is hidden (tips disappearing behind the palm in a fist).
"""

from __future__ import annotations

import numpy as np


def self_occlusion_angle(tip_radius_m: float, phalanx_radius_m: float) -> float:
    """``arccos(r_s / r_c)``, or 0 when the tip sphere is wider than the phalanx (never self-hidden)."""
    if tip_radius_m >= phalanx_radius_m:
        return 0.0
    return float(np.arccos(tip_radius_m / phalanx_radius_m))


def self_occluded(tip_m: np.ndarray, j2_m: np.ndarray, tip_radius_m: float,
                  phalanx_radius_m: float) -> np.ndarray:
    """Tip hidden behind its own distal phalanx (camera frame points, shapes (..., 3))."""
    alpha = self_occlusion_angle(tip_radius_m, phalanx_radius_m)
    u = np.asarray(tip_m) - np.asarray(j2_m)
    v = np.asarray(tip_m)
    if alpha <= 0.0:
        return np.zeros(np.shape(v)[:-1], bool)
    cos = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1) + 1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0)) <= alpha


def sphere_in_cone(centre_m: np.ndarray, radius_m: float, near_centre_m: np.ndarray,
                   near_radius_m: float) -> np.ndarray:
    """Sphere ``(centre, radius)`` inside the cone of the nearer sphere; broadcast over (..., 3)."""
    c = np.asarray(centre_m, float)
    cn = np.asarray(near_centre_m, float)
    dc, dn = np.linalg.norm(c, axis=-1), np.linalg.norm(cn, axis=-1)
    cos = np.sum(c * cn, -1) / (dc * dn + 1e-300)
    gamma = np.arccos(np.clip(cos, -1.0, 1.0))
    half = np.arcsin(np.clip(near_radius_m / np.maximum(dn, 1e-12), 0.0, 1.0))
    own = np.arcsin(np.clip(radius_m / np.maximum(dc, 1e-12), 0.0, 1.0))
    return (dc > dn) & (gamma + own <= half)


def sphere_in_dihedron(centre_m: np.ndarray, radius_m: float, a_m: np.ndarray, b_m: np.ndarray,
                       cylinder_radius_m: float) -> np.ndarray:
    """Sphere hidden by the phalanx cylinder ``a -> b`` (tangent-plane dihedron test); broadcast."""
    c = np.asarray(centre_m, float)
    a = np.asarray(a_m, float)
    b = np.asarray(b_m, float)
    ab = b - a
    length = np.linalg.norm(ab, axis=-1, keepdims=True)
    u = ab / np.maximum(length, 1e-12)
    a_par = np.sum(a * u, -1)
    b_par = np.sum(b * u, -1)
    P = a - a_par[..., None] * u  # axis point nearest the optical centre, across u
    D = np.linalg.norm(P, axis=-1)
    c_par = np.sum(c * u, -1)
    C = c - c_par[..., None] * u
    rho = np.linalg.norm(C, axis=-1)
    cos = np.sum(C * P, -1) / (rho * D + 1e-300)
    gamma = np.arccos(np.clip(cos, -1.0, 1.0))
    beta = np.arcsin(np.clip(cylinder_radius_m / np.maximum(D, 1e-12), 0.0, 1.0))
    own = np.arcsin(np.clip(radius_m / np.maximum(rho, 1e-12), 0.0, 1.0))
    scale = rho / np.maximum(D, 1e-12)
    lo = np.minimum(a_par, b_par) * scale
    hi = np.maximum(a_par, b_par) * scale
    return ((D > cylinder_radius_m) & (gamma + own <= beta) & (rho - radius_m > D)
            & (c_par - radius_m >= lo) & (c_par + radius_m <= hi))


def behind_plate(centre_m: np.ndarray, radius_m: float, corners_m: np.ndarray) -> np.ndarray:
    """Line of sight to the sphere centre crosses the convex plate ``corners`` (n, 3) in front of it.

    The sphere counts as hidden when its centre's ray meets the plate shrunk by nothing and the
    whole sphere lies beyond the plate's plane.
    """
    c = np.asarray(centre_m, float)
    P = np.asarray(corners_m, float)
    e1, e2 = P[1] - P[0], P[2] - P[0]
    n = np.array([e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                  e1[0] * e2[1] - e1[1] * e2[0]])
    n = n / np.linalg.norm(n)
    denom = c @ n
    offset = float(P[0] @ n)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = offset / denom  # ray point s * c on the plane
    X = s[..., None] * c
    # Side of edge i: (e_i x (X - P_i)) . n = (X - P_i) . (n x e_i), all edges in one product.
    E = np.concatenate([P[1:], P[:1]]) - P  # edges P_{i+1} - P_i
    m = np.stack([n[1] * E[:, 2] - n[2] * E[:, 1], n[2] * E[:, 0] - n[0] * E[:, 2],
                  n[0] * E[:, 1] - n[1] * E[:, 0]], axis=1)  # n x E_i, (k, 3)
    side = X @ m.T - np.sum(P * m, axis=1)  # (..., k)
    sign = np.sign(side[..., :1])
    inside = np.all(side * sign >= 0, axis=-1)
    dist_plane = np.abs(denom - offset)
    return np.isfinite(s) & (s > 0) & (s < 1) & inside & (dist_plane > radius_m)
