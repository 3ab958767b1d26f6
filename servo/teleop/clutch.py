"""The relative (clutched) master-slave mapping: the hand's motion, not its place, drives the gripper.

Teleoperation consoles engage a clutch: at that moment the operator's hand pose is tied to the
gripper's current pose, and from then on only the hand's motion is applied. With the desired TCP
poses ``(R_i, p_i)`` of the absolute mapping (:mod:`servo.teleop.mapping`: positions already scaled and turned
into the robot's world) and the first tracked sample ``k``, the clutched poses on an anchor
``(R_a, a)`` are

.. math::

    p'_i = a + (p_i - p_k), \\qquad R'_i = (R_i R_k^\\top)\\, R_a,

so sample ``k`` lands exactly on the anchor, displacements keep the mapping's scale and rotation, and
the hand's turns since ``k`` (expressed in the robot's world) turn the anchor. Any recording servoes
from wherever the glove camera stood: only its motion has to fit the robot's workspace.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DesiredTrajectoryError
from .desired import DesiredTrajectory


def clutch_index(desired: DesiredTrajectory) -> int:
    """The sample the clutch engages on: the first one tracked (not bridged or held), else the first."""
    return next((i for i, s in enumerate(desired.sources) if s == "tracked"), 0)


def clutched(desired: DesiredTrajectory, transform_anchor_to_world: np.ndarray) -> DesiredTrajectory:
    """``desired`` with its poses re-anchored (module docstring) on a TCP pose (4, 4)."""
    A = np.asarray(transform_anchor_to_world, dtype=float)
    if A.shape != (4, 4) or not np.all(np.isfinite(A)):
        raise DesiredTrajectoryError("the clutch anchor must be a finite 4x4 TCP pose")
    k = clutch_index(desired)
    positions, rotations = clutch_pose(desired.positions_m, desired.rotations, desired.positions_m[k],
                                       desired.rotations[k], A)
    return DesiredTrajectory(desired.times_s, positions, rotations, desired.apertures_m, desired.sources)


def clutch_pose(position_m: np.ndarray, rotation: np.ndarray, engaged_position_m: np.ndarray,
                engaged_rotation: np.ndarray, transform_anchor_to_world: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``(p_i, R_i)`` ((..., 3), (..., 3, 3)) clutched (module docstring) on the anchor, the
    clutch engaged at ``(p_k, R_k)``: ``(a + (p_i - p_k), R_i R_k^T R_a)``; for a whole trajectory
    (:func:`clutched`) or one live sample at a time."""
    A = np.asarray(transform_anchor_to_world, dtype=float)
    return (A[:3, 3] + (np.asarray(position_m, float) - engaged_position_m),
            np.einsum("...ij,kj,kl->...il", np.asarray(rotation, float), engaged_rotation, A[:3, :3]))


def anchor_pose(arm, xyz_text: str | None = None, option: str = "--anchor") -> np.ndarray:
    """The clutch anchor: the arm's rest TCP pose (4, 4), moved to ``"X,Y,Z"`` (metres, robot world)
    when given.

    Raises
    ------
    DesiredTrajectoryError
        ``xyz_text`` is not three finite numbers (the error names ``option``).
    """
    T = arm.tcp_pose(arm.q_rest).copy()
    if xyz_text is None:
        return T
    try:
        xyz = [float(v) for v in xyz_text.split(",")]
    except ValueError:
        xyz = []
    if len(xyz) != 3 or not all(map(math.isfinite, xyz)):
        raise DesiredTrajectoryError(f"{option} {xyz_text!r}: expected three finite numbers X,Y,Z in metres")
    T[:3, 3] = xyz
    return T
