"""Verdicts proven before anything is built: the wall, the workspace, the free transits' speed.

Each screen states a necessary condition of every plan; when it fails, no motion can do the
task, and the verdict needs no solver (milliseconds instead of a relaxed solve of seconds):

1. The links out of the wall (:func:`.clearance.wall_verdict`).
2. The workspace: the end-effector reaches a pinned wall point only if the point, seen from the
   (swaying) mount, lies in the arm's annulus ``[|l1 - l2|, l1 + l2]``. The violation: the
   distance needed, the annulus bound and the time (the same numbers the relaxed diagnosis gave).
3. The joint ranges: a pinned contact knot where neither elbow branch's posture is within them.
4. The joints' speed on each free transit (a reach from rest to the first contact, a release's
   return from the last contact to rest): by the mean value theorem some instant of the
   transit moves joint ``j`` at least at ``|q_end - q_start| / T`` (the postures at its two
   ends: the rest, and a contact posture within the ranges at its contact knot). When that
   mean exceeds the joint's limit on every such branch, the task is infeasible; the violation's value
   is that mean, a lower bound (the peak of any motion is higher: it starts and ends nearly at
   rest), over the transit's time span.

Not a screen but a shortcut (:func:`static_overload`): where the static torque of every in-range
contact posture exceeds the torque bound by :data:`STATIC_OVERLOAD_FACTOR`, the planner skips its
primary solve (which could only fail, after its longest run) for the relaxed diagnosis, which
names the limits, and whose solution is the plan should it need no relaxation after all.

A screen that cannot decide (no branch within range, a sliding contact whose posture is not
pinned) returns ``None`` and the planner's relaxed diagnosis speaks instead.
"""

from __future__ import annotations

import numpy as np

from ..core.limits import Limit, Violation
from ..model.arm import JOINT_NAMES, RANGE_TOLERANCE_RAD, Arm
from ..model.statics import jacobian_batch
from .clearance import ContactPostures, transits, wall_verdict
from .config import KnotValues, TranscriptionConfig
from .diagnostics import outside_annulus

Found = tuple[tuple[Violation, ...], tuple[str, ...]]  # a screen's violations and notes

__all__ = [
    "screen_verdict", "reach_verdict", "range_verdict", "speed_verdict", "static_overload", "STATIC_OVERLOAD_FACTOR",
]  # fmt: skip


def reach_verdict(arm: Arm, knots: KnotValues) -> Found | None:
    """The workspace screen (2.): the wall point farthest outside the annulus, or ``None``."""
    rows, r, outside = outside_annulus(arm, knots)
    if rows.size == 0 or not np.max(outside) > 0.0:
        return None
    i = int(np.argmax(outside))
    inner, outer = arm.reach_m
    bound = outer if r[i] > outer else inner
    t = float(knots.t[rows[i]])
    side = "beyond the arm's reach" if r[i] > outer else "inside the arm's inner reach"
    note = (
        f"the wall point is {r[i]:.4f} m from the shoulder at t = {t:.2f} s, {side} "
        f"(the annulus {inner:.4f}-{outer:.4f} m): no posture touches it"
    )
    return (Violation(Limit.REACH, "contact", float(r[i]), float(bound), t, "m"),), (note,)


def range_verdict(arm: Arm, knots: KnotValues, postures: ContactPostures) -> Found | None:
    """The joint-range screen: pinned contact knots where neither elbow branch is within range, or ``None``.

    Per such knot the branch nearer its ranges (least total excess) is the one named; per joint the
    violation is its worst angle past a stop over those knots (value: the angle, bound: the stop).
    """
    if postures.q is None:
        return None  # outside the annulus: the workspace screen's verdict
    lower, upper = np.asarray(arm.lower), np.asarray(arm.upper)
    worst: dict[int, tuple[float, float, float, float]] = {}  # joint -> (excess, angle, bound, t)
    for i, k in enumerate(postures.pinned):
        if postures.in_range[:, i].any():
            continue
        q = min(postures.q[:, i], key=lambda q: float(np.sum(np.maximum(np.maximum(q - upper, lower - q), 0))))
        for j in range(2):
            excess = max(q[j] - upper[j], lower[j] - q[j])
            if excess > RANGE_TOLERANCE_RAD and excess > worst.get(j, (-1.0,))[0]:
                worst[j] = (excess, float(q[j]), float(upper[j] if q[j] > upper[j] else lower[j]), float(knots.t[k]))
    if not worst:
        return None
    violations = tuple(
        Violation(Limit.JOINT_RANGE, JOINT_NAMES[j], angle, bound, t, "rad")
        for j, (_, angle, bound, t) in sorted(worst.items())
    )
    return violations, ("on the contact point neither elbow branch is within the joint ranges",)


def speed_verdict(
    arm: Arm, config: TranscriptionConfig, knots: KnotValues, q_rest: np.ndarray, postures: ContactPostures
) -> Found | None:
    """The transit-speed screen (3.): the transits too fast on every in-range elbow branch, or ``None``.

    Each transit is judged on its own (the branch at its contact end, within range there), so a task
    whose contacts are separated by free motion is judged soundly too.
    """
    if postures.q is None:
        return None  # outside the annulus: the workspace screen's verdict
    v_max = np.asarray(arm.velocity_limit, dtype=float)
    worst: dict[int, tuple[float, float, float, float]] = {}  # joint -> (ratio, mean, t0, t1)
    for start, stop, to_contact in transits(config):
        i = postures.index(stop if to_contact else start)
        if i is None:
            continue  # the transit meets an unpinned contact (a sliding stroke): its posture is not known
        t0, t1 = float(knots.t[start]), float(knots.t[stop])
        means = [np.abs(postures.q[b, i] - np.asarray(q_rest)) / (t1 - t0) for b in (0, 1) if postures.in_range[b, i]]
        if not means or any(np.all(m <= v_max) for m in means):
            continue  # no branch within range here (the ranges' verdict), or a branch fast enough
        best = min(means, key=lambda m: float(np.max(m / v_max)))
        for j in np.flatnonzero(best > v_max):
            if best[j] / v_max[j] > worst.get(int(j), (0.0,))[0]:
                worst[int(j)] = (float(best[j] / v_max[j]), float(best[j]), t0, t1)
    if not worst:
        return None
    violations, notes = [], []
    for j, (_, mean, t0, t1) in sorted(worst.items()):
        name = JOINT_NAMES[j]
        violations.append(
            Violation(Limit.JOINT_VELOCITY, name, mean, float(v_max[j]), None, "rad/s", time_span_s=(t0, t1))
        )
        notes.append(
            f"the {name} must turn {mean * (t1 - t0):.3f} rad between the rest and the contact posture in"
            f" {t1 - t0:.3f} s (t = {t0:.3f}-{t1:.3f} s): {mean:.3f} rad/s on average against its"
            f" {v_max[j]:.3g} rad/s limit, so every motion is faster still at some instant"
        )
    notes.append("the other limits were not examined: no motion of these transits is fast enough")
    return tuple(violations), tuple(notes)


STATIC_OVERLOAD_FACTOR = 1.1
"""How far the torque of holding the contact posture must exceed the bound, on every in-range branch, for
the primary solve to be skipped (an assumption; a shortcut, not a proof: the relaxed solve that runs
instead returns the plan when it needs no slack)."""


def _holding_torques(arm: Arm, q: np.ndarray, knots: KnotValues, rows: np.ndarray) -> np.ndarray:
    """(K, 2) joint torques [N·m] holding the end-effector still on the wall point while the mount moves.

    Inverse dynamics at the contact postures ``q`` with the joint velocity and acceleration that cancel
    the mount's (``J v = -m'``, ``J a = -m'' - J' v``), the wall force and the mount's acceleration
    (Pinocchio's RNEA, :func:`~srl_planner.model.dynamics.rnea_with_base_acceleration`).
    """
    from ..model.dynamics import rnea_with_base_acceleration

    J = jacobian_batch(arm, q)
    v = np.linalg.solve(J, -knots.mount_velocity[rows][..., None])[..., 0]
    eps = 1e-7  # [s] J' v by a forward difference of J along v
    jdot_v = np.einsum("kij,kj->ki", (jacobian_batch(arm, q + eps * v) - J) / eps, v)
    a = np.linalg.solve(J, (-knots.mount_acceleration[rows] - jdot_v)[..., None])[..., 0]
    return np.array([
        rnea_with_base_acceleration(arm, q[i], v[i], a[i], knots.force_on_env[k], knots.mount_acceleration[k])
        for i, k in enumerate(rows)
    ])  # fmt: skip


def static_overload(arm: Arm, knots: KnotValues, torque_bound, postures: ContactPostures) -> str | None:
    """Why the primary solve is skipped (a note), or ``None``: see :data:`STATIC_OVERLOAD_FACTOR`."""
    loaded = np.abs(knots.force_on_env[postures.pinned]).sum(axis=1) > 0.0
    if not loaded.any() or postures.q is None:
        return None
    rows = postures.pinned[loaded]
    bound = np.asarray(torque_bound, dtype=float)
    ratios = []
    for b in (0, 1):
        q = postures.q[b, loaded]
        if not postures.in_range[b, loaded].all():
            continue
        if np.min(np.abs(np.linalg.det(jacobian_batch(arm, q)))) < 1e-6:
            return None  # at the annulus' edge the holding motion is not determined
        ratios.append(float(np.max(np.abs(_holding_torques(arm, q, knots, rows)) / bound)))
    if not ratios or min(ratios) <= STATIC_OVERLOAD_FACTOR:
        return None
    return (
        f"holding the contact posture takes {min(ratios):.2f} times the torque bound: the relaxed"
        " diagnosis ran without the primary solve"
    )


def screen_verdict(
    arm: Arm, config: TranscriptionConfig, knots: KnotValues, wall_forward_m: float, q_rest: np.ndarray,
    postures: ContactPostures,
) -> tuple[str, tuple[Violation, ...], tuple[str, ...]] | None:  # fmt: skip
    """(screen name, violations, notes) of the first screen that proves the task infeasible, or ``None``.

    ``postures``: :func:`.clearance.contact_postures` of ``knots``, computed once for every screen.
    """
    for name, verdict in (
        ("wall", lambda: wall_verdict(arm, config, knots, wall_forward_m, q_rest, postures)),
        ("workspace", lambda: reach_verdict(arm, knots)),
        ("joint_range", lambda: range_verdict(arm, knots, postures)),
        ("transit_speed", lambda: speed_verdict(arm, config, knots, q_rest, postures)),
    ):
        found = verdict()
        if found is not None:
            return (name, *found)
    return None
