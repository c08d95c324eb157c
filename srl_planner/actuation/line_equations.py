"""The free-body equations of one actuation line in matrix form: their one home.

Paper Fig. 6 and Table 1 (``m1, m2, k1, k2, b1, b2``, the 10 ms clutch lag), every quantity
reflected to the slave cylinder's output: ``x1`` the clutch output and master piston, ``x2``
the fluid column, ``x3`` the output (the joint pulley on the arm, the bench's output), ``F_c``
the clutch force after the magnetic lag::

    m1 v1' = F_c - k1 (x1 - x2) - b1 v1
    m2 v2' = k1 (x1 - x2) - k2 (x2 - x3) - b2 v2
    tau_c F_c' = F_cmd - F_c

The forces depend only on the stretches ``e1 = x1 - x2``, ``e2 = x2 - x3`` and the velocities,
so the equations are written once, as :func:`force_balance` on the stretch coordinates
``STRETCH = (F_c, e1, e2, w1, w2)`` (``w1 = v1``, ``w2 = v2``), and both forms the code uses are
built from it with the definition of the stretches (:data:`TO_STRETCH`):

* :func:`stretch_matrix`, inputs ``(F_cmd, x3')``: the MPC's lines
  (:mod:`srl_planner.mpc.actuator`, :mod:`srl_planner.mpc.linearise`); the equations are linear
  and the same for every line, so they also hold for the difference of two lines;
* :func:`absolute_matrices`, states ``ABSOLUTE = (x1, x2, v1, v2, F_c)``, inputs ``(F_cmd, x3)``:
  the coupled plant's lines (:class:`srl_planner.simulation.plant.CoupledArm`) and the blocked
  bench line (:class:`srl_planner.actuation.line_model.LineModel`).

The signals: the master-side force ``k1 e1`` (the line pressure near the master cylinder times
the slave area) and the force on the output ``k2 e2`` (:func:`master_force_row`,
:func:`output_force_row`); held at a force ``F``, a line settles at ``e1 = F / k1``,
``e2 = F / k2``, ``w1 = w2 = x3'`` (:func:`settled_stretches_m`).
"""

from __future__ import annotations

import numpy as np

from ..core.params import LineParams

__all__ = [
    "ABSOLUTE",
    "STRETCH",
    "TO_STRETCH",
    "absolute_matrices",
    "force_balance",
    "master_force_row",
    "output_force_row",
    "settled_stretches_m",
    "stretch_matrix",
]

ABSOLUTE = ("x1", "x2", "v1", "v2", "F_c")
STRETCH = ("F_c", "e1", "e2", "w1", "w2")
TO_STRETCH = np.array(
    [  # x1  x2  v1  v2  F_c  x3
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],  # F_c
        [1.0, -1.0, 0.0, 0.0, 0.0, 0.0],  # e1 = x1 - x2
        [0.0, 1.0, 0.0, 0.0, 0.0, -1.0],  # e2 = x2 - x3
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],  # w1 = v1
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],  # w2 = v2
    ]
)
"""(5, 6): the stretch coordinates of ``(x1, x2, v1, v2, F_c, x3)``."""
TO_STRETCH.setflags(write=False)


def force_balance(line: LineParams) -> np.ndarray:
    """(2, 5): ``(v1', v2')`` [m/s²] per ``STRETCH`` state: the two masses' free-body equations."""
    m1, m2, k1, k2, b1, b2 = line.m1_kg, line.m2_kg, line.k1_N_m, line.k2_N_m, line.b1_Ns_m, line.b2_Ns_m
    return np.array(
        [  # F_c     e1        e2        w1        w2
            [1.0 / m1, -k1 / m1, 0.0, -b1 / m1, 0.0],  # m1 v1' = F_c - k1 e1 - b1 v1
            [0.0, k1 / m2, -k2 / m2, 0.0, -b2 / m2],  # m2 v2' = k1 e1 - k2 e2 - b2 v2
        ]
    )


def _lag_row(line: LineParams, states: tuple[str, ...], size: int) -> np.ndarray:
    """``F_c'`` per ``states`` then ``F_cmd`` (column ``len(states)``): ``tau_c F_c' = F_cmd - F_c``."""
    row = np.zeros(size)
    rate = 1.0 / line.clutch_time_constant_s
    row[states.index("F_c")], row[len(states)] = -rate, rate
    return row


def stretch_matrix(line: LineParams, *, lag: bool = False) -> np.ndarray:
    """(5, 7): ``d/dt STRETCH`` per ``[*STRETCH, F_cmd, x3']``; the clutch lag's row only with ``lag``."""
    A = np.zeros((5, 7))
    A[1, [3, 4]] = 1.0, -1.0  # e1' = w1 - w2
    A[2, [4, 6]] = 1.0, -1.0  # e2' = w2 - x3'
    A[3:5, :5] = force_balance(line)
    if lag:
        A[0] = _lag_row(line, STRETCH, 7)
    return A


def absolute_matrices(line: LineParams) -> tuple[np.ndarray, np.ndarray]:
    """``(A (5, 5), B (5, 2))``: ``d/dt ABSOLUTE = A s + B [F_cmd, x3]``, the clutch lag included."""
    A = np.zeros((5, 6))  # per [x1, x2, v1, v2, F_c, x3]
    A[0, 2] = A[1, 3] = 1.0  # x1' = v1, x2' = v2
    A[2:4] = force_balance(line) @ TO_STRETCH
    lag = _lag_row(line, ABSOLUTE, 6)  # per [*ABSOLUTE, F_cmd]
    A[4, :5] = lag[:5]
    B = np.zeros((5, 2))
    B[4, 0] = lag[5]
    B[:, 1] = A[:, 5]
    return A[:, :5], B


def master_force_row(line: LineParams) -> np.ndarray:
    """(5,): ``k1 e1`` [N] per ``STRETCH`` state (times ``TO_STRETCH``: per ``(x1, x2, v1, v2, F_c, x3)``)."""
    row = np.zeros(5)
    row[STRETCH.index("e1")] = line.k1_N_m
    return row


def output_force_row(line: LineParams) -> np.ndarray:
    """(5,): ``k2 e2`` [N], the line's force on its output, per ``STRETCH`` state."""
    row = np.zeros(5)
    row[STRETCH.index("e2")] = line.k2_N_m
    return row


def settled_stretches_m(line: LineParams, force_N) -> tuple[np.ndarray, np.ndarray]:
    """``(e1, e2)`` [m] of lines settled at ``force_N`` [N] (any shape): ``k1 e1 = k2 e2 = F``."""
    force = np.asarray(force_N, dtype=float)
    return force / line.k1_N_m, force / line.k2_N_m
