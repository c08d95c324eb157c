"""The MPC's quadratic program: one sparsity structure, values updated in place, solved by OSQP.

Decision vector (before scaling), ``N`` knots::

    z = [u_0 .. u_{N-1} (4 each) | s_1 .. s_N (S each) | e_1 .. e_N (1 each)]

``u_k`` the four clutch force commands [N] held over knot interval ``k`` (the inputs),
``s_k = (dx_k, [L_k], F_c,k)`` the arm's state deviation from the plan [rad, rad/s], for
compliant lines their differential stretches [m] and velocities [m/s], and the four clutch
forces after the lag [N] (:func:`~srl_planner.mpc.linearise.discretise`, ``S`` =
:func:`~srl_planner.mpc.linearise.state_size`: 16, or 8 for rigid or ideal lines, whose
``F_c`` reach the joints as ``tau = B F_c``, B from
:class:`~srl_planner.actuation.hydraulics.HydraulicChain`), ``e_k >= 0`` the friction-cone
slack [N]. Rows, each a group of ``N`` blocks:

=========  ======  ==========================================================================
group      rows    constraint
=========  ======  ==========================================================================
dynamics   S       ``s_{k+1} - Ad s_k - Bu u_k = Ed0 d_k + Ed1 (d_{k+1} - d_k) + c_k``
force      4       ``F_min <= u_k <= F_max`` (preload; pressure rating and clutch cap)
motor      1       ``sum(u_k) <= T_motor / kappa``
torque     2       ``|B u_k| <= tau_max`` (joint torque limits)
state      4       ``q_lo <= q*_k + dq_k <= q_hi``, ``|v*_k + dv_k| <= v_max``
cone       2       ``|F_t| - mu F_n <= e_k`` (friction cone, soft)
slack      1       ``e_k >= 0``
=========  ======  ==========================================================================

The limits are on the commands: ``F_c`` is a first-order lag of them, so at every instant it
is a convex combination of its start and the commands held since, and the same convex box,
budget and torque polytope hold for it (its start, the measured state, is inside them). The
lag's reachable set, a separate rate constraint when the forces themselves were the inputs,
is now the dynamics. The variables are scaled (forces by ``F_max``, angles by 1 mrad, rates
by 10 mrad/s, line stretches by 0.1 mm, line velocities by 1 mm/s) and each dynamics row by its
state's scale, so OSQP's tolerances mean the same thing on every block. Every matrix entry that
can ever be non-zero is stored, so a new window only changes the values (``update(Px=, Ax=)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse

__all__ = ["QpLayout", "QpValues", "SparseTemplate"]

FORCE_SCALE_NOTE = "forces scaled by F_max"
ANGLE_SCALE_RAD = 1e-3
RATE_SCALE_RAD_S = 1e-2
SLACK_SCALE_N = 1.0
STRETCH_SCALE_M = 1e-4
LINE_VELOCITY_SCALE_M_S = 1e-3
ROW_GROUPS = ("dynamics", "force", "motor", "torque", "state", "cone", "slack")
ROWS_PER_KNOT = {"force": 4, "motor": 1, "torque": 2, "state": 4, "cone": 2, "slack": 1}  # dynamics: the state size


class SparseTemplate:
    """A sparse matrix of fixed pattern built from blocks; values are refilled in one pass.

    Add blocks with :meth:`add` (index arrays of any shape, one entry each); :meth:`freeze`
    fixes the CSC pattern; :meth:`csc_data` maps a flat vector of block values (in the
    order the blocks were added) to OSQP's CSC data. The pattern has no duplicates.
    """

    def __init__(self, shape: tuple[int, int]):
        self.shape = shape
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self.sizes: list[int] = []

    def add(self, rows: np.ndarray, cols: np.ndarray) -> int:
        """Register one block (``rows``, ``cols`` broadcast to one shape); returns its index."""
        rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
        self._rows.append(rows.ravel())
        self._cols.append(cols.ravel())
        self.sizes.append(rows.size)
        return len(self.sizes) - 1

    def freeze(self) -> None:
        """Fix the CSC pattern of the blocks added so far."""
        self.rows = np.concatenate(self._rows)
        self.cols = np.concatenate(self._cols)
        ids = np.arange(1, self.rows.size + 1, dtype=float)
        pattern = sparse.csc_matrix((ids, (self.rows, self.cols)), shape=self.shape)
        if pattern.nnz != self.rows.size:
            raise RuntimeError("SparseTemplate: two blocks share an entry")
        pattern.sort_indices()
        self.permutation = pattern.data.astype(int) - 1
        self.indices = pattern.indices.copy()
        self.indptr = pattern.indptr.copy()

    def csc_data(self, values: np.ndarray) -> np.ndarray:
        """OSQP's CSC data of block values given in the order the blocks were added."""
        return values[self.permutation]

    def matrix(self, values: np.ndarray) -> sparse.csc_matrix:
        """The CSC matrix of block values."""
        return sparse.csc_matrix((self.csc_data(values), self.indices, self.indptr), shape=self.shape)


@dataclass(frozen=True)
class QpValues:
    """One instance of the QP in scaled variables: ``min 1/2 z'Pz + q'z  s.t.  l <= A z <= u``."""

    P: sparse.csc_matrix
    q: np.ndarray
    A: sparse.csc_matrix
    l: np.ndarray  # noqa: E741 (OSQP's name)
    u: np.ndarray


class QpLayout:
    """Index bookkeeping of the QP for ``knots`` knots and ``state_size`` states a knot (8 or 16; module docstring)."""

    def __init__(self, knots: int, force_scale_N: float, state_size: int = 8):
        if state_size not in (8, 16):
            raise ValueError(f"state_size = {state_size!r} must be 8 or 16")
        N, S = knots, state_size
        self.knots = N
        self.state_size = S
        self.rows_per_knot = {"dynamics": S, **ROWS_PER_KNOT}
        self.n_force = 4 * N
        self.n_state = S * N
        self.n_var = (4 + S + 1) * N
        self.force_cols = np.arange(4 * N).reshape(N, 4)
        self.state_cols = 4 * N + np.arange(S * N).reshape(N, S)
        self.slack_cols = (4 + S) * N + np.arange(N)
        angles_rates = [ANGLE_SCALE_RAD, ANGLE_SCALE_RAD, RATE_SCALE_RAD_S, RATE_SCALE_RAD_S]
        line = [STRETCH_SCALE_M] * 4 + [LINE_VELOCITY_SCALE_M_S] * 4 if S == 16 else []
        self.scale = np.concatenate(
            [
                np.full(4 * N, force_scale_N),
                np.tile(angles_rates + line + [force_scale_N] * 4, N),
                np.full(N, SLACK_SCALE_N),
            ]
        )
        self.row_start: dict[str, int] = {}
        start = 0
        for group in ROW_GROUPS:
            self.row_start[group] = start
            start += self.rows_per_knot[group] * N
        self.n_row = start

    def rows(self, group: str) -> np.ndarray:
        """(N, r) row indices of a group."""
        r = self.rows_per_knot[group]
        return self.row_start[group] + np.arange(r * self.knots).reshape(self.knots, r)

    def shift_variables(self, z: np.ndarray, steps: int) -> np.ndarray:
        """``z`` moved ``steps`` knots earlier per block, the last knot repeated (warm start)."""
        N, S = self.knots, self.state_size
        return self._shift(z, steps, [(0, 4), (4 * N, S), ((4 + S) * N, 1)])

    def shift_rows(self, y: np.ndarray, steps: int) -> np.ndarray:
        """Dual vector moved ``steps`` knots earlier per row group, the last knot repeated."""
        return self._shift(y, steps, [(self.row_start[g], self.rows_per_knot[g]) for g in ROW_GROUPS])

    def _shift(self, vector: np.ndarray, steps: int, blocks: list[tuple[int, int]]) -> np.ndarray:
        out = np.array(vector, dtype=float, copy=True)
        N = self.knots
        source = np.minimum(np.arange(N) + max(int(steps), 0), N - 1)
        for start, width in blocks:
            block = vector[start : start + width * N].reshape(N, width)
            out[start : start + width * N] = block[source].ravel()
        return out
