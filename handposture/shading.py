"""Light and shading of the synthetic glove: one wandering key light, Lambertian with a specular term.

**Light.** The direction towards the light, in the camera frame, and a global gain wander slowly
with the time ``t``, with ``w = 2 pi t / T`` (``T`` the period):

.. math::

    \\ell(t) = \\frac{\\ell_0 + 0.35\\,(\\sin(w + \\phi_0), \\sin(0.7 w + \\phi_1), 0)}
                    {\\lVert \\cdot \\rVert}, \\qquad
    g(t) = 1 + a \\sin(w + \\phi_2),

with ``l0`` drawn above-left-front, the phases ``phi`` random and ``a`` the gain range.

**Shading.** A surface point of normal ``n`` seen along ``v`` gets the luminance
``L = k_a + k_d max(n . l, 0)`` (``k_a`` = :data:`AMBIENT`, ``k_d`` = :data:`DIFFUSE`), times the
glove colour, plus a specular term ``s max(n . h, 0)^p`` with the half vector ``h = (l + v)/|l + v|``,
all times the gain ``g``. A capsule or a sphere is drawn as nested layers shifted towards the bright
side; each layer gets the luminance of a representative normal: the one facing the viewer, the
bright-side normal, and their mean. Colours whose brightest channel exceeds 255 are scaled down
(:func:`fit_colour`), keeping the hue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Ambient and diffuse coefficients of the Lambertian model.
AMBIENT = 0.45
DIFFUSE = 0.95


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norms (..., 1) of real vectors (..., n): ``sqrt(sum v_i^2)``.

    The very operations of ``numpy.linalg.norm(v, axis=-1, keepdims=True)`` on real input (so the
    same values, bit for bit), without its argument handling, which costs more than the sum for the
    few vectors of a frame.
    """
    return np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))


def normalize(v: np.ndarray) -> np.ndarray:
    """Vectors (..., n) scaled to unit length (zero vectors left as they are)."""
    n = norm(v)
    return v / np.where(n > 1e-12, n, 1.0)


def fit_colour(bgr: np.ndarray) -> np.ndarray:
    """Scale colours (..., 3) whose brightest channel exceeds 255 down to 255, keeping the hue
    (clipping each channel alone would shift it), and clip below at 0."""
    bgr = np.maximum(np.asarray(bgr, float), 0.0)
    peak = bgr.max(axis=-1, keepdims=True)
    return bgr * np.minimum(1.0, 255.0 / np.maximum(peak, 1e-9))


@dataclass(frozen=True)
class Lighting:
    """The wandering key light (see the module docstring).

    Attributes
    ----------
    direction0:
        Mean unit direction towards the light ``l0``, camera frame, (3,).
    phase_rad:
        Phases ``(phi0, phi1, phi2)`` of the wobble and of the gain, (3,).
    gain_range:
        Relative amplitude ``a`` of the gain.
    period_s:
        Period ``T`` of the changes, seconds.
    """

    direction0: np.ndarray
    phase_rad: np.ndarray
    gain_range: float
    period_s: float

    @staticmethod
    def draw(rng: np.random.Generator, gain_range: float, period_s: float) -> Lighting:
        """A key light from above-left-front with random phases, drawn from ``rng``."""
        direction0 = normalize(np.array([rng.uniform(-0.6, 0.2), rng.uniform(-0.9, -0.4), -1.0]))
        return Lighting(direction0, rng.uniform(0, 2 * np.pi, size=3), gain_range, period_s)

    def at(self, time_s: float) -> tuple[np.ndarray, float]:
        """Unit direction towards the light (camera frame) and global gain at ``time_s``."""
        w = 2 * np.pi * time_s / self.period_s
        ph = self.phase_rad
        wobble = 0.35 * np.array([np.sin(w + ph[0]), np.sin(0.7 * w + ph[1]), 0.0])
        gain = 1.0 + self.gain_range * np.sin(w + ph[2])
        return normalize(self.direction0 + wobble), float(gain)


def capsule_shading(a_m: np.ndarray, b_m: np.ndarray, light: np.ndarray, gain: float,
                    glove_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Colours of the three nested layers of capsule pieces, and their bright-side normals.

    For a piece from ``a`` to ``b`` (camera frame, (P, 3) each) of axis ``u``, the normal facing the
    viewer is ``n0``, the view direction ``v`` made perpendicular to ``u``; the bright-side normal
    ``nb`` is the light direction made perpendicular to ``u`` (moved onto the rim when it faces
    away from the viewer); the middle layer uses ``(n0 + nb)/|n0 + nb|``. The specular term is
    ``40 max(nb . h, 0)^16``, none on the outer layer and 0.3 of it on the middle one.

    Returns
    -------
    colours:
        (P, 3, 3) BGR of layers outer to inner, fitted to 0..255.
    bright_normal:
        (P, 3) ``nb``, camera frame.
    """
    amb, kd = AMBIENT, DIFFUSE
    mid = (a_m + b_m) / 2
    axis = normalize(b_m - a_m)
    view = normalize(-mid)
    n0 = normalize(view - np.sum(view * axis, -1, keepdims=True) * axis)
    lp = light - (axis @ light)[:, None] * axis
    nb = normalize(lp)
    facing = np.sum(nb * n0, -1, keepdims=True)
    rim = normalize(nb - facing * n0)
    nb = np.where(facing >= 0, nb, rim)
    nm = normalize(n0 + nb)
    half = normalize(light + view)
    spec = 40.0 * np.clip(np.sum(nb * half, -1), 0, 1) ** 16
    lum = np.stack([amb + kd * 0.6 * np.clip(n0 @ light, 0, 1),
                    amb + kd * np.clip(np.sum(nm * light, -1), 0, 1),
                    amb + kd * np.clip(np.sum(nb * light, -1), 0, 1)], axis=1)  # (P, 3)
    spec_layers = np.stack([0 * spec, 0.3 * spec, spec], 1)[..., None]
    return fit_colour(gain * (lum[..., None] * glove_bgr + spec_layers)), nb


def sphere_shading(centres_m: np.ndarray, base_bgr: np.ndarray, light: np.ndarray, gain: float,
                   white_spec: float = 255.0) -> tuple[np.ndarray, np.ndarray]:
    """Colours of the four nested layers of spheres, and the image direction of their bright side.

    For a sphere centred at ``c`` (camera frame, (N, 3)) with ``v = -c/|c|``, the bright normal is
    the light direction ``l`` (or, when the light is behind the sphere, ``l`` moved towards ``v``);
    the layers use ``v``, ``(v + nb)/|v + nb|`` and ``nb``, and a fourth, the highlight, mixes the
    inner colour with white: ``0.45 C_3 + 0.55 w (0.6 + 0.4 max(nb . h, 0)^8)``.

    Returns
    -------
    colours:
        (N, 4, 3) BGR of the layers outer to inner, fitted to 0..255.
    bright_px:
        (N, 2) image-plane direction of the bright side (``(-0.45, -0.6)`` when the light faces the
        viewer).
    """
    amb, kd = AMBIENT, DIFFUSE
    v = normalize(-centres_m)
    ln = np.broadcast_to(light, v.shape)
    f = np.sum(ln * v, -1, keepdims=True)
    nbs = np.where(f > 0.1, ln, normalize(ln - f * v + 0.1 * v))
    nms = normalize(v + nbs)
    hs = normalize(ln + v)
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
    return fit_colour(cols), e


def face_shading(normals_camera: np.ndarray, vertices_camera_m: np.ndarray, light: np.ndarray,
                 gain: float, glove_bgr: np.ndarray) -> np.ndarray:
    """Flat colours of planar faces of outward normals (F, 3), with the specular term
    ``25 max(n . h, 0)^20`` of the half vector at the mean vertex; (F, 3) BGR fitted to 0..255."""
    lam = AMBIENT + DIFFUSE * np.clip(normals_camera @ light, 0.0, None)
    hv = normalize(light - normalize(vertices_camera_m.mean(axis=0)))
    sp = 25.0 * np.clip(normals_camera @ hv, 0.0, None) ** 20
    return fit_colour(gain * (lam[:, None] * glove_bgr + sp[:, None]))
