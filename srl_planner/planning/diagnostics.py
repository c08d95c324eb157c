"""Infeasibility diagnostics: the smallest relaxation of each limit, as :class:`Violation` objects.

The relaxed problem (:mod:`.transcription` with ``relaxed=True``) adds one
non-negative slack per limit family and joint (:data:`.layout.SLACKS`), valid
over the whole horizon::

    |tau_j| <= tau_max_j + s_tau_j,   lower_j - s_range_j <= q_j <= upper_j + s_range_j,
    |v_j| <= v_max_j + s_vel_j,        |contact residual| <= s_reach,
    link point forward - wall <= s_wall (every knot and inside every interval),

and minimises ``sum(s / scale)`` with an exact-penalty weight over the plan's
own objective, so a slack is zero unless its limit must give way, and then it
is the smallest peak relaxation (L1-weighted across families). Each non-zero
slack becomes one violation: the limit, the joint, the value the task needs
at its worst knot, the bound, and the time; but only where the relaxed motion
itself breaks that limit (its row of the limit table, :func:`~srl_planner.core.limits.trajectory_limit_table`).
The velocity rows bound each interval's velocity by its middle Bernstein point, which on a coarse grid
lies far beyond the velocity the motion reaches: a slack that widens only such rows is no violation,
and the diagnosis says so in a note. The reach and wall slacks are
charged per millimetre so they are used only when nothing else helps; the
reach slack is allowed at all only when a wall point lies outside the
workspace annulus (:func:`reach_slack_allowed`): inside it, missing the
contact is never the answer, and a large force shows as the torque or range
it needs (the reach violation is a geometric fact, not a trade-off).

The friction cone of sticking contact involves only prescribed forces in the
planner's model (:mod:`.problem`), so :func:`friction_violation` checks it
directly on the grid.
"""

from __future__ import annotations

import numpy as np

from ..core.limits import Limit, Violation, trajectory_limit_table
from ..model.arm import JOINT_NAMES, Arm
from .config import KnotValues
from .layout import SLACKS
from .trajectory import Trajectory
from .verify import link_depths, link_points, wall_collision

__all__ = [
    "SLACK_RELATIVE_TOLERANCE",
    "SKIP_START_FACTOR",
    "relaxation_violations",
    "friction_violation",
    "reach_slack_allowed",
    "feasible_slacks",
    "outside_annulus",
]

SKIP_START_FACTOR = 100.0
"""The relaxed diagnosis solves its starts (the guess and each elbow branch) from the least relaxed
one up, and skips a start whose relaxed objective is above this factor times the best solution
found (an assumption: on the task library the other branch's start is 700-1000 times the best
solution and ends 4,000-40,000 times above it, at 6-8 s of solver time per skipped solve)."""


SLACK_RELATIVE_TOLERANCE = 1e-5  # a relaxation below this fraction of its bound counts as none
REACH_SLACK_TOLERANCE_M = 1e-7  # [m]
WALL_SLACK_TOLERANCE_M = 1e-6  # [m]


def outside_annulus(arm: Arm, knots: KnotValues) -> np.ndarray:
    """Per pinned knot: how far its wall point (relative to the mount) lies outside the annulus [m].

    Pinned: both coordinates held (a sliding knot holds only the forward one; its stored target
    height is the stroke's start, not where it slides).
    """
    rows = np.flatnonzero(knots.contact_mask.all(axis=1))
    rel = knots.target[rows] - knots.mount[rows]
    r = np.hypot(rel[:, 0], rel[:, 1])
    inner, outer = arm.reach_m
    return rows, r, np.maximum(r - outer, inner - r)


def reach_slack_allowed(arm: Arm, knots: KnotValues) -> bool:
    """Whether some wall point lies outside the workspace annulus (only then may the contact be missed)."""
    rows, _, outside = outside_annulus(arm, knots)
    return bool(rows.size and np.max(outside) > 0.0)


def feasible_slacks(
    arm: Arm, traj: Trajectory, jerk: np.ndarray, knots: KnotValues, free_interval: np.ndarray, torque_bound,
    wall_forward_m: float,
):  # fmt: skip
    """Slacks that make the trajectory ``traj`` (its intervals' ``jerk``) feasible for the relaxed problem.

    The wall slack covers the deepest point of the dense check (:func:`.verify.link_depths`), which
    samples every interval more finely than the relaxed problem's rows.
    """
    need = np.concatenate(
        [
            np.max(np.abs(traj.tau), axis=0) - torque_bound,
            np.max(np.maximum(traj.q - arm.upper, arm.lower - traj.q), axis=0),
            velocity_rows_peak(traj) - arm.velocity_limit,
        ]
    )
    mask = knots.contact_mask
    ee = link_points(arm, traj.q)[:, 1] + traj.mount_offset
    reach = float(np.max(np.abs(ee - knots.target)[mask])) if mask.any() else 0.0
    depth = float(np.max(link_depths(arm, traj, jerk, knots, free_interval, wall_forward_m)[1]))
    slack = np.maximum(np.concatenate([need, [reach, depth]]), 0.0) * 1.01 + 1e-6
    return slack


def velocity_rows_peak(traj: Trajectory) -> np.ndarray:
    """(2,) largest ``|v|`` the velocity rows see: the knots and each interval's middle Bernstein point."""
    h = np.diff(traj.t)[:, None]
    middle = np.abs(traj.v[:-1] + h / 2 * traj.a[:-1]).max(axis=0, initial=0.0)
    return np.maximum(np.abs(traj.v).max(axis=0), middle)


def relaxation_violations(
    arm: Arm,
    traj: Trajectory,
    slack: np.ndarray,
    torque_bound: np.ndarray,
    torque_limits: tuple[Limit, Limit],
    knots: KnotValues,
    wall_forward_m: float,
    jerk: np.ndarray,
    free_interval: np.ndarray,
) -> tuple[list[Violation], list[str]]:
    """Violations of the relaxed solution ``traj`` with slacks ``slack`` (:data:`.layout.SLACKS`), and notes.

    A joint's torque, range or velocity slack is a violation only where ``traj`` breaks that limit
    (its row of the limit table, with the table's tolerance); a slack that widened only the rows
    (the velocity's conservative interval bound on a coarse grid) is a note instead.

    Args:
        arm: the arm (ranges, velocity limits, workspace annulus).
        traj: the relaxed solve's trajectory.
        slack: the optimal slacks (torque, range, velocity per joint, then reach, then wall).
        torque_bound: (2,) torque bound used [N·m].
        torque_limits: the limit name of each joint's torque bound (``joint_torque`` or the actuator's).
        knots: the knot values (wall targets, which coordinates are pinned, mount offsets).
        wall_forward_m: the wall plane [m].
        jerk: (N, 2) the relaxed solution's jerk per interval [rad/s³] (the dense wall check).
        free_interval: (N,) which intervals are free motion.

    """
    out: list[Violation] = []
    notes: list[str] = []
    table = {(row.limit, row.where): row for row in trajectory_limit_table(arm, traj, torque_bound, torque_limits)}

    def breaks(limit: Limit, name: str, widened: float, unit: str) -> bool:
        row = table[(limit, name)]
        if row.exceeded:
            return True
        why = ""
        if limit is Limit.JOINT_VELOCITY:
            h = float(np.max(np.diff(traj.t)))
            why = (
                f"; the rows bound the velocity inside each interval by its middle Bernstein point, conservative"
                f" by up to |jerk| h²/8 on intervals of up to {h:.3g} s (more knots per second tighten it)"
            )
        notes.append(
            f"the relaxed solve widened the {name} {limit.value} rows by {widened:.4g} {unit}, but the motion"
            f" stays within that limit ({row.peak:.4g} {unit} against {row.bound:.4g}): no violation{why}"
        )
        return False

    for j, name in enumerate(JOINT_NAMES):  # the torque and velocity rows are the violations' own figures
        if slack[j] > SLACK_RELATIVE_TOLERANCE * torque_bound[j] and breaks(torque_limits[j], name, slack[j], "N·m"):
            out.append(table[(torque_limits[j], name)].violation())
    for j, name in enumerate(JOINT_NAMES):
        if slack[2 + j] > SLACK_RELATIVE_TOLERANCE and breaks(Limit.JOINT_RANGE, name, slack[2 + j], "rad"):
            above = traj.q[:, j] - arm.upper[j]
            below = arm.lower[j] - traj.q[:, j]
            if above.max() >= below.max():
                k, bound = int(np.argmax(above)), arm.upper[j]
            else:
                k, bound = int(np.argmax(below)), arm.lower[j]
            out.append(Violation(Limit.JOINT_RANGE, name, float(traj.q[k, j]), float(bound), float(traj.t[k]), "rad"))
    for j, name in enumerate(JOINT_NAMES):
        vmax = float(arm.velocity_limit[j])
        if slack[4 + j] > SLACK_RELATIVE_TOLERANCE * vmax and breaks(Limit.JOINT_VELOCITY, name, slack[4 + j], "rad/s"):
            out.append(table[(Limit.JOINT_VELOCITY, name)].violation())
    rows, r, outside = outside_annulus(arm, knots)
    if slack[SLACKS.slice("reach")][0] > REACH_SLACK_TOLERANCE_M and rows.size and np.max(outside) > 0.0:
        # The wall point relative to the (swaying) mount, against the workspace annulus.
        i = int(np.argmax(outside))
        inner, outer = arm.reach_m
        bound = outer if r[i] > outer else inner
        out.append(Violation(Limit.REACH, "contact", float(r[i]), float(bound), float(traj.t[rows[i]]), "m"))
    if slack[SLACKS.slice("wall")][0] > WALL_SLACK_TOLERANCE_M:
        collision = wall_collision(arm, traj, jerk, knots, free_interval, wall_forward_m)
        if collision is not None:
            out.append(collision)
    return out, notes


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
