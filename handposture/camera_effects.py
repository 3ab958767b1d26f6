"""What a real camera does to a glove image: exposure, tone curve, white balance, noise, blur and
compression, applied to frames of the synthetic renderer to test the tracker on them.

A rendered frame ``I`` (8-bit sRGB-like values) becomes, per channel ``c`` and pixel,

.. math::

    I'_c = 255 \\left( \\mathrm{clip}\\left(\\frac{g\\, w_c\\, I_c}{255}, 0, 1\\right) \\right)^{\\gamma}
           + n, \\qquad n \\sim \\mathcal{N}(0, \\sigma^2),

with the exposure gain ``g``, the colour cast (white-balance error) ``w_c``, the tone exponent
``gamma`` (above 1 darkens the mid-tones), then an optional Gaussian blur (optics) before the noise,
and an optional JPEG round trip at a quality (what an MJPEG webcam sends). MPEG-4 compression needs
the whole sequence: :func:`mpeg4_round_trip` writes the frames with OpenCV's ``mp4v`` encoder and
reads them back.

Also :func:`scaled_hand_model`, a hand of another size (every length and radius times ``s``).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass

import cv2
import numpy as np

from .errors import HandPostureError
from .model import HandModel
from .values import check_fields


@dataclass(frozen=True)
class CameraEffects:
    """A camera's departures from the renderer's ideal image (see the module docstring).

    Attributes
    ----------
    exposure:
        Gain ``g`` on every channel (0.5: half as bright).
    gamma:
        Tone exponent (1: linear).
    cast_bgr:
        Per-channel gains ``w_c`` in B, G, R order (a colour cast; (1, 1, 1): none).
    noise_sigma:
        Standard deviation of additive Gaussian sensor noise, grey levels.
    blur_sigma_px:
        Gaussian blur before the noise, pixels (0: none).
    jpeg_quality:
        JPEG round trip at this quality (1..100), or None.
    """

    exposure: float = 1.0
    gamma: float = 1.0
    cast_bgr: tuple[float, float, float] = (1.0, 1.0, 1.0)
    noise_sigma: float = 0.0
    blur_sigma_px: float = 0.0
    jpeg_quality: int | None = None

    def __post_init__(self):
        check_fields(self, ("exposure", "gamma"), lambda v: np.isfinite(v) and v > 0,
                     "camera effect {name} must be a finite number > 0, got {value!r}", HandPostureError)
        check_fields(self, ("noise_sigma", "blur_sigma_px"), lambda v: np.isfinite(v) and v >= 0,
                     "camera effect {name} must be a finite number >= 0, got {value!r}", HandPostureError)
        cast = np.asarray(self.cast_bgr, float)
        if cast.shape != (3,) or not np.all(np.isfinite(cast)) or np.any(cast <= 0):
            raise HandPostureError(
                f"camera effect cast_bgr must be three positive gains, got {self.cast_bgr!r}")
        if self.jpeg_quality is not None and not 1 <= int(self.jpeg_quality) <= 100:
            raise HandPostureError(f"camera effect jpeg_quality must be 1..100, got {self.jpeg_quality!r}")

    @property
    def is_identity(self) -> bool:
        return self == CameraEffects()

    def apply(self, image_bgr: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The degraded copy of one (H, W, 3) uint8 frame."""
        if self.is_identity:
            return image_bgr
        x = image_bgr.astype(np.float32) * (np.float32(self.exposure) * np.asarray(self.cast_bgr, np.float32))
        np.clip(x, 0.0, 255.0, out=x)
        if self.gamma != 1.0:
            x = 255.0 * (x / 255.0) ** np.float32(self.gamma)
        if self.blur_sigma_px > 0:
            x = cv2.GaussianBlur(x, (0, 0), self.blur_sigma_px)
        if self.noise_sigma > 0:
            x = x + rng.normal(0.0, self.noise_sigma, x.shape).astype(np.float32)
        out = np.clip(np.round(x), 0, 255).astype(np.uint8)
        if self.jpeg_quality is not None:
            ok, data = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(self.jpeg_quality)])
            if not ok:
                raise HandPostureError("OpenCV could not encode a JPEG frame")
            out = cv2.imdecode(data, cv2.IMREAD_COLOR)
        return out


def mpeg4_round_trip(frames: list[np.ndarray], fps: float = 30.0) -> list[np.ndarray]:
    """The frames after OpenCV's MPEG-4 part 2 (``mp4v``) encoder and decoder, as a glove video is
    recorded. Raises :class:`HandPostureError` when this OpenCV build cannot write MPEG-4."""
    if not frames:
        return []
    h, w = frames[0].shape[:2]
    fd, path = tempfile.mkstemp(suffix=".mp4")
    os.close(fd)
    try:
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
        if not writer.isOpened():
            raise HandPostureError("this OpenCV build cannot write MPEG-4 (mp4v) video")
        for f in frames:
            writer.write(f)
        writer.release()
        cap = cv2.VideoCapture(path)
        out = []
        while len(out) < len(frames):
            ok, img = cap.read()
            if not ok:
                break
            out.append(img)
        cap.release()
    finally:
        os.unlink(path)
    if len(out) != len(frames):
        raise HandPostureError(f"MPEG-4 round trip gave {len(out)} of {len(frames)} frames back")
    return out


def scaled_hand_model(model: HandModel, scale: float) -> HandModel:
    """The same hand ``scale`` times larger: finger lengths, marker positions and every radius."""
    if not np.isfinite(scale) or not 0.5 <= scale <= 2.0:
        raise HandPostureError(f"hand scale {scale!r} is outside 0.5..2")
    fingers = tuple(dataclasses.replace(f, lengths_m=np.asarray(f.lengths_m) * scale) for f in model.fingers)
    return dataclasses.replace(
        model, name=f"{model.name} x{scale:g}", markers_hand_m=np.asarray(model.markers_hand_m) * scale,
        marker_radius_m=model.marker_radius_m * scale, phalanx_radius_m=model.phalanx_radius_m * scale,
        tip_radius_m=model.tip_radius_m * scale, fingers=fingers)
