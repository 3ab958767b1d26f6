"""What the synthetic glove camera adds around the hand: noise, blur, clutter, lighting, detail."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import HandPostureError
from .values import check_fields, is_count, is_number_at_least_zero, is_positive_number


@dataclass(frozen=True)
class RenderOptions:
    """What the synthetic camera adds around the hand.

    Attributes
    ----------
    noise_sigma:
        Standard deviation of the additive Gaussian pixel noise, grey levels (0: none).
    blur_sigma_px:
        Gaussian blur of the whole frame (optics), pixels (0: none).
    clutter_shapes:
        Random background shapes with colours kept away from the cue colours.
    distractors:
        Background shapes deliberately close to a cue: near-hue blobs, white blobs, dark glove-like
        shapes.
    light_gain_range:
        Relative amplitude of the slow global brightness change (0.15: from 85 % to 115 %).
    light_period_s:
        Period of the brightness and light-direction changes, seconds.
    piece_length_m:
        Length of the capsule pieces the phalanges are cut into for the depth ordering.
    antialias:
        Draw the colour image with anti-aliased edges.
    """

    noise_sigma: float = 3.0
    blur_sigma_px: float = 0.7
    clutter_shapes: int = 14
    distractors: int = 3
    light_gain_range: float = 0.15
    light_period_s: float = 5.0
    piece_length_m: float = 0.015
    antialias: bool = True

    def __post_init__(self):
        check_fields(self, ("noise_sigma", "blur_sigma_px", "light_gain_range"), is_number_at_least_zero,
                     "render option {name} must be a number >= 0, got {value!r}", HandPostureError)
        check_fields(self, ("clutter_shapes", "distractors"), is_count,
                     "render option {name} must be an integer >= 0, got {value!r}", HandPostureError)
        check_fields(self, ("light_period_s", "piece_length_m"), is_positive_number,
                     "render option {name} must be a positive number, got {value!r}", HandPostureError)
        if self.light_gain_range >= 1.0:
            raise HandPostureError("render option light_gain_range must be below 1")

    @staticmethod
    def clean() -> RenderOptions:
        """No noise, blur, clutter or lighting change: for tests of colours and positions."""
        return RenderOptions(noise_sigma=0.0, blur_sigma_px=0.0, clutter_shapes=0, distractors=0,
                             light_gain_range=0.0)
