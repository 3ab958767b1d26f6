"""Pinned outcomes of a short deterministic trial run (perfect tracking, so no rendering): the numbers
were recorded from the flat ``servo`` package before it became sub-packages, and re-recorded once
since, when the closing axis came to be taken from the fused tips (:mod:`servo.teleop.tip_fusion`:
the 3-point axis errors went from 1.8 and 3.0 to 0.4 and 0.8 degrees, the outcomes stayed), and
again when the grasp point did (the midpoint of the fused tips: the 3-point lateral errors went from
0.5 and 4.5 to 3.0 and 1.1 mm, the outcomes stayed; perfect tracking still succeeds in 100 of 100
trials), and when the aperture came from the fused tips' distance (the complementary filter of
:mod:`servo.teleop.tip_fusion`: bracket margins moved by 0.01-0.02 mm, the outcomes stayed), and
when the closing hold came to take the grasp from the closing's onset, averaged over the frames
before it (:func:`servo.teleop.grasp.hold_closing_axis`: the 3-point axis errors went from 0.43 and
0.80 to 0.31 and 0.35 degrees, the outcomes stayed; perfect tracking succeeds in 200 of 200 trials of
seeds 0-99 with 3 and 4 points); they must not move otherwise.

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
    (0, '2'): (False, 'TCP 47.5 mm aside of the grasp point; TCP 32.0 mm off along the approach',
               47.49176187045862, 5.937766758498879, 3.265698674656023,
               0.9844440008975923, 47.64992381799166),
    (0, '3'): (True, None,
               3.2120746050521287, 0.3095318752766739, 12.23607949074072,
               0.9064060878981219, 3.054134201522794),
    (1, '2'): (False, 'TCP 61.3 mm aside of the grasp point; TCP 21.1 mm off along the approach',
               61.31844468365261, 0.3382955429326547, 11.483974507802484,
               0.9943364333429476, 47.32076894425807),
    (1, '3'): (True, None,
               1.0175494720974787, 0.35420230821197385, 11.18092598653684,
               0.9835414269752155, 3.4259569103135146),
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
