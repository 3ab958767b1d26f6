"""Image features of the gripper points in the robot camera, their image Jacobian, and desired features.

Feature vector
--------------
For a feature point set of ``n`` points fixed in the TCP frame, the feature vector stacks the pixel
positions of the points in the robot camera, ``s = (u_0, v_0, u_1, v_1, ..., u_{n-1}, v_{n-1})``
(shape ``(2 n,)``). Pixels are those of the *undistorted* pinhole projection,
``[u, v]^T = K_2 [x, y, 1]^T`` with ``(x, y) = (X / Z, Y / Z)`` the normalised coordinates of the point
in the camera frame; for a camera without distortion these are the image pixels, with distortion a
measured pixel is undistorted first (:meth:`PinholeCamera.pixel_to_normalized`).

Image Jacobian
--------------
The interaction matrix of a point (Chaumette & Hutchinson 2006, eq. 11) relates the camera twist
``(v_c, ω_c)`` (camera frame) to the rate of its normalised coordinates, for a static point::

    L(x, y, Z) = [[-1/Z,    0, x/Z,   x y, -(1 + x²),  y],
                  [   0, -1/Z, y/Z, 1 + y²,    -x y,  -x]]       (columns vx, vy, vz, wx, wy, wz)

Here the camera is fixed (eye-to-hand) and the point moves with the gripper. Relative to the point,
the camera moves with the *camera twist of the point* ``(-ṗ_c, 0)``, where ``ṗ_c`` is the point's
velocity in the camera frame (a point has no orientation, so the angular part is zero). With the TCP
frame Jacobian ``J(q) = [J_v; J_ω]`` (6 x nq, Pinocchio ``LOCAL_WORLD_ALIGNED``: TCP origin velocity
and angular velocity, world axes) and ``r_i = R_tcp p_i`` the lever arm of point ``i``::

    ṗ_c,i = R_cw (J_v - [r_i]_× J_ω) q̇
    ds_i/dq = K_px · L(x_i, y_i, Z_i) · [-R_cw (J_v - [r_i]_× J_ω); 0]       (2 x nq, pixels / rad)

with ``K_px = [[fx, skew], [0, fy]]`` and ``R_cw`` the world-to-camera rotation. Rows are stacked in
the feature order. Only the translational columns of ``L`` meet a non-zero twist.

Desired features (for the hand-guided trajectory of the next stage)
-------------------------------------------------------------------
:func:`project_gripper_points` places the point set at a desired TCP pose (``transform_tcp_to_world``)
and projects it, giving ``s*``; :func:`servo.control.feature_trajectory.feature_trajectory_from_poses`
does so along a sampled pose trajectory and returns a
:class:`~servo.control.feature_trajectory.FeatureTrajectory` holding ``s*(t)``, its rate ``ṡ*(t)``,
the poses and an optional gripper aperture command, ready for
:func:`servo.control.simulation.simulate`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from handposture.camera import PinholeCamera
from handposture.so3 import skew
from robots.arm import Arm
from robots.camera import robot_camera
from robots.feature_points import FeaturePointSet

from ..errors import DesiredFeatureError, FeatureVisibilityError


# ---------------------------------------------------------------------------- interaction matrix
def point_interaction_matrix(x: float, y: float, depth: float) -> np.ndarray:
    """The 2 x 6 interaction matrix of an image point, columns ``(vx, vy, vz, wx, wy, wz)``.

    Parameters
    ----------
    x, y:
        Normalised image coordinates ``(X / Z, Y / Z)`` of the point.
    depth:
        Its depth ``Z`` in the camera frame, metres (positive: in front of the camera).

    Returns
    -------
    numpy.ndarray
        ``[[-1/Z, 0, x/Z, x y, -(1 + x²), y], [0, -1/Z, y/Z, 1 + y², -x y, -x]]`` such that
        ``(ẋ, ẏ) = L (v_c, ω_c)`` for a static point seen by a camera moving with twist ``(v_c, ω_c)``.
    """
    if not depth > 0:
        raise FeatureVisibilityError(
            f"point depth {depth} m is not positive: the point is behind the camera; "
            "the camera must see the gripper (check camera_pose and the arm configuration)")
    return point_interaction_matrices(np.array([[x, y]], dtype=float), np.array([depth], dtype=float))[0]


def point_interaction_matrices(xy: np.ndarray, depth_m: np.ndarray,
                               out: np.ndarray | None = None) -> np.ndarray:
    """Interaction matrices of ``n`` points at once: ``xy`` (n, 2), ``depth_m`` (n,) -> (n, 2, 6).

    No check on the depths (hot path); see :func:`point_interaction_matrix` for the formula.
    """
    x, y = xy[:, 0], xy[:, 1]
    inv_z = 1.0 / depth_m
    L = np.empty((xy.shape[0], 2, 6)) if out is None else out
    L[:, 0, 0] = -inv_z
    L[:, 0, 1] = 0.0
    L[:, 0, 2] = x * inv_z
    L[:, 0, 3] = x * y
    L[:, 0, 4] = -(1.0 + x * x)
    L[:, 0, 5] = y
    L[:, 1, 0] = 0.0
    L[:, 1, 1] = -inv_z
    L[:, 1, 2] = y * inv_z
    L[:, 1, 3] = 1.0 + y * y
    L[:, 1, 4] = -x * y
    L[:, 1, 5] = -x
    return L


# ---------------------------------------------------------------------------- current features
class GripperPointFeatures:
    """The pixel features of a gripper point set seen by the robot camera, and their image Jacobian.

    Call :meth:`update` with the arm configuration, then read :attr:`s_px` (2n,), :attr:`depth_m`
    (n,), :attr:`jacobian_px` (2n, nq) and :attr:`transform_tcp_to_world` (4, 4). Buffers are reused
    between updates: copy them if they must outlive the next call.

    Parameters
    ----------
    arm:
        The arm; its :attr:`~robots.arm.Arm.control_model` and TCP frame are used.
    camera:
        The robot camera, with its pose in the world (robot base) frame.
    point_set:
        The feature points (TCP frame), or the name of one of the arm's sets (``"2"``, ``"3"``, ``"4"``).
    depth_scale:
        Factor applied to the depths used in the interaction matrix (``1`` exact; ``1.1`` simulates a
        10 % depth over-estimate). The projection itself uses the true geometry.
    """

    def __init__(self, arm: Arm, camera: PinholeCamera, point_set: FeaturePointSet | str,
                 depth_scale: float = 1.0):
        self.arm = arm
        self.camera = robot_camera(camera)
        self.point_set = arm.point_set(point_set) if isinstance(point_set, str) else point_set
        self.depth_scale = depth_scale
        self._model = arm.control_model
        self._data = self._model.createData()
        self._frame = arm.tcp_frame_id
        self._T_cw = np.ascontiguousarray(self.camera.transform_world_to_camera)
        self._K = np.ascontiguousarray(self.camera.camera_matrix)
        self._K_inv = np.linalg.inv(self._K)
        # (3, 4) world -> (u Z, v Z, -Z): K [R_cw | t_cw] with its last row negated (see update).
        self._KT_cw = np.diag([1.0, 1.0, -1.0]) @ self._K @ self._T_cw[:3]
        pts = self.point_set.points_tcp_m
        n, nq = self.point_set.count, self._model.nq
        self.n_points, self.nq = n, nq
        self._points_tcp_h = np.vstack([pts.T, np.ones(n)])              # (4, n), homogeneous
        C = np.zeros((n, 3, 6))                                          # C_i = [I, -[p_i]x]
        C[:, :, :3] = np.eye(3)
        C[:, :, 3:] = -skew(pts)
        self._C = C.reshape(3 * n, 6)
        # E_i = [[1, 0, u_i], [0, 1, v_i]]: its last column is the feature vector itself.
        self._E = np.zeros((n, 2, 3))
        self._E[:, 0, 0] = self._E[:, 1, 1] = 1.0
        #: Features (2n,) in pixels, stacked (u_0, v_0, u_1, v_1, ...) (a strided view of a buffer).
        self.s_px = self._E[:, :, 2].reshape(2 * n)
        self._s2 = self.s_px.reshape(n, 2)
        self._s2_T = self._s2.T                                          # (2, n) view of s_px
        #: Image Jacobian (2n, nq), pixels per radian, rows stacked like s_px.
        self.jacobian_px = np.zeros((2 * n, nq))
        self._Jv = self.jacobian_px.reshape(n, 2, nq)
        self._inv_z = np.ones(n)
        self._inv_z_3 = self._inv_z.reshape(n, 1, 1)
        self._neg_z = -np.ones(n)
        #: TCP pose (4, 4) at the last update (a new array at each update).
        self.transform_tcp_to_world = np.eye(4)
        #: TCP frame Jacobian (6, nq) in TCP axes (Pinocchio ``LOCAL``: linear then angular) at the
        #: last update (a new array at each update).
        self.tcp_jacobian_local = np.zeros((6, nq))
        self._tcp = self._data.oMf[self._frame]              # live reference, refreshed by Pinocchio

    @property
    def depth_scale(self) -> float:
        """Factor on the depths of the interaction matrix (settable, e.g. to simulate a depth error)."""
        return self._depth_scale

    @depth_scale.setter
    def depth_scale(self, value: float) -> None:
        if not value > 0:
            raise DesiredFeatureError(f"depth_scale must be positive, got {value}")
        self._depth_scale = float(value)
        self._inv_scale = 1.0 / self._depth_scale

    @property
    def points_camera_m(self) -> np.ndarray:
        """The points in the camera frame at the last update, (n, 3)."""
        depth = -self._neg_z
        uvw = np.vstack([self._s2_T * depth, depth])
        return (self._K_inv @ uvw).T

    @property
    def depth_m(self) -> np.ndarray:
        """True depths ``Z_i`` (n,) at the last update (before ``depth_scale``)."""
        return -self._neg_z

    @property
    def xy(self) -> np.ndarray:
        """Normalised coordinates (n, 2) at the last update."""
        p_c = self.points_camera_m
        return p_c[:, :2] / p_c[:, 2:]

    @property
    def size(self) -> int:
        """Length of the feature vector, ``2 n``."""
        return 2 * self.n_points

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics, TCP frame Jacobian, projection and image Jacobian at ``q`` (nq,).

        Implementation (few NumPy calls, for the control loop): Pinocchio's joint Jacobians, then
        the TCP Jacobian in TCP axes ``J_l = diag(R^T, R^T) J`` (``LOCAL``; ``J`` the
        ``LOCAL_WORLD_ALIGNED`` one of the module docstring, ``R`` the TCP orientation; the same
        call places the TCP frame). With ``C_i = [I, -[p_i]_×]`` (constant) the velocity of point
        ``i`` in camera axes is ``ṗ_c,i = R_ct C_i J_l q̇`` (equal to ``R_cw (J_v - [r_i]_× J_ω) q̇``).
        With ``(U_i, V_i, Z_i) = K p_c,i`` and ``(u_i, v_i) = (U_i, V_i) / Z_i``, the rate of
        ``(U_i, V_i, -Z_i)`` is ``W_i q̇`` with ``W_i = diag(1, 1, -1) K R_ct C_i J_l`` (3 x nq), and

        ``ds_i/dq = (1 / Z_i) [[1, 0, u_i], [0, 1, v_i]] W_i``

        (``= K_px · L(x_i, y_i, Z_i) · [-ṗ_c,i; 0]``, the interaction-matrix form of the module
        docstring); ``depth_scale`` multiplies the ``Z_i`` of the Jacobian only.

        Raises
        ------
        FeatureVisibilityError
            If a point is behind the camera (the Jacobian would be meaningless).
        """
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, q)
        J_l = pin.getFrameJacobian(model, data, self._frame, pin.LOCAL)      # also sets data.oMf
        T = self._tcp.homogeneous                            # a fresh (4, 4) array
        self.transform_tcp_to_world = T
        self.tcp_jacobian_local = J_l
        M = np.dot(self._KT_cw, T)                           # (3, 4) = diag(1, 1, -1) K [R_ct | t_ct]
        uvw = np.dot(M, self._points_tcp_h)                  # (3, n): (U, V, -Z) per point
        neg_z = uvw[2]
        if max(neg_z.tolist()) >= -1e-6:
            bad = np.flatnonzero(neg_z >= -1e-6).tolist()
            raise FeatureVisibilityError(
                f"gripper feature points {bad} are behind the robot camera; "
                "the camera does not see the gripper: check camera_pose or move the arm into view")
        inv_z = np.divide(-1.0, neg_z, out=self._inv_z)
        np.multiply(uvw[:2], inv_z, out=self._s2_T)          # s_px, also the last column of E
        self._neg_z = neg_z
        W = np.matmul(M[:, :3], np.dot(self._C, J_l).reshape(self.n_points, 3, self.nq))   # (n, 3, nq)
        Jv = np.matmul(self._E, W, out=self._Jv)
        if self._inv_scale != 1.0:
            inv_z *= self._inv_scale
        np.multiply(Jv, self._inv_z_3, out=Jv)

    def project(self, transform_tcp_to_world: np.ndarray) -> np.ndarray:
        """Features ``s`` (2n,) of the point set at a given TCP pose (see :func:`project_gripper_points`)."""
        return project_gripper_points(self.camera, self.point_set, transform_tcp_to_world)


# ---------------------------------------------------------------------------- desired features
def project_gripper_points(camera: PinholeCamera, point_set: FeaturePointSet,
                           transform_tcp_to_world: np.ndarray, margin_px: float | None = None) -> np.ndarray:
    """Place the point set at a TCP pose and project it: the features ``s`` (2n,) in pixels.

    Parameters
    ----------
    camera:
        The robot camera (with pose).
    point_set:
        The gripper feature points.
    transform_tcp_to_world:
        Homogeneous TCP pose (4, 4) in the world (robot base) frame, or stacked poses (T, 4, 4),
        giving features of shape (T, 2n).
    margin_px:
        When given, every point must project at least this far inside the image.

    Raises
    ------
    DesiredFeatureError
        A point is behind the camera, or (with ``margin_px``) outside the image.
    """
    cam = robot_camera(camera)
    T = np.asarray(transform_tcp_to_world, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise DesiredFeatureError(f"transform_tcp_to_world must have shape (..., 4, 4), got {T.shape}")
    pts_w = np.einsum("...ij,nj->...ni", T[..., :3, :3], point_set.points_tcp_m) + T[..., None, :3, 3]
    pc = cam.world_to_camera(pts_w)
    if np.any(pc[..., 2] <= 1e-6):
        raise DesiredFeatureError(
            "a desired gripper feature point is behind the robot camera; choose desired gripper poses "
            "the camera sees (in front of it)")
    xy = pc[..., :2] / pc[..., 2:3]
    K = cam.camera_matrix
    u = K[0, 0] * xy[..., 0] + K[0, 1] * xy[..., 1] + K[0, 2]
    v = K[1, 1] * xy[..., 1] + K[1, 2]
    uv = np.stack([u, v], axis=-1)
    if margin_px is not None:
        inside = cam.in_image(uv, margin_px)
        if not np.all(inside):
            bad = np.argwhere(~inside)[0]
            raise DesiredFeatureError(
                f"desired feature (point {bad[-1]}{', sample ' + str(bad[0]) if uv.ndim > 2 else ''}) at "
                f"{np.round(uv[tuple(bad)], 1).tolist()} px is outside the image "
                f"({cam.width_px}x{cam.height_px}, margin {margin_px} px); keep the desired gripper "
                "poses inside the camera's view")
    return uv.reshape(uv.shape[:-2] + (-1,))
