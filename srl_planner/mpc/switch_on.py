"""The controller's switch-on: the first window's QP solved before the loop engages, and its solution map.

At a run's first tick the QP has no previous solution to start from, and its data are far from
the plan's: the measured unplanned mount motion (a velocity and an acceleration the plan does
not have) is extrapolated over the horizon. Started from the plan with zero duals, OSQP needs
5-15 times the iterations of a warm-started re-solve there (measured on the panel task: median
275, up to 750, against 50), so that first solve is the slowest of a run.

:class:`SwitchOnStart` is made when the controller is set up, before its first tick (outside
the timed control ticks): it solves the QP of the first window with the plan as the measurement
(no deviation, the lines settled on the planned allocation, no disturbance) to convergence, from
the plan, and keeps the solution, its active inequality rows (non-zero duals, with their side)
and the factorised KKT matrix of the QP with those rows held as equalities. A QP whose active
set is fixed has a solution affine in ``(q, l, u)``: for the first tick's data (same window, so
the same ``P`` and ``A``: only the vectors change) :meth:`SwitchOnStart.predict` returns that
solution (one back-substitution), exact if the active set did not change and a close start for
OSQP when it did (on the panel task the first solve then takes 125-175 iterations). The
prediction is made inside the timed solve; the switch-on solve and factorisation are reported
on their own (:attr:`setup_time_s`).
"""

from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg

from .qp import QpLayout, QpValues

__all__ = ["SwitchOnStart"]

ACTIVE_DUAL = 1e-9  # |y| above which an inequality row counts as active (OSQP's duals of inactive rows are 0)


class SwitchOnStart:
    """The first window's QP at the plan, solved by ``solver`` (already set up with ``values``) from ``guess``.

    Args:
        solver: the controller's OSQP workspace, set up with ``values`` (it keeps the adapted step size).
        values: the scaled QP of the first window at the plan.
        guess: (n_var,) scaled start: the plan (the controller's plan guess).
        layout: the QP's index bookkeeping.
        start: grid index of the window's first knot.

    Attributes:
        solved: whether OSQP solved it (if not, :meth:`predict` returns ``None``).
        iterations: OSQP's iterations.
        setup_time_s: wall time [s] of the solve and the KKT factorisation.
    """

    def __init__(self, solver: osqp.OSQP, values: QpValues, guess: np.ndarray, layout: QpLayout, start: int):
        self.start = start
        began = time.perf_counter()
        solver.warm_start(x=guess, y=np.zeros(layout.n_row))
        result = solver.solve(raise_error=False)
        self.iterations = int(result.info.iter)
        self.solved = result.info.status_val == osqp.SolverStatus.OSQP_SOLVED and bool(np.all(np.isfinite(result.x)))
        self._factor = None
        if self.solved:
            self.x, self.y = np.array(result.x), np.array(result.y)
            self._factorise(values, layout)
        self.setup_time_s = time.perf_counter() - began

    def _factorise(self, values: QpValues, layout: QpLayout) -> None:
        equality = layout.rows("dynamics").ravel()
        inequality = np.setdiff1d(np.arange(layout.n_row), equality)
        active = inequality[np.abs(self.y[inequality]) > ACTIVE_DUAL]
        self._rows = np.r_[equality, active]
        self._upper = np.r_[np.zeros(equality.size, bool), self.y[active] > 0.0]  # which bound each row holds
        self._n_var, self._n_row = layout.n_var, layout.n_row
        P = values.P + sparse.triu(values.P, 1).T  # OSQP gets the upper triangle
        A = values.A[self._rows]
        kkt = sparse.bmat([[P, A.T], [A, None]], format="csc")
        try:
            self._factor = sparse_linalg.splu(kkt)
        except RuntimeError:  # a degenerate active set (dependent rows): no prediction, the plan start instead
            self._factor = None

    def predict(self, values: QpValues) -> tuple[np.ndarray, np.ndarray] | None:
        """Primal and dual start for ``values`` (the same window: same ``P`` and ``A``), or ``None`` if unavailable."""
        if self._factor is None:
            return None
        bound = np.where(self._upper, values.u[self._rows], values.l[self._rows])
        solution = self._factor.solve(np.r_[-values.q, bound])
        if not np.all(np.isfinite(solution)):
            return None
        y = np.zeros(self._n_row)
        y[self._rows] = solution[self._n_var :]
        return solution[: self._n_var], y
