"""The live desired-grasp estimator's hand-frame smoothing against its closed-form sums."""

from __future__ import annotations

import math

import numpy as np

from handposture.model import load_hand_model
from servo.live.causal_desired import CausalDesiredGrasp
from servo.teleop.grasp import HandGrasp
from servo.teleop.mapping import load_setup


def _grasps(rng, n):
    return [HandGrasp(np.eye(3), np.array([0.0, 0.0, 0.5]), rng.normal(0, 0.02, 3),
                      np.array([0.0, 0.06, 0.0]) + rng.normal(0, 0.02, 3), float(rng.choice([1.0, 0.3])))
            for _ in range(n)]


def _weighted_mean(times, weights, values, k, tau):
    w = np.array([weights[j] * math.exp(-(times[k] - times[j]) / tau) for j in range(k + 1)])
    return w @ np.asarray(values[: k + 1]) / w.sum()


def test_hand_smoothing_is_the_exponentially_weighted_mean_of_the_frames_seen():
    """Point and gap: sum_j w_j e^{-(t_k - t_j)/tau} z_j / sum_j w_j e^{-(t_k - t_j)/tau} (the gaps are
    kept above the axis hold's gap here)."""
    setup = load_setup(None)
    est = CausalDesiredGrasp(load_hand_model(), setup, (0.0, 0.08))
    rng = np.random.default_rng(4)
    grasps = _grasps(rng, 25)
    times = np.cumsum(rng.uniform(0.02, 0.05, 25))
    tau = setup.hand_smoothing_s
    assert tau > 0
    weights = [g.weight for g in grasps]
    for k, (g, t) in enumerate(zip(grasps, times, strict=True)):
        out = est._smooth_hand(g, float(t))
        for name in ("point_hand_m", "gap_hand_m"):
            expected = _weighted_mean(times, weights, [getattr(h, name) for h in grasps], k, tau)
            np.testing.assert_allclose(getattr(out, name), expected, atol=1e-12)


def test_fused_tips_give_the_point_and_the_direction_and_the_frame_the_gap_length():
    est = CausalDesiredGrasp(load_hand_model(), load_setup(None), (0.0, 0.08))
    g = HandGrasp(np.eye(3), np.zeros(3), np.zeros(3), np.array([0.06, 0.0, 0.0]), 1.0)
    tips = np.array([[0.05, -0.1, 0.02], [0.05, 0.1, 0.02]])
    out = est._smooth_hand(g, 0.0, tips)
    np.testing.assert_allclose(out.gap_hand_m, [0.0, 0.06, 0.0], atol=1e-12)
    np.testing.assert_allclose(out.point_hand_m, [0.05, 0.0, 0.02], atol=1e-12)


def test_relative_mapping_ties_the_first_sample_to_the_anchor_and_keeps_the_motion():
    """With an anchor, the first sample lands on it; a later sample's displacement (robot world) is the
    absolute mapping's, and its turn since the first is applied to the anchor: ``R_i R_k^T R_a``."""
    import pinocchio as pin

    from servo.teleop.grasp import GraspSample

    A = np.eye(4)
    A[:3, :3] = pin.exp3(np.array([0.1, -0.2, 0.3]))
    A[:3, 3] = [0.4, 0.1, 0.3]
    est = CausalDesiredGrasp(load_hand_model(), load_setup(None), (0.0, 0.08), anchor=A)
    rng = np.random.default_rng(7)
    z0, z1 = (GraspSample(rng.normal(0, 0.1, 3), pin.exp3(rng.normal(0, 0.5, 3)), 0.05) for _ in range(2))
    first, later = est.clutched(z0), est.clutched(z1)
    np.testing.assert_allclose(first.position_m, A[:3, 3], atol=1e-12)
    np.testing.assert_allclose(first.rotation, A[:3, :3], atol=1e-12)
    np.testing.assert_allclose(later.position_m - first.position_m, z1.position_m - z0.position_m, atol=1e-12)
    np.testing.assert_allclose(later.rotation, z1.rotation @ z0.rotation.T @ A[:3, :3], atol=1e-12)
    # A turn of the hand since the first sample turns the gripper by the same rotation, in the world.
    np.testing.assert_allclose(later.rotation @ first.rotation.T, z1.rotation @ z0.rotation.T, atol=1e-12)
    assert CausalDesiredGrasp(load_hand_model(), load_setup(None), (0.0, 0.08)).clutched(z1) is z1
