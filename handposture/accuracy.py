"""Accuracy of a posture track against its ground truth (a renderer's ``truth.jsonl``).

Per frame pair (tracked, truth), over frames the tracker called ok: wrist rotation error (geodesic
angle of ``R_t^T R``), wrist translation error, 3D error of the fingertips the truth calls visible
(``visible >= 0.3``) and of the occluded ones, the error of every finger point, the component of the
visible-tip error along the true line of sight (depth: where a single cue leaves the ambiguity) and
across it (lateral), and
the pixel error of the visible cues, and the share of visible tips whose error along the line of sight
is within the standard deviation the track states for it (``tip_sigma_m``; an honest one gives about
68 %). The ok-rate counts the frames whose three palm dots are visible.
A frame whose wrist rotation is more than :data:`WRONG_BRANCH_DEG` off is on a wrong palm branch (a
wrong dot labelling or the other P3P solution); the longest run of such frames is reported.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .model import FINGER_NAMES
from .posture import rotation_angle_deg
from .track import TrackFrame

#: A cue whose visible fraction is below this counts as not seen (shared/data/README.md).
VISIBLE = 0.3

#: Wrist rotation error beyond which a frame counts as on a wrong palm branch, degrees.
WRONG_BRANCH_DEG = 15.0


def _stats(values) -> tuple[float | None, float | None]:
    if not len(values):
        return None, None
    return float(np.median(values)), float(np.percentile(values, 95))


def track_accuracy(tracked: Sequence[TrackFrame], truth: Sequence[TrackFrame]) -> dict:
    """Medians (and 95th percentiles) of the errors of the module docstring, in mm, degrees, pixels.

    Frames are paired in order; the shorter sequence sets the count.
    """
    rot, trans, vis, occ, allp, cue, depth, lateral = [], [], [], [], [], [], [], []
    within = []  # visible tips whose error along the line of sight is within their stated sigma
    palm_visible = ok_palm = ok = 0
    run = longest_run = wrong = 0
    for out, tr in zip(tracked, truth, strict=False):
        v = tr.visible or {}
        palm_vis = all(v.get(f"palm{k}", 1.0) >= VISIBLE for k in range(3))
        palm_visible += palm_vis
        if not out.ok or out.posture is None or out.points_camera_m is None:
            continue
        if tr.posture is None or tr.points_camera_m is None:  # a truth frame without a posture
            continue
        ok += 1
        ok_palm += palm_vis
        rot.append(float(rotation_angle_deg(out.posture.wrist.rotation, tr.posture.wrist.rotation)))
        run = run + 1 if rot[-1] > WRONG_BRANCH_DEG else 0
        wrong += rot[-1] > WRONG_BRANCH_DEG
        longest_run = max(longest_run, run)
        dt = out.posture.wrist.translation_m - tr.posture.wrist.translation_m
        trans.append(1e3 * float(np.linalg.norm(dt)))
        allp.extend((1e3 * np.linalg.norm(out.points_camera_m - tr.points_camera_m, axis=-1)).ravel())
        for k, name in enumerate(FINGER_NAMES):
            err = out.points_camera_m[k, 3] - tr.points_camera_m[k, 3]
            if v.get(name, 1.0) >= VISIBLE:
                vis.append(1e3 * float(np.linalg.norm(err)))
                ray = tr.points_camera_m[k, 3] / np.linalg.norm(tr.points_camera_m[k, 3])
                along = float(err @ ray)
                depth.append(1e3 * abs(along))
                lateral.append(1e3 * float(np.linalg.norm(err - along * ray)))
                if out.tip_sigma_m is not None:
                    within.append(abs(along) <= float(out.tip_sigma_m[k, 0]))
                if np.all(np.isfinite(out.tip_cues_px[k])) and np.all(np.isfinite(tr.tip_cues_px[k])):
                    cue.append(float(np.linalg.norm(out.tip_cues_px[k] - tr.tip_cues_px[k])))
            else:
                occ.append(1e3 * float(np.linalg.norm(err)))
        for k in range(3):
            if (v.get(f"palm{k}", 1.0) >= VISIBLE and np.all(np.isfinite(out.palm_cues_px[k]))
                    and np.all(np.isfinite(tr.palm_cues_px[k]))):
                cue.append(float(np.linalg.norm(out.palm_cues_px[k] - tr.palm_cues_px[k])))
    n = min(len(tracked), len(truth))
    result = {"frames": n, "ok_frames": ok, "wrong_branch_frames": wrong,
              "visible_tip_within_1sigma": float(np.mean(within)) if within else None,
              "wrong_branch_longest_run": longest_run,
              "ok_rate_palm_visible": ok_palm / palm_visible if palm_visible else None}
    for key, values in (("wrist_rot_deg", rot), ("wrist_trans_mm", trans), ("visible_tip_mm", vis),
                        ("occluded_tip_mm", occ), ("all_points_mm", allp), ("cue_px", cue),
                        ("visible_tip_depth_mm", depth), ("visible_tip_lateral_mm", lateral)):
        result[f"{key}_median"], result[f"{key}_p95"] = _stats(values)
    return result


def visible_tip_errors_mm(tracked: Sequence[TrackFrame], truth: Sequence[TrackFrame]) -> np.ndarray:
    """The 3D errors (mm) of the tips the truth calls visible, over the tracked frames with a posture
    (the values whose median is :func:`track_accuracy`'s ``visible_tip_mm_median``)."""
    out = []
    for t, tr in zip(tracked, truth, strict=False):
        if not t.ok or t.points_camera_m is None or tr.points_camera_m is None or tr.posture is None:
            continue
        v = tr.visible or {}
        keep = [k for k, name in enumerate(FINGER_NAMES) if v.get(name, 1.0) >= VISIBLE]
        out.extend(1e3 * np.linalg.norm(t.points_camera_m[keep, 3] - tr.points_camera_m[keep, 3], axis=1))
    return np.asarray(out, float)
