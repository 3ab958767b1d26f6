"""The visual servo controller as a quadratic program, in the style of pink.

At each step, with the state ``q``, measured features ``s``, desired ``s*`` and rate ``ṡ*``
(:class:`~servo.control.state.ControlState`), the controller solves

.. math::

    \\min_{\\dot q} \\sum_{\\text{tasks}} w_k \\| J_k \\dot q - b_k \\|^2
    \\quad \\text{s.t.} \\quad l_j \\le A_j \\dot q \\le u_j \\ (\\text{limits}),
    \\quad lb \\le \\dot q \\le ub

where the default tasks are the feature task (``J = ds/dq``, ``b = ṡ* - λ (s - s*)``), a low-weight
posture task and damping (:mod:`servo.control.tasks`), and the default limits are joint velocity, joint
position over the next step, and the field of view over the next step (:mod:`servo.control.limits`).
Tasks give an :class:`~servo.control.tasks.Objective` ``(H, c)``, limits give
:class:`~servo.control.limits.Bounds`; the controller only adds them up (:meth:`QPController.build`)
into a :class:`~servo.control.qp.Problem`, and hands it to a back end (:mod:`servo.control.qp`; OSQP
kept between steps by default), which returns a :class:`~servo.control.qp.Solution`.
:meth:`QPController.problem` returns the same QP as a :class:`qpsolvers.Problem`.

Safe fallbacks, never an exception in the loop: if the solve fails or the QP is infeasible, the
soft limits (the field of view) are relaxed and the QP solved again (status ``relaxed_fov``); if that
fails too the command is zero velocity (``stopped``). The status is returned with the command.

>>> features = GripperPointFeatures(arm, scene.camera, "3")
>>> ctrl = QPController.default(features, dt_s=0.01)          # or solver="daqp", any qpsolvers name
>>> out = ctrl.step(q, s_measured_px, s_star_px, s_star_dot_px_s)
>>> out.q_dot, out.status, out.step_time_s
"""

from __future__ import annotations

import operator
import time
from collections.abc import Iterable

import numpy as np
import qpsolvers

from ..errors import ControllerConfigError, FeatureVisibilityError
from .features import GripperPointFeatures
from .limits import ConfigurationLimit, FieldOfViewLimit, Limit, TableLimit, VelocityLimit
from .qp import INF, Problem, make_backend
from .state import ControlOutput, ControlState, SolveStatus
from .tasks import DampingTask, FeatureTask, PoseTask, PostureTask, Task


class QPController:
    """QP visual servo controller (see the module docstring).

    Parameters
    ----------
    features:
        The gripper feature model (arm, robot camera, point set).
    tasks:
        :class:`~servo.control.tasks.Task` objects; their objectives are added in this order.
    limits:
        :class:`~servo.control.limits.Limit` objects.
    dt_s:
        Control period, seconds.
    solver:
        Back-end name (``"osqp"`` default, ``"daqp"``, any qpsolvers solver, ``"qpsolvers:<name>"``).
    solver_options:
        Keyword options passed to the back end.
    """

    def __init__(self, features: GripperPointFeatures, tasks: Iterable[Task], limits: Iterable[Limit],
                 dt_s: float, solver: str = "osqp", solver_options: dict | None = None):
        if not dt_s > 0:
            raise ControllerConfigError(f"control period dt_s must be positive, got {dt_s}")
        self.features = features
        self.tasks: list[Task] = list(tasks)
        self.limits: list[Limit] = list(limits)
        self.state = ControlState(features, dt_s)
        self.backend = make_backend(solver, **(solver_options or {}))
        self.solver = solver
        nq = features.nq
        self._box = [lim for lim in self.limits if lim.is_box]
        self._rows = [lim for lim in self.limits if not lim.is_box]
        self._slices = []
        start = 0
        for lim in self._rows:
            self._slices.append(slice(start, start + lim.rows(nq)))
            start += lim.rows(nq)
        m = start
        #: Objective ``½ q̇ᵀ P q̇ + cᵀ q̇`` of the last :meth:`build`.
        self.P = np.zeros((nq, nq))
        self.c = np.zeros(nq)
        #: Rows ``A`` (m, nq) of the non-box limits, stacked. With a single such limit (the default:
        #: the field of view) it is that limit's own matrix after :meth:`build` (the image Jacobian
        #: buffer, no copy): read it, do not write it.
        self.A = np.zeros((m, nq))
        #: Bounds of ``[I; A] q̇``: the first nq entries bound q̇ (``lb``, ``ub`` are views), then the rows.
        self.l = np.zeros(nq + m)
        self.u = np.zeros(nq + m)
        self.lb, self.ub = self.l[:nq], self.u[:nq]
        self.lower, self.upper = self.l[nq:], self.u[nq:]
        self._soft = np.zeros(nq + m, dtype=bool)
        for lim, sl in zip(self._rows, self._slices, strict=True):
            self._soft[nq + sl.start:nq + sl.stop] = lim.soft
        self._zero = np.zeros(nq)
        self._zero_rate = np.zeros(features.size)
        self._row_out = [(self.lower[sl], self.upper[sl]) for sl in self._slices]
        self._single_row_limit = len(self._rows) == 1

    @classmethod
    def default(cls, features: GripperPointFeatures, dt_s: float, gain: float = 10.0,
                posture_weight: float = 0.1, posture_gain: float = 1.0, damping: float = 1e-4,
                fov_margin_px: float = 20.0, solver: str = "osqp", solver_options: dict | None = None,
                q_ref: np.ndarray | None = None, table: TableLimit | None = None,
                pose: PoseTask | None = None) -> QPController:
        """The controller of the issue: feature + posture + damping tasks; velocity, position, FoV limits
        (and the ``table`` limit, when given; and the ``pose`` task, the three points' tie-breaker).

        The two regularising tasks come first: the sum of the objectives is the same in any order up to
        rounding, and this order rounds as the controller always has (``P = H_feature + 2 (w_p + w_d) I``).
        """
        arm = features.arm
        tasks = [PostureTask(arm.q_rest if q_ref is None else q_ref, gain=posture_gain,
                             weight=posture_weight),
                 DampingTask(damping),
                 FeatureTask(gain=gain)]
        if pose is not None:
            tasks.append(pose)
        limits = [VelocityLimit(arm.limits.velocity_rad_s),
                  ConfigurationLimit(arm.limits.lower_rad, arm.limits.upper_rad),
                  FieldOfViewLimit(features.camera, features.n_points, margin_px=fov_margin_px)]
        if table is not None:
            limits.append(table)
        return cls(features, tasks, limits, dt_s, solver=solver, solver_options=solver_options)

    # ------------------------------------------------------------------ building
    def set_state(self, q, s_px, s_star_px, s_star_dot_px_s, transform_tcp_to_world_star=None) -> None:
        """Update the features at ``q`` and store the step's inputs (``s_px=None``: the model features).

        The state refers to the given arrays (no copies) until the next call.
        """
        st = self.state
        st.q = q
        self.features.update(q)
        st.s_px = self.features.s_px if s_px is None else s_px
        st.s_star_px = s_star_px
        st.s_star_dot_px_s = self._zero_rate if s_star_dot_px_s is None else s_star_dot_px_s
        st.transform_tcp_to_world_star = transform_tcp_to_world_star

    def build(self) -> None:
        """Add up the tasks' objectives and the limits' bounds into the controller's QP buffers.

        ``P = Σ H_k``, ``c = Σ c_k``; box limits are intersected, ``lb = max_j l_j``,
        ``ub = min_j u_j`` (where they cross, e.g. a joint already past its limit, both are set to
        their mean); the other limits fill their rows of ``A``, ``lower``, ``upper``.
        """
        self._add_objectives()
        self._intersect_boxes()
        self._stack_rows()

    def _add_objectives(self) -> None:
        st, P, c = self.state, self.P, self.c
        if not self.tasks:
            P[:] = 0.0
            c[:] = 0.0
            return
        H, g = self.tasks[0].compute_qp_objective(st)
        P[:] = H
        c[:] = g
        for task in self.tasks[1:]:
            H, g = task.compute_qp_objective(st)
            P += H
            c += g

    def _intersect_boxes(self) -> None:
        st, lb, ub = self.state, self.lb, self.ub
        if not self._box:
            lb[:] = -INF
            ub[:] = INF
            return
        _, lo, hi = self._box[0].compute_bounds(st)
        if len(self._box) == 1:
            lb[:] = lo
            ub[:] = hi
        for lim in self._box[1:]:
            _, lo_k, hi_k = lim.compute_bounds(st)
            np.maximum(lo, lo_k, out=lb)
            np.minimum(hi, hi_k, out=ub)
            lo, hi = lb, ub
        if min(map(operator.sub, ub.tolist(), lb.tolist())) < 0.0:     # any lb > ub (cheap test)
            bad = lb > ub
            mid = 0.5 * (lb[bad] + ub[bad])
            lb[bad] = mid
            ub[bad] = mid

    def _stack_rows(self) -> None:
        for lim, sl, out in zip(self._rows, self._slices, self._row_out, strict=True):
            A = lim.compute_bounds(self.state, out=out).A
            if self._single_row_limit:
                self.A = A                    # the limit's matrix itself (no copy; read-only use)
            else:
                self.A[sl] = A

    def qp(self) -> Problem:
        """The QP of the current state (call :meth:`build` first); its arrays are the controller's."""
        return Problem(self.P, self.c, self.A, self.l, self.u)

    def problem(self) -> qpsolvers.Problem:
        """The QP of the current state as a :class:`qpsolvers.Problem` (call :meth:`build` first)."""
        return self.qp().to_qpsolvers()

    # ------------------------------------------------------------------ solving
    def solve(self) -> tuple[np.ndarray, SolveStatus, float]:
        """Solve the built QP with the fallbacks of the module docstring: ``(q̇, status, solve seconds)``."""
        t0 = time.perf_counter()
        solution = self.backend.solve(self.qp())
        if solution.found:
            # The box rows (joint velocity and position limits) hold only to the solver's tolerance
            # (OSQP: ~1e-6 rad past a joint limit); clipping onto the box makes them exact.
            x = solution.x                                  # the back end's fresh array
            np.maximum(x, self.lb, out=x)
            np.minimum(x, self.ub, out=x)
            return x, SolveStatus.SOLVED, time.perf_counter() - t0
        if self._soft.any():
            lower, upper = self.l.copy(), self.u.copy()
            lower[self._soft] = -INF
            upper[self._soft] = INF
            solution = self.backend.solve(Problem(self.P, self.c, self.A, lower, upper))
            if solution.found:
                n = self._zero.size
                return (np.clip(solution.x, lower[:n], upper[:n]), SolveStatus.RELAXED_FOV,
                        time.perf_counter() - t0)
        return self._zero.copy(), SolveStatus.STOPPED, time.perf_counter() - t0

    def step(self, q: np.ndarray, s_px: np.ndarray | None, s_star_px: np.ndarray,
             s_star_dot_px_s: np.ndarray | None = None,
             transform_tcp_to_world_star: np.ndarray | None = None) -> ControlOutput:
        """One control step: features and Jacobian at ``q``, QP build and solve.

        Parameters
        ----------
        q:
            Arm configuration (nq,).
        s_px:
            Measured features (2n,), or ``None`` to use the model projection at ``q``.
        s_star_px, s_star_dot_px_s:
            Desired features and rate (2n,); a ``None`` rate means zero (no feed-forward).
        transform_tcp_to_world_star:
            The desired TCP pose (4, 4), for a :class:`~servo.control.tasks.PoseTask` (optional).

        A point behind the camera (Jacobian undefined) gives the ``stopped`` command, not an exception.
        """
        t0 = time.perf_counter()
        try:
            q = np.asarray(q, dtype=float)
            self.set_state(q, s_px, s_star_px, s_star_dot_px_s, transform_tcp_to_world_star)
        except FeatureVisibilityError:              # a point behind the camera: stop safely
            return ControlOutput(self._zero.copy(), SolveStatus.STOPPED, time.perf_counter() - t0, 0.0)
        self.build()
        x, status, solve_s = self.solve()
        return ControlOutput(x, status, time.perf_counter() - t0, solve_s)
