"""The visual servo controller as a quadratic program, in the style of pink.

At each step, with the state ``q``, measured features ``s``, desired ``s*`` and rate ``ṡ*``
(:class:`~servo.controller_state.ControlState`), the controller solves

.. math::

    \\min_{\\dot q} \\sum_{\\text{tasks}} w_k \\| J_k \\dot q - b_k \\|^2
    \\quad \\text{s.t.} \\quad l_j \\le A_j \\dot q \\le u_j \\ (\\text{limits}),
    \\quad lb \\le \\dot q \\le ub

where the default tasks are the feature task (``J = ds/dq``, ``b = ṡ* - λ (s - s*)``), a low-weight
posture task and damping, and the default limits are joint velocity, joint position over the next
step, and the field of view over the next step. Tasks give ``(H, c)``, limits give bounds; the
controller only adds them up (:meth:`QPController.build`), and hands them to a back end
(:mod:`servo.qp_backends`; OSQP kept between steps by default). :meth:`QPController.problem` returns the
same QP as a :class:`qpsolvers.Problem`.

Safe fallbacks, never an exception in the loop: if the solve fails or the QP is infeasible, the
soft limits (the field of view) are relaxed and the QP solved again (status ``relaxed_fov``); if that
fails too the command is zero velocity (``stopped``). The status is returned with the command.

>>> features = GripperPointFeatures(arm, scene.camera, "3")
>>> ctrl = QPController.default(features, dt_s=0.01)          # or solver="daqp", any qpsolvers name
>>> out = ctrl.step(q, s_measured_px, s_star_px, s_star_dot_px_s)
>>> out.q_dot, out.status, out.step_time_s
"""

from __future__ import annotations

import inspect
import operator
import time

import numpy as np
import qpsolvers

from ..errors import ControllerConfigError, FeatureVisibilityError
from .features import GripperPointFeatures
from .limits import ConfigurationLimit, FieldOfViewLimit, Limit, TableLimit, VelocityLimit
from .qp_backends import INF, make_backend, to_problem
from .state import ControlOutput, ControlState, SolveStatus
from .tasks import DampingTask, FeatureTask, PostureTask


def _accepts_out(method) -> bool:
    """Whether a task's or limit's method takes an ``out`` argument (buffers to write into)."""
    try:
        return "out" in inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False


class QPController:
    """QP visual servo controller (see the module docstring).

    Parameters
    ----------
    features:
        The gripper feature model (arm, robot camera, point set).
    tasks:
        Objects with ``compute_qp_objective(state) -> (H, c)`` (``H`` a matrix or a scalar times I).
    limits:
        :class:`~servo.limits.Limit` objects.
    dt_s:
        Control period, seconds.
    solver:
        Back-end name (``"osqp"`` default, ``"daqp"``, any qpsolvers solver, ``"qpsolvers:<name>"``).
    solver_options:
        Keyword options passed to the back end.
    """

    def __init__(self, features: GripperPointFeatures, tasks, limits, dt_s: float, solver: str = "osqp",
                 solver_options: dict | None = None):
        if not dt_s > 0:
            raise ControllerConfigError(f"control period dt_s must be positive, got {dt_s}")
        self.features = features
        self.tasks = list(tasks)
        self.limits: list[Limit] = list(limits)
        self.state = ControlState(features, dt_s)
        self.backend = make_backend(solver, **(solver_options or {}))
        self.solver = solver
        nq = features.nq
        self._box = [lim for lim in self.limits if lim.is_box]
        self._rows = [lim for lim in self.limits if not lim.is_box]
        sizes = [lim.rows(nq) for lim in self._rows]
        self._slices = []
        start = 0
        for size in sizes:
            self._slices.append(slice(start, start + size))
            start += size
        m = start
        self._soft = np.zeros(m, dtype=bool)
        for lim, sl in zip(self._rows, self._slices, strict=True):
            self._soft[sl] = lim.soft
        #: Objective ``½ q̇ᵀ P q̇ + cᵀ q̇`` of the last :meth:`build`.
        self.P = np.zeros((nq, nq))
        self.c = np.zeros(nq)
        self._diag = self.P.reshape(-1)[:: nq + 1]           # writable view of P's diagonal
        #: Rows ``A`` (m, nq) of the non-box limits, stacked. With a single such limit (the default:
        #: the field of view) it is that limit's own matrix after :meth:`build` (the image Jacobian
        #: buffer, no copy): read it, do not write it.
        self.A = np.zeros((m, nq))
        #: Bounds of ``[I; A] q̇``: the first nq entries bound q̇ (``lb``, ``ub`` are views), then the rows.
        self.l = np.zeros(nq + m)
        self.u = np.zeros(nq + m)
        self.lb, self.ub = self.l[:nq], self.u[:nq]
        self.lower, self.upper = self.l[nq:], self.u[nq:]
        self._soft = np.concatenate([np.zeros(nq, dtype=bool), self._soft])
        self._zero = np.zeros(nq)
        self._zero_rate = np.zeros(features.size)
        self._matrix_tasks = []
        self._scalar_tasks = []
        for task in self.tasks:
            H, _ = task.compute_qp_objective(self.state)
            (self._scalar_tasks if np.ndim(H) == 0 else self._matrix_tasks).append(task)
        # Pieces that can be written straight into the QP buffers (an ``out`` argument) are.
        self._first_task_out = (bool(self._matrix_tasks)
                                and _accepts_out(self._matrix_tasks[0].compute_qp_objective))
        self._row_out = [(self.lower[sl], self.upper[sl]) if _accepts_out(lim.compute_bounds) else None
                         for lim, sl in zip(self._rows, self._slices, strict=True)]
        self._single_row_limit = len(self._rows) == 1

    @classmethod
    def default(cls, features: GripperPointFeatures, dt_s: float, gain: float = 10.0,
                posture_weight: float = 0.1, posture_gain: float = 1.0, damping: float = 1e-4,
                fov_margin_px: float = 20.0, solver: str = "osqp", solver_options: dict | None = None,
                q_ref: np.ndarray | None = None, table: TableLimit | None = None) -> QPController:
        """The controller of the issue: feature + posture + damping tasks; velocity, position, FoV limits
        (and the ``table`` limit, when given)."""
        arm = features.arm
        tasks = [FeatureTask(gain=gain),
                 PostureTask(arm.q_rest if q_ref is None else q_ref, gain=posture_gain,
                             weight=posture_weight),
                 DampingTask(damping)]
        limits = [VelocityLimit(arm.limits.velocity_rad_s),
                  ConfigurationLimit(arm.limits.lower_rad, arm.limits.upper_rad),
                  FieldOfViewLimit(features.camera, features.n_points, margin_px=fov_margin_px)]
        if table is not None:
            limits.append(table)
        return cls(features, tasks, limits, dt_s, solver=solver, solver_options=solver_options)

    # ------------------------------------------------------------------ building
    def set_state(self, q, s_px, s_star_px, s_star_dot_px_s) -> None:
        """Update the features at ``q`` and store the step's inputs (``s_px=None``: the model features).

        The state refers to the given arrays (no copies) until the next call.
        """
        st = self.state
        st.q = q
        self.features.update(q)
        st.s_px = self.features.s_px if s_px is None else s_px
        st.s_star_px = s_star_px
        st.s_star_dot_px_s = self._zero_rate if s_star_dot_px_s is None else s_star_dot_px_s

    def build(self) -> None:
        """Add up the tasks' ``(H, c)`` and the limits' bounds into the controller's QP buffers.

        ``P = Σ H_k`` (scalar ``H_k`` meaning ``H_k I``), ``c = Σ c_k``; box limits are intersected,
        ``lb = max_j l_j``, ``ub = min_j u_j`` (where they cross, e.g. a joint already past its limit,
        both are set to their mean); the other limits fill their rows of ``A``, ``lower``, ``upper``.
        """
        st = self.state
        P, c = self.P, self.c
        if self._matrix_tasks:
            if self._first_task_out:
                self._matrix_tasks[0].compute_qp_objective(st, out=(P, c))
            else:
                H, g = self._matrix_tasks[0].compute_qp_objective(st)
                P[:] = H
                c[:] = g
            for task in self._matrix_tasks[1:]:
                H, g = task.compute_qp_objective(st)
                P += H
                c += g
        else:
            P[:] = 0.0
            c[:] = 0.0
        diag = 0.0
        for task in self._scalar_tasks:
            H, g = task.compute_qp_objective(st)
            diag += H
            if not (isinstance(g, float) and g == 0.0):
                c += g
        self._diag += diag
        lb, ub = self.lb, self.ub
        if self._box:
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
        else:
            lb[:] = -INF
            ub[:] = INF
        for lim, sl, out in zip(self._rows, self._slices, self._row_out, strict=True):
            if out is None:
                A, lo, hi = lim.compute_bounds(st)
                self.lower[sl] = lo
                self.upper[sl] = hi
            else:
                A, _, _ = lim.compute_bounds(st, out=out)
            if self._single_row_limit:
                self.A = A                    # the limit's matrix itself (no copy; read-only use)
            else:
                self.A[sl] = A

    def problem(self) -> qpsolvers.Problem:
        """The QP of the current state as a :class:`qpsolvers.Problem` (call :meth:`build` first)."""
        return to_problem(self.P, self.c, self.A, self.l, self.u)

    # ------------------------------------------------------------------ solving
    def solve(self) -> tuple[np.ndarray, SolveStatus, float]:
        """Solve the built QP with the fallbacks of the module docstring: ``(q̇, status, solve seconds)``."""
        t0 = time.perf_counter()
        x = self.backend.solve(self.P, self.c, self.A, self.l, self.u)
        if x is not None:
            # The box rows (joint velocity and position limits) hold only to the solver's tolerance
            # (OSQP: ~1e-6 rad past a joint limit); clipping onto the box makes them exact.
            np.maximum(x, self.lb, out=x)                   # x is the back end's fresh array
            np.minimum(x, self.ub, out=x)
            return x, SolveStatus.SOLVED, time.perf_counter() - t0
        if self._soft.any():
            lower, upper = self.l.copy(), self.u.copy()
            lower[self._soft] = -INF
            upper[self._soft] = INF
            x = self.backend.solve(self.P, self.c, self.A, lower, upper)
            if x is not None:
                n = self._zero.size
                return np.clip(x, lower[:n], upper[:n]), SolveStatus.RELAXED_FOV, time.perf_counter() - t0
        return self._zero.copy(), SolveStatus.STOPPED, time.perf_counter() - t0

    def step(self, q: np.ndarray, s_px: np.ndarray | None, s_star_px: np.ndarray,
             s_star_dot_px_s: np.ndarray | None = None) -> ControlOutput:
        """One control step: features and Jacobian at ``q``, QP build and solve.

        Parameters
        ----------
        q:
            Arm configuration (nq,).
        s_px:
            Measured features (2n,), or ``None`` to use the model projection at ``q``.
        s_star_px, s_star_dot_px_s:
            Desired features and rate (2n,); a ``None`` rate means zero (no feed-forward).

        A point behind the camera (Jacobian undefined) gives the ``stopped`` command, not an exception.
        """
        t0 = time.perf_counter()
        try:
            q = np.asarray(q, dtype=float)
            self.set_state(q, s_px, s_star_px, s_star_dot_px_s)
        except FeatureVisibilityError:              # a point behind the camera: stop safely
            return ControlOutput(self._zero.copy(), SolveStatus.STOPPED, time.perf_counter() - t0, 0.0)
        self.build()
        x, status, solve_s = self.solve()
        return ControlOutput(x, status, time.perf_counter() - t0, solve_s)
