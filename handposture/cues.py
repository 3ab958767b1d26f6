"""Glove cues: the values of the 5 tips and 3 palm dots found in a frame, and where to look for them.

A :class:`CueSet` is one frame's cues in :data:`CUE_ORDER`, a :class:`CuePrediction` the positions and
sizes the next search starts from. The work is done in three modules, whose names this module keeps
importable:

* :mod:`handposture.blobs`: colour masks, blob extraction and scoring, white-dot refinement and the
  splitting of touching dots (the segmentation and scoring maths);
* :mod:`handposture.cue_detector`: :class:`~handposture.cue_detector.CueDetector`, the search for tips
  and palm dots in windows and the labelling of the palm dots;
* :mod:`handposture.cue_tracker`: :class:`~handposture.cue_tracker.CueTracker`, the frame-to-frame
  state, the windows, the predictions and the update.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The names of the former single module, kept importable from here (explicit re-exports).
from .blobs import MIN_SCORE as MIN_SCORE
from .blobs import Blob as _Blob  # noqa: F401
from .blobs import all_finite as _all_finite  # noqa: F401
from .blobs import components as _components  # noqa: F401
from .color_model import CueColors as CueColors
from .color_model import cue_colors as cue_colors
from .cue_detector import OUTLINE_HUE_FACTOR as OUTLINE_HUE_FACTOR
from .cue_detector import WEAK_RING_SCORE as WEAK_RING_SCORE
from .cue_detector import WHITE_CONTRAST_LEVELS as WHITE_CONTRAST_LEVELS
from .cue_detector import WHOLE_DISK_FRACTION as WHOLE_DISK_FRACTION
from .cue_detector import CueDetector as CueDetector
from .model import FINGER_NAMES

#: Cue order of a :class:`CueSet`: the three palm dots, then the five tips thumb..little.
CUE_ORDER: tuple[str, ...] = ("palm0", "palm1", "palm2") + FINGER_NAMES


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class CueSet:
    """The cues of one frame.

    Attributes
    ----------
    uv_px:
        Shape (8, 2): palm dots 0..2 (in ``palm.markers`` order) then tips thumb..little; NaN where
        not seen.
    seen:
        Shape (8,), bool.
    confidence:
        Shape (8,), blob score in 0..1 (0 when not seen).
    radius_px:
        Shape (8,), equivalent radius ``sqrt(area / pi)`` of the blob (NaN when not seen).
    full_frame:
        Whether the whole frame was searched for this frame.
    palm_candidates_px, palm_candidate_radius_px, palm_candidate_weak:
        After a whole-frame search, every palm-dot blob found, (n, 2), (n,) and (n,) (weak: with
        background rather than glove around it), best first (the three in ``uv_px`` are the
        likeliest triple among them); None otherwise.
    edge_radius_px:
        Shape (8,), the sub-pixel radius of a tip seen whole (its apparent size,
        :mod:`handposture.tip_size`); NaN where not measured (and for the palm dots). None: unknown.
    """

    uv_px: np.ndarray
    seen: np.ndarray
    confidence: np.ndarray
    radius_px: np.ndarray
    full_frame: bool = False
    palm_candidates_px: np.ndarray | None = None
    palm_candidate_radius_px: np.ndarray | None = None
    palm_candidate_weak: np.ndarray | None = None
    edge_radius_px: np.ndarray | None = None

    @property
    def palm_uv_px(self) -> np.ndarray:
        return self.uv_px[:3]

    @property
    def tip_uv_px(self) -> np.ndarray:
        return self.uv_px[3:]

    @property
    def palm_seen(self) -> np.ndarray:
        return self.seen[:3]

    @property
    def tip_seen(self) -> np.ndarray:
        return self.seen[3:]

    @staticmethod
    def empty() -> CueSet:
        return CueSet(np.full((8, 2), np.nan), np.zeros(8, bool), np.zeros(8), np.full(8, np.nan))


@dataclass
class CuePrediction:
    """Where to look: predicted positions (8, 2) (NaN = unknown) and expected radii (8,) in pixels."""

    uv_px: np.ndarray
    radius_px: np.ndarray = field(default_factory=lambda: np.full(8, np.nan))


def __getattr__(name: str):
    """The cue tracker, kept importable from this module (PEP 562; it imports the value types above)."""
    if name in ("CueTracker", "_nanmean_if_finite"):
        from . import cue_tracker

        return getattr(cue_tracker, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
