"""Pinned outcomes of a short deterministic trial run (perfect tracking, so no rendering): the numbers
were recorded from the flat ``servo`` package before it became sub-packages, and re-recorded once
since, when the closing axis came to be taken from the fused tips (:mod:`servo.teleop.tip_fusion`:
the 3-point axis errors went from 1.8 and 3.0 to 0.4 and 0.8 degrees, the outcomes stayed); they must
not move otherwise.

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
    (0, "2"): (False, "TCP 50.1 mm aside of the grasp point; TCP 30.1 mm off along the approach",
               50.13462044475947, 6.127528195365339, 3.674824294341784, 0.9844096241313094,
               47.68042107214857),
    (0, "3"): (True, None, 0.4849646123724072, 0.43136971843949085, 12.484942063911465,
               0.9064407284075969, 3.0565693069842395),
    (1, "2"): (False, "TCP 65.9 mm aside of the grasp point; TCP 20.8 mm off along the approach",
               65.94760894739338, 0.46108356790002947, 10.402542674665737, 0.9951269586775896,
               47.40261565284069),
    (1, "3"): (True, None, 4.541922654237418, 0.8008418013604446, 11.033427680042822,
               0.9834756294285375, 3.4253038334664097),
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
