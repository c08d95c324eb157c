"""``trajectory.csv``: the planned motion, forces and actuation of a plan, one row per knot.

Columns (units in the names, SI; joints ``shoulder``, ``elbow``; lines ``shoulder+``,
``shoulder-``, ``elbow+``, ``elbow-`` as in :data:`srl_planner.actuation.hydraulics.CYLINDERS`)::

    t_s, phase,
    q_<joint>_rad, v_<joint>_rad_s, a_<joint>_rad_s2, tau_<joint>_Nm,
    force_normal_N, force_tangential_up_N,          # force the end-effector exerts on the wall
    mount_forward_m, mount_up_m,                    # mount (pelvis) offset from its standing place
    pressure_<line>_Pa, clutch_torque_<line>_Nm, current_<line>_A   # the four-clutch allocation

Times are written to the microsecond (the knot times, without float noise); other
values with 9 significant digits. A plan without an allocation leaves the actuation
columns empty.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from ..actuation.hydraulics import CYLINDERS
from ..core.errors import InputError
from ..model import JOINT_NAMES

__all__ = ["trajectory_columns", "trajectory_csv"]


def trajectory_columns() -> list[str]:
    """The header of ``trajectory.csv``."""
    cols = ["t_s", "phase"]
    for quantity, unit in (("q", "rad"), ("v", "rad_s"), ("a", "rad_s2"), ("tau", "Nm")):
        cols += [f"{quantity}_{j}_{unit}" for j in JOINT_NAMES]
    cols += ["force_normal_N", "force_tangential_up_N", "mount_forward_m", "mount_up_m"]
    for quantity, unit in (("pressure", "Pa"), ("clutch_torque", "Nm"), ("current", "A")):
        cols += [f"{quantity}_{line}_{unit}" for line in CYLINDERS]
    return cols


def trajectory_csv(trajectory, allocation=None) -> str:
    """The CSV text of ``trajectory`` (a :class:`~srl_planner.planning.trajectory.Trajectory`).

    Args:
        trajectory: the planned (or relaxed) trajectory.
        allocation: its :class:`~srl_planner.actuation.allocation.BatchAllocation` (same knots), or ``None``.

    Raises:
        InputError: the allocation's times are not the trajectory's.
    """
    traj = trajectory
    n = len(traj)
    if allocation is not None:
        if np.shape(allocation.t_s) != (n,) or not np.allclose(allocation.t_s, traj.t, rtol=0.0, atol=1e-9):
            raise InputError("trajectory_csv: the allocation is not on the trajectory's knots")
        actuation = np.hstack([allocation.pressure_Pa, allocation.clutch_torque_Nm, allocation.current_A])
    else:
        actuation = None
    numeric = np.hstack([traj.q, traj.v, traj.a, traj.tau, traj.force_on_env, traj.mount_offset])
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(trajectory_columns())
    width = 3 * len(CYLINDERS)
    for k in range(n):
        row = [f"{traj.t[k]:.6f}", str(traj.phase[k])]
        row += [f"{x:.9g}" for x in numeric[k]]
        row += [f"{x:.9g}" for x in actuation[k]] if actuation is not None else [""] * width
        writer.writerow(row)
    return buf.getvalue()
