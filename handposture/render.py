"""The synthetic glove camera: draws a gloved hand for a posture, with its ground truth.

The glove is drawn from OpenCV primitives in depth order (a painter's algorithm), never by casting a
ray per pixel:

- the **palm** is a convex slab: the convex hull, in the palm plane XZ of the hand frame, of the
  wrist and the knuckles O, extruded to ``Y = +-h`` with ``h`` the depth of the markers below the
  palm plane (the markers sit on its back face). Only the faces turned towards the camera are drawn
  (back-face culling), so the slab needs no ordering of its own;
- each **phalanx** is a capsule of radius ``glove.phalanx_radius`` cut into pieces of about
  :attr:`RenderOptions.piece_length_m`, each drawn as the projected stadium (two end disks and the
  band between them); the last phalanx stops where the fingertip sphere begins;
- each **fingertip** is a sphere of ``glove.tip_radius`` at M in its model colour, and each palm
  **marker** a sphere of ``palm.marker_radius`` in ``palm.marker_color``, drawn only when the back
  of the hand (normal ``-Y`` of the hand frame) faces the camera.

Order: pieces are sorted far to near by the depth of their centre. Against the palm, whose faces
may be large, a piece is placed by casting the one ray from the optical centre through the piece's
centre: it is drawn before the palm if the ray meets the slab before the piece, after it otherwise.
Shading is Lambertian with a small specular term: each capsule and sphere gets nested, offset
layers towards the light.

Ground truth is exact for the drawing: a label image is drawn with the same primitives in the same
order, and the visibility of a marker is the fraction of the pixels of its projected disk (drawn
alone) that carry its label in the final label image.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from .camera import PinholeCamera
from .errors import HandPostureError
from .kinematics import hand_points_hand
from .model import FINGER_NAMES, HandModel
from .posture import HandPosture
from .track import TrackFrame

#: Label image values.
LABEL_BACKGROUND = 0
LABEL_GLOVE = 1
LABEL_TIP0 = 2  # thumb; +i for finger i
LABEL_MARKER0 = 7  # palm0; +k for marker k

#: Keys of :attr:`TrackFrame.visible`, fingertips then palm markers.
VISIBILITY_KEYS: tuple[str, ...] = FINGER_NAMES + ("palm0", "palm1", "palm2")

#: A tip seen over less than this fraction of its disk is listed as occluded (data README).
OCCLUSION_THRESHOLD = 0.3

_SHIFT = 4  # sub-pixel bits of the OpenCV drawing calls
_SCALE = float(1 << _SHIFT)
_HALF = 7  # vertices per half disk of a stadium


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
        for name in ("noise_sigma", "blur_sigma_px", "light_gain_range"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise HandPostureError(f"render option {name} must be a number >= 0, got {value!r}")
        for name in ("clutter_shapes", "distractors"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise HandPostureError(f"render option {name} must be an integer >= 0, got {value!r}")
        for name in ("light_period_s", "piece_length_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise HandPostureError(f"render option {name} must be a positive number, got {value!r}")
        if self.light_gain_range >= 1.0:
            raise HandPostureError("render option light_gain_range must be below 1")

    @staticmethod
    def clean() -> RenderOptions:
        """No noise, blur, clutter or lighting change: for tests of colours and positions."""
        return RenderOptions(noise_sigma=0.0, blur_sigma_px=0.0, clutter_shapes=0, distractors=0,
                             light_gain_range=0.0)


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered frame.

    Attributes
    ----------
    image_bgr:
        (H, W, 3) uint8.
    labels:
        (H, W) uint8: :data:`LABEL_BACKGROUND`, :data:`LABEL_GLOVE`, ``LABEL_TIP0 + i`` for the tip of
        finger i, ``LABEL_MARKER0 + k`` for palm marker k.
    truth:
        The ground truth: posture, points, projected centres of every marker (seen or not), per-cue
        visibility and the occluded fingers.
    """

    image_bgr: np.ndarray
    labels: np.ndarray
    truth: TrackFrame


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _fit_colour(bgr: np.ndarray) -> np.ndarray:
    """Scale colours (..., 3) whose brightest channel exceeds 255 down to 255, keeping the hue
    (clipping each channel alone would shift it), and clip below at 0."""
    bgr = np.maximum(np.asarray(bgr, float), 0.0)
    peak = bgr.max(axis=-1, keepdims=True)
    return bgr * np.minimum(1.0, 255.0 / np.maximum(peak, 1e-9))


def _hsv_hue(rgb: np.ndarray) -> np.ndarray:
    """OpenCV hue (0..180) of sRGB colours (..., 3)."""
    px = np.asarray(rgb, np.uint8).reshape(-1, 1, 3)
    return cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[:, 0, 0].astype(float)


class GloveRenderer:
    """Renders postures of one hand model seen by one camera.

    The background (clutter, distractors) and the noise are drawn once from ``seed``; the lighting
    changes with the frame time, and each frame's noise is chosen from the frame index, so a frame
    depends only on ``(seed, posture, frame, time_s)``.

    Parameters
    ----------
    model:
        Hand and glove model.
    camera:
        The glove camera (image size, intrinsics, distortion).
    options:
        :class:`RenderOptions`; defaults to the default options.
    seed:
        Seed of the background, lighting and noise.
    """

    def __init__(self, model: HandModel, camera: PinholeCamera, options: RenderOptions | None = None,
                 seed: int = 0):
        self.model = model
        self.camera = camera
        self.options = RenderOptions() if options is None else options
        self.seed = int(seed)
        rng = np.random.default_rng([self.seed, 1])
        self._line = cv2.LINE_AA if self.options.antialias else cv2.LINE_8
        self._tip_bgr = np.array([f.tip_color_rgb[::-1] for f in model.fingers], float)
        self._glove_bgr = np.asarray(model.glove_color_rgb[::-1], float)
        self._marker_bgr = np.asarray(model.marker_color_rgb[::-1], float)
        self._sphere_bgr = np.concatenate([self._tip_bgr, np.tile(self._marker_bgr, (3, 1))])
        self._palm_half_m = max(float(-np.mean(model.markers_hand_m[:, 1])), 0.5 * model.phalanx_radius_m)
        self._build_pieces()
        # Lighting: a key light from above-left-front, wandering slowly.
        self._light0 = _normalize(np.array([rng.uniform(-0.6, 0.2), rng.uniform(-0.9, -0.4), -1.0]))
        self._light_phase = rng.uniform(0, 2 * np.pi, size=3)
        self._background = self._make_background(rng)
        self._noise = self._make_noise(rng)

    # ------------------------------------------------------------------ set-up
    def _build_pieces(self) -> None:
        """Split every phalanx into pieces of about ``piece_length_m``: index arrays and fractions."""
        model, step = self.model, self.options.piece_length_m
        finger, phalanx, t0, t1 = [], [], [], []
        for i, f in enumerate(model.fingers):
            lengths = list(f.lengths_m[1:3]) + [max(f.lengths_m[3] - model.tip_radius_m
                                                    - model.phalanx_radius_m, 0.0)]
            for k, length in enumerate(lengths):
                n = max(1, int(np.ceil(length / step)))
                for j in range(n):
                    finger.append(i)
                    phalanx.append(k)
                    t0.append(j / n)
                    t1.append((j + 1) / n)
        self._piece_finger = np.array(finger)
        self._piece_phalanx = np.array(phalanx)
        self._piece_t = np.stack([t0, t1], axis=1)
        #: 1.0 where a piece end is a phalanx end (drawn round), 0.0 at an inner cut (flat), (P, 2).
        self._piece_round = np.stack([self._piece_t[:, 0] == 0.0, self._piece_t[:, 1] == 1.0],
                                     axis=1).astype(float)

    def _make_background(self, rng: np.random.Generator) -> np.ndarray:
        o = self.options
        h, w = self.camera.height_px, self.camera.width_px
        grey = rng.uniform(115.0, 175.0)
        tint = rng.uniform(-8.0, 8.0, size=3)
        ramp = np.linspace(-1.0, 1.0, h)[:, None, None] * rng.uniform(-22.0, 22.0)
        side = np.linspace(-1.0, 1.0, w)[None, :, None] * rng.uniform(-12.0, 12.0)
        img = np.clip(grey + tint + ramp + side, 0, 255).astype(np.uint8)
        tip_hues = _hsv_hue(np.array([f.tip_color_rgb for f in self.model.fingers]))

        def hue_gap(hue):
            d = np.abs(tip_hues - hue)
            return float(np.min(np.minimum(d, 180.0 - d)))

        def safe_colour():
            for _ in range(200):
                hsv = np.array([rng.uniform(0, 180), rng.uniform(15, 200), rng.uniform(60, 225)])
                if hsv[1] > 70 and hue_gap(hsv[0]) < 16:
                    continue  # could be taken for a fingertip
                if hsv[2] > 195 and hsv[1] < 50:
                    continue  # could be taken for a white marker
                return hsv
            return np.array([0.0, 0.0, 128.0])

        def distractor_colour():
            kind = rng.integers(3)
            if kind == 0:  # near a fingertip hue, but off by 9..18 OpenCV hue steps
                base = tip_hues[rng.integers(len(tip_hues))]
                hue = (base + rng.choice([-1, 1]) * rng.uniform(9, 18)) % 180
                return np.array([hue, rng.uniform(110, 200), rng.uniform(140, 230)]), kind
            if kind == 1:  # a white blob
                return np.array([rng.uniform(0, 180), rng.uniform(0, 25), rng.uniform(215, 245)]), kind
            return np.array([rng.uniform(0, 180), rng.uniform(0, 60), rng.uniform(25, 55)]), kind

        specs = [(safe_colour(), -1) for _ in range(o.clutter_shapes)]
        specs += [distractor_colour() for _ in range(o.distractors)]
        order = rng.permutation(len(specs))
        marker_px = self.camera.fx * self.model.marker_radius_m / 0.45
        for idx in order:
            hsv, kind = specs[idx]
            bgr = cv2.cvtColor(np.uint8(np.round(hsv)).reshape(1, 1, 3), cv2.COLOR_HSV2BGR)[0, 0]
            colour = tuple(int(c) for c in bgr)
            centre = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
            if kind == 1:  # white blobs: several times a marker's size, so only a careless detector bites
                r = int(max(3.0, marker_px * rng.uniform(2.2, 4.0)))
                cv2.circle(img, centre, r, colour, -1, cv2.LINE_AA)
                continue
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
        return cv2.GaussianBlur(img, (0, 0), 1.2)

    def _make_noise(self, rng: np.random.Generator):
        sigma = self.options.noise_sigma
        if sigma <= 0:
            return None
        h, w = self.camera.height_px, self.camera.width_px
        n = np.round(rng.normal(0.0, sigma, size=(3, h + 16, w + 16, 3)))
        return np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)

    # ------------------------------------------------------------------ lighting
    def light(self, time_s: float) -> tuple[np.ndarray, float]:
        """Unit direction towards the light (camera frame) and global gain at ``time_s``."""
        o = self.options
        w = 2 * np.pi * time_s / o.light_period_s
        ph = self._light_phase
        wobble = 0.35 * np.array([np.sin(w + ph[0]), np.sin(0.7 * w + ph[1]), 0.0])
        gain = 1.0 + o.light_gain_range * np.sin(w + ph[2])
        return _normalize(self._light0 + wobble), float(gain)

    # ------------------------------------------------------------------ geometry
    def _palm_faces(self, pts_hand: np.ndarray):
        """The palm slab in the hand frame: vertices, faces and outward face planes.

        Returns
        -------
        vertices:
            (2m, 3): the m hull vertices on the back face (Y = -h), then the same on the front face
            (Y = +h).
        faces:
            list of vertex index arrays: back face, front face, then one quad per hull edge.
        normals, offsets:
            (F, 3), (F,): face planes ``n . p = d`` in the hand frame, outward.
        """
        r, h = self.model.phalanx_radius_m, self._palm_half_m
        o = pts_hand[:, 0, :]  # knuckles, (5, 3)
        z_hi = max(float(o[1, 2]) + r, float(o[0, 2]))
        z_lo = float(o[4, 2]) - r
        xz = np.empty((11, 2), np.float32)
        xz[0] = o[0, [0, 2]]
        xz[1:9:2] = o[1:, [0, 2]] + [0.0, r]
        xz[2:9:2] = o[1:, [0, 2]] - [0.0, r]
        xz[9] = (-0.01, 0.55 * z_hi)
        xz[10] = (-0.01, 0.8 * z_lo)
        hull = cv2.convexHull(xz).reshape(-1, 2).astype(float)
        m = len(hull)
        vertices = np.empty((2 * m, 3))
        vertices[:m, 0], vertices[:m, 1], vertices[:m, 2] = hull[:, 0], -h, hull[:, 1]
        vertices[m:, 0], vertices[m:, 1], vertices[m:, 2] = hull[:, 0], h, hull[:, 1]
        k = np.arange(m)
        k1 = (k + 1) % m
        faces = [k, k + m] + list(np.stack([k, k1, k1 + m, k + m], axis=1))
        e = hull[k1] - hull
        n2 = _normalize(np.stack([e[:, 1], -e[:, 0]], axis=1))
        n2 *= np.where(np.sum(n2 * (hull - hull.mean(axis=0)), axis=1) < 0, -1.0, 1.0)[:, None]
        normals = np.zeros((m + 2, 3))
        normals[0, 1], normals[1, 1] = -1.0, 1.0
        normals[2:, 0], normals[2:, 2] = n2[:, 0], n2[:, 1]
        offsets = np.concatenate([[h, h], np.sum(n2 * hull, axis=1)])
        return vertices, faces, normals, offsets

    def _radii_px(self, centres_cam: np.ndarray, radius_m: np.ndarray, uv: np.ndarray) -> np.ndarray:
        """Projected radius of spheres: distance between the projections of the centre and of a point
        ``radius`` away perpendicular to the line of sight (so distortion is accounted for)."""
        side = _normalize(np.cross(centres_cam, np.array([0.0, 1.0, 0.0])))
        rim = self.camera.project(centres_cam + radius_m[..., None] * side)
        return np.linalg.norm(rim - uv, axis=-1)

    # ------------------------------------------------------------------ render
    def render(self, posture: HandPosture, frame: int = 0, time_s: float = 0.0) -> RenderedFrame:
        """Draw ``posture`` and return the image, the label image and the ground truth."""
        model, cam, o = self.model, self.camera, self.options
        R = np.asarray(posture.wrist.rotation)
        t = np.asarray(posture.wrist.translation_m)
        q = np.asarray(posture.angles_rad)
        pts_hand = hand_points_hand(model, q)
        fingers = pts_hand @ R.T + t  # p_camera = R p_hand + t
        markers = model.markers_hand_m @ R.T + t
        light, gain = self.light(time_s)
        amb, kd = 0.45, 0.95

        # --- capsule pieces: ends A, B in the camera frame
        tips = fingers[:, 3]
        ends = fingers.copy()
        seg = fingers[:, 3] - fingers[:, 2]
        seg_len = np.linalg.norm(seg, axis=-1, keepdims=True)
        cut = np.maximum(seg_len - model.tip_radius_m - model.phalanx_radius_m, 0.0)
        ends[:, 3] = fingers[:, 2] + seg / np.maximum(seg_len, 1e-12) * cut
        A0 = ends[self._piece_finger, self._piece_phalanx]
        B0 = ends[self._piece_finger, self._piece_phalanx + 1]
        A = A0 + (B0 - A0) * self._piece_t[:, :1]
        B = A0 + (B0 - A0) * self._piece_t[:, 1:]
        P = len(A)
        sphere_c = np.concatenate([A, B, tips, markers])  # (2P + 8, 3)
        sphere_r = np.concatenate([np.full(2 * P, model.phalanx_radius_m), np.full(5, model.tip_radius_m),
                                   np.full(3, model.marker_radius_m)])
        with np.errstate(invalid="ignore"):
            uv_all = cam.project(sphere_c)
            rad_all = self._radii_px(sphere_c, sphere_r, uv_all)
        in_front = sphere_c[:, 2] > 1e-3
        uv_a, uv_b = uv_all[:P], uv_all[P:2 * P]
        ra, rb = rad_all[:P], rad_all[P:2 * P]
        uv_tips, r_tips = uv_all[2 * P:2 * P + 5], rad_all[2 * P:2 * P + 5]
        uv_mk, r_mk = uv_all[2 * P + 5:], rad_all[2 * P + 5:]
        piece_ok = in_front[:P] & in_front[P:2 * P]

        # --- capsule shading and stadium polygons, three nested layers
        mid = (A + B) / 2
        axis = _normalize(B - A)
        view = _normalize(-mid)
        n0 = _normalize(view - np.sum(view * axis, -1, keepdims=True) * axis)
        lp = light - (axis @ light)[:, None] * axis
        nb = _normalize(lp)
        facing = np.sum(nb * n0, -1, keepdims=True)
        rim = _normalize(nb - facing * n0)
        nb = np.where(facing >= 0, nb, rim)
        nm = _normalize(n0 + nb)
        half = _normalize(light + view)
        spec = 40.0 * np.clip(np.sum(nb * half, -1), 0, 1) ** 16
        lum = np.stack([amb + kd * 0.6 * np.clip(n0 @ light, 0, 1),
                        amb + kd * np.clip(np.sum(nm * light, -1), 0, 1),
                        amb + kd * np.clip(np.sum(nb * light, -1), 0, 1)], axis=1)  # (P, 3)
        spec_layers = np.stack([0 * spec, 0.3 * spec, spec], 1)[..., None]
        cap_col = gain * (lum[..., None] * self._glove_bgr + spec_layers)
        d2 = uv_b - uv_a
        l2 = np.linalg.norm(d2, axis=-1, keepdims=True)
        dhat = np.where(l2 > 1e-9, d2 / np.maximum(l2, 1e-9), np.array([1.0, 0.0]))
        nhat = np.stack([-dhat[:, 1], dhat[:, 0]], -1)
        e2 = nb[:, :2] - np.sum(nb[:, :2] * dhat, -1, keepdims=True) * dhat  # bright side, image
        scales = np.array([1.0, 0.68, 0.32])
        offs = np.array([0.0, 0.25, 0.5])
        theta = np.linspace(-np.pi / 2, np.pi / 2, _HALF)
        ct, st = np.cos(theta), np.sin(theta)
        rr_a = ra[:, None] * scales[None, :]  # (P, L)
        rr_b = rb[:, None] * scales[None, :]
        shift = (0.5 * (ra + rb))[:, None, None] * offs[None, :, None] * e2[:, None, :]  # (P, L, 2)
        ca = (uv_a[:, None, :] + shift)[:, :, None, :]
        cb = (uv_b[:, None, :] + shift)[:, :, None, :]
        dd, nn = dhat[:, None, None, :], nhat[:, None, None, :]
        # Round ends only at the ends of a phalanx; cuts inside a phalanx are flat, so no seam shows.
        round_a = self._piece_round[:, 0, None, None, None]
        round_b = self._piece_round[:, 1, None, None, None]
        cap_b = cb + rr_b[..., None, None] * (round_b * ct[:, None] * dd + st[:, None] * nn)
        cap_a = ca - rr_a[..., None, None] * (round_a * ct[:, None] * dd + st[:, None] * nn)
        polys = np.concatenate([cap_b, cap_a], axis=2)  # (P, L, 2K, 2)
        polys = np.round(np.nan_to_num(polys) * _SCALE).astype(np.int32)

        # --- spheres (tips and markers): layer colours, centres, radii
        def sphere_layers(centres, base_bgr, white_spec):
            v = _normalize(-centres)
            ln = np.broadcast_to(light, v.shape)
            f = np.sum(ln * v, -1, keepdims=True)
            nbs = np.where(f > 0.1, ln, _normalize(ln - f * v + 0.1 * v))
            nms = _normalize(v + nbs)
            hs = _normalize(ln + v)
            sp = np.clip(np.sum(nbs * hs, -1), 0, 1) ** 8
            lums = np.stack([amb + kd * 0.55 * np.clip(np.sum(v * ln, -1), 0, 1),
                             amb + kd * np.clip(np.sum(nms * ln, -1), 0, 1),
                             amb + kd * np.clip(np.sum(nbs * ln, -1), 0, 1)], 1)
            cols = lums[..., None] * np.asarray(base_bgr)[:, None, :]
            highlight = 0.45 * cols[:, 2] + 0.55 * white_spec * (0.6 + 0.4 * sp[:, None])
            cols = np.concatenate([cols, highlight[:, None]], 1) * gain
            e = nbs[:, :2].copy()
            small = np.linalg.norm(e, axis=-1) < 0.3
            e[small] = [-0.45, -0.6]
            return _fit_colour(cols), e

        sph_cols, sph_e = sphere_layers(np.concatenate([tips, markers]), self._sphere_bgr, 255.0)
        tip_cols, tip_e, mk_cols, mk_e = sph_cols[:5], sph_e[:5], sph_cols[5:], sph_e[5:]
        s_scales = np.array([1.0, 0.72, 0.42, 0.16])
        s_offs = np.array([0.0, 0.22, 0.4, 0.55])

        def circle_params(c, r, e):
            """Integer (centre, radius) of the 4 layers and of the label disk, per sphere."""
            cc = c[:, None, :] + s_offs[None, :, None] * r[:, None, None] * e[:, None, :]
            ci = np.round(np.nan_to_num(cc) * _SCALE).astype(np.int64).tolist()
            ri = np.round(np.nan_to_num(s_scales[None, :] * r[:, None]) * _SCALE).astype(np.int64).tolist()
            return [[(tuple(ci[n][j]), ri[n][j]) for j in range(4)] for n in range(len(c))]

        tip_circles = circle_params(uv_tips, r_tips, tip_e)
        mk_circles = circle_params(uv_mk, r_mk, mk_e)
        tip_cols_l, mk_cols_l = tip_cols.tolist(), mk_cols.tolist()

        # --- palm slab: faces in the camera frame, visible ones, ray test against it
        verts_h, faces, normals_h, offsets_h = self._palm_faces(pts_hand)
        normals_c = normals_h @ R.T
        offsets_c = offsets_h + normals_c @ t
        verts_c = verts_h @ R.T + t
        # A face is turned to the camera when the optical centre is on its outer side: 0 > d.
        visible_face = offsets_c < 0
        back_visible = bool(visible_face[0])
        palm_polys, palm_cols = [], []
        if np.all(verts_c[:, 2] > 1e-3):
            uv_palm = np.round(cam.project(verts_c) * _SCALE).astype(np.int32)
            lam = amb + kd * np.clip(normals_c @ light, 0.0, None)
            hv = _normalize(light - _normalize(verts_c.mean(axis=0)))
            sp = 25.0 * np.clip(normals_c @ hv, 0.0, None) ** 20
            cols = _fit_colour(gain * (lam[:, None] * self._glove_bgr + sp[:, None])).tolist()
            for k in np.flatnonzero(visible_face):
                palm_polys.append(uv_palm[faces[k]])
                palm_cols.append(cols[k])

        def in_front_of_palm(points):
            """True where the ray to a point meets the palm slab after the point (or misses it and
            the point is outside a visible face plane)."""
            den = points @ normals_c.T  # (N, F): n . p ; ray x = s p
            with np.errstate(divide="ignore", invalid="ignore"):
                s = offsets_c[None, :] / den
            enter = np.where(den < 0, s, -np.inf).max(axis=1)
            leave = np.where(den > 0, s, np.inf).min(axis=1)
            parallel_out = np.any((den == 0) & (offsets_c[None, :] < 0), axis=1)
            hit = (enter < leave) & (leave > 0) & ~parallel_out
            outside_visible = np.any((den - offsets_c[None, :] > 0) & visible_face[None, :], axis=1)
            return np.where(hit, enter > 1.0, outside_visible)

        # (the visible faces of a convex slab do not overlap in the image: no order among them)

        # --- draw list: (group, -depth, kind, index); group 0 behind the palm, 1 palm, 2 in front
        front = in_front_of_palm(np.concatenate([mid, tips]))
        piece_front, tip_front = front[:P], front[P:]
        items = []
        for p in np.flatnonzero(piece_ok):
            items.append((2 if piece_front[p] else 0, -mid[p, 2], 0, int(p)))
        for i in range(5):
            if in_front[2 * P + i]:
                items.append((2 if tip_front[i] else 0, -tips[i, 2], 1, i))
        if palm_polys:
            items.append((1, 0.0, 2, 0))
        if back_visible:
            for k in range(3):
                if in_front[2 * P + 5 + k]:
                    items.append((2, -(markers[k, 2] - model.marker_radius_m), 3, k))
        items.sort(key=lambda it: (it[0], it[1]))

        img = cv2.convertScaleAbs(self._background, alpha=gain)
        labels = np.zeros((cam.height_px, cam.width_px), np.uint8)
        line = self._line
        cap_cols = _fit_colour(cap_col).tolist()
        for _, _, kind, idx in items:
            if kind == 0:
                pl = polys[idx]
                for j in range(3):
                    cv2.fillConvexPoly(img, pl[j], cap_cols[idx][j], line, _SHIFT)
                cv2.fillConvexPoly(labels, pl[0], LABEL_GLOVE, cv2.LINE_8, _SHIFT)
            elif kind == 2:
                for poly, col in zip(palm_polys, palm_cols, strict=True):
                    cv2.fillConvexPoly(img, poly, col, line, _SHIFT)
                    cv2.fillConvexPoly(labels, poly, LABEL_GLOVE, cv2.LINE_8, _SHIFT)
            else:
                if kind == 1:
                    circles, cols, lab = tip_circles[idx], tip_cols_l[idx], LABEL_TIP0 + idx
                else:
                    circles, cols, lab = mk_circles[idx], mk_cols_l[idx], LABEL_MARKER0 + idx
                for j in range(4):
                    cv2.circle(img, circles[j][0], circles[j][1], cols[j], -1, line, _SHIFT)
                cv2.circle(labels, circles[0][0], circles[0][1], lab, -1, cv2.LINE_8, _SHIFT)

        if o.blur_sigma_px > 0 and items:
            # The background is blurred once at set-up; blur only the box around the hand.
            drawn_uv = uv_all[np.isfinite(uv_all).all(axis=1)]
            if palm_polys:
                drawn_uv = np.concatenate([drawn_uv] + [pp / _SCALE for pp in palm_polys])
            pad = float(np.nanmax(rad_all)) + 3.0 * o.blur_sigma_px + 2.0
            x0, y0 = np.maximum(np.floor(drawn_uv.min(axis=0) - pad), 0).astype(int)
            x1, y1 = np.minimum(np.ceil(drawn_uv.max(axis=0) + pad), cam.image_size).astype(int)
            if x1 > x0 and y1 > y0:
                roi = img[y0:y1, x0:x1]
                img[y0:y1, x0:x1] = cv2.GaussianBlur(roi, (0, 0), o.blur_sigma_px)
        if self._noise is not None:
            rng = np.random.default_rng([self.seed, 2, int(frame)])
            k, dy, dx = int(rng.integers(3)), int(rng.integers(16)), int(rng.integers(16))
            h, w = cam.height_px, cam.width_px
            cv2.add(img, self._noise[0][k, dy:dy + h, dx:dx + w], dst=img)
            cv2.subtract(img, self._noise[1][k, dy:dy + h, dx:dx + w], dst=img)

        visible = {}
        drawn = {(kind, idx) for _, _, kind, idx in items}
        for i, name in enumerate(FINGER_NAMES):
            visible[name] = (_disk_fraction(labels, uv_tips[i], r_tips[i], LABEL_TIP0 + i)
                             if (1, i) in drawn else 0.0)
        for k in range(3):
            visible[f"palm{k}"] = (_disk_fraction(labels, uv_mk[k], r_mk[k], LABEL_MARKER0 + k)
                                   if (3, k) in drawn else 0.0)
        occluded = tuple(n for n in FINGER_NAMES if visible[n] < OCCLUSION_THRESHOLD)
        truth = TrackFrame(frame=int(frame), time_s=float(time_s), ok=True, posture=posture,
                           points_camera_m=fingers, markers_camera_m=markers, palm_cues_px=uv_mk,
                           tip_cues_px=uv_tips, occluded=occluded, visible=visible)
        return RenderedFrame(img, labels, truth)


def _disk_fraction(labels: np.ndarray, centre_px: np.ndarray, radius_px: float, label: int) -> float:
    """Fraction of the pixels of the disk (drawn as the renderer draws it) that carry ``label``."""
    if not np.all(np.isfinite(centre_px)) or not np.isfinite(radius_px):
        return 0.0
    cx, cy = int(round(centre_px[0] * _SCALE)), int(round(centre_px[1] * _SCALE))
    rr = int(round(radius_px * _SCALE))
    half = int(np.ceil(radius_px)) + 2
    ox, oy = (cx >> _SHIFT) - half, (cy >> _SHIFT) - half
    patch = np.zeros((2 * half + 1, 2 * half + 1), np.uint8)
    cv2.circle(patch, (cx - (ox << _SHIFT), cy - (oy << _SHIFT)), rr, 1, -1, cv2.LINE_8, _SHIFT)
    total = int(np.count_nonzero(patch))
    if total == 0:
        return 0.0
    h, w = labels.shape
    x0, y0 = max(ox, 0), max(oy, 0)
    x1, y1 = min(ox + 2 * half + 1, w), min(oy + 2 * half + 1, h)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    seen = int(np.count_nonzero(labels[y0:y1, x0:x1] == label))
    return min(1.0, seen / total)


# ---------------------------------------------------------------------- conveniences
def default_camera() -> PinholeCamera:
    """The default glove camera: 640x480, about 55 degrees horizontal field, mild barrel distortion."""
    K = np.array([[620.0, 0.0, 319.5], [0.0, 620.0, 239.5], [0.0, 0.0, 1.0]])
    return PinholeCamera(K, np.array([-0.06, 0.02, 0.0, 0.0, 0.0]), 640, 480)


def render_posture(model: HandModel, camera: PinholeCamera, posture: HandPosture,
                   options: RenderOptions | None = None, seed: int = 0) -> RenderedFrame:
    """Render one posture (frame 0, time 0) with a fresh renderer."""
    return GloveRenderer(model, camera, options, seed).render(posture)


def render_sequence(sequence, model: HandModel, camera: PinholeCamera,
                    options: RenderOptions | None = None,
                    seed: int = 0) -> Iterator[tuple[np.ndarray, TrackFrame]]:
    """Render a :class:`~handposture.sequences.Sequence` frame by frame, in memory.

    Yields
    ------
    (image_bgr, truth):
        (H, W, 3) uint8 image and its :class:`TrackFrame` ground truth, for frames 0..N-1.
    """
    renderer = GloveRenderer(model, camera, options, seed)
    for i in range(len(sequence)):
        out = renderer.render(sequence.posture(i), frame=i, time_s=sequence.time_s(i))
        yield out.image_bgr, out.truth


def render_kind(kind: str, frames: int, seed: int = 0, model: HandModel | None = None,
                camera: PinholeCamera | None = None, fps: float = 30.0,
                options: RenderOptions | None = None) -> Iterator[tuple[np.ndarray, TrackFrame]]:
    """Make a sequence of ``kind`` and render it in memory: the one call the tracker and trials need.

    ``model`` defaults to the packaged hand model, ``camera`` to :func:`default_camera`. The same
    ``seed`` drives the motion and the scene. Errors in the arguments are raised at once, before the
    first frame.
    """
    from .model import load_hand_model
    from .sequences import make_sequence

    model = load_hand_model() if model is None else model
    camera = default_camera() if camera is None else camera
    sequence = make_sequence(kind, model, camera, frames, seed=seed, fps=fps)
    return render_sequence(sequence, model, camera, options, seed)
