"""The filter over a finger's abduction family triangulates over frames: one view leaves a family
of postures on the line of sight, two wrist rotations of the same finger posture single it out."""

import numpy as np

from handposture.finger_filter import FamilyFilter
from handposture.fingers import FingerSolver
from handposture.kinematics import finger_points_hand
from handposture.sequences import rotation_from_vector


def _families(solver, model, q_true, R, t):
    """Candidates and margins of the family through the true tips' lines of sight."""
    tips = np.array([R @ finger_points_hand(f, q)[3] + t
                     for f, q in zip(model.fingers[1:], q_true, strict=True)])
    rays = tips / np.linalg.norm(tips, axis=1, keepdims=True)
    cand, margin, _ = solver.evaluate(-(R.T @ t), rays @ R, solver.q0_grid)
    return cand, margin


def test_two_views_single_out_the_true_abduction(model):
    solver = FingerSolver(model)
    rng = np.random.default_rng(4)
    lo, hi = solver.lower, solver.upper
    q_true = lo + (0.3 + 0.4 * rng.random(lo.shape)) * (hi - lo)
    t = np.array([0.0, 0.0, 0.45])
    views = [rotation_from_vector(np.array([0.2, 0.1, 0.0])),
             rotation_from_vector(np.array([-0.5, 0.6, 0.3]))]
    filt = FamilyFilter(solver.q0_grid, solver.rest_q0[:, 0], joint_step_rad=np.array([0.01, 0.01, 0.01]))
    spreads = []
    for R in views:
        cand, margin = _families(solver, model, q_true, R, t)
        filt.update(cand, margin, np.ones(4, bool))
        _, sd = filt.posterior(np.broadcast_to(solver.q0_grid, margin.shape))
        spreads.append(sd)
    best = solver.q0_grid[np.arange(4), np.argmax(filt.log_alpha, axis=1)]
    step = (hi[:, 0] - lo[:, 0]) / (solver.candidates - 1)
    assert np.all(np.abs(best - q_true[:, 0]) <= 1.5 * step)
    assert np.all(spreads[1] < spreads[0])  # the second view narrows every family


def test_unseen_fingers_are_carried_over(model):
    solver = FingerSolver(model)
    filt = FamilyFilter(solver.q0_grid, solver.rest_q0[:, 0])
    before = filt.log_alpha.copy()
    cand = np.zeros(solver.q0_grid.shape + (3,))
    filt.update(cand, np.zeros(solver.q0_grid.shape), np.zeros(4, bool))
    assert np.array_equal(filt.log_alpha, before) and np.all(filt.since == 1)
