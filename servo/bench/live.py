"""Bench section ``live``: the live loop on recorded pinch demonstrations played in real time.

For each trial seed the demonstration of the grasp trial (:func:`servo.experiments.trials.trial_grasp`,
:func:`servo.teleop.demonstration.make_demonstration`) is rendered with the trials' glove camera (640x480,
30 fps) into a frame folder and played with ``--realtime`` through :mod:`servo.live` (3 points,
100 Hz). Measured against the targets of issue 12: glass-to-command latency p50 <= 10 ms and
p99 <= 30 ms, zero missed control deadlines; the same sample with the tracker slowed to 50 ms a
frame (drops counted, latency bounded); and the live grasp judged by the offline trial's success
criteria (:func:`servo.experiments.grasp_judgement.judge_grasp` at the demonstration's closing
time), next to the offline trial of the same seed (render, track, smooth, servo).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from handposture.render import render_sequence
from handposture.tracker import HandTracker
from handposture.video import read_hand_text, write_sequence_folder

from ..experiments.grasp_judgement import judge_grasp
from ..experiments.trial_config import TrialConfig
from ..experiments.trials import (
    _arm,
    _model,
    _scene,
    _setup,
    run_trial_record,
    trial_demonstration,
    trial_grasp,
    with_trial_glove_camera,
)
from ..live.metrics import percentiles_ms
from ..live.session import LiveSession

#: Seeds of the samples (the first is also played with the slowed tracker).
SEEDS = (0, 1, 2, 3, 4, 5)

#: The slowed tracker's time per frame, seconds.
SLOW_TRACKER_S = 0.05


def _render(seed: int, config: TrialConfig, folder: Path):
    model = _model()
    grasp = trial_grasp(seed, config)
    _, obj, G, _ = grasp
    demo = trial_demonstration(seed, config, _setup(config.setup_path), model, grasp)
    frames = render_sequence(demo.sequence, model, config.glove_camera, config.render_options, seed)
    write_sequence_folder(folder, frames, config.glove_camera, model, read_hand_text(None),
                          fps=config.plan.fps)
    return obj, G, demo.closing_time_s


def _live(folder: Path, config: TrialConfig, delay_s: float = 0.0):
    session = LiveSession(_arm(config.robot), _scene(config.robot), "3", _model(), _setup(config.setup_path),
                          config.glove_camera, tracker_delay_s=delay_s, mapping="absolute")
    return session.run(session.open(folder, realtime=True), HandTracker(_model(), config.glove_camera))


def _figures(result) -> dict:
    m = result.measures
    return {"latency_ms": m["latency_ms"], "tracker_ms_p50": m["tracker_ms"]["p50"],
            "frames_published": m["frames_published"], "frames_dropped": m["frames_dropped"],
            "missed_deadlines": m["missed_deadlines"], "control_steps": m["control_steps"],
            "jitter_ms_p99": m["control_jitter_ms"]["p99"], "control_realtime": m["control_realtime"],
            "feature_error_px_rms": m["feature_error_px_rms"], "end_reason": result.end_reason}


def _seed(seed: int, config: TrialConfig, tmp: Path, slow: bool) -> tuple[dict, tuple[float, ...]]:
    """One seed live and offline, on the same demonstration (the trial's glove camera and operator):
    its row and the live run's latency of every frame (seconds)."""
    config = with_trial_glove_camera(seed, config, _setup(config.setup_path))
    folder = tmp / f"seed{seed}"
    obj, G, t_close = _render(seed, config, folder)
    live = _live(folder, config)
    row = {"seed": seed, **_figures(live)}
    judged = judge_grasp(live.log, obj, _scene(config.robot).table, G, t_close, config)
    row["live_reason"] = judged.reason
    row["live_success"] = judged.success
    row["live_measures"] = judged.measures()
    offline = run_trial_record(seed, config)[0].result
    row["offline_success"], row["offline_reason"] = bool(offline.success), offline.reason
    if slow:
        row["slow_tracker"] = _figures(_live(folder, config, SLOW_TRACKER_S))
    return row, live.latency_s


def run(quick: bool = False, progress=None) -> dict:
    config = TrialConfig(feature_sets=("3",))
    seeds = SEEDS[:1] if quick else SEEDS
    rows, pooled = [], []
    with tempfile.TemporaryDirectory(prefix="handservo-bench-live-") as tmp:
        for i, seed in enumerate(seeds):
            if progress:
                progress(f"bench live: seed {seed} (render, live in real time, offline trial)")
            row, latency_s = _seed(seed, config, Path(tmp), slow=i == 0)
            rows.append(row)
            pooled.extend(latency_s)
    return {"source": "640x480, 30 fps, --realtime", "feature_set": "3", "control_rate_hz": 100.0,
            "targets": {"latency_ms_p50": 10.0, "latency_ms_p99": 30.0, "missed_deadlines": 0},
            "seeds": rows, "all_frames_latency_ms": percentiles_ms(pooled)}


def table(results: dict) -> str:
    realtime = sum(bool(r.get("control_realtime")) for r in results["seeds"])
    lines = [f"source {results['source']}, {results['feature_set']} points, "
             f"{results['control_rate_hz']:g} Hz control (real-time policy granted in {realtime} of "
             f"{len(results['seeds'])} runs); targets: latency p50 <= 10 ms, p99 <= 30 ms, "
             "0 missed deadlines",
             f"{'seed':>4} {'lat p50':>7} {'p95':>6} {'p99':>6} {'track':>6} {'drops':>5} {'missed':>6} "
             f"{'jit p99':>7} {'feat px':>7}  live grasp / offline grasp"]
    for r in results["seeds"]:
        lat = r["latency_ms"]
        live = "ok" if r["live_success"] else f"fail ({r['live_reason']})"
        offline = "ok" if r["offline_success"] else f"fail ({r['offline_reason']})"
        lines.append(f"{r['seed']:>4} {lat['p50']:>7.1f} {lat['p95']:>6.1f} {lat['p99']:>6.1f} "
                     f"{r['tracker_ms_p50']:>6.1f} {r['frames_dropped']:>5} {r['missed_deadlines']:>6} "
                     f"{r['jitter_ms_p99']:>7.2f} {r['feature_error_px_rms']:>7.2f}  {live} / {offline}")
        if "slow_tracker" in r:
            s = r["slow_tracker"]
            lines.append(f"     tracker slowed to {1000 * SLOW_TRACKER_S:g} ms: {s['frames_dropped']} of "
                         f"{s['frames_published']} frames dropped, latency p50 {s['latency_ms']['p50']:.1f} "
                         f"/ p99 {s['latency_ms']['p99']:.1f} / max {s['latency_ms']['max']:.1f} ms, "
                         f"{s['missed_deadlines']} missed deadlines")
    if "all_frames_latency_ms" in results:
        a = results["all_frames_latency_ms"]
        lines.append(f" all {a['p50']:>7.1f} {a['p95']:>6.1f} {a['p99']:>6.1f}  (every frame of the "
                     f"{len(results['seeds'])} runs, n {a['n']}; max {a['max']:.1f} ms)")
    return "\n".join(lines)
