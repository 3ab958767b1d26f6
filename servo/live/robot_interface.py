"""The robot side of the live loop: a small interface, and a simulated arm implementing it.

The loop (:mod:`servo.live.loop`) talks to the arm only through :class:`RobotInterface`:

* :meth:`~RobotInterface.read_joint_state` returns the measured joints ``q`` (nq,) and their time;
* :meth:`~RobotInterface.send_joint_velocity` commands ``q̇`` (nq,), rad/s, held until the next
  command (the loop sends one every control period);
* :meth:`~RobotInterface.send_gripper` commands the gripper aperture (metres);
* :meth:`~RobotInterface.stop` commands zero velocity (the loop's end, Ctrl-C, a stalled source);
* :meth:`~RobotInterface.move_to` is called once before the loop starts commanding velocities, with
  the joints of the first desired gripper pose.

A real arm's driver subclasses :class:`RobotInterface` and implements these five (each must return
within a fraction of the control period; a driver with its own servo thread just stores the command).
Its ``move_to`` moves there with the driver's own joint-space motion and returns when arrived (or
returns at once to start servoing from where the arm is); ``stop`` must leave the arm standing.
Joint order is that of :attr:`robots.arm.Arm.control_model` (the arm's ``arm_joints``).

:class:`SimulatedArm` is the default: it integrates the held command over the wall-clock time
between calls on the Pinocchio control model, ``q(t) = integrate(q(t_k), q̇_k (t - t_k))`` (exact for a
velocity held since ``t_k``), and moves the gripper towards its command at the finger speed limit.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots.arm import Arm

from ..errors import ControllerConfigError


@dataclass(frozen=True)
class JointState:
    """Measured joints ``q`` (nq,), gripper aperture (m) and the ``time.perf_counter()`` they are of."""

    q: np.ndarray
    aperture_m: float
    time_s: float


class RobotInterface:
    """What the live loop needs from an arm (see the module docstring). Methods are thread-safe."""

    #: Number of commanded joints.
    nq: int = 0

    def read_joint_state(self) -> JointState:
        raise NotImplementedError

    def send_joint_velocity(self, q_dot: np.ndarray) -> None:
        raise NotImplementedError

    def send_gripper(self, aperture_m: float) -> None:
        raise NotImplementedError

    def stop(self) -> None:
        """Command zero joint velocity (and keep the gripper where it is)."""
        self.send_joint_velocity(np.zeros(self.nq))

    def move_to(self, q: np.ndarray) -> None:
        raise NotImplementedError


class SimulatedArm(RobotInterface):
    """An arm simulated in wall-clock time (module docstring).

    Parameters
    ----------
    arm:
        The loaded arm (:func:`robots.arm.load_arm`).
    q0:
        Initial joints (default the arm's rest configuration).
    clock:
        Time source (default ``time.perf_counter``).
    """

    def __init__(self, arm: Arm, q0: np.ndarray | None = None, clock=time.perf_counter):
        self.arm = arm
        self.nq = arm.nq
        self._clock = clock
        self._lock = threading.Lock()
        self._q = np.array(arm.q_rest if q0 is None else q0, dtype=float)
        if self._q.shape != (self.nq,):
            raise ControllerConfigError(f"q0 must have shape ({self.nq},), got {self._q.shape}")
        self._q_dot = np.zeros(self.nq)
        self._aperture = float(arm.gripper.aperture_max_m)
        self._aperture_cmd = self._aperture
        self._t = clock()

    def _advance(self, now: float) -> None:
        """Integrate the held command from the last call to ``now`` (lock held)."""
        dt = now - self._t
        if dt > 0:
            self._q = pin.integrate(self.arm.control_model, self._q, self._q_dot * dt)
            self._aperture = self.arm.gripper.follow(self._aperture, self._aperture_cmd, dt)
        self._t = now

    def read_joint_state(self) -> JointState:
        with self._lock:
            now = self._clock()
            self._advance(now)
            return JointState(self._q.copy(), self._aperture, now)

    def send_joint_velocity(self, q_dot: np.ndarray) -> None:
        q_dot = np.asarray(q_dot, dtype=float)
        if q_dot.shape != (self.nq,) or not np.all(np.isfinite(q_dot)):
            q_dot = np.zeros(self.nq)          # never integrate a malformed command
        with self._lock:
            self._advance(self._clock())
            self._q_dot = q_dot.copy()

    def send_gripper(self, aperture_m: float) -> None:
        with self._lock:
            self._advance(self._clock())
            self._aperture_cmd = float(aperture_m)

    def move_to(self, q: np.ndarray) -> None:
        """Place the simulated arm at ``q`` at once, standing still."""
        with self._lock:
            self._q = np.array(q, dtype=float)
            self._q_dot = np.zeros(self.nq)
            self._t = self._clock()

    @property
    def commanded_velocity(self) -> np.ndarray:
        """The velocity held now (a copy)."""
        with self._lock:
            return self._q_dot.copy()
