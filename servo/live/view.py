"""The live meshcat view: the arm, the hand replica, the robot camera's frustum and the feature points,
updated at about 30 Hz by a thread of its own.

The scene is drawn by :class:`servo.viewer.arm_view.ArmView` (arm meshes, table, object, robot camera
and its frustum, the gripper feature points on the TCP, a marker at the desired TCP position) and
:class:`servo.viewer.hand_replica.HandReplica` (the tracked hand, upright beside the scene, as
``handservo view`` draws it). The server is :class:`servo.viewer.server.MeshcatServer`, which binds
127.0.0.1 only. Only the view thread talks to meshcat; the loop hands it the newest frame.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from handposture.model import HandModel
from handposture.track import TrackFrame
from robots.arm import Arm
from robots.scene import Scene

from .causal_desired import DesiredState
from .robot_interface import RobotInterface

#: Update rate of the view, hertz.
VIEW_RATE_HZ = 30.0


class LiveView:
    """A thread placing the arm and the hand in a meshcat visualizer at :data:`VIEW_RATE_HZ`.

    Parameters
    ----------
    vis:
        A :class:`meshcat.Visualizer` (e.g. ``MeshcatServer().start().visualizer()``).
    arm, scene, point_set, model:
        What to draw.
    robot:
        Where the joints are read from.
    """

    def __init__(self, vis, arm: Arm, scene: Scene, point_set: str, model: HandModel,
                 robot: RobotInterface):
        from ..viewer.arm_view import ArmView
        from ..viewer.hand_replica import HandReplica
        from ..viewer.page import beside_scene

        self.robot = robot
        self.arm_view = ArmView(vis, arm, scene, arm.point_set(point_set)).load()
        self.arm_view.draw_paths(None, np.zeros((0, 3)))        # the desired TCP marker
        self.hand = HandReplica(vis, model, "handservo/hand/live", beside_scene(scene)).load()
        self._lock = threading.Lock()
        self._frame: TrackFrame | None = None
        self._desired: np.ndarray | None = None
        self._shown: TrackFrame | None = None
        self.updates = 0
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="view", daemon=True)

    def publish(self, frame: TrackFrame, state: DesiredState | None) -> None:
        """Hand the view the newest tracked frame and desired state (called by the loop)."""
        with self._lock:
            self._frame = frame
            if state is not None:
                self._desired = state.transform_tcp_to_world[:3, 3].copy()

    def start(self) -> LiveView:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        period = 1.0 / VIEW_RATE_HZ
        next_t = time.perf_counter()
        try:
            while not self._stop.is_set():
                js = self.robot.read_joint_state()
                with self._lock:
                    frame, desired = self._frame, self._desired
                self.arm_view.show(js.q, js.aperture_m, desired)
                if frame is not None and frame is not self._shown:
                    self.hand.show(frame)
                    self._shown = frame
                self.updates += 1
                next_t += period
                self._stop.wait(max(0.0, next_t - time.perf_counter()))
        except Exception as exc:  # noqa: BLE001 - a closed viewer must not stop the arm's loop
            self.error = f"{type(exc).__name__}: {exc}"
