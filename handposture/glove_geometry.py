"""The pieces the synthetic glove is drawn from, in 3-D: capsule pieces, the palm slab, a ray test.

- **Capsule pieces.** Phalanges 1 to 3 of each finger (the last one shortened so that it stops where
  the fingertip sphere begins) are cut into ``n = ceil(length / step)`` equal pieces; piece ``j`` of a
  phalanx from ``A0`` to ``B0`` runs from ``A0 + (B0 - A0) j/n`` to ``A0 + (B0 - A0) (j + 1)/n``.
- **Palm slab.** The convex hull, in the palm plane XZ of the hand frame, of the wrist, the knuckles
  widened by the phalanx radius and two points on the far side, extruded to ``Y = +-h``. Its faces
  are planes ``n . p = d`` with outward normals; a face is turned to the camera (optical centre at
  the origin) when ``d < 0``.
- **Hand frame.** The finger points and the palm slab in the hand frame depend on the finger angles
  alone; :class:`HandFrames` keeps them for the last few angle sets, since a sequence often holds
  the fingers while the wrist moves.
- **Ray test.** The ray ``x = s p`` from the optical centre through a point ``p`` meets the convex
  slab for ``s`` between ``s_enter = max over faces with n . p < 0 of d / (n . p)`` and
  ``s_leave = min over faces with n . p > 0``; the point lies in front of the slab when the ray
  enters it beyond the point (``s_enter > 1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from .camera import PinholeCamera
from .kinematics import hand_points_hand
from .model import HandModel
from .shading import normalize


@dataclass(frozen=True)
class CapsulePieces:
    """Which phalanx each capsule piece belongs to and which part of it it covers.

    Attributes
    ----------
    finger, phalanx:
        (P,) indices: finger ``i`` (thumb to little) and phalanx ``k`` (0 to 2 for phalanges 1 to 3).
    t:
        (P, 2) start and end of the piece as fractions of the phalanx.
    round_ends:
        (P, 2) 1.0 where a piece end is a phalanx end (drawn round), 0.0 at an inner cut (flat).
    """

    finger: np.ndarray
    phalanx: np.ndarray
    t: np.ndarray
    round_ends: np.ndarray

    @staticmethod
    def build(model: HandModel, step_m: float) -> CapsulePieces:
        """Split every phalanx of ``model`` into pieces of about ``step_m``."""
        finger, phalanx, t0, t1 = [], [], [], []
        for i, f in enumerate(model.fingers):
            lengths = list(f.lengths_m[1:3]) + [max(f.lengths_m[3] - model.tip_radius_m
                                                    - model.phalanx_radius_m, 0.0)]
            for k, length in enumerate(lengths):
                n = max(1, int(np.ceil(length / step_m)))
                for j in range(n):
                    finger.append(i)
                    phalanx.append(k)
                    t0.append(j / n)
                    t1.append((j + 1) / n)
        t = np.stack([t0, t1], axis=1)
        round_ends = np.stack([t[:, 0] == 0.0, t[:, 1] == 1.0], axis=1).astype(float)
        return CapsulePieces(np.array(finger), np.array(phalanx), t, round_ends)

    def __len__(self) -> int:
        return len(self.finger)

    def ends(self, fingers_m: np.ndarray, model: HandModel) -> tuple[np.ndarray, np.ndarray]:
        """Ends ``A, B`` (P, 3) of every piece, from the finger points (5, 4, 3) in any frame."""
        ends = fingers_m.copy()
        seg = fingers_m[:, 3] - fingers_m[:, 2]
        seg_len = np.linalg.norm(seg, axis=-1, keepdims=True)
        cut = np.maximum(seg_len - model.tip_radius_m - model.phalanx_radius_m, 0.0)
        ends[:, 3] = fingers_m[:, 2] + seg / np.maximum(seg_len, 1e-12) * cut
        a0 = ends[self.finger, self.phalanx]
        b0 = ends[self.finger, self.phalanx + 1]
        return a0 + (b0 - a0) * self.t[:, :1], a0 + (b0 - a0) * self.t[:, 1:]


@dataclass(frozen=True)
class PalmSlab:
    """The palm slab: vertices, faces and outward face planes ``n . p = d``.

    Attributes
    ----------
    vertices_m:
        (2m, 3): the m hull vertices on the back face (Y = -h), then the same on the front face.
    faces:
        Vertex index arrays: back face, front face, then one quad per hull edge.
    normals:
        (F, 3) outward unit normals.
    offsets_m:
        (F,) plane offsets ``d``.
    """

    vertices_m: np.ndarray
    faces: list
    normals: np.ndarray
    offsets_m: np.ndarray

    @staticmethod
    def in_hand(model: HandModel, points_hand_m: np.ndarray, half_thickness_m: float) -> PalmSlab:
        """The slab in the hand frame, from the finger points (5, 4, 3) in the hand frame."""
        r, h = model.phalanx_radius_m, half_thickness_m
        o = points_hand_m[:, 0, :]  # knuckles, (5, 3)
        z_hi = max(float(o[1, 2]) + r, float(o[0, 2]))
        z_lo = float(o[4, 2]) - r
        xz = np.empty((11, 2), np.float32)
        xz[0] = o[0, [0, 2]]
        xz[1:9:2] = o[1:, [0, 2]] + [0.0, r]
        xz[2:9:2] = o[1:, [0, 2]] - [0.0, r]
        xz[9] = (-0.01, 0.55 * z_hi)
        xz[10] = (-0.01, 0.8 * z_lo)
        hull = cv2.convexHull(xz).reshape(-1, 2).astype(float)
        m = len(hull)
        vertices = np.empty((2 * m, 3))
        vertices[:m, 0], vertices[:m, 1], vertices[:m, 2] = hull[:, 0], -h, hull[:, 1]
        vertices[m:, 0], vertices[m:, 1], vertices[m:, 2] = hull[:, 0], h, hull[:, 1]
        k = np.arange(m)
        k1 = (k + 1) % m
        faces = [k, k + m] + list(np.stack([k, k1, k1 + m, k + m], axis=1))
        e = hull[k1] - hull
        n2 = normalize(np.stack([e[:, 1], -e[:, 0]], axis=1))
        n2 *= np.where(np.sum(n2 * (hull - hull.mean(axis=0)), axis=1) < 0, -1.0, 1.0)[:, None]
        normals = np.zeros((m + 2, 3))
        normals[0, 1], normals[1, 1] = -1.0, 1.0
        normals[2:, 0], normals[2:, 2] = n2[:, 0], n2[:, 1]
        offsets = np.concatenate([[h, h], np.sum(n2 * hull, axis=1)])
        return PalmSlab(vertices, faces, normals, offsets)

    def moved(self, rotation: np.ndarray, translation_m: np.ndarray) -> PalmSlab:
        """The slab moved by ``p' = R p + t``: normals ``R n``, offsets ``d + (R n) . t``."""
        normals = self.normals @ rotation.T
        offsets = self.offsets_m + normals @ translation_m
        return PalmSlab(self.vertices_m @ rotation.T + translation_m, self.faces, normals, offsets)

    def faces_to_origin(self) -> np.ndarray:
        """(F,) bool: faces turned towards the origin (the optical centre), ``d < 0``."""
        return self.offsets_m < 0

    def in_front(self, points_m: np.ndarray, visible_face: np.ndarray) -> np.ndarray:
        """(N,) bool: the ray from the origin to each point meets the slab after the point (or misses
        it and the point is outside a visible face plane). The slab is in the camera frame."""
        normals, offsets = self.normals, self.offsets_m
        den = points_m @ normals.T  # (N, F): n . p ; ray x = s p
        with np.errstate(divide="ignore", invalid="ignore"):
            s = offsets[None, :] / den
        enter = np.where(den < 0, s, -np.inf).max(axis=1)
        leave = np.where(den > 0, s, np.inf).min(axis=1)
        parallel_out = np.any((den == 0) & (offsets[None, :] < 0), axis=1)
        hit = (enter < leave) & (leave > 0) & ~parallel_out
        outside_visible = np.any((den - offsets[None, :] > 0) & visible_face[None, :], axis=1)
        return np.where(hit, enter > 1.0, outside_visible)


class HandFrame(NamedTuple):
    """What depends only on the finger angles: the finger points and the palm slab in the hand frame."""

    points_m: np.ndarray  # finger points O, J1, J2, M, hand frame, (5, 4, 3), read-only
    palm: PalmSlab  # the palm slab, hand frame


class HandFrames:
    """The :class:`HandFrame` of finger angles, kept for the last :attr:`KEPT` angle sets.

    A sequence often holds its finger angles while the wrist moves (a grasp demonstration has some 20
    distinct angle sets in over 100 frames). The same angles give the same arrays, so a kept
    :class:`HandFrame` is exactly the one that would be computed again.

    Parameters
    ----------
    model:
        The hand model.
    half_thickness_m:
        Half thickness ``h`` of the palm slab.
    """

    KEPT = 64

    def __init__(self, model: HandModel, half_thickness_m: float):
        self.model = model
        self.half_thickness_m = half_thickness_m
        self._kept: dict[tuple, HandFrame] = {}

    def at(self, angles_rad: np.ndarray) -> HandFrame:
        """The hand frame of the float angles (5, 3), computed unless kept."""
        key = (angles_rad.shape, angles_rad.tobytes())
        hand_frame = self._kept.get(key)
        if hand_frame is None:
            points = hand_points_hand(self.model, angles_rad)
            points.setflags(write=False)
            hand_frame = HandFrame(points, PalmSlab.in_hand(self.model, points, self.half_thickness_m))
            if len(self._kept) >= self.KEPT:
                del self._kept[next(iter(self._kept))]  # the oldest
            self._kept[key] = hand_frame
        return hand_frame


def project_spheres(camera: PinholeCamera, centres_camera_m: np.ndarray, radius_m: np.ndarray,
                    points_camera_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Projected centres ``uv_px`` (N, 2) and radii (N,) of spheres (camera frame, metres), and the
    projections (M, 2) of further points (M, 3).

    The projected radius is the distance between the projections of the centre ``c`` and of the rim
    point ``c + r s``, ``s = (c x Y)/|c x Y|`` perpendicular to the line of sight (so distortion is
    accounted for). Centres, rims and the further points are projected in one call (the projection
    works point by point, so each value is what a call of its own gives); points behind the camera
    give NaN.
    """
    side = normalize(np.cross(centres_camera_m, np.array([0.0, 1.0, 0.0])))
    rims = centres_camera_m + radius_m[..., None] * side
    with np.errstate(invalid="ignore"):
        uv_all = camera.project(np.concatenate([centres_camera_m, rims, points_camera_m]))
    n = len(centres_camera_m)
    uv = uv_all[:n]
    return uv, np.linalg.norm(uv_all[n:2 * n] - uv, axis=-1), uv_all[2 * n:]
