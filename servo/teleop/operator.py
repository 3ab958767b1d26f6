"""How an operator moves: speed, hesitation and tremor, drawn per trial within stated ranges.

A demonstration (:mod:`servo.teleop.demonstration`) is a minimum-jerk reach, a pause, a closing pinch
and a hold. Real operators differ from it in three ways, each modelled here:

* **speed**: the reach and the closing take ``1 / speed`` times their planned durations;
* **hesitation**: the reach stops once on its way, at a fraction ``h`` of the path, for ``pause_s``,
  then goes on. The path parameter is two minimum-jerk segments,

  .. math::

      s(t) = h \\, \\sigma(t / T_1) \\ \\text{for} \\ t < T_1, \\quad h \\ \\text{until} \\ T_1 + T_p,
      \\quad h + (1 - h) \\, \\sigma((t - T_1 - T_p) / T_2),

  with ``sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``T_1 = h T`` and ``T_2 = (1 - h) T`` (``T``
  the reach time), so the reach's duration grows by ``T_p`` and it rests with zero velocity in between;
* **tremor**: physiological tremor of the hand, 6-12 Hz, a few millimetres. The wrist moves by a sum
  of three sinusoids per axis of the glove camera,
  ``d(t) = sum_j a_j (sin(2 pi f_j t + phi_j))``, scaled so that the displacement's RMS norm is
  ``tremor_m`` (each axis contributes a third of the power).

The ranges are a :class:`OperatorRanges`; :func:`draw_operator` draws one :class:`OperatorStyle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from handposture.values import check_fields

from ..errors import DesiredTrajectoryError
from .desired import min_jerk


@dataclass(frozen=True)
class OperatorStyle:
    """One operator's way of moving (see the module docstring).

    Attributes
    ----------
    speed:
        Speed factor of the reach and the closing (1: as planned).
    hesitation_at:
        Fraction of the reach's path where the operator stops (NaN: no hesitation).
    hesitation_s:
        How long the stop lasts, seconds.
    tremor_m:
        RMS norm of the tremor displacement, metres.
    tremor_hz, tremor_phase_rad:
        Frequencies (3, 3) and phases (3, 3) of the three sinusoids of each axis.
    """

    speed: float = 1.0
    hesitation_at: float = math.nan
    hesitation_s: float = 0.0
    tremor_m: float = 0.0
    tremor_hz: tuple = ((8.0,) * 3,) * 3
    tremor_phase_rad: tuple = ((0.0,) * 3,) * 3

    def __post_init__(self):
        if not (math.isfinite(self.speed) and 0.2 <= self.speed <= 5.0):
            raise DesiredTrajectoryError(f"operator speed must be in [0.2, 5], got {self.speed}")
        if math.isfinite(self.hesitation_at) and not 0.05 <= self.hesitation_at <= 0.95:
            raise DesiredTrajectoryError(f"operator hesitation_at must be in [0.05, 0.95] of the reach, "
                                         f"got {self.hesitation_at}")
        check_fields(self, ("hesitation_s", "tremor_m"), lambda v: math.isfinite(v) and v >= 0,
                     "operator {name} must be zero or positive, got {value}", DesiredTrajectoryError)
        if self.tremor_m > 0.02:
            raise DesiredTrajectoryError(f"operator tremor_m {self.tremor_m} m is no tremor (at most 0.02 m)")

    @property
    def hesitates(self) -> bool:
        return math.isfinite(self.hesitation_at) and self.hesitation_s > 0

    def as_dict(self) -> dict[str, float]:
        """The scalar values, for trial reports."""
        return {"operator_speed": self.speed, "operator_hesitation_s": self.hesitation_s if self.hesitates
                else 0.0, "operator_tremor_mm": 1000.0 * self.tremor_m}


@dataclass(frozen=True)
class OperatorRanges:
    """Ranges an :class:`OperatorStyle` is drawn from: speed factor ``(min, max)`` (drawn
    log-uniformly), the probability of one hesitation, its place on the path and duration (s), and
    the tremor's RMS (m)."""

    speed: tuple[float, float] = (0.75, 1.35)
    hesitation_probability: float = 0.5
    hesitation_at: tuple[float, float] = (0.3, 0.8)
    hesitation_s: tuple[float, float] = (0.1, 0.4)
    tremor_m: tuple[float, float] = (0.0005, 0.003)
    tremor_band_hz: tuple[float, float] = (6.0, 12.0)


def draw_operator(rng: np.random.Generator, ranges: OperatorRanges | None = None) -> OperatorStyle:
    """One operator drawn from ``ranges`` (uniformly, the speed log-uniformly)."""
    r = ranges or OperatorRanges()
    speed = math.exp(rng.uniform(math.log(r.speed[0]), math.log(r.speed[1])))
    hesitates = rng.uniform() < r.hesitation_probability
    at, pause = rng.uniform(*r.hesitation_at), rng.uniform(*r.hesitation_s)
    tremor = rng.uniform(*r.tremor_m)
    hz = rng.uniform(*r.tremor_band_hz, size=(3, 3))
    phase = rng.uniform(0.0, 2 * math.pi, size=(3, 3))
    return OperatorStyle(speed, at if hesitates else math.nan, pause if hesitates else 0.0, tremor,
                         tuple(map(tuple, hz.tolist())), tuple(map(tuple, phase.tolist())))


def timed_plan(plan, style: OperatorStyle):
    """The demonstration plan as this operator performs it: the reach and closing at its speed, the
    reach lengthened by its hesitation."""
    reach = plan.reach_s / style.speed + (style.hesitation_s if style.hesitates else 0.0)
    return replace(plan, reach_s=reach, close_s=plan.close_s / style.speed)


def reach_profile(t_s: np.ndarray, reach_s: float, style: OperatorStyle) -> np.ndarray:
    """Path parameter ``s(t)`` in [0, 1] of a reach lasting ``reach_s`` (hesitation included)."""
    t = np.asarray(t_s, dtype=float)
    if not style.hesitates:
        return min_jerk(t / reach_s)
    moving = reach_s - style.hesitation_s
    h = style.hesitation_at
    t1, t2 = h * moving, (1.0 - h) * moving
    first = h * min_jerk(t / t1)
    second = h + (1.0 - h) * min_jerk((t - t1 - style.hesitation_s) / t2)
    return np.where(t < t1 + style.hesitation_s, first, second)


def tremor_m(t_s: np.ndarray, style: OperatorStyle) -> np.ndarray:
    """Tremor displacement (N, 3) at times ``t_s``, RMS norm ``style.tremor_m`` (module docstring)."""
    t = np.asarray(t_s, dtype=float)
    if style.tremor_m == 0:
        return np.zeros((t.size, 3))
    hz, phase = np.asarray(style.tremor_hz), np.asarray(style.tremor_phase_rad)
    waves = np.sin(2 * math.pi * hz[None] * t[:, None, None] + phase[None])  # (N, 3 axes, 3 sines)
    # Three unit sines of power 1/2 each per axis: an axis' power is 3/2 and the norm's 9/2.
    return waves.sum(axis=2) * (style.tremor_m / math.sqrt(4.5))
