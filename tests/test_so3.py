"""Group-axiom property tests of handposture.so3 (in the style of mink's SO(3) tests).

Rotations are drawn as a random unit axis times an angle drawn near 0, in the middle, or near pi, so
the three regimes of exp and log are each exercised.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handposture import so3

TOL = 1e-10

finite = st.floats(-1.0, 1.0, allow_nan=False)
axes = st.tuples(finite, finite, finite).filter(lambda v: math.hypot(*v) > 1e-3).map(
    lambda v: np.array(v) / np.linalg.norm(v))
small_angles = st.floats(0.0, 1e-6)
middle_angles = st.floats(1e-6, np.pi - 1e-6)
near_pi_angles = st.floats(np.pi - 1e-6, np.pi - 1e-15)
angles = st.one_of(small_angles, middle_angles, near_pi_angles)
rotvecs = st.builds(lambda a, t: a * t, axes, angles)
rotations = rotvecs.map(so3.exp)
common = settings(max_examples=200, deadline=None)


def _is_rotation(R: np.ndarray) -> bool:
    return np.allclose(R.T @ R, np.eye(3), atol=1e-12) and abs(np.linalg.det(R) - 1.0) < 1e-12


@common
@given(rotvecs)
def test_exp_is_a_rotation_and_matches_pinocchio(w):
    R = so3.exp(w)
    assert _is_rotation(R)
    assert np.allclose(R, pin.exp3(w), atol=1e-15)


@common
@given(rotvecs)
def test_log_matches_pinocchio(w0):
    # The angle is checked against the drawn one (exact to rounding through atan2, even near pi)
    # for both: ours to 1e-12, Pinocchio's log3 to 1e-9 (near pi it is a few 1e-12 off).
    R = so3.exp(w0)
    w, ref = so3.log(R), pin.log3(R)
    if np.linalg.norm(ref) < np.pi - 1e-9:  # at pi itself either sign of the axis is right
        assert np.abs(w - ref).max() < 1e-9
    assert abs(np.linalg.norm(w) - np.linalg.norm(w0)) < 1e-12
    assert abs(np.linalg.norm(ref) - np.linalg.norm(w0)) < 1e-9


@common
@given(rotations)
def test_exp_of_log_is_identity_near_zero_middle_and_pi(R):
    assert np.abs(so3.exp(so3.log(R)) - R).max() < TOL


@common
@given(rotvecs)
def test_log_of_exp_recovers_the_vector_below_pi(w):
    # Below pi - 1e-6 the log is unique; closer to pi its error grows as 1/(pi - |w|) times rounding.
    if np.linalg.norm(w) < np.pi - 1e-6:
        assert np.abs(so3.log(so3.exp(w)) - w).max() < TOL


@common
@given(rotvecs)
def test_inverse_is_exp_of_minus_w_and_the_transpose(w):
    R = so3.exp(w)
    assert np.abs(so3.exp(-w) - R.T).max() < 1e-15
    assert np.abs(so3.exp(-w) @ R - np.eye(3)).max() < 1e-14


@common
@given(rotations, rotations)
def test_composition_angle_is_the_geodesic_distance(Ra, Rb):
    # |log(Ra^T Rb)| is the geodesic distance, whichever way it is computed, and the product is a
    # rotation.
    rel = Ra.T @ Rb
    assert _is_rotation(Ra @ Rb)
    assert abs(np.linalg.norm(so3.log(rel)) - so3.angle(Ra, Rb)) < 1e-9
    # Left-invariance: d(C Ra, C Rb) = d(Ra, Rb).
    C = so3.exp(np.array([0.3, -1.1, 0.7]))
    assert abs(so3.angle(C @ Ra, C @ Rb) - so3.angle(Ra, Rb)) < 1e-9


@common
@given(axes, st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_exp_is_a_one_parameter_subgroup(axis, s, t):
    assert np.abs(so3.exp(s * axis) @ so3.exp(t * axis) - so3.exp((s + t) * axis)).max() < 1e-14


@common
@given(rotvecs)
def test_skew_and_vee(w):
    v = np.array([0.2, -0.4, 1.3])
    assert np.allclose(so3.skew(w) @ v, np.cross(w, v), atol=1e-15)
    assert np.allclose(so3.skew(w).T, -so3.skew(w))
    assert np.allclose(so3.vee(so3.skew(w)), w)


@common
@given(rotations, rotations)
def test_slerp_endpoints_and_pinocchio_quaternion(Ra, Rb):
    assert np.abs(so3.slerp(Ra, Rb, 0.0) - Ra).max() < 1e-14
    if so3.angle(Ra, Rb) < np.pi - 1e-6:  # at pi the two halves are equally short
        assert np.abs(so3.slerp(Ra, Rb, 1.0) - Rb).max() < TOL
        ref = pin.Quaternion(Ra).slerp(0.3, pin.Quaternion(Rb)).matrix()
        assert np.abs(so3.slerp(Ra, Rb, 0.3) - ref).max() < 1e-9


@common
@given(rotations, rotations, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_slerp_turns_at_constant_angular_speed(Ra, Rb, s, t):
    theta = so3.angle(Ra, Rb)
    Rs, Rt = so3.slerp(Ra, Rb, s), so3.slerp(Ra, Rb, t)
    assert _is_rotation(Rs)
    assert abs(so3.angle(Rs, Rt) - abs(s - t) * theta) < 1e-9


@common
@given(rotations, rotations)
def test_angle_matches_arccos_of_the_trace_away_from_pi(Ra, Rb):
    rel = Ra.T @ Rb
    ref = np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))
    if 1e-3 < ref < np.pi - 1e-3:  # where arccos itself is accurate
        assert abs(so3.angle(Ra, Rb) - ref) < 1e-12
    assert 0.0 <= so3.angle(Ra, Rb) <= np.pi


def test_angle_keeps_precision_where_arccos_does_not():
    for t in (1e-9, 1e-6, np.pi - 1e-9, np.pi - 1e-6):
        R = so3.exp(np.array([0.0, 0.0, t]))
        assert abs(so3.angle(R) - t) < 1e-15
        assert abs(so3.angle(np.eye(3), R) - t) < 1e-15


def test_log_near_pi_round_trip_of_the_old_desired_log_case():
    # desired._so3_log took the axis from (R + I) / 2: 2e-5 round-trip error at pi - 1e-5.
    rng = np.random.default_rng(1)
    for eps in (1e-3, 1e-5, 1e-7, 1e-9, 1e-12, 0.0):
        axis = rng.normal(size=3)
        R = so3.exp((np.pi - eps) * axis / np.linalg.norm(axis))
        assert np.abs(so3.exp(so3.log(R)) - R).max() < 1e-14


def test_batches_broadcast_like_single_calls():
    rng = np.random.default_rng(2)
    w = rng.normal(size=(4, 5, 3))
    R = so3.exp(w)
    assert R.shape == (4, 5, 3, 3)
    assert np.allclose(R[2, 3], so3.exp(w[2, 3]))
    assert np.allclose(so3.log(R), np.stack([[so3.log(r) for r in row] for row in R]))
    assert so3.angle(R, R[:, :1]).shape == (4, 5)
    tau = np.linspace(0, 1, 7)
    many = so3.slerp(R[0, 0], R[0, 1], tau)
    assert many.shape == (7, 3, 3)
    assert np.allclose(many[4], so3.slerp(R[0, 0], R[0, 1], tau[4]))
    pairs = so3.slerp(R[0], R[1], np.full(5, 0.25))
    assert np.allclose(pairs[2], so3.slerp(R[0, 2], R[1, 2], 0.25))
    assert so3.exp(np.zeros((0, 3))).shape == (0, 3, 3)


def test_shapes_are_checked_and_nan_propagates():
    with pytest.raises(ValueError):
        so3.exp(np.zeros(4))
    with pytest.raises(ValueError):
        so3.log(np.zeros((3, 4)))
    assert np.isnan(so3.exp(np.array([np.nan, 0.0, 0.0]))).all()
