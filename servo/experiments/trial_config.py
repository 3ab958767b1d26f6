"""What a grasp trial depends on besides its seed (:class:`TrialConfig`) and what it gives
(:class:`TrialResult`, and :class:`TrialRecord` with everything to plot or replay it)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from handposture.camera import PinholeCamera
from handposture.render import RenderOptions
from handposture.track import TrackFrame
from handposture.values import check_fields
from robots.scene import Scene

from ..control.simulation import SimulationLog
from ..errors import TrialConfigError
from ..teleop.demonstration import Demonstration, DemonstrationPlan
from ..teleop.desired import DesiredTrajectory
from ..teleop.operator import OperatorRanges

VISION_MODES = ("tracker", "truth")
CONTROLLERS = ("qp", "ibvs")


def default_glove_camera() -> PinholeCamera:
    """The trials' glove camera: 640x480, fx = fy = 800 px, mild barrel distortion."""
    K = np.array([[800.0, 0.0, 319.5], [0.0, 800.0, 239.5], [0.0, 0.0, 1.0]])
    return PinholeCamera(K, np.array([-0.05, 0.01, 0.0, 0.0, 0.0]), 640, 480)


@dataclass(frozen=True)
class TrialConfig:
    """Everything a trial depends on besides its seed (all picklable, for process pools and Dask).

    Attributes
    ----------
    robot, feature_sets, controller, solver, gain:
        The arm, the gripper point sets compared, ``"qp"`` or ``"ibvs"``, the QP back end, the gain.
    control_rate_hz, settle_s:
        Control rate, and time simulated after the demonstration ends.
    noise_px, drop_probability, latency_s, depth_error, camera_rate_hz:
        Robot camera imperfections (see :class:`servo.control.simulation.SimulationConfig`).
    vision:
        ``"tracker"`` (render and track: the real chain) or ``"truth"`` (the demonstration's true
        postures; an ablation that isolates the servo).
    object_x_m, object_y_m, object_width_m, object_height_m, object_yaw_deg:
        Ranges ``(min, max)`` the object's centre, size and yaw about the vertical are drawn from
        (the square box looks the same every 90 degrees, so +-45 covers every yaw).
    clearance_m, max_axis_deg, table_clearance_m, fingertip_beyond_tcp_m:
        Success criteria (module docstring); the fingertips reach ``fingertip_beyond_tcp_m`` past
        the TCP along the approach.
    open_margin_m:
        The demonstration opens the pinch to the object's width plus this (within the gripper range).
    table_limit, pose_task:
        The table guard in the QP, and the low-weight pull to the desired pose
        (:class:`servo.control.tasks.PoseTask`), the guard against the three points' other poses.
    setup_path, render_options, glove_camera, plan:
        Master-slave setup file (``None``: default), rendering options, glove camera, demonstration plan.
    operator:
        Ranges each trial's operator (speed, hesitation, tremor) is drawn from
        (:class:`servo.teleop.operator.OperatorRanges`); None: every demonstration as planned.
    """

    robot: str = "panda"
    feature_sets: tuple[str, ...] = ("2", "3")
    controller: str = "qp"
    solver: str = "osqp"
    gain: float = 10.0
    control_rate_hz: float = 100.0
    settle_s: float = 0.3
    noise_px: float = 0.3
    drop_probability: float = 0.02
    latency_s: float = 0.02
    depth_error: float = 0.0
    camera_rate_hz: float | None = 50.0
    vision: str = "tracker"
    object_x_m: tuple[float, float] = (0.42, 0.56)
    object_y_m: tuple[float, float] = (-0.10, 0.12)
    object_width_m: tuple[float, float] = (0.03, 0.05)
    object_height_m: tuple[float, float] = (0.08, 0.14)
    object_yaw_deg: tuple[float, float] = (-45.0, 45.0)
    clearance_m: float = 0.015
    max_axis_deg: float = 10.0
    table_clearance_m: float = 0.003
    fingertip_beyond_tcp_m: float = 0.01
    open_margin_m: float = 0.03
    table_limit: bool = True
    pose_task: bool = False
    random_imperfections: bool = False
    setup_path: str | None = None
    render_options: RenderOptions = field(default_factory=RenderOptions)
    glove_camera: PinholeCamera = field(default_factory=default_glove_camera)
    plan: DemonstrationPlan = field(default_factory=DemonstrationPlan)
    operator: OperatorRanges | None = field(default_factory=OperatorRanges)

    def __post_init__(self):
        if self.vision not in VISION_MODES:
            raise TrialConfigError(f"vision must be one of {VISION_MODES}, got '{self.vision}'")
        if self.controller not in CONTROLLERS:
            raise TrialConfigError(f"controller must be one of {CONTROLLERS}, got '{self.controller}'")
        if not self.feature_sets:
            raise TrialConfigError("at least one feature set is needed, e.g. --features 2,3")
        check_fields(self, ("control_rate_hz", "gain", "clearance_m", "max_axis_deg"), lambda v: v > 0,
                     "{name} must be positive, got {value}", TrialConfigError)
        for name in ("object_x_m", "object_y_m", "object_width_m", "object_height_m", "object_yaw_deg"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise TrialConfigError(f"{name}: inverted range ({lo}, {hi}); write (min, max)")


@dataclass(frozen=True)
class TrialResult:
    """The outcome of one trial for one feature set (all plain values, JSON-ready via :meth:`to_dict`).

    ``failed`` trials could not be run to the end (``reason`` says why); they count as unsuccessful.
    Errors are NaN where a trial failed before the servo ran.
    """

    seed: int
    feature_set: str
    success: bool
    failed: bool
    reason: str | None = None
    object_center_m: tuple[float, float, float] = (math.nan,) * 3
    object_yaw_deg: float = 0.0
    operator_speed: float = 1.0
    operator_hesitation_s: float = 0.0
    operator_tremor_mm: float = 0.0
    lateral_error_mm: float = math.nan
    approach_error_mm: float = math.nan
    axis_error_deg: float = math.nan
    bracket_margin_mm: float = math.nan
    table_clearance_mm: float = math.nan
    feature_error_px_rms: float = math.nan
    orientation_error_deg_rms: float = math.nan
    orientation_error_deg_max: float = math.nan
    position_error_mm_rms: float = math.nan
    joint_limit_violations: int = 0
    fov_violations: int = 0
    table_penetration_steps: int = 0
    table_penetration_mm: float = 0.0
    wrong_pose_events: int = 0
    wrong_pose_steps: int = 0
    step_time_us_median: float = math.nan
    track_ok_rate: float = math.nan
    render_s: float = 0.0
    track_s: float = 0.0
    servo_s: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class TrialRecord:
    """A trial with everything needed to plot or replay it (kept only when asked: it is large)."""

    result: TrialResult
    demonstration: Demonstration | None
    track: tuple[TrackFrame, ...]
    desired: DesiredTrajectory | None
    log: SimulationLog | None
    scene: Scene | None
