"""Bench section ``tracking``: accuracy and speed of hand posture tracking.

Sequences: the project's own renderer (every kind of :data:`handposture.sequences.SEQUENCE_KINDS`),
grasp-trial demonstrations as :mod:`servo.experiments.trials` renders them (the trials' glove camera 0.7 m
obliquely above the hand, palm dots seen at ~40 degrees and often touching in the image), and the
four samples in ``../shared/data`` (another renderer). Per sequence: ok-rate (over frames
whose three palm dots are visible), wrist rotation and translation error, 3D error of visible and
of occluded tips, all-points error, cue error in pixels (median, p95) of visible cues, depth error
of visible tips along their line of sight (where one cue leaves the error), and tracker frames per
second without decoding, with decoding (samples), next to a bare ``cv2.cvtColor`` to HSV of the
same frames (the floor any colour tracker pays once per frame).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from handposture.accuracy import track_accuracy
from handposture.camera import load_calibration
from handposture.frames import open_frames
from handposture.model import FINGER_NAMES, load_hand_model
from handposture.track import read_track
from handposture.tracker import HandTracker

from .tip_ablation import ablate, table_rows
from .tip_ablation import plot as plot_ablation

SAMPLES = Path(__file__).resolve().parents[3] / "shared" / "data"


def evaluate(frames, truths, model, camera, ambiguity: bool = True) -> dict:
    """Track ``frames`` and score them against ``truths``: :func:`track_accuracy`, tracker and bare
    HSV-conversion frames per second, and (``ambiguity``) the depth-ambiguity study."""
    tracker = HandTracker(model, camera)
    t0 = time.perf_counter()
    outs = [tracker.track(img, i, tr.time_s) for i, (img, tr) in enumerate(zip(frames, truths, strict=True))]
    track_s = time.perf_counter() - t0
    tracked = outs
    t0 = time.perf_counter()
    for img in frames:
        cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    hsv_s = time.perf_counter() - t0
    result = track_accuracy(outs, truths)
    result.update(tracker_fps=len(frames) / track_s, hsv_fps=len(frames) / hsv_s)
    if ambiguity:
        result.update(_ambiguity(truths, model, camera))
        # Ablation: index..little by the filter over their families in time instead of the rule.
        filtered = HandTracker(model, camera, finger_filter=True)
        outs = [filtered.track(img, i, tr.time_s)
                for i, (img, tr) in enumerate(zip(frames, truths, strict=True))]
        result["finger_filter_visible_tip_mm_median"] = track_accuracy(outs, truths)["visible_tip_mm_median"]
        # The fingertip ablation: the paper's rule, then each addition (servo.bench.tip_ablation).
        result["tip_ablation"] = ablate(frames, truths, model, camera, tracked)
        result["size_scale"] = tracker.size_scale.value
    return result


def _ambiguity(truths, model, camera) -> dict:
    """Where the visible-tip error comes from, with detection and wrist errors taken away.

    With the true wrist pose and the exact projected tip centres (so only the finger fit is left),
    the fingers index..little are fitted by the tracker's rule (abduction chosen away from critical
    positions, no history), and again with the true abduction (an oracle: what a second cue per
    finger, which fixed the abduction, would give). Median 3D tip errors in mm over visible tips.
    """
    from handposture.fingers import FingerSolver
    from handposture.kinematics import finger_points_hand

    solver = FingerSolver(model, rest_weight=1.0)
    rule, oracle = [], []
    for tr in truths:
        if tr.posture is None or tr.visible is None:
            continue
        R, t = tr.posture.wrist.rotation, tr.posture.wrist.translation_m
        seen = np.array([tr.visible.get(n, 0.0) >= 0.3 for n in FINGER_NAMES[1:]])
        if not seen.any():
            continue
        rays = camera.lines_of_sight(tr.tip_cues_px[1:])
        fit = solver.fit(R, t, rays, seen)
        q_true = tr.posture.angles_rad[1:]
        q_oracle, _, _ = solver.evaluate(-(R.T @ t), rays @ R, q_true[:, :1])
        for k, finger in enumerate(model.fingers[1:]):
            if not seen[k]:
                continue
            true_tip = tr.points_camera_m[k + 1, 3]
            for q, out in ((fit.angles_rad[k], rule), (q_oracle[k, 0], oracle)):
                tip = R @ finger_points_hand(finger, q)[3] + t
                out.append(1e3 * float(np.linalg.norm(tip - true_tip)))
    return {"fit_true_cues_tip_mm_median": float(np.median(rule)) if rule else None,
            "oracle_abduction_tip_mm_median": float(np.median(oracle)) if oracle else None}


#: Grasp-trial seeds whose demonstrations are tracked (rendered as in
#: :func:`servo.experiments.trials.run_trial_record`).
DEMO_SEEDS = (0, 1, 2)


def _demonstration(seed: int, model):
    """Rendered frames ``(image, truth)`` of trial ``seed``'s demonstration, and the glove camera."""
    from handposture.render import render_sequence
    from servo.experiments.trial_config import TrialConfig
    from servo.experiments.trials import trial_demonstration, with_trial_glove_camera
    from servo.teleop.mapping import load_setup

    config = TrialConfig()
    setup = load_setup(config.setup_path)
    config = with_trial_glove_camera(seed, config, setup)
    demo = trial_demonstration(seed, config, setup, model)
    frames = list(render_sequence(demo.sequence, model, config.glove_camera, config.render_options, seed))
    return frames, config.glove_camera


def evaluate_samples(quick: bool = False, progress=None, ambiguity: bool = True) -> dict:
    """:func:`evaluate` on every sample of ``../shared/data`` (none when it is absent), decoding
    timed apart (``tracker_fps_with_decoding``)."""
    results = {}
    for folder in sorted(SAMPLES.glob("sample_*")) if SAMPLES.is_dir() else []:
        if progress:
            progress(f"tracking: {folder.name}")
        camera = load_calibration(folder / "calibration.yaml")
        m = load_hand_model(folder / "hand.toml")
        truths = list(read_track(folder / "truth.jsonl"))
        t0 = time.perf_counter()
        frames = [f.image for f in open_frames(folder / "glove.mp4", expected_size=camera.image_size)]
        decode_s = time.perf_counter() - t0
        frames, truths = frames[:len(truths)], truths[:len(frames)]
        if quick:
            frames, truths = frames[:30], truths[:30]
            decode_s *= 30 / 90
        r = evaluate(frames, truths, m, camera, ambiguity)
        r["tracker_fps_with_decoding"] = 1.0 / (1.0 / r["tracker_fps"] + decode_s / max(len(frames), 1))
        results[folder.name] = r
    return results


def run(quick: bool = False, progress=None) -> dict:
    from handposture.render import default_camera, render_kind
    from handposture.sequences import SEQUENCE_KINDS

    model = load_hand_model()
    results: dict = {}
    n_frames = 30 if quick else 90
    for kind in SEQUENCE_KINDS:
        if progress:
            progress(f"tracking: rendering and tracking '{kind}'")
        camera = default_camera()
        pairs = list(render_kind(kind, n_frames, seed=1, model=model, camera=camera))
        results[f"render_{kind}"] = evaluate([p[0] for p in pairs], [p[1] for p in pairs], model, camera)
    for seed in DEMO_SEEDS[:1] if quick else DEMO_SEEDS:
        if progress:
            progress(f"tracking: rendering and tracking grasp demonstration {seed}")
        pairs, camera = _demonstration(seed, model)
        pairs = pairs[:n_frames]
        results[f"trial_demo_{seed}"] = evaluate([p[0] for p in pairs], [p[1] for p in pairs], model, camera)
    results.update(evaluate_samples(quick, progress))
    return results


def table(results: dict) -> str:
    from .runner import format_rows

    cols = [("ok%", "ok_rate_palm_visible", 100, ".1f"), ("rot°", "wrist_rot_deg_median", 1, ".2f"),
            ("t mm", "wrist_trans_mm_median", 1, ".1f"), ("vis mm", "visible_tip_mm_median", 1, ".1f"),
            ("vis p95", "visible_tip_mm_p95", 1, ".1f"), ("occ mm", "occluded_tip_mm_median", 1, ".1f"),
            ("all mm", "all_points_mm_median", 1, ".1f"),
            ("cue px", "cue_px_median", 1, ".2f"), ("p95 px", "cue_px_p95", 1, ".2f"),
            ("depth mm", "visible_tip_depth_mm_median", 1, ".1f"),
            ("lat mm", "visible_tip_lateral_mm_median", 1, ".1f"),
            ("rule mm", "fit_true_cues_tip_mm_median", 1, ".1f"),
            ("q0* mm", "oracle_abduction_tip_mm_median", 1, ".1f"),
            ("filt mm", "finger_filter_visible_tip_mm_median", 1, ".1f"),
            ("κ", "size_scale", 1, ".3f"),
            ("1σ %", "visible_tip_within_1sigma", 100, ".0f"),
            ("fps", "tracker_fps", 1, ".0f"), ("fps+dec", "tracker_fps_with_decoding", 1, ".0f"),
            ("hsv fps", "hsv_fps", 1, ".0f")]
    lines = ["targets: ok>=99% rot<=2° t<=5mm vis<=8mm occ<=20mm cue<=0.5px fps>=500 (no decoding)",
             "rule mm / q0* mm: index..little tip error with the true wrist and exact cues, by the "
             "tracker's abduction rule / with the true abduction (what limits vis mm); filt mm: vis mm "
             "with the filter over the abduction families in time (handposture.finger_filter); "
             "κ: the calibrated scale of the tips' apparent size (handposture.tip_size; -: never "
             "calibrated); 1σ %: visible "
             "tips within their stated along-sight sigma (honest: 50-80 %)",
]
    rows = format_rows(results, cols, 20)
    rows[0] = f"{'sequence':<20}" + rows[0][20:]
    return "\n".join(lines + rows + [""] + table_rows(results))


def plot(results: dict, path: str | Path) -> Path:
    """The fingertip ablation's distributions (:func:`servo.bench.tip_ablation.plot`)."""
    return plot_ablation(results, path)
