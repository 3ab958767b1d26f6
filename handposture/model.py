"""The hand and glove model: loading and validating the model TOML of ``hand-model.md``.

A :class:`HandModel` holds the palm markers, the glove and, for each of the five fingers, its four
lengths ``d0..d3`` (metres) and its joint limits (stored in radians; the file is in degrees).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ModelFileError
from .values import frozen_array

#: Finger names, in posture-vector order (thumb first, little last).
FINGER_NAMES: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")

#: Names of the four points of a finger, in order.
POINT_NAMES: tuple[str, ...] = ("O", "J1", "J2", "M")

#: Range of each finger length ``d0..d3`` of a human hand, metres (a model file outside it is a typo
#: or a unit mistake).
LENGTH_RANGE_M: tuple[float, float] = (0.005, 0.150)

#: Range of the marker, phalanx and tip radii, metres.
RADIUS_RANGE_M: tuple[float, float] = (0.001, 0.030)

#: Joint limits and rest abduction must lie within this range, degrees.
ANGLE_RANGE_DEG: tuple[float, float] = (-180.0, 180.0)

#: Largest distance of a palm marker from the hand frame's origin, metres.
MAX_MARKER_DISTANCE_M: float = 0.25


@dataclass(frozen=True)
class FingerModel:
    """One finger: lengths, limits, tip colour.

    Attributes
    ----------
    name:
        One of :data:`FINGER_NAMES`.
    lengths_m:
        ``(d0, d1, d2, d3)`` in metres, shape (4,).
    rest_abduction_rad:
        Abduction at rest (radians).
    abduction_rad:
        ``(q0_min, q0_max)`` in radians, shape (2,).
    flexion_rad:
        ``[[q1_min, q1_max], [q2_min, q2_max]]`` in radians, shape (2, 2).
    tip_color_rgb:
        sRGB 0-255, shape (3,).
    """

    name: str
    lengths_m: np.ndarray
    rest_abduction_rad: float
    abduction_rad: np.ndarray
    flexion_rad: np.ndarray
    tip_color_rgb: np.ndarray

    def __post_init__(self):
        for attr, shape in (("lengths_m", (4,)), ("abduction_rad", (2,)), ("flexion_rad", (2, 2)),
                            ("tip_color_rgb", (3,))):
            value = frozen_array(getattr(self, attr))
            if value.shape != shape:
                raise ModelFileError(f"expected shape {shape}, got {value.shape}",
                                     key=f"fingers.{self.name}.{attr}")
            object.__setattr__(self, attr, value)

    @property
    def is_thumb(self) -> bool:
        return self.name == "thumb"

    @property
    def coupling(self) -> float:
        """Ratio ``q3 / q2``: 1 for the thumb, 2/3 for the other fingers."""
        return 1.0 if self.is_thumb else 2.0 / 3.0

    @property
    def lower_rad(self) -> np.ndarray:
        """Lower limits of ``(q0, q1, q2)``, shape (3,)."""
        return np.array([self.abduction_rad[0], self.flexion_rad[0, 0], self.flexion_rad[1, 0]])

    @property
    def upper_rad(self) -> np.ndarray:
        """Upper limits of ``(q0, q1, q2)``, shape (3,)."""
        return np.array([self.abduction_rad[1], self.flexion_rad[0, 1], self.flexion_rad[1, 1]])

    @property
    def rest_rad(self) -> np.ndarray:
        """A rest posture ``(q0, q1, q2)`` inside the limits (rest abduction, lowest flexion >= 0)."""
        lo, hi = self.lower_rad, self.upper_rad
        return np.clip(np.array([self.rest_abduction_rad, 0.0, 0.0]), lo, hi)


@dataclass(frozen=True)
class HandModel:
    """A hand and glove model (hand-model.md).

    Attributes
    ----------
    name:
        Free text.
    markers_hand_m:
        Centres of the three palm markers in the hand frame Rc, shape (3, 3), one row per marker.
    marker_radius_m, marker_color_rgb:
        Palm marker radius and colour.
    glove_color_rgb, phalanx_radius_m, tip_radius_m:
        The glove.
    fingers:
        The five :class:`FingerModel`, in :data:`FINGER_NAMES` order.
    """

    name: str
    markers_hand_m: np.ndarray
    marker_radius_m: float
    marker_color_rgb: np.ndarray
    glove_color_rgb: np.ndarray
    phalanx_radius_m: float
    tip_radius_m: float
    fingers: tuple[FingerModel, ...]

    def __post_init__(self):
        object.__setattr__(self, "markers_hand_m", frozen_array(self.markers_hand_m))
        object.__setattr__(self, "marker_color_rgb", frozen_array(self.marker_color_rgb))
        object.__setattr__(self, "glove_color_rgb", frozen_array(self.glove_color_rgb))
        if tuple(f.name for f in self.fingers) != FINGER_NAMES:
            raise ModelFileError(f"fingers must be {FINGER_NAMES} in that order", key="fingers")

    def finger(self, name: str) -> FingerModel:
        """The finger called ``name``; raises :class:`ModelFileError` for an unknown name."""
        try:
            return self.fingers[FINGER_NAMES.index(name)]
        except ValueError:
            raise ModelFileError(f"unknown finger '{name}'; expected one of {FINGER_NAMES}") from None

    @property
    def lengths_m(self) -> np.ndarray:
        """All finger lengths, shape (5, 4)."""
        return np.stack([f.lengths_m for f in self.fingers])

    @property
    def lower_rad(self) -> np.ndarray:
        """Lower joint limits, shape (5, 3)."""
        return np.stack([f.lower_rad for f in self.fingers])

    @property
    def upper_rad(self) -> np.ndarray:
        """Upper joint limits, shape (5, 3)."""
        return np.stack([f.upper_rad for f in self.fingers])

    @property
    def rest_rad(self) -> np.ndarray:
        """Rest angles, shape (5, 3)."""
        return np.stack([f.rest_rad for f in self.fingers])


# ---------------------------------------------------------------------- parsing
def _get(table: dict, key: str, dotted: str, path: str | None):
    if not isinstance(table, dict) or key not in table:
        raise ModelFileError("missing", key=dotted, path=path)
    return table[key]


def _number(value, dotted: str, path: str | None, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ModelFileError(f"expected a finite number, got {value!r}", key=dotted, path=path)
    if positive and value <= 0:
        raise ModelFileError(f"must be positive, got {value!r}", key=dotted, path=path)
    return float(value)


def _has_bool(value) -> bool:
    """Whether a (nested) list holds a TOML boolean, which NumPy would read as 0 or 1."""
    if isinstance(value, bool):
        return True
    return isinstance(value, list | tuple) and any(_has_bool(v) for v in value)


def _in_range(value: float | np.ndarray, bounds: tuple[float, float], unit: str, what: str, dotted: str,
              path: str | None) -> None:
    """Refuse values outside ``bounds`` (the range of a human hand), naming the key and the range."""
    array = np.asarray(value, dtype=float)
    if np.any(array < bounds[0]) or np.any(array > bounds[1]):
        shown = array.tolist() if array.ndim else float(array)
        raise ModelFileError(f"{what} must lie within {bounds[0]:g}..{bounds[1]:g} {unit} (a human hand), "
                             f"got {shown}; check the value and its unit", key=dotted, path=path)


def _array(value, shape: tuple[int, ...], dotted: str, path: str | None) -> np.ndarray:
    if _has_bool(value):
        raise ModelFileError(f"expected numbers, got a boolean in {value!r}", key=dotted, path=path)
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelFileError(f"expected numbers of shape {shape}, got {value!r}",
                             key=dotted, path=path) from None
    if array.shape != shape:
        raise ModelFileError(f"expected shape {shape}, got {array.shape}", key=dotted, path=path)
    if not np.all(np.isfinite(array)):
        raise ModelFileError("contains a non-finite value", key=dotted, path=path)
    return array


def _radius(value, dotted: str, path: str | None) -> float:
    radius = _number(value, dotted, path, positive=True)
    _in_range(radius, RADIUS_RANGE_M, "m", "a radius", dotted, path)
    return radius


def _color(value, dotted: str, path: str | None) -> np.ndarray:
    array = _array(value, (3,), dotted, path)
    if np.any(array < 0) or np.any(array > 255):
        raise ModelFileError(f"sRGB values must lie in 0..255, got {value!r}", key=dotted, path=path)
    return array


def _interval(value, dotted: str, path: str | None) -> np.ndarray:
    array = _array(value, (2,), dotted, path)
    if array[0] > array[1]:
        raise ModelFileError(f"inverted limits {value!r}: write [min, max]", key=dotted, path=path)
    return array


def hand_model_from_dict(data: dict, path: str | None = None) -> HandModel:
    """Build and validate a :class:`HandModel` from the parsed TOML tables.

    Raises
    ------
    ModelFileError
        Naming the first key that is missing or out of range.
    """
    palm = _get(data, "palm", "palm", path)
    glove = _get(data, "glove", "glove", path)
    fingers_table = _get(data, "fingers", "fingers", path)
    markers = _markers(_get(palm, "markers", "palm.markers", path), path)
    fingers = [_finger(name, _get(fingers_table, name, f"fingers.{name}", path), path)
               for name in FINGER_NAMES]
    return HandModel(
        name=str(data.get("name", "unnamed hand")),
        markers_hand_m=markers,
        marker_radius_m=_radius(_get(palm, "marker_radius", "palm.marker_radius", path),
                                "palm.marker_radius", path),
        marker_color_rgb=_color(_get(palm, "marker_color", "palm.marker_color", path),
                                "palm.marker_color", path),
        glove_color_rgb=_color(_get(glove, "color", "glove.color", path), "glove.color", path),
        phalanx_radius_m=_radius(_get(glove, "phalanx_radius", "glove.phalanx_radius", path),
                                 "glove.phalanx_radius", path),
        tip_radius_m=_radius(_get(glove, "tip_radius", "glove.tip_radius", path), "glove.tip_radius", path),
        fingers=tuple(fingers),
    )

def _markers(value, path: str | None) -> np.ndarray:
    """The palm markers (3, 3), metres: within reach of the origin, on a scalene triangle."""
    markers = _array(value, (3, 3), "palm.markers", path)
    _in_range(np.linalg.norm(markers, axis=1), (0.0, MAX_MARKER_DISTANCE_M), "m",
              "each marker's distance from the hand frame's origin", "palm.markers", path)
    sides = [np.linalg.norm(markers[i] - markers[j]) for i, j in ((0, 1), (1, 2), (2, 0))]
    if min(sides) <= 0 or min(abs(a - b) for a, b in ((sides[0], sides[1]), (sides[1], sides[2]),
                                                     (sides[2], sides[0]))) < 1e-3:
        raise ModelFileError(
            "the three markers must form a scalene triangle (side lengths differing by >= 1 mm) "
            f"so they can be told apart; side lengths are {np.round(sides, 4).tolist()} m",
            key="palm.markers", path=path)
    return markers


def _finger(name: str, table: dict, path: str | None) -> FingerModel:
    """One ``[fingers.<name>]`` table: lengths (m), limits and rest abduction (degrees), tip colour."""
    prefix = f"fingers.{name}"
    lengths = _array(_get(table, "lengths", f"{prefix}.lengths", path), (4,),
                     f"{prefix}.lengths", path)
    if np.any(lengths <= 0):
        raise ModelFileError(f"all lengths must be positive, got {lengths.tolist()}",
                             key=f"{prefix}.lengths", path=path)
    _in_range(lengths, LENGTH_RANGE_M, "m", "each length", f"{prefix}.lengths", path)
    abduction = _interval(_get(table, "abduction", f"{prefix}.abduction", path),
                          f"{prefix}.abduction", path)
    _in_range(abduction, ANGLE_RANGE_DEG, "degrees", "the limits", f"{prefix}.abduction", path)
    flexion_raw = _get(table, "flexion", f"{prefix}.flexion", path)
    flexion = _array(flexion_raw, (2, 2), f"{prefix}.flexion", path)
    for k in range(2):
        _interval(flexion[k], f"{prefix}.flexion[{k}]", path)
    _in_range(flexion, ANGLE_RANGE_DEG, "degrees", "the limits", f"{prefix}.flexion", path)
    rest = _number(_get(table, "rest_abduction", f"{prefix}.rest_abduction", path),
                   f"{prefix}.rest_abduction", path)
    if not abduction[0] <= rest <= abduction[1]:
        raise ModelFileError(f"{rest} lies outside the abduction range {abduction.tolist()}",
                             key=f"{prefix}.rest_abduction", path=path)
    color = _color(_get(table, "tip_color", f"{prefix}.tip_color", path),
                   f"{prefix}.tip_color", path)
    return FingerModel(name, lengths, math.radians(rest), np.radians(abduction),
                       np.radians(flexion), color)



def load_hand_model(path: str | os.PathLike | None = None) -> HandModel:
    """Load a hand model TOML file; ``None`` loads the default model shipped with the package.

    Raises
    ------
    ModelFileError
        If the file is missing, is not TOML, or has a bad key (the key is named).
    """
    if path is None:
        text = resources.files("handposture").joinpath("data/hand_default.toml").read_text("utf-8")
        return hand_model_from_dict(tomllib.loads(text), path="<default hand model>")
    path_str = str(path)
    if not Path(path_str).is_file():
        raise ModelFileError("file not found; pass the path of a hand model TOML", path=path_str)
    try:
        data = tomllib.loads(Path(path_str).read_text("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"is not valid TOML ({exc})", path=path_str) from None
    return hand_model_from_dict(data, path=path_str)
