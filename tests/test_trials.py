"""Grasp trials: the success criteria on constructed logs, reproducibility across executors."""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

from robots.scene import Box
from servo.errors import TrialConfigError
from servo.experiments.grasp_judgement import judge_grasp
from servo.experiments.trial_config import TrialConfig
from servo.experiments.trials import run_trial, run_trials

TABLE = Box([0.35, 0.0, -0.02], [1.2, 1.0, 0.04])
OBJ = Box([0.5, 0.05, 0.06], [0.04, 0.04, 0.12])


class _Log:
    """The fields of a SimulationLog that judge_grasp reads."""

    def __init__(self, T, aperture):
        self.time_s = np.array([0.0, 1.0, 2.0])
        self.transform_tcp_to_world = np.stack([T, T, T])
        self.aperture_m = np.full(3, aperture)


def _grasp():
    G = np.eye(4)
    G[:3, :3] = np.diag([1.0, -1.0, -1.0])
    G[:3, 3] = OBJ.center_m
    return G


def test_judge_grasp_success_and_each_failure():
    cfg = TrialConfig()
    G = _grasp()
    ok = judge_grasp(_Log(G, 0.07), OBJ, TABLE, G, 1.5, cfg)
    assert ok.reason is None and ok.success and ok.bracket_margin_mm == pytest.approx(15.0)
    side = G.copy()
    side[0, 3] += 0.02
    assert "aside" in judge_grasp(_Log(side, 0.07), OBJ, TABLE, G, 1.5, cfg).reason
    along = G.copy()
    along[1, 3] += 0.02  # along the closing axis: the object is no longer between the fingers
    assert "not between the fingers" in judge_grasp(_Log(along, 0.07), OBJ, TABLE, G, 1.5, cfg).reason
    narrow = judge_grasp(_Log(G, 0.03), OBJ, TABLE, G, 1.5, cfg)
    assert "not between the fingers" in narrow.reason
    turned = G.copy()
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    turned[:3, :3] = G[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    result = judge_grasp(_Log(turned, 0.08), OBJ, TABLE, G, 1.5, cfg)
    assert result.axis_error_deg == pytest.approx(20.0) and "closing axis" in result.reason
    assert not result.success
    low = G.copy()
    low[2, 3] = 0.005
    assert "table" in judge_grasp(_Log(low, 0.07), Box([0.5, 0.05, 0.03], [0.04, 0.04, 0.06]), TABLE,
                                  low, 1.5, cfg).reason


def test_bad_trial_config_is_a_trial_config_error():
    with pytest.raises(TrialConfigError, match="vision"):
        TrialConfig(vision="magic")
    with pytest.raises(TrialConfigError, match="inverted range"):
        TrialConfig(object_x_m=(0.6, 0.4))


FAST = TrialConfig(vision="truth", feature_sets=("2", "3"), settle_s=0.1)


def test_three_points_grasp_where_two_points_let_the_gripper_turn():
    results = run_trials([1, 2], FAST)
    by_set = {fs: [r for r in results if r.feature_set == fs] for fs in ("2", "3")}
    assert [r.seed for r in results] == [1, 1, 2, 2]
    assert all(r.success for r in by_set["3"]), [r.reason for r in by_set["3"]]
    for r3, r2 in zip(by_set["3"], by_set["2"], strict=True):
        # The free rotation about the two points' line shows in the orientation error.
        assert r2.orientation_error_deg_rms > 5 * r3.orientation_error_deg_rms
        assert r3.fov_violations == 0 and r3.joint_limit_violations == 0


def test_failed_trial_is_reported_and_the_sweep_goes_on():
    far = replace(FAST, object_x_m=(1.4, 1.4), object_y_m=(0.9, 0.9), feature_sets=("3",))
    (result,) = run_trial(0, far)
    assert result.failed and not result.success
    assert "glove camera" in result.reason or "reach" in result.reason


def test_same_seeds_same_results_in_a_process_pool():
    cfg = replace(FAST, feature_sets=("3",))
    serial = run_trials([3, 4], cfg)
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = run_trials([3, 4], cfg, executor=pool)
    for a, b in zip(serial, pooled, strict=True):
        assert a.seed == b.seed and a.success == b.success
        assert a.feature_error_px_rms == b.feature_error_px_rms
        assert a.lateral_error_mm == b.lateral_error_mm


def test_same_seeds_same_results_on_a_dask_cluster():
    distributed = pytest.importorskip("dask.distributed")
    cfg = replace(FAST, feature_sets=("3",))
    serial = run_trials([5], cfg)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = run_trials([5], cfg, executor=client.get_executor())
    assert remote[0].feature_error_px_rms == serial[0].feature_error_px_rms
    assert remote[0].success == serial[0].success


def test_reports_with_failed_trials_are_strict_json(tmp_path):
    import json

    from servo.experiments.report import write_report

    far = replace(FAST, object_x_m=(1.4, 1.4), object_y_m=(0.9, 0.9), feature_sets=("3",))
    results = run_trials([0], far) + run_trials([1], replace(FAST, feature_sets=("3",)))
    assert results[0].failed and not results[1].failed
    write_report(tmp_path, results, {}, {"note": float("nan")})
    text = (tmp_path / "report.json").read_text()
    report = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in report.json"))
    assert report["feature_sets"]["3"]["trials"] == 2 and report["feature_sets"]["3"]["failed"] == 1
    assert report["meta"]["note"] is None


def test_report_counts_each_failed_criterion_and_keeps_the_numbers(tmp_path):
    import json

    from servo.experiments.report import summarize, write_report
    from servo.experiments.trial_config import TrialResult

    results = [
        TrialResult(seed=0, feature_set="3", success=False, failed=False, axis_error_deg=34.3,
                    lateral_error_mm=3.0, reason="closing axis 34.3 deg off (limit 10)"),
        TrialResult(seed=1, feature_set="3", success=False, failed=False, axis_error_deg=12.0,
                    lateral_error_mm=18.0,
                    reason="TCP 18.0 mm aside of the grasp point; closing axis 12.0 deg off (limit 10)"),
        TrialResult(seed=2, feature_set="3", success=True, failed=False, axis_error_deg=2.0,
                    lateral_error_mm=1.0),
    ]
    s = summarize(results)["3"]
    assert s["unsuccessful_by_criterion"] == {"closing axis # deg off (limit #)": 2,
                                              "TCP # mm aside of the grasp point": 1}
    report = write_report(tmp_path, results, {}, {})
    assert (tmp_path / "error_histograms.png").stat().st_size > 1000
    reasons = [t["reason"] for t in json.loads((tmp_path / "report.json").read_text())["trials"]]
    assert reasons[0] == "closing axis 34.3 deg off (limit 10)" and "error_histograms.png" in report["plots"]
    assert "2 x closing axis # deg off (limit #)" in (tmp_path / "report.md").read_text()


def test_random_imperfections_are_drawn_per_seed_within_their_ranges():
    from servo.experiments.trial_config import TrialConfig
    from servo.experiments.trials import IMPERFECTION_RANGES, with_random_imperfections

    base = TrialConfig(random_imperfections=True)
    drawn = [with_random_imperfections(seed, base) for seed in range(200)]
    for key, (lo, hi) in IMPERFECTION_RANGES.items():
        values = np.array([getattr(c, key) for c in drawn])
        assert np.all((values >= lo) & (values <= hi))
        assert values.max() - values.min() > 0.8 * (hi - lo)  # the range is covered
    assert with_random_imperfections(7, base) == with_random_imperfections(7, base)
    assert not drawn[0].random_imperfections and drawn[0].render_options == base.render_options
