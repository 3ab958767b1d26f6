"""Track accuracy against a truth: zero on the truth itself, known errors split along and across the ray."""

from dataclasses import replace

import numpy as np
import pytest

from handposture.accuracy import track_accuracy
from handposture.track import load_track


def test_truth_against_itself_is_exact(data_dir):
    truth = load_track(data_dir / "sample_pinch" / "truth.jsonl")
    acc = track_accuracy(truth, truth)
    assert acc["frames"] == 90 and acc["ok_frames"] == 90 and acc["ok_rate_palm_visible"] == 1.0
    for key in ("wrist_rot_deg_median", "wrist_trans_mm_median", "visible_tip_mm_median", "cue_px_median"):
        assert acc[key] == pytest.approx(0.0, abs=1e-6)


def test_tip_error_splits_into_depth_and_lateral(data_dir):
    truth = load_track(data_dir / "sample_pinch" / "truth.jsonl")[:10]
    moved = []
    for f in truth:
        pts = f.points_camera_m.copy()
        ray = pts[:, 3] / np.linalg.norm(pts[:, 3], axis=1, keepdims=True)
        side = np.cross(ray, [0.0, 1.0, 0.0])
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        pts[:, 3] += 0.004 * ray + 0.003 * side  # 4 mm along the line of sight, 3 mm across: 5 mm
        moved.append(replace(f, points_camera_m=pts))
    acc = track_accuracy(moved, truth)
    assert acc["visible_tip_mm_median"] == pytest.approx(5.0, abs=1e-6)
    assert acc["visible_tip_depth_mm_median"] == pytest.approx(4.0, abs=1e-6)
    assert acc["visible_tip_lateral_mm_median"] == pytest.approx(3.0, abs=1e-6)
    lost = [replace(f, ok=False, reason="test") for f in truth]
    assert track_accuracy(lost, truth)["ok_rate_palm_visible"] == 0.0


def test_share_of_tips_within_their_stated_sigma(model):
    """Tips 4 mm off along their lines of sight: all within a stated 5 mm, none within 3 mm."""
    from handposture.render import render_kind

    truth = [tr for _, tr in render_kind("pinch", 6, seed=2, model=model)]
    for sigma_mm, expected in ((5.0, 1.0), (3.0, 0.0)):
        moved = []
        for f in truth:
            pts = f.points_camera_m.copy()
            pts[:, 3] *= 1.0 + 0.004 / np.linalg.norm(pts[:, 3], axis=1, keepdims=True)
            moved.append(replace(f, points_camera_m=pts, tip_sigma_m=np.full((5, 2), sigma_mm / 1000)))
        assert track_accuracy(moved, truth)["visible_tip_within_1sigma"] == pytest.approx(expected)
    assert track_accuracy(truth, truth)["visible_tip_within_1sigma"] is None  # no sigma stated
