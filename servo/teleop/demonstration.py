"""Operator demonstrations: hand motions that, through the master-slave mapping, reach and grasp.

A demonstration is made backwards from the grasp the robot should perform. For every frame the
desired TCP pose in the robot world ``T = (R, p)`` is mapped back into the glove camera by the
inverse of the setup's similarity (:meth:`servo.teleop.mapping.ServoSetup.transform_handcam_to_robot`),
``p_cam = M^{-1}(p)``, ``R_cam = R_map^T R``; the finger angles of that frame give, by forward
kinematics, the grasp frame of the hand in its own frame, ``(g_h, R_h)``
(:func:`servo.teleop.desired.grasp_frame` on the thumb and index tips and the palm normal ``Y``); the
wrist is then ``R_wrist = R_cam R_h^T``, ``t_wrist = p_cam - R_wrist g_h``, so that the tracked hand
(if tracking were perfect) maps exactly onto the desired TCP pose.

The motion: from a start pose above the grasp (offset against the approach and to the side, turned
about the approach), a minimum-jerk reach to the grasp pose with an open pinch, a pause, the pinch
closing with the wrist held still (the desired TCP pose then follows the fingers), a hold. An
:class:`~servo.teleop.operator.OperatorStyle` changes how it is performed: the reach and closing at
another speed, a hesitation on the way, and tremor of the wrist throughout (which the desired TCP
pose then carries too: the robot is asked to follow the hand as it is). The
demonstration is then rendered by the project's glove renderer and tracked by the tracker: the grasp
trials run the whole vision chain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handposture.camera import PinholeCamera
from handposture.kinematics import hand_points_camera, hand_points_hand
from handposture.model import HandModel
from handposture.sequences import Sequence, pinch_angles
from handposture.so3 import slerp
from handposture.values import check_fields

from ..errors import DesiredTrajectoryError
from .desired import min_jerk
from .grasp import grasp_frame
from .mapping import ServoSetup, rotation_xyz_deg
from .operator import OperatorStyle, reach_profile, timed_plan, tremor_m


@dataclass(frozen=True)
class DemonstrationPlan:
    """Timing and amplitudes of a demonstration (seconds, metres, degrees).

    The reach lasts ``reach_s``, the pause ``pause_s``, the closing ``close_s``, the final hold
    ``hold_s``. The start pose is ``lift_m`` back along the approach, ``side_m`` to the side (random
    direction), turned by up to ``turn_deg`` about the approach and ``tilt_deg`` about the others.
    """

    reach_s: float = 1.6
    pause_s: float = 0.4
    close_s: float = 0.5
    hold_s: float = 0.5
    lift_m: float = 0.12
    side_m: float = 0.05
    turn_deg: float = 20.0
    tilt_deg: float = 8.0
    fps: float = 30.0

    def __post_init__(self):
        check_fields(self, ("reach_s", "close_s", "fps"), lambda v: v > 0,
                     "demonstration plan: {name} must be positive, got {value}", DesiredTrajectoryError)
        check_fields(self, ("pause_s", "hold_s", "lift_m", "side_m", "turn_deg", "tilt_deg"),
                     lambda v: v >= 0, "demonstration plan: {name} must be zero or positive, got {value}",
                     DesiredTrajectoryError)

    @property
    def duration_s(self) -> float:
        return self.reach_s + self.pause_s + self.close_s + self.hold_s

    @property
    def closing_time_s(self) -> float:
        """When the pinch starts closing."""
        return self.reach_s + self.pause_s


@dataclass(frozen=True)
class Demonstration:
    """A demonstration: the hand postures for the glove camera and what they command.

    Attributes
    ----------
    sequence:
        The hand postures, one per frame (a :class:`handposture.sequences.Sequence`).
    transform_tcp_to_world:
        The desired TCP pose at each frame (N, 4, 4), robot world.
    grasp_transform_tcp_to_world:
        The grasp pose (4, 4).
    closing_time_s:
        When the pinch starts closing.
    """

    sequence: Sequence
    transform_tcp_to_world: np.ndarray
    grasp_transform_tcp_to_world: np.ndarray
    closing_time_s: float


def hand_grasp_frames(model: HandModel, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp frames of postures in the hand frame: points (N, 3), rotations (N, 3, 3), distances (N,)."""
    tips = hand_points_hand(model, angles_rad)[:, :, 3]  # (N, 5, 3)
    points, rotations, dists = [], [], []
    for k in range(tips.shape[0]):
        found = grasp_frame(tips[k, 0], tips[k, 1], np.array([0.0, 1.0, 0.0]))
        if found is None:
            raise DesiredTrajectoryError("the demonstration's pinch has coinciding thumb and index tips")
        points.append(found[0])
        rotations.append(found[1])
        dists.append(found[2])
    return np.array(points), np.array(rotations), np.array(dists)


def make_demonstration(model: HandModel, hand_camera: PinholeCamera, setup: ServoSetup,
                       grasp_transform_tcp_to_world: np.ndarray, open_aperture_m: float,
                       rng: np.random.Generator, plan: DemonstrationPlan | None = None,
                       margin_px: float = 8.0, operator: OperatorStyle | None = None) -> Demonstration:
    """A seeded demonstration reaching the grasp pose with an open pinch, then closing it.

    Parameters
    ----------
    grasp_transform_tcp_to_world:
        The TCP pose the robot should reach (4, 4), robot world.
    open_aperture_m:
        Gripper aperture commanded during the reach (the pinch's gap maps onto it).
    operator:
        How the operator performs ``plan`` (None: exactly as planned, no tremor).

    Raises
    ------
    DesiredTrajectoryError
        If the hand would leave the glove camera's view or pass behind it (the message says which
        frames and what to change).
    """
    operator = operator or OperatorStyle()
    plan = timed_plan(plan or DemonstrationPlan(), operator)
    G = np.asarray(grasp_transform_tcp_to_world, dtype=float)
    n = max(2, int(round(plan.duration_s * plan.fps)))
    t = np.arange(n) / plan.fps
    # Finger angles: an open pinch whose gap gives the open aperture, then a touching pinch.
    gap_open = open_aperture_m / setup.scale - setup.aperture_margin_m + 2 * model.tip_radius_m
    q_open = pinch_angles(model, rng, gap_m=gap_open)
    q_closed = q_open.copy()
    q_closed[:2] = pinch_angles(model, rng)[:2]
    closing = min_jerk((t - plan.closing_time_s) / plan.close_s)
    q = q_open[None] + closing[:, None, None] * (q_closed - q_open)[None]
    # The random start: offset against the approach and to the side, turned. Should the hand leave
    # the glove camera's view, the same start is tried nearer the grasp (offsets and turn scaled).
    approach = G[:3, 2]
    side = np.cross(approach, rng.normal(size=3))
    side /= np.linalg.norm(side)
    offset = -plan.lift_m * approach + plan.side_m * rng.uniform(0.3, 1.0) * side
    turn_deg = rng.uniform(-1, 1, 3) * [plan.tilt_deg, plan.tilt_deg, plan.turn_deg]
    error = None
    for scale in START_SCALES:
        try:
            return _demonstration(model, hand_camera, setup, G, q, t, G[:3, 3] + scale * offset,
                                  G[:3, :3] @ rotation_xyz_deg(scale * turn_deg), plan, margin_px, operator)
        except DesiredTrajectoryError as exc:
            error = exc
    raise error


#: Scales of the start offset tried in turn when the hand would leave the glove camera's view.
START_SCALES = (1.0, 0.6, 0.3)


def _demonstration(model: HandModel, hand_camera: PinholeCamera, setup: ServoSetup, G: np.ndarray,
                   q: np.ndarray, t: np.ndarray, start_p: np.ndarray, start_R: np.ndarray,
                   plan: DemonstrationPlan, margin_px: float, operator: OperatorStyle) -> Demonstration:
    """The demonstration from a given start pose (see :func:`make_demonstration`)."""
    n = t.size
    reach = reach_profile(t, plan.reach_s, operator)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = start_p + reach[:, None] * (G[:3, 3] - start_p)
    T[:, :3, :3] = slerp(start_R, G[:3, :3], reach)
    # Back through the mapping into the glove camera, then the wrist from each frame's grasp frame.
    M, R_map = setup.transform_handcam_to_robot(hand_camera)
    M_inv = np.linalg.inv(M)
    p_cam = T[:, :3, 3] @ M_inv[:3, :3].T + M_inv[:3, 3]
    R_cam = np.einsum("ji,njk->nik", R_map, T[:, :3, :3])
    g_h, R_h, _ = hand_grasp_frames(model, q)
    R_wrist = R_cam @ np.swapaxes(R_h, 1, 2)
    t_wrist = p_cam - np.einsum("nij,nj->ni", R_wrist, g_h)
    # While the pinch closes the operator holds the wrist still: the grasp frame then moves with the
    # fingers, and so does the desired TCP pose (forwards through the mapping).
    k_close = int(np.searchsorted(t, plan.closing_time_s))
    if k_close < n:
        R_wrist[k_close:] = R_wrist[k_close]
        t_wrist[k_close:] = t_wrist[k_close]
        R_cam_c = R_wrist[k_close:] @ R_h[k_close:]
        p_cam_c = np.einsum("nij,nj->ni", R_wrist[k_close:], g_h[k_close:]) + t_wrist[k_close:]
        T[k_close:, :3, :3] = R_map @ R_cam_c
        T[k_close:, :3, 3] = p_cam_c @ M[:3, :3].T + M[:3, 3]
    if operator.tremor_m > 0:
        # The hand trembles: the wrist, and with it the TCP pose it commands, moves by d(t).
        shake = tremor_m(t, operator)
        t_wrist = t_wrist + shake
        T[:, :3, 3] += shake @ M[:3, :3].T
    fingers, markers = hand_points_camera(model, R_wrist, t_wrist, q)
    pts = np.concatenate([fingers.reshape(n, -1, 3), markers], axis=1)
    behind = np.flatnonzero(np.any(pts[..., 2] <= 0.05, axis=1))
    if behind.size:
        raise DesiredTrajectoryError(
            f"the demonstration puts the hand behind or within 5 cm of the glove camera at frames "
            f"{behind[:5].tolist()}...; move the object or change the setup's offset_m")
    uv = hand_camera.project(pts)
    outside = np.flatnonzero(~np.all(hand_camera.in_image(uv, margin_px), axis=1))
    if outside.size:
        raise DesiredTrajectoryError(
            f"the demonstration's hand leaves the glove camera's view at {outside.size} of {n} frames "
            f"(first {outside[0]}); move the object nearer the workspace centre or change the setup's "
            "offset_m or scale")
    sequence = Sequence("demonstration", plan.fps, R_wrist, t_wrist, q)
    return Demonstration(sequence, T, G, plan.closing_time_s)
