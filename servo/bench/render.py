"""Bench section ``render``: speed of the synthetic glove camera at its default 640x480.

Times :meth:`handposture.render.GloveRenderer.render` (drawing, label image, visibility, blur, noise:
everything but writing files) over a ``wander`` sequence, then a bare ``cv2.cvtColor`` BGR -> HSV of
the same frames in the same run, the cheapest step any colour tracker must take per frame. The ratio
says how many such conversions one rendered frame costs, which is steadier across machines than
absolute times.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from handposture.model import load_hand_model
from handposture.render import GloveRenderer, RenderOptions, default_camera
from handposture.sequences import make_sequence


def _time_render(renderer, sequence) -> tuple[float, list[np.ndarray]]:
    images = []
    start = time.perf_counter()
    for i in range(len(sequence)):
        images.append(renderer.render(sequence.posture(i), frame=i, time_s=sequence.time_s(i)).image_bgr)
    return time.perf_counter() - start, images


def run(quick: bool = False, progress=None) -> dict:
    frames = 40 if quick else 300
    model, camera = load_hand_model(), default_camera()
    sequence = make_sequence("wander", model, camera, frames, seed=0)
    results: dict = {"frames": frames, "width_px": camera.width_px, "height_px": camera.height_px}
    for name, options in (("default", RenderOptions()), ("clean", RenderOptions.clean())):
        renderer = GloveRenderer(model, camera, options, seed=0)
        renderer.render(sequence.posture(0))  # warm-up
        if progress:
            progress(f"bench render: {frames} frames, {name} options")
        elapsed, images = _time_render(renderer, sequence)
        start = time.perf_counter()
        for image in images:
            cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        hsv = time.perf_counter() - start
        results[name] = {
            "render_ms_per_frame": 1e3 * elapsed / frames,
            "render_fps": frames / elapsed,
            "cvtcolor_hsv_ms_per_frame": 1e3 * hsv / frames,
            "ratio_render_to_cvtcolor": elapsed / hsv,
        }
    return results


def table(results: dict) -> str:
    lines = [f"{results['frames']} frames at {results['width_px']}x{results['height_px']}",
             f"{'options':<10}{'ms/frame':>10}{'frames/s':>10}{'HSV ms':>10}{'ratio':>8}"]
    for name in ("default", "clean"):
        r = results[name]
        lines.append(f"{name:<10}{r['render_ms_per_frame']:>10.2f}{r['render_fps']:>10.0f}"
                     f"{r['cvtcolor_hsv_ms_per_frame']:>10.3f}{r['ratio_render_to_cvtcolor']:>8.1f}")
    lines.append("ratio = render time / cv2.cvtColor(BGR->HSV) time of the same frames, same run")
    return "\n".join(lines)
