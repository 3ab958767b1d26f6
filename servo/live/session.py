"""A live session: the pieces of :mod:`servo.live` put together for one arm, point set and glove camera.

>>> session = LiveSession(arm, scene, "3", model, setup, camera)
>>> capture = session.open("demo/frames", realtime=True)        # or a camera index
>>> result = session.run(capture, HandTracker(model, camera))   # until the end, Ctrl-C or a timeout
>>> session.write(result, session.summary(result, "demo/frames", True), "live-out")

The desired grasp is made exactly as offline (:mod:`servo.teleop.grasp`'s hand-frame grasp and the setup's
mapping), causally (:class:`~servo.live.causal_desired.CausalDesiredGrasp`); the controller is the
offline one (:meth:`servo.control.controller.QPController.default` at the control rate); the arm is a
:class:`~servo.live.robot_interface.SimulatedArm` unless another
:class:`~servo.live.robot_interface.RobotInterface` is given.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from handposture.camera import PinholeCamera
from handposture.model import HandModel
from robots.arm import Arm
from robots.scene import Scene

from ..control.controller import QPController
from ..control.features import GripperPointFeatures
from ..control.tasks import PoseTask
from ..errors import ControllerConfigError
from ..teleop.clutch import anchor_pose
from ..teleop.mapping import ServoSetup
from .causal_desired import CausalDesiredGrasp
from .loop import LiveConfig, LiveResult, run_live
from .metrics import describe, targets_met
from .robot_interface import RobotInterface, SimulatedArm
from .source import FrameReader, LatestFrame, open_reader

#: The servo's feature-task gain (as the offline trials).
GAIN = 10.0


@dataclass
class LiveSession:
    """Everything a live run depends on besides its source and tracker (see the module docstring)."""

    arm: Arm
    scene: Scene
    point_set: str
    model: HandModel
    setup: ServoSetup
    camera: PinholeCamera
    solver: str = "osqp"
    rate_hz: float = 100.0
    timeout_s: float = 3.0
    tracker_delay_s: float = 0.0
    #: The tracker's worker process polls for frames (a core kept busy) instead of sleeping.
    tracker_spin: bool = True
    robot: RobotInterface | None = None
    table_limit: bool = True
    pose_task: bool = True
    #: ``"relative"`` (a clutch on ``anchor``, default the arm's rest TCP pose: any recording or
    #: camera place works) or ``"absolute"`` (the setup's fixed mapping, as the trials use it).
    mapping: str = "relative"
    anchor: np.ndarray | None = None

    def __post_init__(self):
        if self.mapping not in ("relative", "absolute"):
            raise ControllerConfigError(f"live mapping must be 'relative' or 'absolute', "
                                        f"got {self.mapping!r}")
        self.config = LiveConfig(control_rate_hz=self.rate_hz, source_timeout_s=self.timeout_s,
                                 tracker_delay_s=self.tracker_delay_s, tracker_spin=self.tracker_spin)
        if self.robot is None:
            self.robot = SimulatedArm(self.arm)

    def open(self, source: str | int | os.PathLike | FrameReader, realtime: bool = True,
             fps: float | None = None, max_frames: int | None = None) -> LatestFrame:
        """The capture thread (not started) of a camera index, a video, a folder or a reader."""
        reader = source if isinstance(source, FrameReader) else open_reader(source, fps)
        return LatestFrame(reader, realtime=realtime, max_frames=max_frames)

    def controller(self) -> QPController:
        """The offline trials' controller: the same tasks and limits, the table guard among them (the
        TCP and the fingertips kept above the table: without it a fast first approach dived through
        the table), and the low-weight :class:`~servo.control.tasks.PoseTask` on the desired pose
        (``pose_task``): a live run starts at the first estimate, whose closing axis is still far off,
        and on the fast turn that follows three points alone settled on another pose with the same
        image (bench live seed 2: 105 mm aside). Offline the arm starts on a smoothed trajectory and
        follows it closely, and the trials keep the controller without it."""
        from ..experiments.grasp_judgement import table_guard
        from ..experiments.trial_config import TrialConfig

        features = GripperPointFeatures(self.arm, self.scene.camera, self.point_set)
        table = table_guard(self.arm, self.scene, TrialConfig()) if self.table_limit else None
        pose = PoseTask(GAIN) if self.pose_task else None
        return QPController.default(features, 1.0 / self.rate_hz, gain=GAIN, solver=self.solver, table=table,
                                    pose=pose)

    def estimator(self) -> CausalDesiredGrasp:
        gripper = self.arm.gripper
        anchor = None
        if self.mapping == "relative":
            anchor = anchor_pose(self.arm) if self.anchor is None else self.anchor
        return CausalDesiredGrasp(self.model, self.setup, (gripper.aperture_min_m, gripper.aperture_max_m),
                                  self.camera, anchor)

    def run(self, capture: LatestFrame, tracker, progress=None, vis=None, on_frame=None) -> LiveResult:
        """Run the loop (:func:`servo.live.loop.run_live`); with ``vis`` a live meshcat view too."""
        view = None
        if vis is not None:
            from .view import LiveView

            view = LiveView(vis, self.arm, self.scene, self.point_set, self.model, self.robot).start()

        def frame_seen(record, state):
            if view is not None:
                view.publish(record, state)
            if on_frame is not None:
                on_frame(record, state)

        try:
            result = run_live(capture, tracker, self.estimator(), self.controller(), self.robot, self.arm,
                              self.config, progress, frame_seen)
        finally:
            if view is not None:
                view.stop()
        if view is not None:
            result.measures["view_updates"] = view.updates
            if view.error:
                result.events.append(f"the view stopped: {view.error}")
        return result

    def summary(self, result: LiveResult, source: str, realtime: bool) -> dict:
        """The summary JSON of a run: source, end, measures (and the offline figures of its log)."""
        from ..experiments.trials import log_figures

        out = {"source": source, "realtime": bool(realtime), "robot": self.arm.name,
               "feature_set": self.point_set, "control_rate_hz": self.rate_hz,
               "end_reason": result.end_reason, "interrupted": result.interrupted,
               "frames": len(result.frames), "ok_frames": int(sum(f.ok for f in result.frames)),
               "events": list(result.events), **result.measures,
               "targets_met": targets_met(result.measures), "describe": describe(result.measures)}
        if result.log is not None:
            out["servo"] = log_figures(result.log)
        return out

    def write(self, result: LiveResult, summary: dict, out: str | os.PathLike):
        """Write the outputs atomically (:func:`servo.live.outputs.write_outputs`)."""
        from .outputs import write_outputs

        return write_outputs(result, out, self.model, summary, self.arm.name, self.point_set)
