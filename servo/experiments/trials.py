"""Simulated grasp trials: the whole chain, from a rendered glove video to the gripper closing.

One trial (seed ``k``):

1. an object (an upright box) is placed on the table at a random place of the trial region, with a
   random width, height and yaw; the grasp is a top grasp at its centre, closing across its faces;
2. an operator's demonstration reaching for it and closing a pinch is made
   (:mod:`servo.teleop.demonstration`), performed by an operator drawn for the trial (speed,
   hesitation, tremor: :mod:`servo.teleop.operator`), **rendered** as a glove video by the project's
   renderer and **tracked** by the project's tracker (``vision="truth"`` skips the two for ablations only);
3. the tracked posture track becomes the desired gripper trajectory (:mod:`servo.teleop.desired`) and, for
   each feature set (``"2"``, ``"3"``, ...), the desired features ``s*(t)``, ``ṡ*(t)``;
4. the arm, started at the inverse kinematics of the first desired pose, servoes on them in the
   closed-loop simulation (:mod:`servo.control.simulation`) with camera noise, frame drops and latency;
5. at the closing time of the demonstration the grasp is judged
   (:func:`servo.experiments.grasp_judgement.judge_grasp`; the servo errors are reported over the
   approach, up to that time): **success** when the object lies
   between the fingers (the half aperture exceeds the object's half width plus its offset along the
   closing axis), the TCP is within ``clearance_m`` of the grasp point across the closing axis (along
   the approach and sideways), the closing axis is within ``max_axis_deg`` of the object's grasp axis,
   and the fingertips stay ``table_clearance_m`` above the table.

Everything is seeded from the trial's seed, so the same seeds give the same results on any executor.
A trial that cannot be run (the hand leaves the glove camera's view, the arm cannot reach, the robot
camera does not see the gripper, ...) is *failed* with its reason; the sweep goes on.
"""

from __future__ import annotations

import functools
import math
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, as_completed
from dataclasses import replace

import numpy as np

from handposture.camera import PinholeCamera
from handposture.errors import HandPostureError
from handposture.model import HandModel, load_hand_model
from handposture.render import RenderOptions, render_sequence
from handposture.track import TrackFrame
from robots.arm import Arm, load_arm
from robots.errors import RobotsError
from robots.inverse_kinematics import solve_tcp_pose
from robots.scene import Box, Scene, default_scene

from ..control.controller import QPController
from ..control.feature_trajectory import feature_trajectory_from_poses
from ..control.features import GripperPointFeatures
from ..control.ibvs import IBVSController
from ..control.simulation import SimulationConfig, SimulationLog, simulate
from ..control.tasks import PoseTask
from ..errors import ServoError
from ..teleop.demonstration import Demonstration, make_demonstration
from ..teleop.desired import DesiredTrajectory, desired_from_track
from ..teleop.mapping import ServoSetup, load_setup
from ..teleop.operator import OperatorStyle, draw_operator
from .grasp_judgement import (
    grasp_pose,
    judge_grasp,
    sample_object,
    table_guard,
    table_penetration,
    wrong_pose_events,
)
from .trial_config import TrialConfig, TrialRecord, TrialResult


# ---------------------------------------------------------------------- per-process caches
@functools.lru_cache(maxsize=4)
def _arm(name: str) -> Arm:
    return load_arm(name)


@functools.lru_cache(maxsize=4)
def _scene(name: str) -> Scene:
    return default_scene(name)


@functools.lru_cache(maxsize=1)
def _model() -> HandModel:
    return load_hand_model()


@functools.lru_cache(maxsize=4)
def _setup(path: str | None) -> ServoSetup:
    return load_setup(path)


# ---------------------------------------------------------------------- stages
def track_demonstration(
    demo: Demonstration, model: HandModel, camera: PinholeCamera, options: RenderOptions, seed: int,
    vision: str,
) -> tuple[list[TrackFrame], float, float]:
    """Render the demonstration and track it; returns ``(track, render_s, track_s)``."""
    frames: list[TrackFrame] = []
    render_s = track_s = 0.0
    if vision == "truth":
        start = time.perf_counter()
        fingers, markers = demo.sequence.points_camera(model)
        for i in range(len(demo.sequence)):
            frames.append(TrackFrame(frame=i, time_s=demo.sequence.time_s(i), ok=True,
                                     posture=demo.sequence.posture(i), points_camera_m=fingers[i],
                                     markers_camera_m=markers[i]))
        return frames, 0.0, time.perf_counter() - start
    from handposture.tracker import HandTracker

    tracker = HandTracker(model, camera)
    images = render_sequence(demo.sequence, model, camera, options, seed, truth=False)
    start = time.perf_counter()
    for i, (image, _) in enumerate(images):
        t0 = time.perf_counter()
        render_s += t0 - start
        frames.append(tracker.track(image, frame=i, time_s=demo.sequence.time_s(i)))
        start = time.perf_counter()
        track_s += start - t0
    return frames, render_s, track_s


def _controller(arm: Arm, scene: Scene, feature_set: str, config: TrialConfig):
    features = GripperPointFeatures(arm, scene.camera, feature_set, depth_scale=1.0 + config.depth_error)
    dt = 1.0 / config.control_rate_hz
    if config.controller == "ibvs":
        return IBVSController(features, dt, gain=config.gain)
    table = table_guard(arm, scene, config) if config.table_limit else None
    pose = PoseTask(config.gain) if config.pose_task else None
    return QPController.default(features, dt, gain=config.gain, solver=config.solver, table=table, pose=pose)


def _failed(seed: int, feature_sets: Iterable[str], reason: str, **extra) -> list[TrialResult]:
    return [TrialResult(seed=seed, feature_set=fs, success=False, failed=True, reason=reason, **extra)
            for fs in feature_sets]


def trial_grasp(seed: int, config: TrialConfig) -> tuple[np.random.Generator, Box, np.ndarray, float]:
    """Trial ``seed``'s random generator (after drawing the object), object, grasp pose (4, 4) and
    the aperture its demonstration opens the pinch to; the generator then draws the demonstration."""
    rng = np.random.default_rng([int(seed), 20261213])
    scene = _scene(config.robot)
    obj = sample_object(rng, config, scene.table)
    lo, hi = config.object_yaw_deg
    if hi > lo:  # a generator of its own: the trial's other draws stay as they were
        yaw = np.random.default_rng([int(seed), 20261217]).uniform(lo, hi)
        obj = replace(obj, yaw_rad=math.radians(yaw))
    G = grasp_pose(obj, scene.table, config)
    open_aperture = _arm(config.robot).gripper.clip(float(obj.size_m[1]) + config.open_margin_m)
    return rng, obj, G, open_aperture


#: Ranges the robot camera's imperfections are drawn from with ``random_imperfections``: feature noise
#: (px), frame drops (probability), latency (s: up to 2 frames at 50 Hz), relative depth error.
IMPERFECTION_RANGES = {"noise_px": (0.0, 1.0), "drop_probability": (0.0, 0.10), "latency_s": (0.0, 0.04),
                       "depth_error": (-0.2, 0.2)}


def with_random_imperfections(seed: int, config: TrialConfig) -> TrialConfig:
    """``config`` with the robot camera's imperfections drawn for trial ``seed`` from
    :data:`IMPERFECTION_RANGES` (uniformly, a generator of its own so the trial is otherwise unchanged)."""
    rng = np.random.default_rng([int(seed), 140])
    return replace(config, random_imperfections=False,
                   **{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in IMPERFECTION_RANGES.items()})


def trial_glove_camera(seed: int, config: TrialConfig, setup) -> PinholeCamera:
    """The glove camera of trial ``seed``: ``config.glove_camera``, placed (its ``camera_pose``) at a
    pose drawn within the setup's stated range (:meth:`servo.teleop.mapping.ServoSetup.hand_camera_pose`,
    a generator of its own so that the other draws of the trial stay as they were); without a range,
    ``config.glove_camera`` itself."""
    if setup.hand_camera_position_range_m == 0 and setup.hand_camera_aim_range_deg == 0:
        return config.glove_camera
    pose = setup.hand_camera_pose(np.random.default_rng([int(seed), 20261215]))
    return replace(config.glove_camera, transform_camera_to_world=pose)


def with_trial_glove_camera(seed: int, config: TrialConfig, setup) -> TrialConfig:
    """``config`` with trial ``seed``'s glove camera (:func:`trial_glove_camera`) in place of its own."""
    return replace(config, glove_camera=trial_glove_camera(seed, config, setup))


def trial_operator(seed: int, config: TrialConfig) -> OperatorStyle:
    """How trial ``seed``'s operator moves: drawn from ``config.operator`` (a generator of its own),
    or exactly as planned when it is None."""
    if config.operator is None:
        return OperatorStyle()
    return draw_operator(np.random.default_rng([int(seed), 20261216]), config.operator)


def trial_demonstration(seed: int, config: TrialConfig, setup: ServoSetup, model: HandModel,
                        grasp: tuple | None = None, operator: OperatorStyle | None = None) -> Demonstration:
    """Trial ``seed``'s demonstration for ``config``'s glove camera (the trial's is
    :func:`trial_glove_camera`): of its grasp (``grasp``, what :func:`trial_grasp` gives, drawn when
    None; its generator then draws the demonstration) by its operator (:func:`trial_operator` when
    None).

    Raises
    ------
    DesiredTrajectoryError
        If the hand would leave the glove camera's view (:func:`make_demonstration`).
    """
    rng, _obj, G, open_aperture = trial_grasp(seed, config) if grasp is None else grasp
    operator = trial_operator(seed, config) if operator is None else operator
    return make_demonstration(model, config.glove_camera, setup, G, open_aperture, rng, config.plan,
                              operator=operator)


def run_trial_record(seed: int, config: TrialConfig) -> list[TrialRecord]:
    """Run trial ``seed`` for every feature set of ``config``, keeping everything (:class:`TrialRecord`)."""
    if config.random_imperfections:
        config = with_random_imperfections(seed, config)
    model, arm, scene = _model(), _arm(config.robot), _scene(config.robot)
    setup = _setup(config.setup_path)
    config = with_trial_glove_camera(seed, config, setup)
    grasp = trial_grasp(seed, config)
    _, obj, G, _ = grasp
    operator = trial_operator(seed, config)
    conditions = dict(object_center_m=tuple(float(v) for v in obj.center_m),
                      object_yaw_deg=math.degrees(obj.yaw_rad), **operator.as_dict())
    gripper = arm.gripper
    try:
        demo = trial_demonstration(seed, config, setup, model, grasp, operator)
        track, render_s, track_s = track_demonstration(demo, model, config.glove_camera,
                                                       config.render_options, int(seed), config.vision)
        desired = desired_from_track(track, model, setup, (gripper.aperture_min_m, gripper.aperture_max_m),
                                     config.glove_camera)
    except (HandPostureError, RobotsError, ServoError) as exc:
        return [TrialRecord(r, None, (), None, None, scene)
                for r in _failed(seed, config.feature_sets, str(exc), **conditions)]
    ok_rate = float(np.mean([f.ok for f in track]))
    records = []
    for fs in config.feature_sets:
        start = time.perf_counter()
        common = dict(seed=int(seed), feature_set=fs, track_ok_rate=ok_rate, render_s=render_s,
                      track_s=track_s, **conditions)
        try:
            log = servo_desired(desired, arm, scene, fs, config, seed=int(seed))
        except (RobotsError, ServoError) as exc:
            records.append(TrialRecord(TrialResult(success=False, failed=True, reason=str(exc), **common),
                                       demo, tuple(track), desired, None, scene))
            continue
        judgement = judge_grasp(log, obj, scene.table, G, demo.closing_time_s, config)
        steps, depth_mm = table_penetration(log, table_guard(arm, scene, config))
        wrong_events, wrong_steps = wrong_pose_events(log, scene.camera, arm.point_set(fs).points_tcp_m)
        result = TrialResult(success=judgement.success, failed=False, reason=judgement.reason,
                             **judgement.measures(), table_penetration_steps=steps,
                             wrong_pose_events=wrong_events, wrong_pose_steps=wrong_steps,
                             table_penetration_mm=depth_mm, **common, **log_figures(log, demo.closing_time_s),
                             servo_s=time.perf_counter() - start)
        records.append(TrialRecord(result, demo, tuple(track), desired, log, scene))
    return records


def servo_desired(desired: DesiredTrajectory, arm: Arm, scene: Scene, feature_set: str,
                  config: TrialConfig, seed: int = 0) -> SimulationLog:
    """Servo the arm along a desired gripper trajectory with the controller of ``config``.

    The trajectory is sampled at the control rate (to ``settle_s`` past its end) and projected into the
    robot camera for ``feature_set``; the arm starts at the inverse kinematics of the first pose.

    Raises
    ------
    RobotsError
        The first pose is out of the arm's reach, or the camera does not see the gripper.
    ServoError
        A desired feature is behind the camera or outside the image.
    """
    dt = 1.0 / config.control_rate_hz
    times = np.arange(desired.times_s[0], desired.times_s[-1] + config.settle_s + 1e-9, dt)
    poses, apertures = desired.sample(times)
    start = poses[0].copy()
    if config.table_limit and config.controller != "ibvs":
        # The arm starts where the table limit allows: a first pose below it is lifted.
        start = table_guard(arm, scene, config).lifted(start)
    q0 = solve_tcp_pose(arm, start)
    traj = feature_trajectory_from_poses(scene.camera, arm.point_set(feature_set), times, poses, apertures)
    sim_config = SimulationConfig(noise_px=config.noise_px, drop_probability=config.drop_probability,
                                  latency_s=config.latency_s, camera_rate_hz=config.camera_rate_hz,
                                  seed=int(seed))
    return simulate(_controller(arm, scene, feature_set, config), traj, q0, sim_config)


def log_figures(log: SimulationLog, until_s: float | None = None) -> dict:
    """The error, violation and timing figures of one servo log (the report's per-trial figures).

    Errors are over the steps up to ``until_s`` (all steps when None): in a grasp trial, up to the
    closing, since once the pinch closes the thumb-index geometry no longer describes a grasp pose.
    Violations and step times are over every step.
    """
    mask = np.ones(len(log.time_s), dtype=bool) if until_s is None else log.time_s <= until_s
    return dict(
        feature_error_px_rms=log.feature_error_rms_px(mask),
        orientation_error_deg_rms=float(np.sqrt(np.nanmean(log.orientation_error_deg[mask] ** 2))),
        orientation_error_deg_max=float(np.nanmax(log.orientation_error_deg[mask])),
        position_error_mm_rms=1000 * float(np.sqrt(np.nanmean(log.position_error_m[mask] ** 2))),
        joint_limit_violations=int(log.joint_limit_violations), fov_violations=int(log.fov_violations),
        step_time_us_median=1e6 * float(np.median(log.step_time_s)))


def run_trial(seed: int, config: TrialConfig) -> list[TrialResult]:
    """Run trial ``seed`` for every feature set; never raises for a trial's own problems.

    Unexpected errors are caught too (the sweep goes on) and reported with their type and place.
    """
    try:
        return [r.result for r in run_trial_record(seed, config)]
    except Exception as exc:  # noqa: BLE001 - a sweep of thousands must not die on one trial
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return _failed(seed, config.feature_sets,
                       f"internal error {type(exc).__name__}: {exc} (at {where.filename}:{where.lineno})")


def run_trials(seeds: Iterable[int], config: TrialConfig, executor: Executor | None = None,
               progress: Callable[[int, int], None] | None = None, store=None) -> list[TrialResult]:
    """Run many trials, on ``executor`` (any ``concurrent.futures.Executor``: a process pool, a
    Dask ``Client.get_executor()``) or in this process when ``None``.

    Parameters
    ----------
    seeds, config:
        The trials: one per seed, each for every feature set of ``config``.
    executor:
        Where they run (``None``: here, one after the other).
    progress:
        ``progress(done, total)`` is called after each seed (seeds taken from ``store`` count as done).
    store:
        A :class:`servo.experiments.trial_store.TrialStore`: the feature sets of a seed it holds are not
        run again, and each seed's results are added to it as soon as they come (a worker that died is
        not stored, so that seed runs again next time).

    Returns
    -------
    list of TrialResult
        Sorted by seed, then feature set, whatever order the trials finish in.
    """
    seeds = [int(s) for s in seeds]
    results: list[TrialResult] = []
    todo: list[tuple[int, TrialConfig]] = []
    for seed in seeds:
        missing = store.missing(seed, config.feature_sets) if store is not None else config.feature_sets
        if store is not None:
            results.extend(store.stored(seed, config.feature_sets))
        if missing:
            todo.append((seed, config if missing == config.feature_sets
                         else replace(config, feature_sets=missing)))
    done = len(seeds) - len(todo)
    if progress and done:
        progress(done, len(seeds))
    for seed_results, worker_ok in _run_all(todo, executor):
        results.extend(seed_results)
        if store is not None and worker_ok:
            store.add(seed_results)
        done += 1
        if progress:
            progress(done, len(seeds))
    order = {fs: i for i, fs in enumerate(config.feature_sets)}
    return sorted(results, key=lambda r: (r.seed, order.get(r.feature_set, 99)))


def _run_all(todo: list[tuple[int, TrialConfig]], executor: Executor | None):
    """Yield ``(results, worker_ok)`` per trial of ``todo`` as they finish; ``worker_ok`` is False when
    the worker died (its seed is failed with the reason, but is worth running again)."""
    if executor is None:
        for seed, cfg in todo:
            yield run_trial(seed, cfg), True
        return
    futures = {executor.submit(run_trial, seed, cfg): (seed, cfg) for seed, cfg in todo}
    for future in as_completed(futures):
        seed, cfg = futures[future]
        try:
            yield future.result(), True
        except Exception as exc:  # noqa: BLE001 - a worker that died (memory, signal): the sweep goes on
            yield _failed(seed, cfg.feature_sets, f"worker failed: {type(exc).__name__}: {exc}"), False
