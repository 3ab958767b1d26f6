"""``handservo bench --only servo``: accuracy and speed of the visual servo controller.

The Panda in the default scene tracks one smooth moving desired trajectory, made from a TCP pose
trajectory (:func:`smooth_pose_trajectory`: sums of sines in translation and rotation about a nominal
pose), projected through the robot camera with feed-forward ``ṡ*``. For each feature set ``"2"``,
``"3"``, ``"4"`` the main run is the QP controller with the default back end (OSQP, persistent); the
same run is repeated with every other back end and with the IBVS baseline for the step times (median
and 95th percentile, microseconds) next to the bare QP solve time (the floor). Errors are counted once
converged (after ``settle_s``); violations over the whole run. A last run adds camera noise, frame
drops, latency and depth error to the 3-point QP.

The IBVS baseline enforces no joint position and no field-of-view limit (only a uniform scaling to
the velocity limits), so its violation counts are not expected to be zero; the table marks its rows.
"""

from __future__ import annotations

import time

import numpy as np

from robots.arm import load_arm
from robots.scene import default_scene

from ..control.controller import QPController
from ..control.feature_trajectory import feature_trajectory_from_poses
from ..control.features import GripperPointFeatures
from ..control.ibvs import IBVSController
from ..control.pose_trajectories import smooth_pose_trajectory
from ..control.qp import available_backends
from ..control.simulation import SimulationConfig, SimulationLog, simulate

FEATURE_SETS = ("2", "3", "4")
DT_S = 0.01
SETTLE_S = 2.0
FOV_MARGIN_PX = 20.0


def _scenario(duration_s: float):
    arm = load_arm("panda")
    scene = default_scene("panda")
    q0 = np.array(arm.q_rest)
    nominal = arm.tcp_pose(q0)
    nominal[:3, 3] += np.array([0.05, 0.0, -0.10])    # start ~11 cm from the robot's rest pose
    t, poses = smooth_pose_trajectory(nominal, duration_s, DT_S)
    return arm, scene, q0, t, poses


def _metrics(log: SimulationLog) -> dict:
    m = log.after(SETTLE_S)
    return {
        "feature_error_px_rms": log.feature_error_rms_px(m),
        "orientation_error_deg_rms": float(np.sqrt(np.mean(log.orientation_error_deg[m] ** 2))),
        "orientation_error_deg_max": float(np.max(log.orientation_error_deg[m])),
        "position_error_mm_rms": float(1e3 * np.sqrt(np.mean(log.position_error_m[m] ** 2))),
        "joint_limit_violations": int(log.joint_limit_violations),
        "fov_violations": int(log.fov_violations),
        "step_time_us_median": float(1e6 * np.median(log.step_time_s)),
        "step_time_us_p95": float(1e6 * np.percentile(log.step_time_s, 95)),
        "solve_time_us_median": float(1e6 * np.median(log.solve_time_s)),
        "solve_time_us_p95": float(1e6 * np.percentile(log.solve_time_s, 95)),
        "steps": int(log.time_s.size),
        "steps_not_solved": int(np.sum((log.status != "solved") & (log.status != "unconstrained"))),
    }


def _reference_op_us() -> float:
    """Median time of one small NumPy call (adding two 7-vectors), microseconds: the machine's
    per-call overhead, to read the step times against (the control step is dominated by such calls)."""
    a, b = np.ones(7), np.ones(7)
    times = []
    for _ in range(2000):
        t0 = time.perf_counter()
        a + b  # noqa: B018 - timed on purpose
        times.append(time.perf_counter() - t0)
    return float(1e6 * np.median(times))


def run(quick: bool = False, progress=None) -> dict:
    """Run the servo benchmark; see the module docstring. JSON-serialisable results."""
    duration = 6.0 if quick else 20.0
    arm, scene, q0, t, poses = _scenario(duration)
    backends = ["osqp", "daqp"] + [b for b in available_backends() if b not in ("osqp", "daqp")]
    if quick:
        backends = ["osqp", "daqp"]
    results: dict = {"robot": arm.name, "dt_s": DT_S, "duration_s": duration, "settle_s": SETTLE_S,
                     "fov_margin_px": FOV_MARGIN_PX, "gain": 10.0,
                     "reference_numpy_call_us": _reference_op_us()}
    for name in FEATURE_SETS:
        points = arm.point_set(name)
        traj = feature_trajectory_from_poses(scene.camera, points, t, poses, margin_px=FOV_MARGIN_PX)
        per_backend = {}
        for backend in backends:
            if progress:
                progress(f"bench servo: {name} points, QP {backend}")
            ctrl = QPController.default(GripperPointFeatures(arm, scene.camera, points), DT_S,
                                        fov_margin_px=FOV_MARGIN_PX, solver=backend)
            per_backend[backend] = _metrics(simulate(ctrl, traj, q0))
        if progress:
            progress(f"bench servo: {name} points, IBVS")
        ibvs = IBVSController(GripperPointFeatures(arm, scene.camera, points), DT_S, gain=10.0)
        per_backend["ibvs"] = _metrics(simulate(ibvs, traj, q0, fov_margin_px=FOV_MARGIN_PX))
        main = dict(per_backend["osqp"])
        main["backends"] = per_backend
        results[name] = main
    if progress:
        progress("bench servo: 3 points, QP osqp with noise, drops, latency, depth error")
    cfg = SimulationConfig(noise_px=0.5, drop_probability=0.05, latency_s=0.02, depth_error=0.1, seed=1)
    points = arm.point_set("3")
    traj = feature_trajectory_from_poses(scene.camera, points, t, poses, margin_px=FOV_MARGIN_PX)
    ctrl = QPController.default(GripperPointFeatures(arm, scene.camera, points), DT_S,
                                fov_margin_px=FOV_MARGIN_PX)
    results["3_perturbed"] = {**_metrics(simulate(ctrl, traj, q0, cfg)),
                              "noise_px": cfg.noise_px, "drop_probability": cfg.drop_probability,
                              "latency_s": cfg.latency_s, "depth_error": cfg.depth_error}
    return results


def table(results: dict) -> str:
    """Plain-text tables: accuracy per feature set, then step/solve times per back end."""
    lines = [f"robot {results['robot']}, dt {results['dt_s'] * 1e3:.0f} ms, {results['duration_s']:.0f} s "
             f"trajectory, errors after {results['settle_s']:.1f} s, "
             f"FoV margin {results['fov_margin_px']:.0f} px; one small NumPy call takes "
             f"{results.get('reference_numpy_call_us', float('nan')):.2f} us on this machine",
             "",
             f"{'set':<12}{'feat px rms':>12}{'ori deg rms':>12}{'ori deg max':>12}{'pos mm rms':>11}"
             f"{'jl viol':>8}{'fov viol':>9}{'step us med':>12}{'step us p95':>12}"]
    rows = [(name, results[name]) for name in FEATURE_SETS if name in results]
    rows += [(f"{name} ibvs*", results[name]["backends"]["ibvs"]) for name in FEATURE_SETS if name in results]
    if "3_perturbed" in results:
        rows.append(("3 perturbed", results["3_perturbed"]))
    for label, r in rows:
        lines.append(f"{label:<12}{r['feature_error_px_rms']:>12.3f}{r['orientation_error_deg_rms']:>12.3f}"
                     f"{r['orientation_error_deg_max']:>12.3f}{r['position_error_mm_rms']:>11.2f}"
                     f"{r['joint_limit_violations']:>8d}{r['fov_violations']:>9d}"
                     f"{r['step_time_us_median']:>12.1f}{r['step_time_us_p95']:>12.1f}")
    lines.append("* IBVS baseline: enforces no joint position or field-of-view limit (only scales the "
                 "command to the velocity limits); its violations are expected, the QP's must be 0")
    lines += ["", f"{'set':<5}{'backend':<16}{'step us med':>12}{'step us p95':>12}{'solve us med':>13}"
                  f"{'solve us p95':>13}{'step/osqp':>10}{'unsolved':>9}"]
    for name in FEATURE_SETS:
        if name not in results:
            continue
        ref = results[name]["backends"]["osqp"]["step_time_us_median"]
        for backend, r in results[name]["backends"].items():
            lines.append(f"{name:<5}{backend:<16}{r['step_time_us_median']:>12.1f}{r['step_time_us_p95']:>12.1f}"
                         f"{r['solve_time_us_median']:>13.1f}{r['solve_time_us_p95']:>13.1f}"
                         f"{r['step_time_us_median'] / ref:>10.2f}{r['steps_not_solved']:>9d}"
                         f"{'  (baseline, no limits)' if backend == 'ibvs' else ''}")
    return "\n".join(lines)
