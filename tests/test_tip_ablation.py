"""The tracking bench's fingertip ablation (servo.bench.tip_ablation): every configuration scored on
the same frames, histograms that count every visible tip, the tracker's own records reused, a table
and a plot."""

import numpy as np

from handposture.accuracy import track_accuracy, visible_tip_errors_mm
from handposture.model import load_hand_model
from handposture.render import default_camera, render_kind
from handposture.tracker import HandTracker
from servo.bench.tip_ablation import BIN_EDGES_MM, CONFIGS, ablate, plot, table_rows


def test_ablation_counts_every_visible_tip_and_reuses_the_trackers_records(tmp_path):
    model, camera = load_hand_model(), default_camera()
    pairs = list(render_kind("pinch", 12, seed=2, model=model, camera=camera))
    frames, truths = [p[0] for p in pairs], [p[1] for p in pairs]
    tracker = HandTracker(model, camera)
    tracked = [tracker.track(img, i, tr.time_s)
               for i, (img, tr) in enumerate(zip(frames, truths, strict=True))]
    errors = visible_tip_errors_mm(tracked, truths)
    assert abs(np.median(errors) - track_accuracy(tracked, truths)["visible_tip_mm_median"]) < 1e-9
    result = ablate(frames, truths, model, camera, tracked)
    assert [name for name, _ in CONFIGS] == list(result)
    for name, r in result.items():
        assert len(r["histogram"]) == len(BIN_EDGES_MM) - 1
        assert sum(r["histogram"]) == errors.size, name     # the same visible tips in every configuration
    assert result["+size"]["median_mm"] == float(np.median(errors))
    # Without the attachment direction the tracker is another one: its numbers differ.
    assert result["paper"]["histogram"] != result["+direction"]["histogram"]
    rows = table_rows({"render_pinch": {"tip_ablation": result}})
    assert rows[-1].startswith("render_pinch") and len(rows) == 3
    out = plot({"render_pinch": {"tip_ablation": result}}, tmp_path / "bench-tracking.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
