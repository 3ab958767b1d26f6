"""What the synthetic glove camera sees behind the hand: the background and the sensor noise.

The **background** is a grey ramp ``g + tint + a v + b u`` (a random grey level, a small colour tint
and linear ramps down and across the image, ``u, v`` in ``[-1, 1]``) covered with random shapes:

- *clutter*: boxes, ellipses, disks and thick lines whose colours are kept away from the cue
  colours (no saturated colour within 16 OpenCV hue steps of a fingertip, no white);
- *distractors*: shapes deliberately close to a cue: near-hue shapes 9 to 18 hue steps off a
  fingertip, white blobs several times a marker's size, and dark glove-like shapes.

The result is blurred with a Gaussian of 1.2 px, once, at set-up.

The **noise** is drawn once too: three frames of rounded Gaussian noise of ``sigma`` grey levels, 16
pixels larger than the image each way, stored as their positive and negative parts (uint8) so that a
frame adds one part and subtracts the other with saturating OpenCV arithmetic. Each rendered frame
picks one of the three and an offset from its frame index.
"""

from __future__ import annotations

import cv2
import numpy as np

from .camera import PinholeCamera
from .model import HandModel


def hsv_hue(rgb: np.ndarray) -> np.ndarray:
    """OpenCV hue (0..180) of sRGB colours (..., 3)."""
    px = np.asarray(rgb, np.uint8).reshape(-1, 1, 3)
    return cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[:, 0, 0].astype(float)


def _hue_gap(tip_hues: np.ndarray, hue: float) -> float:
    """Smallest distance, in OpenCV hue steps on the circle of 180, from ``hue`` to a fingertip hue."""
    d = np.abs(tip_hues - hue)
    return float(np.min(np.minimum(d, 180.0 - d)))


def _safe_colour(rng: np.random.Generator, tip_hues: np.ndarray) -> np.ndarray:
    """An HSV clutter colour that cannot be taken for a fingertip or a white marker."""
    for _ in range(200):
        hsv = np.array([rng.uniform(0, 180), rng.uniform(15, 200), rng.uniform(60, 225)])
        if hsv[1] > 70 and _hue_gap(tip_hues, hsv[0]) < 16:
            continue  # could be taken for a fingertip
        if hsv[2] > 195 and hsv[1] < 50:
            continue  # could be taken for a white marker
        return hsv
    return np.array([0.0, 0.0, 128.0])


def _distractor_colour(rng: np.random.Generator, tip_hues: np.ndarray) -> tuple[np.ndarray, int]:
    """An HSV colour close to a cue and its kind: 0 near a fingertip hue, 1 white, 2 dark."""
    kind = rng.integers(3)
    if kind == 0:  # near a fingertip hue, but off by 9..18 OpenCV hue steps
        base = tip_hues[rng.integers(len(tip_hues))]
        hue = (base + rng.choice([-1, 1]) * rng.uniform(9, 18)) % 180
        return np.array([hue, rng.uniform(110, 200), rng.uniform(140, 230)]), kind
    if kind == 1:  # a white blob
        return np.array([rng.uniform(0, 180), rng.uniform(0, 25), rng.uniform(215, 245)]), kind
    return np.array([rng.uniform(0, 180), rng.uniform(0, 60), rng.uniform(25, 55)]), kind


def _draw_shape(img: np.ndarray, rng: np.random.Generator, hsv: np.ndarray, kind: int,
                marker_px: float) -> None:
    """Draw one random shape of colour ``hsv`` at a random place of ``img`` (in place)."""
    h, w = img.shape[:2]
    bgr = cv2.cvtColor(np.uint8(np.round(hsv)).reshape(1, 1, 3), cv2.COLOR_HSV2BGR)[0, 0]
    colour = tuple(int(c) for c in bgr)
    centre = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
    if kind == 1:  # white blobs: several times a marker's size, so only a careless detector bites
        r = int(max(3.0, marker_px * rng.uniform(2.2, 4.0)))
        cv2.circle(img, centre, r, colour, -1, cv2.LINE_AA)
        return
    shape = rng.integers(4)
    size = rng.uniform(18, 110, size=2)
    if shape == 0:
        box = cv2.boxPoints((centre, (float(size[0]), float(size[1])), float(rng.uniform(0, 180))))
        cv2.fillConvexPoly(img, np.int32(np.round(box)), colour, cv2.LINE_AA)
    elif shape == 1:
        cv2.ellipse(img, centre, (int(size[0] / 2), int(size[1] / 2)), float(rng.uniform(0, 180)),
                    0, 360, colour, -1, cv2.LINE_AA)
    elif shape == 2:
        cv2.circle(img, centre, int(size[0] / 2), colour, -1, cv2.LINE_AA)
    else:
        end = (int(centre[0] + rng.uniform(-150, 150)), int(centre[1] + rng.uniform(-150, 150)))
        cv2.line(img, centre, end, colour, int(rng.uniform(3, 14)), cv2.LINE_AA)


def make_background(model: HandModel, camera: PinholeCamera, clutter_shapes: int, distractors: int,
                    rng: np.random.Generator) -> np.ndarray:
    """The background image, (H, W, 3) uint8, drawn from ``rng`` (see the module docstring)."""
    h, w = camera.height_px, camera.width_px
    grey = rng.uniform(115.0, 175.0)
    tint = rng.uniform(-8.0, 8.0, size=3)
    ramp = np.linspace(-1.0, 1.0, h)[:, None, None] * rng.uniform(-22.0, 22.0)
    side = np.linspace(-1.0, 1.0, w)[None, :, None] * rng.uniform(-12.0, 12.0)
    ramps = grey + tint + ramp + side
    img = np.clip(ramps, 0, 255, out=ramps).astype(np.uint8)
    tip_hues = hsv_hue(np.array([f.tip_color_rgb for f in model.fingers]))
    specs = [(_safe_colour(rng, tip_hues), -1) for _ in range(clutter_shapes)]
    specs += [_distractor_colour(rng, tip_hues) for _ in range(distractors)]
    order = rng.permutation(len(specs))
    marker_px = camera.fx * model.marker_radius_m / 0.45
    for idx in order:
        hsv, kind = specs[idx]
        _draw_shape(img, rng, hsv, kind, marker_px)
    return cv2.GaussianBlur(img, (0, 0), 1.2)


def make_noise(camera: PinholeCamera, sigma: float,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    """Positive and negative parts of three noise frames, each (3, H + 16, W + 16, 3) uint8; ``None``
    for ``sigma <= 0``."""
    if sigma <= 0:
        return None
    h, w = camera.height_px, camera.width_px
    positive = np.empty((3, h + 16, w + 16, 3), np.uint8)
    negative = np.empty_like(positive)
    n = np.empty(positive.shape[1:])
    for k in range(3):
        # One frame at a time into one buffer: ``sigma z`` is what ``rng.normal(0, sigma)`` draws, and
        # the standard normals come in the same order as in one call for the three frames.
        rng.standard_normal(out=n)
        n *= sigma
        np.round(n, out=n)
        np.clip(n, 0.0, 255.0, out=positive[k], casting="unsafe")  # whole numbers in 0..255: exact
        np.negative(n, out=n)
        np.clip(n, 0.0, 255.0, out=negative[k], casting="unsafe")
    return positive, negative


def noise_window(seed: int, frame: int) -> tuple[int, int, int]:
    """Which noise frame and offset ``(k, dy, dx)`` frame ``frame`` uses: drawn from ``(seed, 2, frame)``."""
    rng = np.random.default_rng([seed, 2, int(frame)])
    return int(rng.integers(3)), int(rng.integers(16)), int(rng.integers(16))


def add_noise(img: np.ndarray, noise: tuple[np.ndarray, np.ndarray], window: tuple[int, int, int]) -> None:
    """Add one noise frame to ``img`` in place, with saturation: ``img + n+ - n-``."""
    k, dy, dx = window
    h, w = img.shape[:2]
    cv2.add(img, noise[0][k, dy:dy + h, dx:dx + w], dst=img)
    cv2.subtract(img, noise[1][k, dy:dy + h, dx:dx + w], dst=img)
