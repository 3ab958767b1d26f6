"""``handservo compare``: the 2- against the 3-point controller (and 4) on the same grasp trials.

:func:`compare` runs the trials of seeds ``0 .. n-1`` for every feature set, keeps one trial whole
per feature set (the first seed that ran), writes the comparison report (:mod:`servo.experiments.report`) and,
for that trial, one meshcat page per feature set (:func:`servo.viewer.page.write_trial_page`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import replace
from pathlib import Path

from handposture.atomic import atomic_folder

from .report import write_report
from .trial_config import TrialConfig, TrialRecord
from .trials import _model, _setup, run_trial_record, run_trials


def compare(n: int, config: TrialConfig, out_dir: str | os.PathLike, executor: Executor | None = None,
            progress: Callable[[int, int], None] | None = None, pages: bool = True,
            ablation: bool = True) -> dict:
    """Run ``n`` trials per feature set and write the report into ``out_dir``; returns the report.

    With ``ablation`` (and tracked vision), the same trials are run again with perfect tracking
    (``vision="truth"``), so the report separates what the vision costs from what the controller does.
    The report is built in a temporary folder swapped in for ``out_dir`` as a whole at the end
    (:func:`handposture.atomic.atomic_folder`): an interrupted run leaves the previous report or none.
    """
    with atomic_folder(out_dir, marker="report.json") as tmp:  # before the work: a bad out_dir fails now
        return _compare_into(tmp, n, config, executor, progress, pages, ablation)


def _compare_into(out: Path, n: int, config: TrialConfig, executor: Executor | None,
                  progress: Callable[[int, int], None] | None, pages: bool, ablation: bool) -> dict:
    start = time.perf_counter()
    results = run_trials(range(n), config, executor=executor, progress=progress)
    elapsed = time.perf_counter() - start
    truth = None
    if ablation and config.vision != "truth":
        truth = run_trials(range(n), replace(config, vision="truth"), executor=executor)
    examples: dict[str, TrialRecord] = {}
    for seed in sorted({r.seed for r in results if not r.failed})[:1]:
        for record in run_trial_record(seed, config):
            examples[record.result.feature_set] = record
    page_names: dict[str, str] = {}
    if pages:
        page_names = write_trial_pages(examples, config, out)
    meta = {"trials per feature set": n, "feature sets": ", ".join(config.feature_sets),
            "robot": config.robot, "controller": config.controller, "solver": config.solver,
            "vision": config.vision, "robot camera noise (px)": config.noise_px,
            "latency (s)": config.latency_s, "frame drops": config.drop_probability,
            "wall time (s)": round(elapsed, 1),
            "trials per second": round(n / elapsed, 2) if elapsed > 0 else None}
    return write_report(out, results, examples, meta, page_names, ablation=truth)


def write_trial_pages(examples: dict[str, TrialRecord], config: TrialConfig, out: Path) -> dict[str, str]:
    """One self-contained meshcat page per kept trial; returns ``{feature_set: file name}``."""
    from ..viewer.page import write_trial_page

    setup = _setup(config.setup_path)
    names = {}
    for fs, record in examples.items():
        if record.log is None:
            continue
        name = f"trial_{record.result.seed}_{fs}points.html"
        write_trial_page(out / name, record.log, robot=config.robot, point_set=fs, track=list(record.track),
                         hand_model=_model(), scene=record.scene,
                         transform_handcam_to_world=setup.transform_handcam_to_robot(config.glove_camera)[0])
        names[fs] = name
    return names
