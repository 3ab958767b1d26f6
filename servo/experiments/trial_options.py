"""The grasp-trial options a command line shares between ``trials`` and ``compare``, and the checked
:class:`~servo.experiments.trials.TrialConfig` they give."""

from __future__ import annotations

import argparse

from robots.arm import load_arm

from ..control.qp import make_backend
from ..errors import TrialConfigError
from ..teleop.mapping import check_hand_camera_range, load_setup
from .executors import WORKER_TIMEOUT_S
from .trial_config import VISION_MODES, TrialConfig


def add_trial_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``trials`` and ``compare``."""
    p.add_argument("--random-imperfections", action="store_true",
                   help="draw each trial's robot camera imperfections (noise up to 1 px, up to 10 %% "
                        "drops, up to 40 ms latency, depth error within 20 %%)")
    p.add_argument("--features", default="2,3,4", help="comma-separated gripper point sets (default 2,3,4)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster (tcp://host:port) instead of local processes")
    p.add_argument("--worker-timeout", type=float, default=WORKER_TIMEOUT_S, metavar="SECONDS",
                   help=f"with --scheduler: seconds to wait for a worker (default {WORKER_TIMEOUT_S:g})")
    p.add_argument("--robot", default="panda", help="arm (panda or ur5)")
    p.add_argument("--controller", default="qp", choices=("qp", "ibvs"))
    p.add_argument("--solver", default="osqp", help="QP back end (osqp, daqp, any qpsolvers name)")
    p.add_argument("--pose-task", action="store_true",
                   help="add the low-weight pull to the desired pose (the guard against the three points' "
                        "other poses; the live loop always has it)")
    p.add_argument("--setup", default=None, metavar="FILE", help="master-slave setup TOML")
    p.add_argument("--vision", default="tracker", choices=VISION_MODES,
                   help="tracker: render and track every demonstration (default); truth: ablation")


def trial_config(args: argparse.Namespace) -> TrialConfig:
    """The :class:`TrialConfig` of the options, checked before any trial runs.

    Raises
    ------
    TrialConfigError
        No point set, a point set given twice, ``--n`` below 1.
    RobotsError, ServoError
        A bad robot, point set, solver or setup file.
    """
    features = tuple(f.strip() for f in args.features.split(",") if f.strip())
    if not features:
        raise TrialConfigError("--features needs at least one point set, e.g. --features 2,3")
    repeated = sorted({f for f in features if features.count(f) > 1})
    if repeated:
        raise TrialConfigError(f"--features {args.features}: point set {', '.join(repeated)} is given more "
                               "than once (it would count each seed twice); name each set once, e.g. "
                               "--features 2,3")
    if args.n < 1:
        raise TrialConfigError(f"--n must be at least 1, got {args.n}")
    cfg = TrialConfig(robot=args.robot, feature_sets=features, controller=args.controller,
                      random_imperfections=args.random_imperfections,
                      solver=args.solver, setup_path=args.setup, vision=args.vision,
                      pose_task=bool(getattr(args, "pose_task", False)))
    # Fail fast, before any worker starts, on a bad robot, point set, solver or setup file.
    arm = load_arm(cfg.robot)
    for fs in features:
        arm.point_set(fs)
    check_hand_camera_range(load_setup(cfg.setup_path), cfg.glove_camera)
    make_backend(cfg.solver)
    return cfg
