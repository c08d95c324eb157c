"""OSQP backend of the per-tick allocation, checked against the exact solution every tick.

Kept as a tested alternative solver (``Backend.OSQP``): the production paths (the pipeline's
batch, the per-tick :class:`~srl_planner.actuation.allocation.Allocator`) use the exact solver;
this backend is the independent cross-check of it (``tests/test_allocation.py``) and the
template for allocations the closed form cannot handle (more joints, other constraints).
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SolverError
from .closed_form import closed_form_tick, coupled_forces
from .problem import ACTIVE_TOL, AllocationProblem, Backend, Method

__all__ = ["OsqpTick", "TickSolver"]

_TORQUE_WEIGHT = 1e4  # W of the soft torque equality [1/(N·m)²], objective in units of 4 F_max kappa
_FORCE_REGULARISER = 1.0  # strictly convex term on the scaled forces (does not move the optimum)
_OSQP_EPS = 1e-5  # OSQP tolerance: it only has to find the active set, the exact step does the rest
_OSQP_AGREEMENT_N = 1e-6  # an OSQP tick is accepted when within this of the exact forces [N]
_FEASIBLE_TOL = 1e-9  # refined solutions must satisfy every constraint to this fraction of F_max


class OsqpTick:
    """OSQP set up once for the tick problem; only the bounds change between ticks.

    Variables ``x = [F / F_max (4), e (2)]``, ``e = B F - tau`` [N·m]; objective
    ``W/2 |e|² + 1/4 sum(F/F_max) + eps/2 |F/F_max|²`` (total clutch torque in
    units of ``4 kappa F_max``); rows: torque (``=tau``), 4 bounds, motor
    budget (``<= 1``), 2 co-contraction sums.
    """

    def __init__(self, problem: AllocationProblem):
        import osqp
        import scipy.sparse as sparse

        self.problem = problem
        fs = problem.f_max
        B = problem.chain.B
        P = sparse.diags([_FORCE_REGULARISER] * 4 + [_TORQUE_WEIGHT] * 2, format="csc")
        q = np.r_[np.full(4, 0.25), 0.0, 0.0]
        A = np.zeros((9, 6))
        A[0:2, 0:4] = B * fs
        A[0:2, 4:6] = -np.eye(2)
        A[2:6, 0:4] = np.eye(4)
        A[6, 0:4] = fs / problem.f_budget
        A[7, 0:2] = 1.0
        A[8, 2:4] = 1.0
        self._l = np.r_[0.0, 0.0, np.full(4, problem.f_min / fs), -np.inf, problem.sum_min / fs]
        self._u = np.r_[0.0, 0.0, np.ones(4), 1.0, np.inf, np.inf]
        self.solver = osqp.OSQP()
        self.solver.setup(
            P,
            q,
            sparse.csc_matrix(A),
            self._l.copy(),
            self._u.copy(),
            verbose=False,
            polishing=True,
            warm_starting=True,
            eps_abs=_OSQP_EPS,
            eps_rel=_OSQP_EPS,
            max_iter=500,
            polish_refine_iter=5,
        )
        # inequality form G F <= h of the same constraints, for the exact step
        self._G = np.vstack([-np.eye(4), np.eye(4), np.ones((1, 4)), -A[7:9, 0:4]])

    def solve(self, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, int]:
        """Solve one tick: forces [N] after the exact step, and OSQP's iterations.

        Raises:
            SolverError: OSQP returned no finite solution.

        """
        fs = self.problem.f_max
        self._l[0:2] = tau
        self._u[0:2] = tau
        self._l[2:6] = lo / fs
        self._u[2:6] = hi / fs
        self.solver.update(l=self._l, u=self._u)
        result = self.solver.solve(raise_error=False)
        if result.x is None or not np.all(np.isfinite(result.x)):
            raise SolverError(f"OSQP returned no solution for tau = {tau.tolist()} N·m (status {result.info.status})")
        force = np.asarray(result.x[:4]) * fs
        return self._exact_step(force, tau, lo, hi), int(result.info.iter)

    def _exact_step(self, force: np.ndarray, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``min |B F - tau|²`` with OSQP's active constraints as equalities, if that pins ``F`` and is feasible.

        Returns OSQP's forces unchanged when the active set does not determine
        ``F`` or the exact solution breaks a constraint or is worse.
        """
        p = self.problem
        B = p.chain.B
        h = np.r_[-lo, hi, p.f_budget, -p.sum_min]
        G = self._G
        scale = p.f_max
        rows: list[int] = []
        for i in np.flatnonzero(h - G @ force <= ACTIVE_TOL * scale):
            if np.linalg.matrix_rank(G[rows + [int(i)]]) == len(rows) + 1:  # drop rows implied by others
                rows.append(int(i))
        Ga, ha = G[rows], h[rows]
        m = Ga.shape[0]
        kkt = np.zeros((4 + m, 4 + m))
        kkt[:4, :4] = 2.0 * B.T @ B
        kkt[:4, 4:] = Ga.T
        kkt[4:, :4] = Ga
        rhs = np.r_[2.0 * B.T @ tau, ha]
        solution, _, rank, _ = np.linalg.lstsq(kkt, rhs, rcond=None)
        if rank < kkt.shape[0]:  # the active set does not pin F (or has redundant rows)
            return force
        exact = solution[:4]
        feasible = np.all(G @ exact <= h + _FEASIBLE_TOL * scale)
        better = np.linalg.norm(B @ exact - tau) <= np.linalg.norm(B @ force - tau) + 1e-9
        return np.clip(exact, lo, hi) if feasible and better else force


class TickSolver:
    """One tick's exact solution, and the OSQP backend checked against it."""

    def __init__(self, problem: AllocationProblem, backend: Backend):
        self.problem = problem
        self.backend = Backend(backend)
        self._osqp = OsqpTick(problem) if self.backend is Backend.OSQP else None

    def exact(self, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, Method]:
        """Exact forces [N] of one tick: the closed form, or the active sets when the budget binds."""
        p = self.problem
        force = closed_form_tick(
            (float(tau[0]), float(tau[1])), p.radius_tuple, lo.tolist(), hi.tolist(), p.sum_min_value
        )
        if sum(force) <= p.f_budget:
            return np.array(force), Method.CLOSED_FORM
        return coupled_forces(tau, p.radius, lo, hi, p.sum_min, p.f_budget), Method.ACTIVE_SET

    def solve(self, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, Method, int, bool]:
        """Solve one tick: forces [N], method, OSQP iterations, whether the budget couples the joints."""
        exact, method = self.exact(tau, lo, hi)
        coupled = method is Method.ACTIVE_SET
        if self._osqp is None:
            return exact, method, 0, coupled
        force, iterations = self._osqp.solve(tau, lo, hi)
        if np.max(np.abs(force - exact)) <= _OSQP_AGREEMENT_N:
            return force, Method.OSQP, iterations, coupled
        return exact, method, iterations, coupled
