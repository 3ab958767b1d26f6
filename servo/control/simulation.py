"""Closed-loop simulation of the eye-to-hand visual servo: arm, robot camera, controller, gripper.

Model
-----
- The arm is velocity controlled and integrated in joint space: ``q_{k+1} = q_k + q̇_k dt`` (exact
  for a velocity held over the control period ``dt``).
- The robot camera captures frames at ``camera_rate_hz`` (default: one per control step). A frame is
  the true projection of the gripper points plus Gaussian noise (``noise_px``, standard deviation per
  coordinate); it is lost with probability ``drop_probability`` and reaches the controller
  ``latency_s`` after its capture. The controller uses the newest frame it has received (held between
  frames); before the first frame arrives it uses the model projection at ``q``.
- The controller's interaction matrices use depths scaled by ``1 + depth_error`` (a depth bias).
- The gripper's fingers follow the trajectory's aperture command at the finger speed limit.

For the next stages
-------------------
>>> traj = feature_trajectory_from_poses(scene.camera, arm.point_set("3"), t, poses, aperture_m=a)
>>> ctrl = QPController.default(GripperPointFeatures(arm, scene.camera, "3"), dt_s=0.01)
>>> log = simulate(ctrl, traj, q0=arm.q_rest, config=SimulationConfig(noise_px=0.5))
>>> log.feature_error_px, log.orientation_error_deg, log.status, log.step_time_s

Nothing is printed; the returned :class:`SimulationLog` holds everything.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from handposture.posture import rotation_angle_deg
from robots.camera import check_sees_points

from ..errors import ControllerConfigError, DesiredFeatureError
from .feature_trajectory import FeatureTrajectory
from .features import GripperPointFeatures


@dataclass(frozen=True)
class SimulationConfig:
    """Parameters of :func:`simulate`.

    Attributes
    ----------
    duration_s:
        Simulated time; ``None``: the trajectory's time span.
    camera_rate_hz:
        Frame rate of the robot camera; ``None``: one frame per control step.
    noise_px:
        Standard deviation of the pixel noise of each measured coordinate.
    drop_probability:
        Probability that a frame is lost.
    latency_s:
        Delay between a frame's capture and its use by the controller.
    depth_error:
        Relative depth error in the interaction matrices (``0.1``: depths over-estimated by 10 %).
    seed:
        Seed of the noise and frame-drop generator.
    """

    duration_s: float | None = None
    camera_rate_hz: float | None = None
    noise_px: float = 0.0
    drop_probability: float = 0.0
    latency_s: float = 0.0
    depth_error: float = 0.0
    seed: int = 0

    def __post_init__(self):
        checks = [
            (self.duration_s is None or self.duration_s > 0, "duration_s must be positive"),
            (self.camera_rate_hz is None or self.camera_rate_hz > 0, "camera_rate_hz must be positive"),
            (self.noise_px >= 0, "noise_px must be non-negative"),
            (0 <= self.drop_probability < 1, "drop_probability must be in [0, 1)"),
            (self.latency_s >= 0, "latency_s must be non-negative"),
            (self.depth_error > -1, "depth_error must be above -1 (depths stay positive)"),
        ]
        for ok, message in checks:
            if not ok:
                raise ControllerConfigError(f"simulation config: {message}")


@dataclass(frozen=True)
class SimulationLog:
    """Per control step ``k`` (K steps), arrays stacked along the first axis.

    Attributes
    ----------
    time_s:
        (K,) step times.
    q, q_dot:
        (K, nq) configuration at the step and the velocity commanded for the next ``dt``.
    s_px:
        (K, 2n) true features (noise-free projection at ``q``).
    s_measured_px:
        (K, 2n) features the controller used (noisy, delayed, held; NaN before the first frame).
    s_star_px, s_star_dot_px_s:
        (K, 2n) desired features and rate.
    feature_error_px:
        (K, 2n) ``s - s*`` with the true features.
    transform_tcp_to_world:
        (K, 4, 4) gripper (TCP) pose.
    desired_transform_tcp_to_world:
        (K, 4, 4) the pose the desired features were made from, or ``None``.
    position_error_m, orientation_error_deg:
        (K,) TCP position error norm and rotation angle of ``R_d^T R`` (NaN without desired poses).
    aperture_m, aperture_command_m:
        (K,) gripper aperture and its command.
    status:
        (K,) solver status strings (:class:`~servo.control.state.SolveStatus` values).
    step_time_s, solve_time_s:
        (K,) controller step and QP solve wall times.
    frame_received:
        (K,) True where a new camera frame reached the controller at this step.
    joint_limit_violations:
        Steps with a joint outside its URDF range.
    fov_violations:
        Steps with a true feature beyond the field-of-view margin ``fov_margin_px``.
    fov_margin_px:
        The margin the violations were counted against.
    solver:
        Name of the controller's solver.
    """

    time_s: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    s_px: np.ndarray
    s_measured_px: np.ndarray
    s_star_px: np.ndarray
    s_star_dot_px_s: np.ndarray
    feature_error_px: np.ndarray
    transform_tcp_to_world: np.ndarray
    desired_transform_tcp_to_world: np.ndarray | None
    position_error_m: np.ndarray
    orientation_error_deg: np.ndarray
    aperture_m: np.ndarray
    aperture_command_m: np.ndarray
    status: np.ndarray
    step_time_s: np.ndarray
    solve_time_s: np.ndarray
    frame_received: np.ndarray
    joint_limit_violations: int
    fov_violations: int
    fov_margin_px: float
    solver: str = field(default="")

    def after(self, t_s: float) -> np.ndarray:
        """Boolean mask of the steps at or after ``t_s`` (e.g. once converged)."""
        return self.time_s >= t_s

    def feature_error_rms_px(self, mask: np.ndarray | None = None) -> float:
        """RMS over steps and points of the point image error ``|| (u, v) - (u*, v*) ||``, pixels."""
        e = self.feature_error_px if mask is None else self.feature_error_px[mask]
        return float(np.sqrt(np.mean(np.sum(e.reshape(e.shape[0], -1, 2) ** 2, axis=-1))))


def _fov_margin(controller) -> float:
    for lim in getattr(controller, "limits", ()):
        if hasattr(lim, "margin_px"):
            return float(lim.margin_px)
    return 0.0


def simulate(controller, trajectory: FeatureTrajectory, q0: np.ndarray,
             config: SimulationConfig | None = None, fov_margin_px: float | None = None) -> SimulationLog:
    """Run the closed loop of the module docstring and return its log.

    Parameters
    ----------
    controller:
        A :class:`~servo.control.controller.QPController` or :class:`~servo.control.ibvs.IBVSController`
        (any object with ``features`` and ``step(q, s_px, s_star_px, s_star_dot_px_s)``).
    trajectory:
        Desired features ``s*(t)``, ``ṡ*(t)`` (same point set as the controller), optional poses and
        aperture command; time 0 of the simulation is the trajectory's first sample.
    q0:
        Initial arm configuration (nq,).
    config:
        Noise, frame drops, latency, depth error, duration.
    fov_margin_px:
        Margin for counting field-of-view violations; default: the controller's field-of-view limit
        margin (0 without one).

    Raises
    ------
    DesiredFeatureError
        The trajectory does not match the controller's point set, or a desired feature is outside
        the image.
    RobotCameraError
        The camera does not see the gripper at ``q0``.
    """
    cfg = config or SimulationConfig()
    q = _checked_start(controller, trajectory, q0)
    features: GripperPointFeatures = controller.features
    arm, camera, points = features.arm, features.camera, features.point_set
    margin = _fov_margin(controller) if fov_margin_px is None else float(fov_margin_px)
    dt = controller.state.dt_s
    duration = trajectory.duration_s if cfg.duration_s is None else cfg.duration_s
    K = int(np.floor(duration / dt + 1e-9)) + 1
    t0 = float(trajectory.time_s[0])
    truth = GripperPointFeatures(arm, camera, points)
    robot_camera = _RobotCamera(cfg, features.size)
    log = _LogBuffers(K, features.size, arm.nq, trajectory.transform_tcp_to_world is not None)
    lo_img = np.full(features.size, margin - 0.5)
    hi_img = np.tile([camera.width_px - 0.5 - margin, camera.height_px - 0.5 - margin], points.count)
    a = arm.gripper.aperture_max_m
    old_scale = features.depth_scale
    features.depth_scale = old_scale * (1.0 + cfg.depth_error)
    try:
        for k in range(K):
            t = k * dt
            truth.update(q)
            s_true = truth.s_px
            measured, log.received[k] = robot_camera.frame_at(t, s_true)
            s_star, s_star_dot = trajectory.at(t0 + t)
            T_star = trajectory.pose_at(t0 + t) if log.Td is not None else None
            result = controller.step(q, measured, s_star, s_star_dot, T_star)
            command = trajectory.aperture_at(t0 + t)
            log.record(k, q, s_true, measured, s_star, s_star_dot, result, truth.transform_tcp_to_world,
                       T_star,
                       a if command is None else command, a)
            log.jl_viol += int(arm.limits.violations(q) > 0)
            log.fov_viol += int(np.any((s_true < lo_img - 1e-6) | (s_true > hi_img + 1e-6)))
            # Integrate.
            q = q + result.q_dot * dt
            a = arm.gripper.follow(a, log.ap_cmd[k], dt)
    finally:
        features.depth_scale = old_scale
    return log.finish(dt, margin, str(getattr(controller, "solver", "")))


def _checked_start(controller, trajectory: FeatureTrajectory, q0: np.ndarray) -> np.ndarray:
    """``q0`` as a float array, once the trajectory matches the controller's point set and stays in the
    image, and the camera sees the gripper at ``q0`` (the errors of :func:`simulate`)."""
    features: GripperPointFeatures = controller.features
    arm, camera, points = features.arm, features.camera, features.point_set
    if trajectory.size != features.size:
        raise DesiredFeatureError(
            f"the trajectory has {trajectory.size // 2} points per sample but the controller's feature "
            f"set '{points.name}' has {points.count}; build both from the same point set")
    trajectory.check_in_image(camera)
    q = np.array(q0, dtype=float)
    if q.shape != (arm.nq,):
        raise ControllerConfigError(f"q0 must have shape ({arm.nq},) for arm '{arm.name}', got {q.shape}")
    check_sees_points(camera, points.points_world(arm.tcp_pose(q)), what="gripper feature points at q0")
    return q


class _RobotCamera:
    """The simulated robot camera of the module docstring: capture, drop, noise and delay."""

    def __init__(self, cfg: SimulationConfig, n2: int):
        self.cfg, self.n2 = cfg, n2
        self.rng = np.random.default_rng(cfg.seed)
        self.frame_period = None if cfg.camera_rate_hz is None else 1.0 / cfg.camera_rate_hz
        self.next_capture = 0.0
        self.in_flight: deque = deque()
        self.measured = None

    def frame_at(self, t: float, s_true: np.ndarray) -> tuple[np.ndarray | None, bool]:
        """The features the controller has at time ``t`` (``None`` before the first frame arrives), and
        whether a new frame arrived at ``t``; captures a frame of ``s_true`` when one is due."""
        cfg, received = self.cfg, False
        if self.frame_period is None or t + 1e-12 >= self.next_capture:
            if self.rng.random() >= cfg.drop_probability:
                noisy = s_true + (self.rng.normal(0.0, cfg.noise_px, self.n2) if cfg.noise_px > 0 else 0.0)
                self.in_flight.append((t + cfg.latency_s, noisy))
            if self.frame_period is not None:
                self.next_capture += self.frame_period
        while self.in_flight and self.in_flight[0][0] <= t + 1e-12:
            self.measured = self.in_flight.popleft()[1]
            received = True
        return self.measured, received


class _LogBuffers:
    """The arrays of a :class:`SimulationLog`, filled step by step."""

    def __init__(self, K: int, n2: int, nq: int, with_poses: bool):
        self.out = {name: np.full((K, n2), np.nan) for name in ("s", "meas", "star", "star_dot")}
        self.q, self.q_dot = np.zeros((K, nq)), np.zeros((K, nq))
        self.T = np.zeros((K, 4, 4))
        self.Td = np.zeros((K, 4, 4)) if with_poses else None
        self.aperture, self.ap_cmd = np.zeros(K), np.zeros(K)
        self.status = np.empty(K, dtype=object)
        self.step_t, self.solve_t = np.zeros(K), np.zeros(K)
        self.received = np.zeros(K, dtype=bool)
        self.jl_viol = self.fov_viol = 0

    def record(self, k: int, q, s_true, measured, s_star, s_star_dot, result, T, Td, ap_cmd: float,
               aperture: float) -> None:
        """Step ``k``'s state, measurement, target and command."""
        out = self.out
        out["s"][k] = s_true
        if measured is not None:
            out["meas"][k] = measured
        out["star"][k], out["star_dot"][k] = s_star, s_star_dot
        self.q[k], self.q_dot[k] = q, result.q_dot
        self.T[k] = T
        if self.Td is not None:
            self.Td[k] = Td
        self.ap_cmd[k] = ap_cmd
        self.aperture[k] = aperture
        self.status[k] = str(result.status)
        self.step_t[k], self.solve_t[k] = result.step_time_s, result.solve_time_s

    def finish(self, dt: float, margin: float, solver: str) -> SimulationLog:
        """The log, with the pose errors against the desired poses (NaN without them)."""
        K, out, T_log, Td_log = len(self.q), self.out, self.T, self.Td
        if Td_log is not None:
            dp = np.linalg.norm(T_log[:, :3, 3] - Td_log[:, :3, 3], axis=1)
            ang = rotation_angle_deg(Td_log[:, :3, :3], T_log[:, :3, :3])
        else:
            dp = ang = np.full(K, np.nan)
        return SimulationLog(
            time_s=np.arange(K) * dt, q=self.q, q_dot=self.q_dot, s_px=out["s"], s_measured_px=out["meas"],
            s_star_px=out["star"], s_star_dot_px_s=out["star_dot"], feature_error_px=out["s"] - out["star"],
            transform_tcp_to_world=T_log, desired_transform_tcp_to_world=Td_log, position_error_m=dp,
            orientation_error_deg=ang, aperture_m=self.aperture, aperture_command_m=self.ap_cmd,
            status=self.status.astype(str), step_time_s=self.step_t, solve_time_s=self.solve_t,
            frame_received=self.received, joint_limit_violations=self.jl_viol, fov_violations=self.fov_viol,
            fov_margin_px=margin, solver=solver)
