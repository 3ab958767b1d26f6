"""The live master-slave loop: camera -> tracker -> causal desired grasp -> QP at a fixed rate -> arm.

Threads:

* the **capture thread** (:class:`servo.live.source.LatestFrame`) keeps only the newest frame;
* the **main thread** (:func:`run_live`) takes each newest frame, has it tracked
  (:class:`handposture.tracker.HandTracker`, by default in a worker process:
  :mod:`servo.live.tracker_process`), updates the causal desired grasp
  (:class:`servo.live.causal_desired.CausalDesiredGrasp`) and hands the new desired state to the
  control thread; before the first one it moves the arm to the inverse kinematics of the first
  desired pose (:meth:`RobotInterface.move_to`) and starts the control thread;
* the **control thread** (:class:`servo.live.control.ControlThread`) runs the controller at its own
  rate on the newest desired state, extrapolated between frames, and commands the arm; it asks for
  the real-time policy and the capture thread yields (:mod:`servo.live.priority`).

The loop ends at the end of a file, on Ctrl-C (or SIGTERM), after ``max_duration_s``, or when the
source has delivered no frame for ``source_timeout_s``; after ``hold_after_s`` without a frame the arm
already holds (zero velocity). Whatever the end, the arm is stopped before :func:`run_live` returns
or raises. Python's thread switch interval is lowered during the run (:data:`SWITCH_INTERVAL_S`) so
that the control thread gets the interpreter within a fraction of a millisecond of its deadline, and
OpenCV keeps to one worker thread (:data:`~servo.live.tracker_process.TRACKER_CV_THREADS`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from handposture.so3 import angle
from handposture.track import TrackFrame
from handposture.values import check_fields
from robots.inverse_kinematics import solve_tcp_pose

from ..control.limits import TableLimit
from ..control.simulation import SimulationLog
from ..errors import ControllerConfigError
from .causal_desired import CausalDesiredGrasp, DesiredState
from .control import ControlThread, Mailbox
from .metrics import live_measures
from .robot_interface import RobotInterface
from .source import LatestFrame
from .tracker_process import TRACKER_CV_THREADS, TrackerProcess, TrackerProcessError

#: Python's thread switch interval during a live run, seconds (the default is 5 ms).
SWITCH_INTERVAL_S = 2e-4

#: How long the main thread waits for a frame before checking the source and the end, seconds.
POLL_S = 0.02


@dataclass(frozen=True)
class LiveConfig:
    """Parameters of :func:`run_live` (seconds, hertz).

    Attributes
    ----------
    control_rate_hz:
        Rate of the control thread.
    horizon_s:
        Longest extrapolation of a desired state with its rates (then held with zero rate).
    hold_after_s, source_timeout_s:
        Without a new frame for ``hold_after_s`` the arm holds; for ``source_timeout_s`` the loop ends.
    max_duration_s:
        The loop ends after this long (bounds the logs' memory: about 1 kB per control step).
    tracker_delay_s:
        Artificial delay added to each tracked frame (to test a slow tracker).
    tracker_process:
        Track in a worker process (:class:`~servo.live.tracker_process.TrackerProcess`), off the
        control thread's interpreter (the tracker must be picklable).
    tracker_spin:
        The worker process polls for frames instead of sleeping between them (a core kept busy for
        about a millisecond less latency a frame; see :class:`~servo.live.tracker_process.TrackerProcess`).
    """

    control_rate_hz: float = 100.0
    horizon_s: float = 0.1
    hold_after_s: float = 0.25
    source_timeout_s: float = 3.0
    max_duration_s: float = 3600.0
    tracker_delay_s: float = 0.0
    tracker_process: bool = True
    tracker_spin: bool = True

    def __post_init__(self):
        check_fields(self, ("control_rate_hz", "horizon_s", "hold_after_s", "source_timeout_s",
                            "max_duration_s"), lambda v: 0 < v < float("inf"),
                     "live config: {name} must be a positive number, got {value}", ControllerConfigError)
        if not 0 <= self.tracker_delay_s < 10:
            raise ControllerConfigError(f"live config: tracker_delay_s must be in [0, 10), "
                                        f"got {self.tracker_delay_s}")


@dataclass
class LiveResult:
    """What a live run returns: the posture track, the servo log, the measures and how it ended.

    ``log`` is None when the control thread never started (no usable hand posture was seen).
    """

    frames: list[TrackFrame]
    log: SimulationLog | None
    measures: dict
    end_reason: str
    interrupted: bool = False
    hold_events: int = 0
    desired_frames: int = 0
    events: list[str] = field(default_factory=list)
    #: Every frame's glass-to-command latency (seconds), in the order the commands were sent.
    latency_s: tuple[float, ...] = ()


def _arm_start(robot: RobotInterface, arm, state: DesiredState, guard=None) -> None:
    """Move the arm to the inverse kinematics of the first desired pose, lifted (as the offline
    trials start) until the table ``guard``'s points clear it when it is below."""
    T = state.transform_tcp_to_world if guard is None else guard.lifted(state.transform_tcp_to_world)
    robot.move_to(solve_tcp_pose(arm, T))


class _Run:
    """The main thread's state during :func:`run_live`."""

    def __init__(self, capture, tracker, estimator, controller, robot, config, arm, progress, on_frame):
        self.capture, self.tracker, self.estimator = capture, tracker, estimator
        self.robot, self.config, self.arm = robot, config, arm
        self.progress = progress or (lambda message: None)
        self.on_frame = on_frame
        self.mailbox = Mailbox()
        limits = getattr(controller, "limits", ())
        self.guard = next((lim for lim in limits if isinstance(lim, TableLimit)), None)
        self.control = ControlThread(controller, robot, self.mailbox, config.control_rate_hz,
                                     config.horizon_s,
                                     max_steps=int(config.max_duration_s * config.control_rate_hz) + 10)
        self.frames: list[TrackFrame] = []
        self.tracker_s: list[float] = []
        self.holding = False
        self.hold_events = 0
        self.events: list[str] = []

    def say(self, message: str) -> None:
        self.events.append(message)
        self.progress(message)

    def silence(self, now: float) -> str | None:
        """Hold the arm on a silent source; the end reason once it has been silent too long."""
        silent = self.capture.seconds_since_frame(now)
        if silent > self.config.hold_after_s and not self.holding and self.control.running:
            self.holding = self.mailbox.hold = True
            self.hold_events += 1
            self.say(f"{self.capture.reader.name} delivers no frame ({silent:.2f} s): the arm holds")
        if silent > self.config.source_timeout_s:
            return (f"{self.capture.reader.name} delivered no frame for {self.config.source_timeout_s:g} s "
                    f"(read failures: {self.capture.read_failures}); the loop ended")
        return None

    def frame(self, live) -> None:
        if self.holding:
            self.holding = self.mailbox.hold = False
            self.say(f"{self.capture.reader.name} delivers frames again: the arm follows")
        t0 = time.perf_counter()
        record = self.tracker.track(live.image, live.index, live.media_time_s, defer=True)
        if self.config.tracker_delay_s:
            time.sleep(max(0.0, self.config.tracker_delay_s - (time.perf_counter() - t0)))
        self.tracker_s.append(time.perf_counter() - t0)
        self.frames.append(record)
        state = self.estimator.update(record, live.capture_time_s)
        if state is not None:
            if not self.control.running and self.control.start_time_s is None:
                _arm_start(self.robot, self.arm, state, self.guard)
                self.control.start()
                self.say("the arm follows the hand")
            self.mailbox.put(state, live.capture_time_s)
        self.tracker.settle()  # the tracker's deferred work, once the control thread has the frame
        if self.on_frame is not None:
            self.on_frame(record, state)

    def loop(self) -> str:
        start = time.perf_counter()
        while True:
            live = self.capture.take(POLL_S)
            now = time.perf_counter()
            if live is not None:
                self.frame(live)
            elif self.capture.exhausted:
                return (f"the source ended ({self.capture.error})" if self.capture.error
                        else "end of the video")
            elif (reason := self.silence(now)) is not None:
                return reason
            if self.control.error:
                return f"the control thread failed: {self.control.error}"
            if self.control.full or now - start > self.config.max_duration_s:
                return f"the {self.config.max_duration_s:g} s limit of a run was reached"


def run_live(capture: LatestFrame, tracker, estimator: CausalDesiredGrasp, controller,
             robot: RobotInterface, arm, config: LiveConfig | None = None,
             progress: Callable[[str], None] | None = None,
             on_frame: Callable[[TrackFrame, DesiredState | None], None] | None = None) -> LiveResult:
    """Run the live loop of the module docstring until it ends; the arm is stopped on return.

    Parameters
    ----------
    capture:
        The capture thread (not started; started here, stopped on return).
    tracker:
        A :class:`handposture.tracker.HandTracker`: ``track(image, frame, time_s, defer=True)``, whose
        colour-model update is done by ``settle()`` once the desired state is with the control thread
        (off the frame's latency).
    estimator, controller, robot, arm:
        Desired grasp, controller (its ``features`` are the arm's point set in the robot camera), the
        arm's interface and its model (:class:`robots.arm.Arm`, for the inverse kinematics).
    progress:
        Called with a line for people at each event (start, hold, resume).
    on_frame:
        Called after each tracked frame with its record and the new desired state (e.g. a viewer).

    Returns
    -------
    LiveResult
        Ctrl-C (``KeyboardInterrupt``) ends the run like the end of a video, with ``interrupted`` set.
    """
    cfg = config or LiveConfig()
    run = _Run(capture, tracker, estimator, controller, robot, cfg, arm, progress, on_frame)
    old_interval, old_threads = sys.getswitchinterval(), cv2.getNumThreads()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    cv2.setNumThreads(TRACKER_CV_THREADS)
    interrupted, worker = False, None
    try:
        if cfg.tracker_process:
            run.tracker = worker = TrackerProcess(tracker, spin=cfg.tracker_spin)
        capture.start()
        reason = run.loop()
    except KeyboardInterrupt:
        interrupted, reason = True, "interrupted"
    except TrackerProcessError as exc:
        reason = str(exc)
    finally:
        run.control.stop()
        robot.stop()
        capture.stop()
        if worker is not None:
            worker.close()
        sys.setswitchinterval(old_interval)
        cv2.setNumThreads(old_threads)
    log = step_log_to_simulation_log(run.control, capture.start_time_s) if len(run.control.log) else None
    measures = _measures(run, capture)
    return LiveResult(run.frames, log, measures, reason, interrupted, run.hold_events,
                      estimator.tracked, run.events, tuple(run.control.log.latency_s))


def _measures(run: _Run, capture: LatestFrame) -> dict:
    lg = run.control.log
    steps = np.asarray(lg.time_s)
    s, s_star = np.asarray(lg.s_px), np.asarray(lg.s_star_px)
    active = np.asarray([st != "held" for st in lg.status], dtype=bool)
    out = live_measures(lg.latency_s, run.tracker_s, steps - np.asarray(lg.deadline_s),
                        np.asarray(lg.sent_s) - steps, lg.missed, capture.dropped, capture.published,
                        len(run.frames), s[active] if active.any() else s[:0],
                        s_star[active] if active.any() else s_star[:0], run.control.dt)
    out["frames_tracked_ok"] = int(sum(f.ok for f in run.frames))
    out["control_realtime"] = bool(run.control.realtime)
    out["held_steps"] = int((~active).sum())
    out["hold_events"] = run.hold_events
    return out


def step_log_to_simulation_log(control: ControlThread, origin_s: float) -> SimulationLog:
    """The control thread's records as a :class:`servo.control.simulation.SimulationLog` (times from
    ``origin_s``, the source's start), so that the offline figures, plots and viewer apply."""
    lg, arm = control.log, control.features.arm
    T, Td = np.asarray(lg.tcp), np.asarray(lg.desired_tcp)
    s, s_star = np.asarray(lg.s_px), np.asarray(lg.s_star_px)
    dp = np.linalg.norm(T[:, :3, 3] - Td[:, :3, 3], axis=1)
    ang = np.degrees(angle(Td[:, :3, :3], T[:, :3, :3]))
    q = np.asarray(lg.q)
    margin = next((float(lim.margin_px) for lim in getattr(control.controller, "limits", ())
                   if hasattr(lim, "margin_px")), 0.0)
    cam = control.features.camera
    uv = s.reshape(len(s), -1, 2)
    fov = int(np.sum(~np.all(cam.in_image(uv, margin - 1e-6), axis=1)))
    times = np.asarray(lg.time_s) - origin_s
    return SimulationLog(
        time_s=times, q=q, q_dot=np.asarray(lg.q_dot), s_px=s, s_measured_px=s.copy(), s_star_px=s_star,
        s_star_dot_px_s=np.asarray(lg.s_star_dot_px_s), feature_error_px=s - s_star,
        transform_tcp_to_world=T, desired_transform_tcp_to_world=Td, position_error_m=dp,
        orientation_error_deg=ang, aperture_m=np.asarray(lg.aperture_m),
        aperture_command_m=np.asarray(lg.aperture_command_m), status=np.asarray(lg.status, dtype=str),
        step_time_s=np.asarray(lg.step_time_s), solve_time_s=np.asarray(lg.solve_time_s),
        frame_received=np.asarray(lg.new_frame, dtype=bool),
        joint_limit_violations=int(sum(arm.limits.violations(qk) > 0 for qk in q)),
        fov_violations=fov, fov_margin_px=margin, solver=str(getattr(control.controller, "solver", "")))
