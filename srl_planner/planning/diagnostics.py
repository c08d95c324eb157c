"""Infeasibility diagnostics: the smallest relaxation of each limit, as :class:`Violation` objects.

The relaxed problem (built by :mod:`.ocp`) adds one non-negative slack per
limit family and joint, valid over the whole horizon::

    |tau_j| <= tau_max_j + s_tau_j,   lower_j - s_range_j <= q_j <= upper_j + s_range_j,
    |v_j| <= v_max_j + s_vel_j,        |contact residual| <= s_reach,

and minimises ``sum(s / scale)`` with an exact-penalty weight over the plan's
own objective, so a slack is zero unless its limit must give way, and then it
is the smallest peak relaxation (L1-weighted across families). Each non-zero
slack becomes one violation: the limit, the joint, the value the task needs
at its worst knot, the bound, and the time. The reach slack is charged per
millimetre so it is used only when no posture reaches the wall point.

The friction cone of sticking contact involves only prescribed forces in the
planner's model (:mod:`.problem`), so :func:`friction_violation` checks it
directly on the grid.
"""

from __future__ import annotations

import numpy as np

from ..feasibility import Limit, Violation
from ..model.arm import JOINT_NAMES, Arm
from .trajectory import Trajectory

__all__ = [
    "SLACK_SIZE",
    "slack_scales",
    "SLACK_RELATIVE_TOLERANCE",
    "REACH_SLACK_SCALE_M",
    "relaxation_violations",
    "friction_violation",
]

SLACK_SIZE = 7  # slacks: torque (2), range (2), velocity (2), reach (1)
REACH_SLACK_SCALE_M = 1e-3  # [m] the reach slack is charged per millimetre: the last resort
SLACK_RELATIVE_TOLERANCE = 1e-5  # a relaxation below this fraction of its bound counts as none
REACH_SLACK_TOLERANCE_M = 1e-7  # [m]


def slack_scales(torque_bound: np.ndarray, velocity_limit: np.ndarray) -> np.ndarray:
    """Normalising scales of the 7 slacks: torque bound [N·m], 1 rad, velocity limit [rad/s], 1 mm."""
    return np.concatenate([torque_bound, [1.0, 1.0], velocity_limit, [REACH_SLACK_SCALE_M]])


def relaxation_violations(
    arm: Arm,
    traj: Trajectory,
    slack: np.ndarray,
    torque_bound: np.ndarray,
    torque_limits: tuple[Limit, Limit],
    contact_mask: np.ndarray,
    contact_targets: np.ndarray,
) -> list[Violation]:
    """Violations of the relaxed solution ``traj`` with slacks ``slack`` (7,).

    Args:
        arm: the arm (ranges, velocity limits, workspace annulus).
        traj: the relaxed solve's trajectory.
        slack: the optimal slacks (torque, range, velocity per joint, then reach).
        torque_bound: (2,) torque bound used [N·m].
        torque_limits: the limit name of each joint's torque bound (``joint_torque`` or the actuator's).
        contact_mask: (N, 2) which end-effector coordinates are pinned at each knot.
        contact_targets: (N, 2) wall point (forward, up) in the world [m] at each knot.

    """
    out = []
    for j, name in enumerate(JOINT_NAMES):
        if slack[j] > SLACK_RELATIVE_TOLERANCE * torque_bound[j]:
            k = int(np.argmax(np.abs(traj.tau[:, j])))
            value = float(abs(traj.tau[k, j]))
            out.append(Violation(torque_limits[j], name, value, float(torque_bound[j]), float(traj.t[k]), "N·m"))
    for j, name in enumerate(JOINT_NAMES):
        if slack[2 + j] > SLACK_RELATIVE_TOLERANCE:
            above = traj.q[:, j] - arm.upper[j]
            below = arm.lower[j] - traj.q[:, j]
            if above.max() >= below.max():
                k, bound = int(np.argmax(above)), arm.upper[j]
            else:
                k, bound = int(np.argmax(below)), arm.lower[j]
            out.append(Violation(Limit.JOINT_RANGE, name, float(traj.q[k, j]), float(bound), float(traj.t[k]), "rad"))
    for j, name in enumerate(JOINT_NAMES):
        vmax = float(arm.velocity_limit[j])
        if slack[4 + j] > SLACK_RELATIVE_TOLERANCE * vmax:
            k = int(np.argmax(np.abs(traj.v[:, j])))
            out.append(Violation(Limit.JOINT_VELOCITY, name, float(abs(traj.v[k, j])), vmax, float(traj.t[k]), "rad/s"))
    if slack[6] > REACH_SLACK_TOLERANCE_M:
        # The wall point relative to the (swaying) mount, against the workspace annulus.
        rel = contact_targets - traj.mount_offset
        rows = np.flatnonzero(np.asarray(contact_mask).any(axis=1))
        r = np.hypot(rel[rows, 0], rel[rows, 1])
        inner, outer = arm.reach_m
        i = int(np.argmax(np.maximum(r - outer, inner - r)))
        bound = outer if r[i] > outer else inner
        out.append(Violation(Limit.REACH, "contact", float(r[i]), float(bound), float(traj.t[rows[i]]), "m"))
    return out


def friction_violation(t: np.ndarray, force_on_env: np.ndarray, sticking: np.ndarray, friction: float):
    """Worst breach of the sticking friction cone ``f_up <= friction * f_normal``, or ``None``.

    Args:
        t: (N,) knot times [s].
        force_on_env: (N, 2) (normal, tangential) force on the environment [N].
        sticking: (N,) which knots stick to the wall.
        friction: Coulomb coefficient of the contact.

    Returns:
        a :class:`Violation` (value: tangential force needed [N], bound: ``friction * F_n`` [N]) or ``None``.

    """
    excess = np.where(sticking, np.abs(force_on_env[:, 1]) - friction * force_on_env[:, 0], -np.inf)
    k = int(np.argmax(excess))
    if not excess[k] > 1e-12:
        return None
    return Violation(
        Limit.FRICTION,
        "contact",
        float(abs(force_on_env[k, 1])),
        float(friction * force_on_env[k, 0]),
        float(t[k]),
        "N",
    )
