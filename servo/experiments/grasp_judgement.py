"""The grasp of a trial: the object, its top grasp, the table guard and the success criteria.

At the closing time of the demonstration the grasp is judged (:func:`judge_grasp`): **success** when
the object lies between the fingers (the half aperture exceeds the object's half width plus its offset
along the closing axis), the TCP is within ``clearance_m`` of the grasp point across the closing axis
(along the approach and sideways), the closing axis is within ``max_axis_deg`` of the object's grasp
axis, and the fingertips stay ``table_clearance_m`` above the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handposture.camera import PinholeCamera
from robots.arm import Arm
from robots.scene import Box, Scene

from ..control.limits import TableLimit
from ..control.simulation import SimulationLog
from .pose_branches import on_other_branch, pose_branches
from .trial_config import TrialConfig


def sample_object(rng: np.random.Generator, config: TrialConfig, table: Box) -> Box:
    """An upright box standing on the table at a random place of the trial region."""
    width = rng.uniform(*config.object_width_m)
    height = rng.uniform(*config.object_height_m)
    top = float(table.center_m[2] + table.size_m[2] / 2)
    centre = np.array([rng.uniform(*config.object_x_m), rng.uniform(*config.object_y_m), top + height / 2])
    return Box(centre, np.array([width, width, height]))


def grasp_pose(obj: Box, table: Box, config: TrialConfig) -> np.ndarray:
    """The top grasp of ``obj``: TCP at its centre (kept clear of the table), approach down, closing
    along the box's ``y`` (TCP axes x = box x, y = -box y, z = -world z; the box's axes are the
    world's turned by its yaw)."""
    top = float(table.center_m[2] + table.size_m[2] / 2)
    lowest = top + config.fingertip_beyond_tcp_m + config.table_clearance_m + 0.01
    G = np.eye(4)
    G[:3, :3] = obj.rotation @ np.diag([1.0, -1.0, -1.0])
    G[:3, 3] = [obj.center_m[0], obj.center_m[1], max(obj.center_m[2], lowest)]
    return G


@dataclass(frozen=True, slots=True)
class GraspJudgement:
    """The grasp at the closing time, measured against the success criteria.

    Attributes
    ----------
    lateral_error_mm, approach_error_mm:
        TCP offset from the grasp point across the closing axis: sideways (grasp x) and along the
        approach (grasp z).
    axis_error_deg:
        Angle between the gripper's closing axis and the object's grasp axis.
    bracket_margin_mm:
        Half aperture minus the object's half width and its offset along the closing axis (negative:
        the object is not between the fingers).
    table_clearance_mm:
        Height of the lowest fingertip over the table top during the approach.
    reason:
        The failed criteria, ``"; "``-separated, or ``None`` when every criterion holds.
    """

    lateral_error_mm: float
    approach_error_mm: float
    axis_error_deg: float
    bracket_margin_mm: float
    table_clearance_mm: float
    reason: str | None

    @property
    def success(self) -> bool:
        """Whether every criterion holds."""
        return self.reason is None

    def measures(self) -> dict[str, float]:
        """The five measures by name (the fields of :class:`~servo.experiments.trial_config.TrialResult`)."""
        return {name: getattr(self, name) for name in ("lateral_error_mm", "approach_error_mm",
                                                       "axis_error_deg", "bracket_margin_mm",
                                                       "table_clearance_mm")}


def judge_grasp(log: SimulationLog, obj: Box, table: Box, G: np.ndarray, t_close_s: float,
                config: TrialConfig) -> GraspJudgement:
    """The success criteria of the module docstring at the closing time."""
    k = int(min(np.searchsorted(log.time_s, t_close_s), len(log.time_s) - 1))
    T = log.transform_tcp_to_world[k]
    R, p = T[:3, :3], T[:3, 3]
    offset = G[:3, :3].T @ (p - G[:3, 3])            # TCP offset in the grasp frame (x, y, z)
    centre_tcp = R.T @ (obj.center_m - p)            # object centre in the TCP frame
    axis = abs(float(R[:, 1] @ G[:3, 1]))
    axis_deg = math.degrees(math.acos(min(1.0, axis)))
    half_width = float(obj.size_m[1]) / 2            # along the closing axis (the box's y)
    bracket_mm = 1000 * (float(log.aperture_m[k]) / 2 - (half_width + abs(float(centre_tcp[1]))))
    tip = p + config.fingertip_beyond_tcp_m * R[:, 2]
    top = float(table.center_m[2] + table.size_m[2] / 2)
    # Lowest finger point over the whole approach, not only at closing.
    tips_z = (log.transform_tcp_to_world[: k + 1, :3, 3]
              + config.fingertip_beyond_tcp_m * log.transform_tcp_to_world[: k + 1, :3, 2])[:, 2]
    clearance_mm = 1000 * (float(min(tips_z.min(), tip[2])) - top)
    lateral_mm, approach_mm = 1000 * abs(float(offset[0])), 1000 * abs(float(offset[2]))
    failures = []
    if lateral_mm > 1000 * config.clearance_m:
        failures.append(f"TCP {lateral_mm:.1f} mm aside of the grasp point")
    if approach_mm > 1000 * config.clearance_m:
        failures.append(f"TCP {approach_mm:.1f} mm off along the approach")
    if axis_deg > config.max_axis_deg:
        failures.append(f"closing axis {axis_deg:.1f} deg off (limit {config.max_axis_deg:g})")
    if bracket_mm < 0:
        failures.append(f"object not between the fingers ({-bracket_mm:.1f} mm short)")
    if clearance_mm < 1000 * config.table_clearance_m:
        failures.append(f"fingertips {clearance_mm:.1f} mm from the table")
    return GraspJudgement(lateral_mm, approach_mm, axis_deg, bracket_mm, clearance_mm,
                          "; ".join(failures) if failures else None)


def table_guard(arm: Arm, scene: Scene, config: TrialConfig) -> TableLimit:
    """The table limit of a trial: the TCP, the fingertips' centre and both fingertips at the widest
    aperture kept ``table_clearance_m`` + 1 mm above the table top."""
    b, half = config.fingertip_beyond_tcp_m, arm.gripper.aperture_max_m / 2
    top = float(scene.table.center_m[2] + scene.table.size_m[2] / 2)
    points = [[0.0, 0.0, 0.0], [0.0, 0.0, b], [0.0, half, b], [0.0, -half, b]]
    return TableLimit(points, top, margin_m=config.table_clearance_m + 0.001)


def table_penetration(log: SimulationLog, guard: TableLimit) -> tuple[int, float]:
    """Control steps with a guard point below the table top, and the worst depth (mm)."""
    depths = [guard.penetration_m(T) for T in log.transform_tcp_to_world]
    return int(np.count_nonzero(np.asarray(depths) > 0.0)), 1000.0 * float(max(depths, default=0.0))


#: A step is on a wrong pose when the image matches the desired one this well (RMS over the points,
#: pixels) while the gripper is turned this far from the desired orientation (degrees).
WRONG_POSE_IMAGE_PX = 3.0
WRONG_POSE_DEG = 10.0


def wrong_pose_events(log: SimulationLog, camera: PinholeCamera | None = None,
                      points_tcp_m: np.ndarray | None = None) -> tuple[int, int]:
    """``(events, steps)`` on another pose than the desired one with nearly the same image.

    A step is a candidate when the features' RMS error is at most :data:`WRONG_POSE_IMAGE_PX` while
    the TCP is turned more than :data:`WRONG_POSE_DEG` from the desired orientation: the three points'
    perspective ambiguity (up to four poses, turned apart, project them alike), the planar four
    points' two poses, or the two points' free rotation about their line. A position offset alone is
    not counted: along the robot camera's line of sight a small point set's image barely changes (a
    depth the table limit holds the gripper above shows as 15-25 mm at under 1 px). Given the robot
    ``camera`` and the set's ``points_tcp_m`` (three or more), a candidate counts only when the gripper
    is on another branch of the desired image's poses than the desired pose
    (:func:`servo.experiments.pose_branches.on_other_branch`): a gripper still turning towards the
    desired pose, both errors falling, is not on a wrong pose. An event is a run of such steps.
    Without desired poses in the log, ``(0, 0)``.
    """
    if log.desired_transform_tcp_to_world is None:
        return 0, 0
    e = np.asarray(log.feature_error_px, float)
    rms = np.sqrt(np.mean(np.sum(e.reshape(len(e), -1, 2) ** 2, axis=-1), axis=1))
    wrong = (rms <= WRONG_POSE_IMAGE_PX) & (np.asarray(log.orientation_error_deg) > WRONG_POSE_DEG)
    if camera is not None and points_tcp_m is not None and len(points_tcp_m) >= 3:
        for k in np.nonzero(wrong)[0]:
            branches = pose_branches(camera, points_tcp_m, log.s_star_px[k])
            wrong[k] = branches is None or on_other_branch(branches, log.transform_tcp_to_world[k],
                                                           log.desired_transform_tcp_to_world[k])
    starts = wrong & ~np.concatenate([[False], wrong[:-1]])
    return int(np.count_nonzero(starts)), int(np.count_nonzero(wrong))
