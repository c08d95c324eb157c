"""Verdicts proven before anything is built: the wall, the workspace, the free transits' speed.

Each screen states a necessary condition of every plan; when it fails, no motion can do the
task, and the verdict needs no solver (milliseconds instead of a relaxed solve of seconds):

1. The links out of the wall (:func:`.clearance.wall_verdict`).
2. The workspace: the end-effector reaches a pinned wall point only if the point, seen from the
   (swaying) mount, lies in the arm's annulus ``[|l1 - l2|, l1 + l2]``. The violation: the
   distance needed, the annulus bound and the time (the same numbers the relaxed diagnosis gave).
3. The joints' speed on each free transit (a reach from rest to the first contact, a release's
   return from the last contact to rest): by the mean value theorem some instant of the
   transit moves joint ``j`` at least at ``|q_end - q_start| / T`` (the postures at its two
   ends: the rest, and the contact posture of the elbow branch, which cannot change while the
   end-effector is on a wall point inside the annulus). When that mean exceeds the joint's
   limit on every branch within the joint ranges, the task is infeasible; the violation's value
   is that mean, a lower bound (the peak of any motion is higher: it starts and ends nearly at
   rest), over the transit's time span.

A screen that cannot decide (no branch within range, a sliding contact whose posture is not
pinned) returns ``None`` and the planner's relaxed diagnosis speaks instead.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ReachError
from ..core.limits import Limit, Violation
from ..model.arm import JOINT_NAMES, Arm
from .clearance import transits, wall_verdict
from .config import KnotValues, TranscriptionConfig
from .diagnostics import outside_annulus

__all__ = ["screen_verdict", "reach_verdict", "speed_verdict"]


def reach_verdict(arm: Arm, knots: KnotValues) -> tuple[tuple[Violation, ...], tuple[str, ...]] | None:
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


def speed_verdict(
    arm: Arm, config: TranscriptionConfig, knots: KnotValues, q_rest: np.ndarray
) -> tuple[tuple[Violation, ...], tuple[str, ...]] | None:
    """The transit-speed screen (3.): the joints too slow on every in-range elbow branch, or ``None``."""
    pinned = np.flatnonzero(knots.contact_mask.all(axis=1))
    trips = transits(config)
    if pinned.size == 0 or not trips:
        return None
    try:
        ik = [arm.inverse_kinematics(knots.target[k] - knots.mount[k]) for k in pinned]
    except ReachError:
        return None  # outside the annulus: the workspace screen's verdict
    at = {int(k): i for i, k in enumerate(pinned)}
    v_max = np.asarray(arm.velocity_limit, dtype=float)
    found = []
    for b in (0, 1):
        postures = np.array([sol[b].q for sol in ik])
        if not all(arm.in_range(q) for q in postures):
            continue
        need = []  # (ratio, joint, mean speed, start knot, stop knot) of every joint that cannot keep up
        for start, stop, to_contact in trips:
            end = stop if to_contact else start
            if end not in at:
                return None  # the transit meets an unpinned contact (a sliding stroke): cannot decide
            span = float(knots.t[stop] - knots.t[start])
            mean = np.abs(postures[at[end]] - np.asarray(q_rest)) / span
            need.extend((mean[j] / v_max[j], j, float(mean[j]), start, stop) for j in range(2) if mean[j] > v_max[j])
        if not need:
            return None  # this branch is fast enough on every transit (as far as the mean tells)
        found.append((max(n[0] for n in need), b, need))
    if not found:
        return None  # no branch within range: the ranges are the relaxed diagnosis's to name
    _, branch, need = min(found, key=lambda f: f[0])
    violations, notes = [], []
    for j in (0, 1):
        worst = max((n for n in need if n[1] == j), default=None, key=lambda n: n[0])
        if worst is None:
            continue
        _, _, mean, start, stop = worst
        t0, t1 = float(knots.t[start]), float(knots.t[stop])
        name = JOINT_NAMES[j]
        violations.append(
            Violation(Limit.JOINT_VELOCITY, name, mean, float(v_max[j]), None, "rad/s", time_span_s=(t0, t1))
        )
        notes.append(
            f"the {name} must turn {mean * (t1 - t0):.3f} rad between the rest and the contact posture in"
            f" {t1 - t0:.2f} s (t = {t0:.2f}-{t1:.2f} s): {mean:.3f} rad/s on average against its"
            f" {v_max[j]:.3g} rad/s limit, so every motion is faster still at some instant"
        )
    if len(found) == 1:
        notes.append("the other elbow branch is outside the joint ranges")
    notes.append("the other limits were not examined: no motion of these transits is fast enough")
    return tuple(violations), tuple(notes)


def screen_verdict(
    arm: Arm, config: TranscriptionConfig, knots: KnotValues, wall_forward_m: float, q_rest: np.ndarray
) -> tuple[str, tuple[Violation, ...], tuple[str, ...]] | None:
    """(screen name, violations, notes) of the first screen that proves the task infeasible, or ``None``."""
    for name, verdict in (
        ("wall", lambda: wall_verdict(arm, config, knots, wall_forward_m, q_rest)),
        ("workspace", lambda: reach_verdict(arm, knots)),
        ("transit_speed", lambda: speed_verdict(arm, config, knots, q_rest)),
    ):
        found = verdict()
        if found is not None:
            return (name, *found)
    return None
