"""The live loop's measures: latency, tracker time, drops, control timing, feature tracking error.

Definitions (all times from ``time.perf_counter``):

* **glass-to-command latency** of a frame: the time its first control command is sent (the first
  control step whose desired features were updated from it) minus its capture time;
* **tracker time**: wall time of :meth:`HandTracker.track` on a frame (with any artificial delay);
* **frames dropped**: frames the capture thread replaced before they were taken (never queued);
* **control-period jitter**: the start of control step ``k`` minus its deadline ``t_0 + k Δt``;
* **missed deadline**: a step whose command is sent after the next step's deadline ``t_0 + (k+1) Δt``
  (it overran its period), or a period skipped because the loop woke too late for it;
* **feature tracking error**: ``s - s*`` of the gripper points against the live desired features,
  RMS over steps and points of ``||(u, v) - (u*, v*)||``, pixels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: The issue's targets (on a 640x480 30 fps source played with --realtime).
TARGETS = {"latency_ms_p50": 10.0, "latency_ms_p99": 30.0, "missed_deadlines": 0}


def percentiles_ms(values_s: Sequence[float]) -> dict:
    """``{"p50", "p95", "p99", "max", "mean", "n"}`` of durations in seconds, as milliseconds (NaN empty)."""
    v = 1000.0 * np.asarray(values_s, dtype=float)
    if v.size == 0:
        return {"p50": float("nan"), "p95": float("nan"), "p99": float("nan"), "max": float("nan"),
                "mean": float("nan"), "n": 0}
    p50, p95, p99 = np.percentile(v, [50, 95, 99])
    return {"p50": float(p50), "p95": float(p95), "p99": float(p99), "max": float(v.max()),
            "mean": float(v.mean()), "n": int(v.size)}


def feature_error_rms_px(s_px: np.ndarray, s_star_px: np.ndarray) -> float:
    """RMS over steps and points of ``||(u, v) - (u*, v*)||`` (NaN without steps)."""
    e = np.asarray(s_px, dtype=float) - np.asarray(s_star_px, dtype=float)
    if e.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(e.reshape(e.shape[0], -1, 2) ** 2, axis=-1))))


def live_measures(latency_s, tracker_s, jitter_s, step_s, missed: int, dropped: int,
                  published: int, taken: int, s_px: np.ndarray, s_star_px: np.ndarray,
                  control_period_s: float) -> dict:
    """The measures of the module docstring as one JSON-ready dict."""
    jitter = percentiles_ms(np.abs(np.asarray(jitter_s, dtype=float)))
    return {
        "latency_ms": percentiles_ms(latency_s),
        "tracker_ms": percentiles_ms(tracker_s),
        "frames_published": int(published),
        "frames_taken": int(taken),
        "frames_dropped": int(dropped),
        "control_period_ms": 1000.0 * control_period_s,
        "control_steps": int(len(step_s)),
        "control_jitter_ms": jitter,
        "control_step_ms": percentiles_ms(step_s),
        "missed_deadlines": int(missed),
        "feature_error_px_rms": feature_error_rms_px(s_px, s_star_px),
    }


def targets_met(measures: dict) -> dict:
    """Which of :data:`TARGETS` a run meets: ``{name: bool}``."""
    lat = measures["latency_ms"]
    return {"latency_ms_p50": bool(lat["p50"] <= TARGETS["latency_ms_p50"]),
            "latency_ms_p99": bool(lat["p99"] <= TARGETS["latency_ms_p99"]),
            "missed_deadlines": bool(measures["missed_deadlines"] <= TARGETS["missed_deadlines"])}


def describe(measures: dict) -> str:
    """One line for people."""
    lat, trk, jit = measures["latency_ms"], measures["tracker_ms"], measures["control_jitter_ms"]
    return (f"latency p50 {lat['p50']:.1f} / p95 {lat['p95']:.1f} / p99 {lat['p99']:.1f} ms (n {lat['n']}); "
            f"tracker {trk['p50']:.1f} ms median, {trk['max']:.1f} max; frames {measures['frames_taken']} "
            f"taken, {measures['frames_dropped']} dropped; control {measures['control_steps']} steps at "
            f"{1000 / measures['control_period_ms']:.0f} Hz"
            f"{' (real-time policy)' if measures.get('control_realtime') else ''}, "
            f"jitter p99 {jit['p99']:.2f} ms, "
            f"{measures['missed_deadlines']} missed deadlines; feature error "
            f"{measures['feature_error_px_rms']:.2f} px RMS")
