"""Pinned outcomes of a short deterministic trial run (perfect tracking, so no rendering): the numbers
were recorded from the flat ``servo`` package before it became sub-packages, and must not move.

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
    (0, "2"): (False, "TCP 48.0 mm aside of the grasp point; TCP 31.3 mm off along the approach",
               48.00974340547987, 6.517068390135093, 1.2166491409560733, 0.9813208517531535,
               47.547970861881),
    (0, "3"): (True, None, 0.37132727148669886, 1.7718872090217876, 12.345354369819084,
               0.9026798998565262, 3.031996076675018),
    (1, "2"): (False, "TCP 69.1 mm aside of the grasp point; TCP 19.6 mm off along the approach",
               69.11017458283702, 1.112529428481727, 8.410390161563766, 0.9921361786050282,
               48.58433348626526),
    (1, "3"): (True, None, 4.260635796615897, 2.9930824976419155, 10.778962965836678,
               0.9800831149247423, 3.4200286077641406),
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
