"""Pinned outcomes of a short deterministic trial run (perfect tracking, so no rendering): the numbers
were recorded from the flat ``servo`` package before it became sub-packages, and re-recorded once
since, when the closing axis came to be taken from the fused tips (:mod:`servo.teleop.tip_fusion`:
the 3-point axis errors went from 1.8 and 3.0 to 0.4 and 0.8 degrees, the outcomes stayed), and
again when the grasp point did (the midpoint of the fused tips: the 3-point lateral errors went from
0.5 and 4.5 to 3.0 and 1.1 mm, the outcomes stayed; perfect tracking still succeeds in 100 of 100
trials), and when the aperture came from the fused tips' distance (the complementary filter of
:mod:`servo.teleop.tip_fusion`: bracket margins moved by 0.01-0.02 mm, the outcomes stayed); they
must not move otherwise.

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
    (0, '2'): (False, "TCP 47.7 mm aside of the grasp point; TCP 31.8 mm off along the approach",
               47.69568155847664, 5.970237259328593, 3.3644433142815435,
               0.9844146323247847, 47.65112633151263),
    (0, '3'): (True, None,
               3.0257679344664057, 0.43066213193557723, 12.234959603923414,
               0.9064194984465205, 3.054590916521784),
    (1, '2'): (False, "TCP 61.9 mm aside of the grasp point; TCP 21.1 mm off along the approach",
               61.8790238692099, 0.35486504357727156, 11.31571479964516,
               0.9944536926640807, 47.34243417561906),
    (1, '3'): (True, None,
               1.0679980723625748, 0.8003787887048547, 11.469738771789386,
               0.9834566635110169, 3.4257157756878582),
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
