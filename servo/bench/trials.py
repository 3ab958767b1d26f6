"""Bench section ``trials``: end-to-end grasp trials per second, the scaling from 1 to 2 workers, and
grasp success.

Runs the same seeds with one worker (in this process) and with a pool of two processes, the whole
chain each time (render, track, desired trajectory, servo for every feature set), and reports trials
per second, per core, the stage times per trial, and the speed-up ``rate(2) / rate(1)`` measured in
the same run. Target of the issue: at least 2 end-to-end trials per second per core.

Success: :data:`SUCCESS_SEEDS` seeds (100; 20 with ``quick``) with the 2-, 3- and 4-point feature sets,
with the tracker in the loop and again with perfect tracking (the demonstration's truth), each rate
with its 95 % Wilson interval, and the joint-limit, field-of-view and table violations over all of them;
and both again with the low-weight pull to the desired pose in the controller
(:class:`servo.control.tasks.PoseTask`), with the trials that had a wrong-pose event
(:func:`servo.experiments.grasp_judgement.wrong_pose_events`).
"""

from __future__ import annotations

import os
import time

import numpy as np

from ..experiments.executors import trial_executor
from ..experiments.report import summarize
from ..experiments.trial_config import TrialConfig
from ..experiments.trials import run_trials


def _sweep(seeds, config, workers):
    start = time.perf_counter()
    with trial_executor(workers) as executor:
        results = run_trials(seeds, config, executor=executor)
    return time.perf_counter() - start, results


#: Seeds of the success measurement (a block of their own, apart from the speed seeds).
SUCCESS_SEEDS = range(2000, 2100)

#: The trial variants of the success table: vision, and the low-weight pose task (the wrong-pose guard)
#: in the controller or not.
VARIANTS = (("tracker", False), ("truth", False), ("tracker", True), ("truth", True))


def _success(quick: bool, progress) -> dict:
    """Success and violations per vision mode and feature set (module docstring)."""
    seeds = list(SUCCESS_SEEDS)[: 20 if quick else None]
    out = {"seeds": [seeds[0], seeds[-1]]}
    for vision, pose in VARIANTS:
        name = vision + ("+pose" if pose else "")
        if progress:
            progress(f"bench trials: success over {len(seeds)} seeds, {name}")
        config = TrialConfig(feature_sets=("2", "3", "4"), vision=vision, pose_task=pose)
        with trial_executor(2) as executor:
            results = run_trials(seeds, config, executor=executor)
        summary = summarize(results)
        out[name] = {fs: {"success_rate": s["success_rate"], "ci95": s["success_rate_ci95"],
                            "failed": s["failed"], "joint_limit_violations": s["joint_limit_violations"],
                            "fov_violations": s["fov_violations"],
                            "table_penetration_steps": s["table_penetration_steps"],
                            "wrong_pose_events": s["wrong_pose_events"],
                            "wrong_pose_trials": s["wrong_pose_trials"],
                            "axis_error_deg_median": s["axis_error_deg_median"],
                            "unsuccessful_by_criterion": s["unsuccessful_by_criterion"]}
                       for fs, s in summary.items()}
    return out


def run(quick: bool = False, progress=None) -> dict:
    n = 4 if quick else 12
    config = TrialConfig(feature_sets=("2", "3"))
    seeds = list(range(1000, 1000 + n))
    run_trials([999], config)  # warm the per-process caches (robot and hand models) first
    out: dict = {"trials": n, "feature_sets": list(config.feature_sets), "cores": os.cpu_count()}
    for workers in (1, 2):
        if progress:
            progress(f"bench trials: {n} trials with {workers} worker(s)")
        elapsed, results = _sweep(seeds, config, workers)
        first = [r for r in results if r.feature_set == config.feature_sets[0]]
        out[f"workers_{workers}"] = {
            "wall_s": elapsed,
            "trials_per_s": n / elapsed,
            "trials_per_s_per_core": n / elapsed / workers,
            "render_s_per_trial": float(np.mean([r.render_s for r in first])),
            "track_s_per_trial": float(np.mean([r.track_s for r in first])),
            "servo_s_per_trial": float(np.mean([r.servo_s for r in results])) * len(config.feature_sets),
            "failed": int(sum(r.failed for r in results)),
            "success_rate": {fs: s["success_rate"] for fs, s in summarize(results).items()},
        }
    out["speedup_2_over_1"] = out["workers_2"]["trials_per_s"] / out["workers_1"]["trials_per_s"]
    out["success"] = _success(quick, progress)
    return out


def table(results: dict) -> str:
    lines = [f"{results['trials']} trials, feature sets {', '.join(results['feature_sets'])}, "
             f"{results['cores']} cores",
             f"{'workers':>7} {'wall s':>7} {'trials/s':>9} {'per core':>9} {'render s':>9} {'track s':>8} "
             f"{'servo s':>8} {'failed':>6}  success"]
    for workers in (1, 2):
        r = results[f"workers_{workers}"]
        success = ", ".join(f"{fs}: {v:.0%}" for fs, v in r["success_rate"].items())
        lines.append(f"{workers:>7} {r['wall_s']:>7.2f} {r['trials_per_s']:>9.2f} "
                     f"{r['trials_per_s_per_core']:>9.2f} {r['render_s_per_trial']:>9.3f} "
                     f"{r['track_s_per_trial']:>8.3f} {r['servo_s_per_trial']:>8.3f} {r['failed']:>6}"
                     f"  {success}")
    lines.append(f"speed-up 2 workers / 1: {results['speedup_2_over_1']:.2f} "
                 "(target: >= 2 trials/s per core)")
    success = results.get("success")
    if success:
        a, b = success["seeds"]
        lines.append(f"grasp success, seeds {a}-{b} (target: 3 and 4 points >= 95 %, Wilson lower bound "
                     ">= 90 %; perfect tracking 100 %; no violations; wrong: trials with a wrong-pose "
                     "event; +pose: with the pose task)")
        lines.append(f"{'vision':>13} {'points':>6} {'success':>8} {'95% CI':>14} {'axis°':>6} {'joint':>6} "
                     f"{'fov':>5} {'table':>6} {'wrong':>6}  failed criteria")
        for vision in [v for v in success if v != "seeds"]:
            for fs, r in success[vision].items():
                lo, hi = r["ci95"]
                kinds = "; ".join(f"{n} x {k}" for k, n in list(r["unsuccessful_by_criterion"].items())[:2])
                lines.append(f"{vision:>13} {fs:>6} {r['success_rate']:>8.0%} {f'[{lo:.0%}, {hi:.0%}]':>14} "
                             f"{r['axis_error_deg_median']:>6.1f} {r['joint_limit_violations']:>6} "
                             f"{r['fov_violations']:>5} {r['table_penetration_steps']:>6} "
                             f"{r.get('wrong_pose_trials', 0):>6}  {kinds}")
    return "\n".join(lines)
