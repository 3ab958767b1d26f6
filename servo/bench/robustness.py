"""Bench section ``robustness``: the tracker under the conditions real cameras and hands bring.

The project's renderer draws the same motions (``wander`` and ``wave``: free motion, and a wrist
turning through edge-on palm views) under one departure from the nominal camera at a time: exposure
0.5-1.3, tone gamma 0.8-1.2, a colour cast of +-10 % per channel, sensor noise sigma up to 8, optical
blur, MJPEG quality 50-95 and MPEG-4 (``mp4v``) compression, barrel distortion k1 down to -0.35, focal
length 500-1200 px, 1280x720, a hand scaled 0.85-1.15 and the hand models of ``../shared/spec``, a
lamp switched on mid-video (exposure 0.55 then 1.2), a webcam-like combination of them;
plus every sample of ``../shared/data`` (another renderer). Per condition: ok-rate (frames whose palm
dots are visible), wrist rotation and translation error, visible cue error, the longest stretch on a
wrong palm branch, tracker frames per second and its time over a bare ``cv2.cvtColor`` to HSV of the
same frames (measured in the same run). :func:`plot` draws ok-rate and errors against each
degradation's level.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handposture.camera import PinholeCamera
from handposture.camera_effects import CameraEffects, mpeg4_round_trip, scaled_hand_model
from handposture.model import HandModel, load_hand_model

SHARED = Path(__file__).resolve().parents[3] / "shared"

#: The motions every condition is tracked on.
KINDS = ("wander", "wave")


@dataclass(frozen=True)
class Condition:
    """One departure from the nominal camera and hand.

    ``group`` names the degradation and ``level`` its value (for the plot); ``focal_px``,
    ``size_px`` and ``k1`` change the camera; ``hand_scale`` or ``hand_path`` the hand;
    ``effects_after`` replaces ``effects`` from the middle frame on (a lamp switched on).
    """

    group: str
    level: float
    effects: CameraEffects = field(default_factory=CameraEffects)
    mp4: bool = False
    focal_px: float = 800.0
    size_px: tuple[int, int] = (640, 480)
    k1: float = 0.0
    hand_scale: float = 1.0
    hand_path: str | None = None
    effects_after: CameraEffects | None = None

    @property
    def name(self) -> str:
        return f"{self.group}={self.level:g}"

    def camera(self) -> PinholeCamera:
        w, h = self.size_px
        K = np.array([[self.focal_px, 0.0, (w - 1) / 2.0], [0.0, self.focal_px, (h - 1) / 2.0],
                      [0.0, 0.0, 1.0]])
        return PinholeCamera(K, np.array([self.k1, 0.0, 0.0, 0.0, 0.0]), w, h)

    def model(self) -> HandModel:
        model = load_hand_model(self.hand_path)
        return model if self.hand_scale == 1.0 else scaled_hand_model(model, self.hand_scale)


def conditions(quick: bool = False) -> list[Condition]:
    """The grid of the module docstring (in ``quick`` mode, its extremes only)."""
    E = CameraEffects
    grid = [Condition("nominal", 0)]
    grid += [Condition("exposure", g, E(exposure=g)) for g in (0.5, 0.7, 1.3)]
    grid += [Condition("gamma", g, E(gamma=g)) for g in (0.8, 1.2)]
    grid += [Condition("cast", c, E(cast_bgr=(1 - c, 1.0, 1 + c))) for c in (-0.1, 0.1)]
    grid += [Condition("noise", s, E(noise_sigma=s)) for s in (4.0, 8.0)]
    grid += [Condition("blur", 1.5, E(blur_sigma_px=1.5))]
    grid += [Condition("mjpeg", q, E(jpeg_quality=q)) for q in (50, 75, 95)]
    grid += [Condition("mp4", 1, mp4=True)]
    grid += [Condition("k1", k, k1=k) for k in (-0.15, -0.35)]
    grid += [Condition("focal", f, focal_px=f) for f in (500.0, 1200.0)]
    grid += [Condition("size", 720, size_px=(1280, 720), focal_px=1600.0)]
    grid += [Condition("hand_scale", s, hand_scale=s) for s in (0.85, 1.15)]
    spec = SHARED / "spec"
    for i, name in enumerate(("hand_default.toml", "hand_large.toml")):
        if (spec / name).is_file():
            grid.append(Condition("hand_file", i, hand_path=str(spec / name)))
    # A lamp switched on mid-video: exposure 0.55 then 1.2.
    grid.append(Condition("lamp", 1, E(exposure=0.55), effects_after=E(exposure=1.2)))
    # A webcam-like combination: all of them at once, at moderate levels.
    grid.append(Condition("webcam", 1, E(exposure=0.7, gamma=1.1, cast_bgr=(0.92, 1.0, 1.08), noise_sigma=5.0,
                                         blur_sigma_px=0.8, jpeg_quality=70), mp4=True, k1=-0.25))
    if quick:
        keep = {"nominal=0", "exposure=0.5", "noise=8", "mjpeg=50", "mp4=1", "k1=-0.35", "lamp=1", "webcam=1"}
        grid = [c for c in grid if c.name in keep]
    return grid


def _frames(condition: Condition, kind: str, n_frames: int, seed: int):
    from handposture.render import render_kind

    model, camera = condition.model(), condition.camera()
    pairs = list(render_kind(kind, n_frames, seed=seed, model=model, camera=camera))
    rng = np.random.default_rng(seed)
    half = len(pairs) // 2
    images = [(condition.effects if condition.effects_after is None or i < half else condition.effects_after)
              .apply(img, rng) for i, (img, _) in enumerate(pairs)]
    if condition.mp4:
        images = mpeg4_round_trip(images)
    return images, [tr for _, tr in pairs], model, camera


def _merge(results: list[dict]) -> dict:
    """One row from the per-motion results: worst ok-rate and run, median of the medians."""
    def worst(key, fn):
        vals = [r[key] for r in results if r.get(key) is not None]
        return fn(vals) if vals else None

    row = {"ok_rate_palm_visible": worst("ok_rate_palm_visible", min),
           "wrong_branch_longest_run": worst("wrong_branch_longest_run", max)}
    for key in ("wrist_rot_deg_median", "wrist_trans_mm_median", "cue_px_median", "visible_tip_mm_median",
                "tracker_fps", "hsv_fps"):
        row[key] = worst(key, lambda v: float(np.median(v)))
    row["time_over_hsv"] = row["hsv_fps"] / row["tracker_fps"] if row["tracker_fps"] else None
    row["per_motion"] = {r["kind"]: {k: v for k, v in r.items() if k != "kind"} for r in results}
    return row


def run(quick: bool = False, progress=None) -> dict:
    from .tracking import evaluate, evaluate_samples

    n_frames = 30 if quick else 60
    rows: dict = {}
    for cond in conditions(quick):
        if progress:
            progress(f"robustness: {cond.name}")
        per = []
        for seed, kind in enumerate(KINDS, start=11):
            images, truths, model, camera = _frames(cond, kind, n_frames, seed)
            r = evaluate(images, truths, model, camera, ambiguity=False)
            r["kind"] = kind
            per.append(r)
        row = _merge(per)
        row.update(group=cond.group, level=cond.level)
        rows[cond.name] = row
    for name, r in evaluate_samples(quick, progress).items():
        r.update(group="sample", level=0, time_over_hsv=r["hsv_fps"] / r["tracker_fps"])
        rows[name] = r
    return rows


def table(results: dict) -> str:
    from .runner import format_rows

    cols = [("ok%", "ok_rate_palm_visible", 100, ".1f"), ("run", "wrong_branch_longest_run", 1, ".0f"),
            ("rot°", "wrist_rot_deg_median", 1, ".2f"), ("t mm", "wrist_trans_mm_median", 1, ".1f"),
            ("cue px", "cue_px_median", 1, ".2f"), ("vis mm", "visible_tip_mm_median", 1, ".1f"),
            ("fps", "tracker_fps", 1, ".0f"), ("×hsv", "time_over_hsv", 1, ".1f")]
    lines = ["targets: ok>=99%, wrong-branch run<=5 frames, rot<=2°, t<=5mm, cue<=0.5px, "
             "fps>=1000 and <=3.5x HSV (640x480, no decoding)",
]
    rows = format_rows(results, cols, 22)
    rows[0] = f"{'condition':<22}" + rows[0][22:]
    return "\n".join(lines + rows)


def plot(results: dict, path: str | Path) -> Path:
    """ok-rate, wrist rotation error and cue error against each degradation's level, one panel per
    degradation (the nominal condition drawn in every panel at its nominal level)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .runner import save_png

    nominal_level = {"exposure": 1.0, "gamma": 1.0, "cast": 0.0, "noise": 0.0, "blur": 0.0, "mjpeg": 100,
                     "k1": 0.0, "focal": 800.0, "hand_scale": 1.0}
    base = results.get("nominal=0")
    groups = [g for g in nominal_level if any(r.get("group") == g for r in results.values())]
    fig, axes = plt.subplots(3, len(groups), figsize=(2.3 * len(groups), 6.5), squeeze=False, sharey="row")
    for j, g in enumerate(groups):
        pts = sorted((r["level"], r) for r in results.values() if r.get("group") == g)
        if base is not None:
            pts = sorted(pts + [(nominal_level[g], base)], key=lambda p: p[0])
        x = [p[0] for p in pts]
        for i, (key, scale, label) in enumerate((("ok_rate_palm_visible", 100, "ok %"),
                                                 ("wrist_rot_deg_median", 1, "wrist °"),
                                                 ("cue_px_median", 1, "cue px"))):
            y = [np.nan if p[1].get(key) is None else p[1][key] * scale for p in pts]
            axes[i, j].plot(x, y, "o-")
            axes[i, j].grid(alpha=0.3)
            if j == 0:
                axes[i, 0].set_ylabel(label)
        axes[0, j].set_title(g)
    axes[0, 0].set_ylim(0, 105)
    fig.suptitle("tracker robustness (project renderer, one degradation at a time)")
    fig.tight_layout()
    return save_png(fig, path, dpi=90)
