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
alone) that carry its label in the final label image. A caller that needs no label image passes
``labels=False`` to :meth:`GloveRenderer.render`: the visibility is then computed from the few label
outlines that can decide it (:mod:`handposture.visibility`), with the same values.

The steps live in their own modules: the options in :mod:`handposture.render_options`, the
background and noise in :mod:`handposture.backdrop`, light and shading in :mod:`handposture.shading`,
the 3-D pieces in :mod:`handposture.glove_geometry`, the outlines, draw list and drawing in
:mod:`handposture.raster` and the visibility in :mod:`handposture.visibility`. This module puts them
together.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from .backdrop import add_noise, make_background, make_noise, noise_window
from .camera import PinholeCamera
from .glove_geometry import CapsulePieces, HandFrames, PalmSlab, project_spheres
from .model import FINGER_NAMES, HandModel
from .posture import HandPosture
from .raster import (
    LABEL_BACKGROUND,
    LABEL_GLOVE,
    LABEL_MARKER0,
    LABEL_TIP0,
    SCALE,
    DrawGroup,
    DrawItem,
    DrawKind,
    GloveOutlines,
    draw_colour,
    draw_labels,
    sort_draw_list,
    sphere_circles,
    stadium_polygons,
)
from .render_options import RenderOptions
from .shading import Lighting, capsule_shading, face_shading, sphere_shading
from .track import TrackFrame
from .visibility import (
    OCCLUSION_THRESHOLD,
    VISIBILITY_KEYS,
    disk_fraction,
    label_items_for_visibility,
)

__all__ = ["LABEL_BACKGROUND", "LABEL_GLOVE", "LABEL_MARKER0", "LABEL_TIP0", "OCCLUSION_THRESHOLD",
           "VISIBILITY_KEYS", "GloveRenderer", "RenderOptions", "RenderedFrame", "default_camera",
           "render_kind", "render_posture", "render_sequence"]


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered frame.

    Attributes
    ----------
    image_bgr:
        (H, W, 3) uint8.
    labels:
        (H, W) uint8: :data:`LABEL_BACKGROUND`, :data:`LABEL_GLOVE`, ``LABEL_TIP0 + i`` for the tip of
        finger i, ``LABEL_MARKER0 + k`` for palm marker k; ``None`` when rendered with
        ``labels=False``.
    truth:
        The ground truth: posture, points, projected centres of every marker (seen or not), per-cue
        visibility and the occluded fingers.
    """

    image_bgr: np.ndarray
    labels: np.ndarray | None
    truth: TrackFrame



class _HandInCamera(NamedTuple):
    """The posture's points and palm slab in the camera frame (``p_camera = R p_hand + t``)."""

    rotation: np.ndarray  # R, (3, 3)
    translation_m: np.ndarray  # t, (3,)
    fingers_m: np.ndarray  # finger points, camera frame, (5, 4, 3)
    markers_m: np.ndarray  # palm markers, camera frame, (3, 3)
    palm_m: PalmSlab  # the palm slab, camera frame


class _Spheres(NamedTuple):
    """Every sphere of the drawing, projected: the 2P piece ends (A then B), 5 tips, 3 markers; and the
    projected vertices of the palm slab (projected in the same camera call)."""

    a_m: np.ndarray  # piece starts, camera frame, (P, 3)
    b_m: np.ndarray  # piece ends, camera frame, (P, 3)
    uv_px: np.ndarray  # projected centres, (2P + 8, 2)
    radius_px: np.ndarray  # projected radii, (2P + 8,)
    in_front: np.ndarray  # centre in front of the camera, (2P + 8,)
    palm_uv_px: np.ndarray  # projected palm slab vertices, (2m, 2)

    @property
    def pieces(self) -> int:
        return len(self.a_m)

    def tips(self) -> slice:
        return slice(2 * self.pieces, 2 * self.pieces + 5)

    def markers(self) -> slice:
        return slice(2 * self.pieces + 5, None)


class _Palm(NamedTuple):
    """The palm slab in the camera frame and which of its faces are drawn."""

    slab: PalmSlab
    visible_face: np.ndarray  # (F,) bool
    polygons: list  # fixed-point polygons of the visible faces (empty: palm behind the camera)
    colours: list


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
        self.options = o = RenderOptions() if options is None else options
        self.seed = int(seed)
        rng = np.random.default_rng([self.seed, 1])
        self._line = cv2.LINE_AA if o.antialias else cv2.LINE_8
        self._tip_bgr = np.array([f.tip_color_rgb[::-1] for f in model.fingers], float)
        self._glove_bgr = np.asarray(model.glove_color_rgb[::-1], float)
        self._marker_bgr = np.asarray(model.marker_color_rgb[::-1], float)
        self._sphere_bgr = np.concatenate([self._tip_bgr, np.tile(self._marker_bgr, (3, 1))])
        self._palm_half_m = max(float(-np.mean(model.markers_hand_m[:, 1])), 0.5 * model.phalanx_radius_m)
        self._pieces = CapsulePieces.build(model, o.piece_length_m)
        P = len(self._pieces)
        self._sphere_radius_m = np.concatenate([np.full(2 * P, model.phalanx_radius_m),
                                                np.full(5, model.tip_radius_m),
                                                np.full(3, model.marker_radius_m)])
        self._lighting = Lighting.draw(rng, o.light_gain_range, o.light_period_s)
        self._background = make_background(model, camera, o.clutter_shapes, o.distractors, rng)
        self._noise = make_noise(camera, o.noise_sigma, rng)
        self._hand_frames = HandFrames(model, self._palm_half_m)

    def light(self, time_s: float) -> tuple[np.ndarray, float]:
        """Unit direction towards the light (camera frame) and global gain at ``time_s``."""
        return self._lighting.at(time_s)

    # ------------------------------------------------------------------ render
    def render(self, posture: HandPosture, frame: int = 0, time_s: float = 0.0,
               labels: bool = True) -> RenderedFrame:
        """Draw ``posture`` and return the image, the label image and the ground truth.

        Parameters
        ----------
        posture:
            The hand's posture in the camera frame.
        frame, time_s:
            Frame index (chooses the noise) and time (the lighting).
        labels:
            Build the full label image (the default). With ``False`` the returned
            :attr:`RenderedFrame.labels` is ``None`` and only the label outlines that decide the
            visibility are drawn; the image and the ground truth are the same either way.
        """
        image, hand, spheres, items, outlines = self._drawn(posture, frame, time_s)
        label_image = self._label_image(items, outlines, full=labels)
        visible = self._visibility(label_image, items, spheres)
        occluded = tuple(n for n in FINGER_NAMES if visible[n] < OCCLUSION_THRESHOLD)
        uv_mk = spheres.uv_px[spheres.markers()]
        truth = TrackFrame(frame=int(frame), time_s=float(time_s), ok=True, posture=posture,
                           points_camera_m=hand.fingers_m, markers_camera_m=hand.markers_m,
                           palm_cues_px=uv_mk, tip_cues_px=spheres.uv_px[spheres.tips()],
                           occluded=occluded, visible=visible)
        return RenderedFrame(image, label_image if labels else None, truth)

    def render_image(self, posture: HandPosture, frame: int = 0, time_s: float = 0.0) -> np.ndarray:
        """The colour image of :meth:`render` alone: no label image, no ground truth (no visibility)."""
        return self._drawn(posture, frame, time_s)[0]

    def _drawn(self, posture: HandPosture, frame: int,
               time_s: float) -> tuple[np.ndarray, _HandInCamera, _Spheres, list[DrawItem], GloveOutlines]:
        """The colour image and what the ground truth is made from: the points, spheres and draw list."""
        light, gain = self.light(time_s)
        hand = self._hand_in_camera(posture)
        spheres = self._project_spheres(hand)
        palm = self._palm(hand, spheres, light, gain)
        outlines = self._outlines(hand, spheres, palm, light, gain)
        items = self._draw_list(hand, spheres, palm)
        return self._draw_image(items, outlines, spheres, palm, gain, frame), hand, spheres, items, outlines

    def _hand_in_camera(self, posture: HandPosture) -> _HandInCamera:
        """Finger points, markers and palm slab of ``posture`` in the camera frame, ``p_camera = R p_hand
        + t`` (the hand-frame points and slab are kept per finger-angle set, :class:`HandFrames`)."""
        R = np.asarray(posture.wrist.rotation)
        t = np.asarray(posture.wrist.translation_m)
        hand_frame = self._hand_frames.at(np.asarray(posture.angles_rad, dtype=float))
        return _HandInCamera(R, t, hand_frame.points_m @ R.T + t,
                             self.model.markers_hand_m @ R.T + t, hand_frame.palm.moved(R, t))

    def _project_spheres(self, hand: _HandInCamera) -> _Spheres:
        """Capsule piece ends, tips and markers, projected with their radii, and the palm slab's
        vertices, in one camera call."""
        a_m, b_m = self._pieces.ends(hand.fingers_m, self.model)
        centres = np.concatenate([a_m, b_m, hand.fingers_m[:, 3], hand.markers_m])  # (2P + 8, 3)
        uv, radius_px, palm_uv = project_spheres(self.camera, centres, self._sphere_radius_m,
                                                 hand.palm_m.vertices_m)
        return _Spheres(a_m, b_m, uv, radius_px, centres[:, 2] > 1e-3, palm_uv)

    def _palm(self, hand: _HandInCamera, spheres: _Spheres, light: np.ndarray, gain: float) -> _Palm:
        """The palm slab in the camera frame, its visible faces, their outlines and colours."""
        slab = hand.palm_m
        # A face is turned to the camera when the optical centre is on its outer side: 0 > d.
        visible_face = slab.faces_to_origin()
        polygons, colours = [], []
        if np.all(slab.vertices_m[:, 2] > 1e-3):
            uv_palm = np.round(spheres.palm_uv_px * SCALE).astype(np.int32)
            cols = face_shading(slab.normals, slab.vertices_m, light, gain, self._glove_bgr).tolist()
            # (the visible faces of a convex slab do not overlap in the image: no order among them)
            for k in np.flatnonzero(visible_face):
                polygons.append(uv_palm[slab.faces[k]])
                colours.append(cols[k])
        return _Palm(slab, visible_face, polygons, colours)

    def _outlines(self, hand: _HandInCamera, spheres: _Spheres, palm: _Palm, light: np.ndarray,
                  gain: float) -> GloveOutlines:
        """Shaded, fixed-point outlines of the capsule pieces, the spheres and the palm."""
        P = spheres.pieces
        cap_cols, bright = capsule_shading(spheres.a_m, spheres.b_m, light, gain, self._glove_bgr)
        polys = stadium_polygons(spheres.uv_px[:P], spheres.uv_px[P:2 * P], spheres.radius_px[:P],
                                 spheres.radius_px[P:2 * P], bright, self._pieces.round_ends)
        centres = np.concatenate([hand.fingers_m[:, 3], hand.markers_m])
        sph_cols, sph_e = sphere_shading(centres, self._sphere_bgr, light, gain, 255.0)
        spheres_only = slice(2 * P, None)  # the tips, then the markers
        circles = sphere_circles(spheres.uv_px[spheres_only], spheres.radius_px[spheres_only], sph_e)
        sph_cols = sph_cols.tolist()
        return GloveOutlines(polys, cap_cols.tolist(), circles[:5], sph_cols[:5], circles[5:],
                             sph_cols[5:], palm.polygons, palm.colours)

    def _draw_list(self, hand: _HandInCamera, spheres: _Spheres, palm: _Palm) -> list[DrawItem]:
        """The sorted draw list: pieces and tips behind or in front of the palm, the palm, the markers.

        A piece or a tip goes in front of the palm when the ray through its centre meets the slab
        beyond it; markers are drawn only when the back of the hand faces the camera.
        """
        P, model = spheres.pieces, self.model
        mid = (spheres.a_m + spheres.b_m) / 2
        tips = hand.fingers_m[:, 3]
        markers = hand.markers_m
        centres = np.concatenate([mid, tips])  # pieces, then tips
        # Python lists, read item by item below (indexing NumPy arrays one element at a time is slow)
        front = palm.slab.in_front(centres, palm.visible_face).tolist()
        neg_depth = (-centres[:, 2]).tolist()
        drawn = spheres.in_front.tolist()  # piece starts, piece ends, tips, markers
        behind, ahead = DrawGroup.BEHIND_PALM, DrawGroup.IN_FRONT
        items = [DrawItem(ahead if front[p] else behind, neg_depth[p], DrawKind.PIECE, p)
                 for p in range(P) if drawn[p] and drawn[P + p]]
        for i in range(5):
            if drawn[2 * P + i]:
                items.append(DrawItem(ahead if front[P + i] else behind, neg_depth[P + i], DrawKind.TIP, i))
        if palm.polygons:
            items.append(DrawItem(DrawGroup.PALM, 0.0, DrawKind.PALM, 0))
        if palm.visible_face[0]:  # the back of the hand faces the camera
            for k in range(3):
                if drawn[2 * P + 5 + k]:
                    depth = markers[k, 2] - model.marker_radius_m
                    items.append(DrawItem(ahead, -depth, DrawKind.MARKER, k))
        return sort_draw_list(items)

    def _draw_image(self, items: list[DrawItem], outlines: GloveOutlines, spheres: _Spheres, palm: _Palm,
                    gain: float, frame: int) -> np.ndarray:
        """The colour image: background times the gain, the glove, blur around the hand, noise."""
        o, cam = self.options, self.camera
        img = cv2.convertScaleAbs(self._background, alpha=gain)
        draw_colour(img, items, outlines, self._line)
        if o.blur_sigma_px > 0 and items:
            # The background is blurred once at set-up; blur only the box around the hand.
            drawn_uv = spheres.uv_px[np.isfinite(spheres.uv_px).all(axis=1)]
            if palm.polygons:
                drawn_uv = np.concatenate([drawn_uv] + [pp / SCALE for pp in palm.polygons])
            pad = float(np.nanmax(spheres.radius_px)) + 3.0 * o.blur_sigma_px + 2.0
            x0, y0 = np.maximum(np.floor(drawn_uv.min(axis=0) - pad), 0).astype(int)
            x1, y1 = np.minimum(np.ceil(drawn_uv.max(axis=0) + pad), cam.image_size).astype(int)
            if x1 > x0 and y1 > y0:
                roi = img[y0:y1, x0:x1]
                img[y0:y1, x0:x1] = cv2.GaussianBlur(roi, (0, 0), o.blur_sigma_px)
        if self._noise is not None:
            add_noise(img, self._noise, noise_window(self.seed, frame))
        return img

    def _label_image(self, items: list[DrawItem], outlines: GloveOutlines, full: bool) -> np.ndarray:
        """The label image: complete, or (``full=False``) only what decides the visibility."""
        labels = np.zeros((self.camera.height_px, self.camera.width_px), np.uint8)
        draw_labels(labels, items if full else label_items_for_visibility(items), outlines)
        return labels

    def _visibility(self, labels: np.ndarray, items: list[DrawItem], spheres: _Spheres) -> dict[str, float]:
        """Per-cue visible fraction of the drawn disks (0 for a cue not drawn), by :data:`VISIBILITY_KEYS`."""
        drawn = {(item.kind, item.index) for item in items}
        uv_tips, r_tips = spheres.uv_px[spheres.tips()], spheres.radius_px[spheres.tips()]
        uv_mk, r_mk = spheres.uv_px[spheres.markers()], spheres.radius_px[spheres.markers()]
        visible = {}
        for i, name in enumerate(FINGER_NAMES):
            visible[name] = (disk_fraction(labels, uv_tips[i], r_tips[i], LABEL_TIP0 + i)
                             if (DrawKind.TIP, i) in drawn else 0.0)
        for k in range(3):
            visible[f"palm{k}"] = (disk_fraction(labels, uv_mk[k], r_mk[k], LABEL_MARKER0 + k)
                                   if (DrawKind.MARKER, k) in drawn else 0.0)
        return visible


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
                    options: RenderOptions | None = None, seed: int = 0,
                    truth: bool = True) -> Iterator[tuple[np.ndarray, TrackFrame | None]]:
    """Render a :class:`~handposture.sequences.Sequence` frame by frame, in memory.

    Yields
    ------
    (image_bgr, truth):
        (H, W, 3) uint8 image and its :class:`TrackFrame` ground truth, for frames 0..N-1; with
        ``truth=False`` the truth is ``None`` and not computed (the images are the same).
    """
    renderer = GloveRenderer(model, camera, options, seed)
    for i in range(len(sequence)):
        if not truth:
            yield renderer.render_image(sequence.posture(i), frame=i, time_s=sequence.time_s(i)), None
            continue
        # No label image: only the image and the truth are yielded, and they do not depend on it.
        out = renderer.render(sequence.posture(i), frame=i, time_s=sequence.time_s(i), labels=False)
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
