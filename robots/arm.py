"""Arms of example-robot-data loaded with Pinocchio: models, TCP frame, limits, gripper, feature points.

>>> arm = load_arm("panda")          # or "ur5"
>>> arm.model, arm.visual_model, arm.collision_model, arm.package_dir   # full model (with fingers)
>>> arm.control_model                # the arm joints only (fingers locked); the controller's model
>>> T = arm.tcp_pose(arm.q_rest)     # transform_tcp_to_world, (4, 4)
>>> q_full = arm.full_configuration(arm.q_rest, aperture_m=0.05)   # for display (meshcat)

Two Pinocchio models are kept: :attr:`Arm.model` is the whole URDF (arm and finger joints) with its
visual and collision geometry, for display; :attr:`Arm.control_model` is the same with the finger joints
locked, so its configuration is the arm joints only (``q`` of size ``nq``, in the order of
``arm_joints`` in ``robots/data/robots.toml``). Both carry the TCP frame. Joint limits come from the
URDF (``lowerPositionLimit``, ``upperPositionLimit``, ``velocityLimit``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from handposture.values import frozen_array

from .description import example_robot_data_dir, package_dir
from .errors import RobotDataError, RobotNotFoundError
from .feature_points import FeaturePointSet
from .gripper import Gripper

ROBOTS_TOML = Path(__file__).resolve().parent / "data" / "robots.toml"


@dataclass(frozen=True)
class JointLimits:
    """Limits of the controlled joints (URDF), arrays of shape (nq,).

    Attributes
    ----------
    lower_rad, upper_rad:
        Position limits.
    velocity_rad_s:
        Symmetric velocity limits, ``|q̇_i| <= velocity_rad_s[i]``.
    """

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray

    def __post_init__(self):
        for name in ("lower_rad", "upper_rad", "velocity_rad_s"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))
        if not (self.lower_rad.shape == self.upper_rad.shape == self.velocity_rad_s.shape):
            raise RobotDataError("joint limit arrays differ in shape")
        if np.any(self.lower_rad > self.upper_rad) or np.any(self.velocity_rad_s <= 0):
            raise RobotDataError("joint limits: need lower <= upper and positive velocity limits")

    def violations(self, q: np.ndarray, tol_rad: float = 1e-9) -> int:
        """Number of joints outside their position range in ``q`` (shape (nq,))."""
        return int(np.sum((q < self.lower_rad - tol_rad) | (q > self.upper_rad + tol_rad)))


@dataclass(frozen=True, eq=False)
class Arm:
    """A loaded arm. See the module docstring for the two models.

    Attributes
    ----------
    name:
        Robot name (a key of ``robots/data/robots.toml``).
    model, visual_model, collision_model:
        The full Pinocchio model (arm and fingers) and its geometry.
    control_model:
        The model of the controlled joints only (fingers locked at their rest position).
    package_dir:
        The folder passed to Pinocchio so ``package://example-robot-data/...`` meshes resolve.
    urdf_path:
        The URDF the arm was loaded from.
    tcp_frame:
        Name of the TCP frame; :attr:`tcp_frame_id` is its id in :attr:`control_model`.
    arm_joints:
        Controlled joints, in configuration order.
    arm_q_index:
        Index of each controlled joint in :attr:`model`'s configuration.
    limits:
        Joint limits of the controlled joints.
    q_rest:
        Rest configuration of the controlled joints, shape (nq,).
    gripper:
        The fingers.
    point_sets:
        Feature point sets by name (``"2"``, ``"3"``, ``"4"``).
    """

    name: str
    model: pin.Model
    visual_model: pin.GeometryModel
    collision_model: pin.GeometryModel
    control_model: pin.Model
    package_dir: Path
    urdf_path: Path
    tcp_frame: str
    tcp_frame_id: int
    arm_joints: tuple[str, ...]
    arm_q_index: tuple[int, ...]
    limits: JointLimits
    q_rest: np.ndarray
    gripper: Gripper
    point_sets: dict[str, FeaturePointSet]

    @property
    def nq(self) -> int:
        """Number of controlled joints."""
        return int(self.control_model.nq)

    def point_set(self, name: str) -> FeaturePointSet:
        """The feature point set ``name``; raises :class:`RobotDataError` listing the known sets."""
        try:
            return self.point_sets[str(name)]
        except KeyError:
            raise RobotDataError(
                f"robot '{self.name}' has no feature point set '{name}'; choose from "
                f"{sorted(self.point_sets)} (or add one to {ROBOTS_TOML})"
            ) from None

    def tcp_pose(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """``transform_tcp_to_world`` (4, 4) at the arm configuration ``q`` (nq,)."""
        data = data or self.control_model.createData()
        pin.framesForwardKinematics(self.control_model, data, np.asarray(q, dtype=float))
        return data.oMf[self.tcp_frame_id].homogeneous.copy()

    def full_configuration(self, q: np.ndarray, aperture_m: float | None = None) -> np.ndarray:
        """Configuration of :attr:`model` (with fingers) for arm joints ``q`` and a gripper aperture."""
        q_full = pin.neutral(self.model)
        q_full[list(self.arm_q_index)] = np.asarray(q, dtype=float)
        if self.gripper.finger_joints:
            aperture = self.gripper.aperture_max_m if aperture_m is None else aperture_m
            q_full[list(self.gripper.finger_q_index)] = self.gripper.finger_positions(aperture)
        return q_full


def robot_names() -> tuple[str, ...]:
    """Names of the robots described in ``robots/data/robots.toml``."""
    return tuple(_read_table()["robot"])


@lru_cache(maxsize=1)
def _read_table() -> dict:
    try:
        with open(ROBOTS_TOML, "rb") as handle:
            table = tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise RobotDataError(f"{ROBOTS_TOML}: cannot be read ({exc})") from None
    if not isinstance(table.get("robot"), dict) or not table["robot"]:
        raise RobotDataError(f"{ROBOTS_TOML}: no [robot.<name>] table")
    return table


def _require(entry: dict, key: str, name: str):
    if key not in entry:
        raise RobotDataError(f"{ROBOTS_TOML}: key 'robot.{name}.{key}' missing")
    return entry[key]


@lru_cache(maxsize=8)
def load_arm(name: str = "panda") -> Arm:
    """Load the arm ``name`` (``"panda"`` or ``"ur5"``) from the installed example-robot-data.

    Raises
    ------
    RobotNotFoundError
        Unknown name (the message lists the known ones) or example-robot-data not installed.
    RobotDataError
        The data file or the URDF does not match (missing joint or frame).
    """
    table = _read_table()["robot"]
    if name not in table:
        raise RobotNotFoundError(f"unknown robot '{name}'; choose from {sorted(table)}")
    entry = table[name]
    share = example_robot_data_dir()
    urdf = share / _require(entry, "urdf", name)
    if not urdf.is_file():
        raise RobotNotFoundError(
            f"URDF {urdf} of robot '{name}' not found; reinstall example-robot-data"
        )
    pkg = package_dir()
    model, collision, visual = pin.buildModelsFromUrdf(str(urdf), str(pkg))

    arm_joints = tuple(_require(entry, "arm_joints", name))
    missing = [j for j in arm_joints if not model.existJointName(j)]
    if missing:
        raise RobotDataError(f"robot '{name}': joints {missing} not in {urdf.name}")
    tcp = _add_tcp_frame(model, entry, name, urdf)
    q_ref, arm_q_index = _rest_configuration(model, entry, name, share, arm_joints)
    gripper = _gripper(model, entry, name, urdf)
    control = _control_model(model, arm_joints, q_ref, name)

    sel = list(arm_q_index)
    limits = JointLimits(model.lowerPositionLimit[sel], model.upperPositionLimit[sel],
                         model.velocityLimit[sel])
    q_rest = frozen_array(q_ref[sel])
    points = {str(k): FeaturePointSet(str(k), _require(v, "points_m", f"{name}.points.{k}"))
              for k, v in entry.get("points", {}).items()}
    return Arm(name, model, visual, collision, control, pkg, urdf, tcp, control.getFrameId(tcp),
               arm_joints, arm_q_index, limits, q_rest, gripper, points)


def _add_tcp_frame(model: pin.Model, entry: dict, name: str, urdf: Path) -> str:
    """The TCP frame's name, after adding it to ``model`` when ``robots.toml`` places it on a parent
    frame: ``transform_tcp_to_parent_joint = placement_parent * (I, tcp_translation_m)``."""
    tcp = str(_require(entry, "tcp_frame", name))
    if "tcp_parent" in entry:
        parent = entry["tcp_parent"]
        if not model.existFrame(parent):
            raise RobotDataError(f"robot '{name}': tcp_parent frame '{parent}' not in {urdf.name}")
        pf = model.getFrameId(parent)
        placement = model.frames[pf].placement * pin.SE3(
            np.eye(3), np.array(entry.get("tcp_translation_m", [0.0, 0.0, 0.0]), dtype=float))
        model.addFrame(pin.Frame(tcp, model.frames[pf].parentJoint, pf, placement,
                                 pin.FrameType.OP_FRAME))
    if not model.existFrame(tcp):
        raise RobotDataError(f"robot '{name}': TCP frame '{tcp}' not in {urdf.name}")
    return tcp


def _rest_configuration(model: pin.Model, entry: dict, name: str, share: Path,
                        arm_joints: tuple[str, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    """Rest configuration of the full model (neutral, else the SRDF ``default_state``, with the arm
    joints set to ``default_q`` when given) and the index of each arm joint in it."""
    q_ref = pin.neutral(model)
    if "default_state" in entry:
        srdf = share / _require(entry, "srdf", name)
        pin.loadReferenceConfigurations(model, str(srdf), False)
        state = entry["default_state"]
        if state not in model.referenceConfigurations:
            raise RobotDataError(f"robot '{name}': SRDF {srdf.name} has no group_state '{state}'")
        q_ref = np.array(model.referenceConfigurations[state])
    arm_q_index = tuple(int(model.joints[model.getJointId(j)].idx_q) for j in arm_joints)
    if "default_q" in entry:
        dq = np.array(entry["default_q"], dtype=float)
        if dq.shape != (len(arm_joints),):
            raise RobotDataError(f"robot '{name}': default_q needs {len(arm_joints)} values")
        q_ref[list(arm_q_index)] = dq
    return q_ref, arm_q_index


def _gripper(model: pin.Model, entry: dict, name: str, urdf: Path) -> Gripper:
    """The fingers: from the URDF's finger joints (aperture = sum of their positions), or, for a
    gripper without joints in the URDF, the ``aperture_m`` range of ``robots.toml``."""
    g = entry.get("gripper", {})
    fingers = tuple(g.get("finger_joints", ()))
    bad = [j for j in fingers if not model.existJointName(j)]
    if bad:
        raise RobotDataError(f"robot '{name}': finger joints {bad} not in {urdf.name}")
    if fingers:
        idx = [int(model.joints[model.getJointId(j)].idx_q) for j in fingers]
        return Gripper(fingers, tuple(idx), float(np.sum(model.lowerPositionLimit[idx])),
                       float(np.sum(model.upperPositionLimit[idx])),
                       float(np.sum(model.velocityLimit[idx])))
    lo, hi = (float(v) for v in _require(g, "aperture_m", f"{name}.gripper"))
    return Gripper((), (), lo, hi, 1.0)


def _control_model(model: pin.Model, arm_joints: tuple[str, ...], q_ref: np.ndarray, name: str) -> pin.Model:
    """The model with every joint that is not an arm joint locked at ``q_ref``."""
    lock = [model.getJointId(n) for n in model.names[1:] if n not in arm_joints]
    if lock:
        control = pin.buildReducedModel(model, lock, q_ref)
    else:
        control = pin.Model(model)
    order = tuple(control.names[1:])
    if order != arm_joints:
        raise RobotDataError(f"robot '{name}': arm_joints must be listed in URDF order {order}")
    return control
