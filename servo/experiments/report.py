"""Comparison reports: grasp-trial results and logs turned into figures, tables and plots.

:func:`summarize` reduces :class:`servo.experiments.trial_config.TrialResult` lists to the figures of
the report, per feature set; :func:`write_report` writes ``report.json``, ``report.md`` and the PNG plots:

* ``image_trajectories.png``: the gripper cues' image trajectories, desired against real, for each
  feature set (the paper's figure 16);
* ``errors_over_time.png``: feature error and gripper orientation error over time;
* ``success_rate.png``: success rate with its 95 % Wilson score interval;
* ``step_times.png``: controller step times.

The success rate's interval is Wilson's score interval,
``(p + z^2/2n ± z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``z = 1.96``.
Nothing is printed; every file is written atomically.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from handposture.atomic import atomic_open, atomic_path

from ..control.simulation import SimulationLog
from .trial_config import TrialConfig, TrialRecord, TrialResult

#: Figures of ``report.json`` per feature set.
FIGURES = ("success_rate", "feature_error_px_rms", "orientation_error_deg_rms", "orientation_error_deg_max",
           "position_error_mm_rms", "joint_limit_violations", "fov_violations", "step_time_us_median",
           "trials")


def json_safe(value):
    """``value`` with every NaN or infinite float replaced by None (strict JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return json_safe(value.item())
    return value


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (module docstring); ``(nan, nan)`` for n = 0."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _rms(values: Sequence[float]) -> float:
    """Pooled RMS of per-trial RMS values (each trial weighted alike)."""
    v = np.array([x for x in values if np.isfinite(x)], dtype=float)
    return float(np.sqrt(np.mean(v**2))) if v.size else math.nan


def summarize(results: Sequence[TrialResult]) -> dict:
    """Per feature set, the figures of :data:`FIGURES`, the interval, and the failures by reason.

    ``trials`` counts every trial; ``failed`` those that could not be run (they count as unsuccessful);
    the error figures are over the trials that ran.
    """
    out: dict = {}
    for fs in dict.fromkeys(r.feature_set for r in results):
        rs = [r for r in results if r.feature_set == fs]
        ran = [r for r in rs if not r.failed]
        wins = sum(r.success for r in rs)
        lo, hi = wilson_interval(wins, len(rs))
        reasons = Counter(_reason_kind(r.reason) for r in rs if not r.success)
        criteria = Counter(kind for r in rs if not r.success for kind in _reason_kinds(r.reason))
        out[fs] = {
            "success_rate": wins / len(rs) if rs else math.nan,
            "success_rate_ci95": [lo, hi],
            "feature_error_px_rms": _rms([r.feature_error_px_rms for r in ran]),
            "orientation_error_deg_rms": _rms([r.orientation_error_deg_rms for r in ran]),
            "orientation_error_deg_max": float(max((r.orientation_error_deg_max for r in ran),
                                                   default=math.nan)),
            "position_error_mm_rms": _rms([r.position_error_mm_rms for r in ran]),
            "joint_limit_violations": int(sum(r.joint_limit_violations for r in ran)),
            "fov_violations": int(sum(r.fov_violations for r in ran)),
            "step_time_us_median": _median([r.step_time_us_median for r in ran]),
            "trials": len(rs),
            "failed": len(rs) - len(ran),
            "unsuccessful_by_reason": dict(reasons.most_common()),
            "unsuccessful_by_criterion": dict(criteria.most_common()),
            "table_penetration_steps": int(sum(r.table_penetration_steps for r in ran)),
            "table_penetration_mm_max": float(max((r.table_penetration_mm for r in ran), default=0.0)),
            "wrong_pose_events": int(sum(r.wrong_pose_events for r in ran)),
            "wrong_pose_trials": int(sum(r.wrong_pose_events > 0 for r in ran)),
            "lateral_error_mm_median": _median([r.lateral_error_mm for r in ran]),
            "axis_error_deg_median": _median([r.axis_error_deg for r in ran]),
            "track_ok_rate_mean": _mean([r.track_ok_rate for r in rs]),
        }
    return out


def _median(values) -> float:
    v = np.array([x for x in values if np.isfinite(x)], dtype=float)
    return float(np.median(v)) if v.size else math.nan


def _mean(values) -> float:
    v = np.array([x for x in values if np.isfinite(x)], dtype=float)
    return float(np.mean(v)) if v.size else math.nan


def _reason_kinds(reason: str | None) -> list[str]:
    """Each failed criterion of a reason (its clauses, ``"; "``-separated) with numbers as ``#``."""
    if not reason:
        return ["unknown"]
    return [re.sub(r"-?\d+(\.\d+)?", "#", part.strip()) for part in reason.split(";") if part.strip()]


def _reason_kind(reason: str | None) -> str:
    """A reason with its numbers replaced by ``#``, so alike failures are counted together."""
    if not reason:
        return "unknown"
    return re.sub(r"-?\d+(\.\d+)?", "#", reason)


def markdown(summary: dict, meta: dict, plots: Sequence[str], pages: dict[str, str],
             ablation: dict | None = None) -> str:
    """The Markdown report: the figures table, failures, plots, trial pages and the ablation."""
    sets = list(summary)
    lines = [f"# handservo comparison report: {', '.join(sets)} gripper feature points", ""]
    lines += [f"- {k}: {v}" for k, v in meta.items()] + [""]
    lines += figures_table(summary)
    if ablation:
        lines += ["## Ablation: the same trials with perfect tracking", "",
                  "The demonstrations' true postures replace rendering and tracking, so what remains is "
                  "the controller and the feature set; the difference to the table above is what the "
                  "vision costs.", ""]
        lines += figures_table(ablation)
    return "\n".join(lines + _tail(summary, plots, pages))


def figures_table(summary: dict) -> list[str]:
    """The table of figures, one column per feature set, with the success intervals and failures."""
    sets = list(summary)
    lines = []
    rows = [("trials", "trials", "{:d}"), ("failed (not run to the end)", "failed", "{:d}"),
            ("success rate", "success_rate", "{:.1%}"),
            ("feature error RMS (px)", "feature_error_px_rms", "{:.2f}"),
            ("orientation error RMS (deg)", "orientation_error_deg_rms", "{:.2f}"),
            ("orientation error max (deg)", "orientation_error_deg_max", "{:.2f}"),
            ("position error RMS (mm)", "position_error_mm_rms", "{:.2f}"),
            ("joint limit violations (steps)", "joint_limit_violations", "{:d}"),
            ("field-of-view violations (steps)", "fov_violations", "{:d}"),
            ("controller step time median (us)", "step_time_us_median", "{:.0f}"),
            ("lateral grasp error median (mm)", "lateral_error_mm_median", "{:.1f}"),
            ("closing axis error median (deg)", "axis_error_deg_median", "{:.1f}"),
            ("tracked frames ok (mean)", "track_ok_rate_mean", "{:.1%}")]
    lines.append("| figure | " + " | ".join(f"{s} points" for s in sets) + " |")
    lines.append("|---|" + "---|" * len(sets))
    for label, key, fmt in rows:
        cells = []
        for s in sets:
            v = summary[s][key]
            cells.append("n/a" if isinstance(v, float) and not math.isfinite(v) else fmt.format(v))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Success rate 95 % interval (Wilson): " + ", ".join(
        f"{s} points [{summary[s]['success_rate_ci95'][0]:.1%}, {summary[s]['success_rate_ci95'][1]:.1%}]"
        for s in sets))
    lines.append("")
    for s in sets:
        reasons = summary[s]["unsuccessful_by_reason"]
        if reasons:
            lines.append(f"Unsuccessful trials with {s} points, by failed criterion (a trial may fail "
                         "several; each trial's reason with its numbers is in report.json):")
            by_kind = summary[s]["unsuccessful_by_criterion"]
            lines += [f"- {count} x {kind}" for kind, count in by_kind.items()]
            lines.append("")
    return lines


def _tail(summary: dict, plots: Sequence[str], pages: dict[str, str]) -> list[str]:
    lines = []
    for plot in plots:
        lines += [f"![{plot}]({plot})", ""]
    if pages:
        lines.append("Trial pages (meshcat, open in a browser): " + ", ".join(
            f"[{s} points]({p})" for s, p in pages.items()))
        lines.append("")
    return lines


# ---------------------------------------------------------------------- plots
def _save(fig, path: Path) -> str:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path.name


def plot_image_trajectories(logs: dict[str, SimulationLog], path: Path, size_px=(640, 480),
                            titles: dict[str, str] | None = None) -> str:
    """The paper's figure 16: desired (dashed) against real (solid) image trajectories of every cue.

    ``logs`` maps a feature set to its servo log; ``titles`` (default ``"<set> points"``) heads each
    panel.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(logs), figsize=(5.2 * len(logs), 4.2), squeeze=False)
    for ax, (fs, log) in zip(axes[0], logs.items(), strict=True):
        n = log.s_px.shape[1] // 2
        for i in range(n):
            color = f"C{i}"
            ax.plot(log.s_star_px[:, 2 * i], log.s_star_px[:, 2 * i + 1], "--", color=color, lw=1.2,
                    label=f"point {i} desired")
            ax.plot(log.s_px[:, 2 * i], log.s_px[:, 2 * i + 1], "-", color=color, lw=1.0, alpha=0.8,
                    label=f"point {i} real")
            ax.plot(*log.s_px[0, 2 * i:2 * i + 2], "o", color=color, ms=4)
        uv = np.concatenate([log.s_px.reshape(-1, 2), log.s_star_px.reshape(-1, 2)])
        lo, hi = np.nanmin(uv, axis=0), np.nanmax(uv, axis=0)
        pad = 0.15 * max(hi - lo) + 5
        ax.set_xlim(max(lo[0] - pad, -0.5), min(hi[0] + pad, size_px[0] - 0.5))
        ax.set_ylim(min(hi[1] + pad, size_px[1] - 0.5), max(lo[1] - pad, -0.5))
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_title((titles or {}).get(fs, f"{fs} points"))
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
        ax.legend(fontsize=6, loc="best")
    fig.suptitle("Gripper cues in the robot camera: desired (dashed) and real (solid)")
    return _save(fig, path)


def plot_errors_over_time(logs: dict[str, SimulationLog], path: Path) -> str:
    """Feature error (px, per-point RMS) and orientation error (deg) over time, per feature set."""
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for fs, log in logs.items():
        e = log.feature_error_px.reshape(len(log.time_s), -1, 2)
        ax1.plot(log.time_s, np.sqrt(np.mean(np.sum(e**2, axis=-1), axis=-1)), label=f"{fs} points")
        ax2.plot(log.time_s, log.orientation_error_deg, label=f"{fs} points")
    ax1.set_ylabel("feature error RMS (px)")
    ax1.set_yscale("log")
    ax2.set_ylabel("gripper orientation error (deg)")
    ax2.set_xlabel("time (s)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend()
    return _save(fig, path)


def plot_success(summary: dict, path: Path) -> str:
    """Success rate per feature set with its 95 % Wilson interval."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    sets = list(summary)
    rates = [summary[s]["success_rate"] for s in sets]
    lo = [summary[s]["success_rate"] - summary[s]["success_rate_ci95"][0] for s in sets]
    hi = [summary[s]["success_rate_ci95"][1] - summary[s]["success_rate"] for s in sets]
    ax.bar([f"{s} points" for s in sets], rates, yerr=[lo, hi], capsize=6,
           color=[f"C{i}" for i in range(len(sets))])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("grasp success rate")
    ax.set_title(f"n = {', '.join(str(summary[s]['trials']) for s in sets)} trials (95 % CI)")
    return _save(fig, path)


def plot_error_histograms(results: Sequence[TrialResult], path: Path) -> str:
    """Histograms of the closing-axis and lateral errors at closing, per feature set, with the
    success limits."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    sets = list(dict.fromkeys(r.feature_set for r in results))
    for key, ax, label in (("axis_error_deg", axes[0], "closing axis error at closing (deg)"),
                           ("lateral_error_mm", axes[1], "TCP aside of the grasp point (mm)")):
        values = [[getattr(r, key) for r in results
                   if r.feature_set == fs and math.isfinite(getattr(r, key))] for fs in sets]
        top = max((max(v) for v in values if v), default=1.0)
        for fs, v in zip(sets, values, strict=True):
            ax.hist(v, bins=20, range=(0, top), alpha=0.55, label=f"{fs} points")
        ax.set_xlabel(label)
        ax.set_ylabel("trials")
    axes[0].axvline(TrialConfig.max_axis_deg, color="k", ls="--", lw=1)
    axes[1].axvline(1000 * TrialConfig.clearance_m, color="k", ls="--", lw=1)
    axes[0].legend()
    return _save(fig, path)


def plot_step_times(logs: dict[str, SimulationLog], path: Path) -> str:
    """Histogram of the controller step times (us) per feature set."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for fs, log in logs.items():
        t = 1e6 * log.step_time_s
        ax.hist(t, bins=60, range=(0, np.percentile(t, 99)), alpha=0.6, label=f"{fs} points")
    ax.set_xlabel("controller step time (us)")
    ax.set_ylabel("steps")
    ax.legend()
    return _save(fig, path)


def write_report(out_dir: str | os.PathLike, results: Sequence[TrialResult],
                 examples: dict[str, TrialRecord], meta: dict, pages: dict[str, str] | None = None,
                 ablation: Sequence[TrialResult] | None = None) -> dict:
    """Write ``report.json``, ``report.md`` and the plots into ``out_dir`` (created if needed).

    Parameters
    ----------
    results:
        Every trial result.
    examples:
        Per feature set, one trial kept whole (with its log) for the trajectory and error plots.
    meta:
        Run description (configuration, timing) written at the head of both reports.
    pages:
        Per feature set, the file name of that trial's meshcat page in ``out_dir``.
    ablation:
        The same trials with perfect tracking, summarised in their own table.

    Returns
    -------
    dict
        The report (as in ``report.json``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(results)
    plots = []
    logs = {fs: r.log for fs, r in examples.items() if r.log is not None}
    if logs:
        titles = {fs: f"{fs} points, trial {examples[fs].result.seed}" for fs in logs}
        plots.append(plot_image_trajectories(logs, out / "image_trajectories.png", titles=titles))
        plots.append(plot_errors_over_time(logs, out / "errors_over_time.png"))
        plots.append(plot_step_times(logs, out / "step_times.png"))
    plots.append(plot_success(summary, out / "success_rate.png"))
    plots.append(plot_error_histograms(results, out / "error_histograms.png"))
    ablation_summary = summarize(ablation) if ablation else None
    report = {"meta": meta, "feature_sets": summary, "plots": plots, "pages": pages or {},
              "trials": [r.to_dict() for r in results]}
    if ablation_summary:
        report["ablation_truth_vision"] = {"feature_sets": ablation_summary,
                                           "trials": [r.to_dict() for r in ablation]}
    with atomic_open(out / "report.json") as handle:
        json.dump(json_safe(report), handle, indent=1, allow_nan=False)
    with atomic_open(out / "report.md") as handle:
        handle.write(markdown(summary, meta, plots, pages or {}, ablation_summary))
    return report
