"""Bench section ``trials``: end-to-end grasp trials per second, and the scaling from 1 to 2 workers.

Runs the same seeds with one worker (in this process) and with a pool of two processes, the whole
chain each time (render, track, desired trajectory, servo for every feature set), and reports trials
per second, per core, the stage times per trial, and the speed-up ``rate(2) / rate(1)`` measured in
the same run. Target of the issue: at least 2 end-to-end trials per second per core.
"""

from __future__ import annotations

import os
import time

import numpy as np

from .executors import trial_executor
from .report import summarize
from .trials import TrialConfig, run_trials


def _sweep(seeds, config, workers):
    start = time.perf_counter()
    with trial_executor(workers) as executor:
        results = run_trials(seeds, config, executor=executor)
    return time.perf_counter() - start, results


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
    return "\n".join(lines)
