"""Pinned outcomes of a short deterministic trial run (perfect tracking, so no rendering): the numbers
were recorded from the flat ``servo`` package before it became sub-packages, and re-recorded once
since, when the closing axis came to be taken from the fused tips (:mod:`servo.teleop.tip_fusion`:
the 3-point axis errors went from 1.8 and 3.0 to 0.4 and 0.8 degrees, the outcomes stayed), and
again when the grasp point did (the midpoint of the fused tips: the 3-point lateral errors went from
0.5 and 4.5 to 3.0 and 1.1 mm, the outcomes stayed; perfect tracking still succeeds in 100 of 100
trials); they must not move otherwise.

A change in the controller, the desired trajectory, the demonstration or the grasp judgement that
alters the maths shows here first; a change that only moves code leaves every number bit-identical
(compared to ``rel=1e-9`` so that a machine with another BLAS rounding still passes). They are the
trials as planned: no operator variation and no object yaw (the defaults since), so the pins also show
that those additions leave the planned trial untouched."""

from __future__ import annotations

import pytest

from servo.experiments.trial_config import TrialConfig
from servo.experiments.trials import run_trials

#: (seed, feature set) -> success, reason, lateral error (mm), axis error (deg), bracket margin (mm),
#: feature error RMS (px), position error RMS (mm).
PINNED = {
    (0, "2"): (False, "TCP 47.7 mm aside of the grasp point; TCP 31.8 mm off along the approach",
               47.69563318499087, 5.97021935187129, 3.344654626715838, 0.9844146822510607,
               47.65112736405483),
    (0, "3"): (True, None, 3.0257542357177702, 0.430523824561858, 12.215305265335541,
               0.9064194745125137, 3.0545902982638333),
    (1, "2"): (False, "TCP 61.9 mm aside of the grasp point; TCP 21.1 mm off along the approach",
               61.879076357577, 0.3548663831687957, 11.325426115200193, 0.9944537120720882,
               47.342439886986234),
    (1, "3"): (True, None, 1.0679911184074409, 0.8004263779046282, 11.479499518684436,
               0.9834566547296685, 3.4257157718509705),
}


def test_pinned_trial_outcomes_of_the_qp_controller():
    results = run_trials([0, 1], TrialConfig(feature_sets=("2", "3"), vision="truth", operator=None,
                                                 object_yaw_deg=(0.0, 0.0)))
    got = {(r.seed, r.feature_set): r for r in results}
    assert set(got) == set(PINNED)
    for key, (success, reason, lateral, axis, bracket, feature, position) in PINNED.items():
        r = got[key]
        assert not r.failed, r.reason
        assert (r.success, r.reason) == (success, reason), key
        measured = (r.lateral_error_mm, r.axis_error_deg, r.bracket_margin_mm, r.feature_error_px_rms,
                    r.position_error_mm_rms)
        expected = (lateral, axis, bracket, feature, position)
        assert measured == pytest.approx(expected, rel=1e-9, abs=1e-12), key
