"""The live loop's control thread: the QP controller at a fixed rate on the newest desired features.

Step ``k`` is due at ``t_0 + k Δt`` (``time.perf_counter`` deadlines, ``Δt = 1 / rate``); a new desired
state (a tracked frame) wakes the thread at once and re-phases the schedule, ``t_0`` = now: a frame's
command does not wait for the next tick (half a period on average), and no period is ever longer
than ``Δt`` (the QP's limits, written for ``Δt``, stay conservative on a shorter one). At each step
the thread reads the joints from the :class:`~servo.live.robot_interface.RobotInterface`, takes the
newest :class:`~servo.live.causal_desired.DesiredState` and extrapolates it to the step's time
(:meth:`DesiredState.at`), projects it into the robot camera to get ``s*`` and its rate

.. math::

    \\dot s^* \\approx \\frac{s^*(T \\oplus h\\,(v, \\omega)) - s^*(T)}{h}, \\qquad h = 1\\,\\text{ms},

runs one controller step on ``(q, s(q), s*, ṡ*)`` (the robot camera is modelled by the projection
at the measured joints) and sends the velocity and the gripper command. While the loop says *hold*
(no desired state yet, a stalled source, a desired pose the camera cannot see) it sends zero velocity.
Each step is logged (:class:`StepLog`); the main thread reads the records once the thread has ended.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import ServoError
from .causal_desired import DesiredState
from .priority import make_realtime
from .robot_interface import RobotInterface

#: Time step of the finite difference giving ``ṡ*``, seconds.
RATE_STEP_S = 1e-3


@dataclass
class StepLog:
    """Per-step records of the control thread (lists, one entry per step)."""

    time_s: list = field(default_factory=list)
    deadline_s: list = field(default_factory=list)
    sent_s: list = field(default_factory=list)
    q: list = field(default_factory=list)
    q_dot: list = field(default_factory=list)
    s_px: list = field(default_factory=list)
    s_star_px: list = field(default_factory=list)
    s_star_dot_px_s: list = field(default_factory=list)
    tcp: list = field(default_factory=list)
    desired_tcp: list = field(default_factory=list)
    aperture_m: list = field(default_factory=list)
    aperture_command_m: list = field(default_factory=list)
    status: list = field(default_factory=list)
    step_time_s: list = field(default_factory=list)
    solve_time_s: list = field(default_factory=list)
    new_frame: list = field(default_factory=list)
    #: Glass-to-command latency of each frame (seconds), and the frames they are of.
    latency_s: list = field(default_factory=list)
    latency_frames: list = field(default_factory=list)
    missed: int = 0

    def __len__(self) -> int:
        return len(self.time_s)


class Mailbox:
    """The newest desired state and its frame's capture time, and the hold flag (thread-safe)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._state: DesiredState | None = None
        self._capture_s = 0.0
        self.hold = False
        #: Set by :meth:`put`: a new desired state is waiting (the control thread steps at once).
        self.fresh = threading.Event()

    def put(self, state: DesiredState, capture_time_s: float) -> None:
        with self._lock:
            self._state, self._capture_s = state, capture_time_s
        self.fresh.set()

    def get(self) -> tuple[DesiredState | None, float]:
        with self._lock:
            return self._state, self._capture_s


def desired_features(features, state: DesiredState, t_s: float, horizon_s: float):
    """``(s*, ṡ*, T*, aperture*)`` of ``state`` extrapolated to ``t_s`` (module docstring)."""
    T, aperture, v, w, _ = state.at(t_s, horizon_s)
    s_star = features.project(T)
    if not (np.any(v) or np.any(w)):
        return s_star, np.zeros_like(s_star), T, aperture
    T_h = T.copy()
    T_h[:3, 3] += v * RATE_STEP_S
    T_h[:3, :3] = pin.exp3(w * RATE_STEP_S) @ T[:3, :3]
    return s_star, (features.project(T_h) - s_star) / RATE_STEP_S, T, aperture


class ControlThread:
    """The fixed-rate control thread of the module docstring.

    Parameters
    ----------
    controller:
        A :class:`~servo.control.controller.QPController` (or anything with ``features`` and ``step``).
    robot:
        The arm.
    mailbox:
        Where the main thread puts the desired states.
    rate_hz, horizon_s:
        Control rate, and how long a desired state is extrapolated with its rates.
    max_steps:
        Steps logged at most (the thread stops after them, setting :attr:`full`).
    """

    def __init__(self, controller, robot: RobotInterface, mailbox: Mailbox, rate_hz: float = 100.0,
                 horizon_s: float = 0.1, max_steps: int = 360_000):
        self.controller = controller
        self.features = controller.features
        self.robot = robot
        self.mailbox = mailbox
        self.dt = 1.0 / float(rate_hz)
        self.horizon_s = float(horizon_s)
        self.max_steps = int(max_steps)
        self.log = StepLog()
        self.full = False
        self.error: str | None = None
        #: Whether the thread runs under the real-time policy (:func:`servo.live.priority.make_realtime`).
        self.realtime = False
        self.start_time_s: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="control", daemon=True)
        self._last_frame = -1
        self._s_star = None

    def start(self) -> ControlThread:
        self._thread.start()
        return self

    def stop(self) -> None:
        """End the thread (after its current step) and command zero velocity."""
        self._stop.set()
        self.mailbox.fresh.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.robot.stop()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        self.realtime = make_realtime()
        t0 = self.start_time_s = time.perf_counter()
        k = 0
        fresh = self.mailbox.fresh
        try:
            while not self._stop.is_set() and len(self.log) < self.max_steps:
                deadline = t0 + k * self.dt
                wait = deadline - time.perf_counter()
                if wait > 0 and fresh.wait(wait) and not self._stop.is_set():
                    # A new desired state before the deadline: step now, and count the period
                    # from here (the frame's latency does not wait for the next tick).
                    t0, k = time.perf_counter(), 0
                    deadline = t0
                fresh.clear()
                start = time.perf_counter()
                late = int((start - deadline) // self.dt)
                if late >= 1:                      # woke after the next deadline: periods skipped
                    self.log.missed += late
                    k += late
                    deadline = t0 + k * self.dt
                self._step(start, deadline)
                k += 1
            self.full = len(self.log) >= self.max_steps
        except Exception as exc:  # noqa: BLE001 - reported by the loop; the arm is stopped below
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.robot.stop()

    def _step(self, start: float, deadline: float) -> None:
        js = self.robot.read_joint_state()
        state, capture_s = self.mailbox.get()
        status, q_dot, step_s, solve_s = "held", np.zeros(self.robot.nq), 0.0, 0.0
        T_star, a_cmd = None, js.aperture_m
        if state is not None:
            try:
                s_star, s_star_dot, T_star, a_cmd = desired_features(self.features, state, start,
                                                                     self.horizon_s)
                self._s_star = s_star
            except ServoError:                     # a desired pose the camera cannot see: hold
                s_star = self._s_star
        if state is not None and not self.mailbox.hold and self._s_star is not None and T_star is not None:
            out = self.controller.step(js.q, None, s_star, s_star_dot, T_star)
            status, q_dot, step_s, solve_s = str(out.status), out.q_dot, out.step_time_s, out.solve_time_s
            self.robot.send_joint_velocity(q_dot)
            self.robot.send_gripper(a_cmd)
        else:
            self.robot.stop()
            s_star_dot = None
            try:
                self.features.update(js.q)
            except ServoError:                     # a gripper point behind the camera: log the last
                pass
        sent = time.perf_counter()
        if sent > deadline + self.dt:
            self.log.missed += 1
        new = state is not None and state.frame != self._last_frame
        if new:
            self._last_frame = state.frame
            if status != "held" and capture_s >= self.start_time_s:
                self.log.latency_s.append(sent - capture_s)
                self.log.latency_frames.append(state.frame)
        self._record(start, deadline, sent, js, q_dot, s_star_dot, T_star, a_cmd, status, step_s, solve_s,
                     new)

    def _record(self, start, deadline, sent, js, q_dot, s_star_dot, T_star, a_cmd, status, step_s,
                solve_s, new) -> None:
        lg, f = self.log, self.features
        s = f.s_px.copy()
        lg.time_s.append(start)
        lg.deadline_s.append(deadline)
        lg.sent_s.append(sent)
        lg.q.append(js.q)
        lg.q_dot.append(np.array(q_dot, dtype=float))
        lg.s_px.append(s)
        lg.s_star_px.append(s.copy() if self._s_star is None else self._s_star)
        lg.s_star_dot_px_s.append(np.zeros_like(s) if s_star_dot is None else s_star_dot)
        lg.tcp.append(f.transform_tcp_to_world.copy())
        lg.desired_tcp.append(f.transform_tcp_to_world.copy() if T_star is None else T_star)
        lg.aperture_m.append(js.aperture_m)
        lg.aperture_command_m.append(a_cmd)
        lg.status.append(status)
        lg.step_time_s.append(step_s)
        lg.solve_time_s.append(solve_s)
        lg.new_frame.append(new)
