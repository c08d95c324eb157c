"""Free space of the links, before anything is built: is the contact reachable from rest outside the wall.

The arm is planar and the wall a plane, so a configuration ``q`` (within the
joint ranges) keeps both links out of the wall when its elbow and its
end-effector are on the wearer's side: ``depth(q) = max(elbow, end-effector)
forward + mount - wall <= 0`` (the links are straight segments from the
shoulder, which is behind the wall). Each free transit of a task (the reach
from rest to the first contact posture; a release's return from the last
contact posture to rest) must join its two postures by a path of such
configurations. Whether one exists is decided on a grid of the joint ranges
(:data:`GRID_STEP_RAD`) by labelling the connected free cells (4-connected,
:func:`scipy.ndimage.label`; where the staircase of cells along the straight line between the two
postures is free, they are connected: those cells alone are evaluated, and neither the grid nor a
labelling is needed):

- A cell counts as free when ``depth`` at its centre is at most the Lipschitz
  bound of ``depth`` over half a cell (``|d depth/d q1| <= l1 + l2``,
  ``|d depth/d q2| <= l2``): every configuration of a continuous free path
  lies in such a cell, and two consecutive cells of the path share a side or
  a corner (a corner's four cells are all free), so "not connected" on the
  grid proves that no continuous path exists.
- When the postures are not connected, the least-deep crossing is the
  smallest wall offset ``d`` that connects them on the grid (bisection on
  ``depth <= d`` at the cell centres): the depth any motion must reach past
  the wall, and the configuration and link where it happens. At such a
  bottleneck ``depth`` is stationary along the path, so the grid's value is
  within ``O(step²)`` of the continuous one.

The wall is taken at its farthest from the mount during the transit (the
mount's sway brings it no farther), so a disconnected transit is disconnected
at every instant: the verdict is sound. The contact point itself is excepted
at the contact posture (its end-effector is on the wall).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import ReachError
from ..core.limits import Limit, Violation
from ..model.arm import JOINT_NAMES, RANGE_TOLERANCE_RAD, Arm
from ..model.statics import forward_kinematics_batch
from .config import Contact, KnotValues, TranscriptionConfig
from .verify import CONTACT_TOLERANCE_M, WALL_WHERE

__all__ = [
    "GRID_STEP_RAD", "Crossing", "ContactPostures", "contact_postures", "least_crossing", "transits", "wall_verdict",
]  # fmt: skip

GRID_STEP_RAD = math.radians(0.25)  # [rad] grid step of the joint ranges
_DEPTH_TOLERANCE_M = 1e-6  # [m] the bisection's resolution of the crossing depth


@dataclass(frozen=True)
class Crossing:
    """The least-deep way through the wall between two postures.

    Attributes:
        depth_m: how far past the wall plane the deepest point of the best motion must go [m].
        where: which point of the links that is (:data:`.verify.WALL_WHERE`).
        q: the configuration of that point [rad].
    """

    depth_m: float
    where: str
    q: np.ndarray


@dataclass(frozen=True)
class ContactPostures:
    """Both elbow branches' postures at the pinned contact knots (both coordinates held).

    Attributes:
        pinned: (K,) the knots' indices.
        q: (2, K, 2) [rad] per branch (0, 1) and knot: the inverse kinematics of the wall point seen
            from the mount; ``None`` when a wall point lies outside the workspace annulus.
        in_range: (2, K) whether each posture is within the joint ranges (``None`` with ``q``).
    """

    pinned: np.ndarray
    q: np.ndarray | None
    in_range: np.ndarray | None

    def index(self, knot: int) -> int | None:
        """Where knot ``knot`` sits among the pinned ones, ``None`` when it is not pinned."""
        found = np.flatnonzero(self.pinned == knot)
        return int(found[0]) if found.size else None


def contact_postures(arm: Arm, knots: KnotValues) -> ContactPostures:
    """The :class:`ContactPostures` of ``knots`` (computed once a plan; every screen reads them)."""
    pinned = np.flatnonzero(knots.contact_mask.all(axis=1))
    try:
        sols = [arm.inverse_kinematics(knots.target[k] - knots.mount[k]) for k in pinned]
    except ReachError:  # outside the annulus: the workspace screen's verdict
        return ContactPostures(pinned, None, None)
    q = np.array([[s[b].q for s in sols] for b in (0, 1)]).reshape(2, len(pinned), 2)
    in_range = np.array([[arm.in_range(qk) for qk in q[b]] for b in (0, 1)], dtype=bool).reshape(2, len(pinned))
    return ContactPostures(pinned, q, in_range)


@dataclass(frozen=True)
class _Axes:
    """The grid's cell centres along each joint range, and the Lipschitz bound of a cell."""

    q1: np.ndarray
    q2: np.ndarray
    lipschitz_m: float  # bound of |depth(q) - depth(centre)| over a cell [m]

    def index(self, q) -> tuple[int, int]:
        i = int(np.clip(np.rint((q[0] - self.q1[0]) / GRID_STEP_RAD), 0, len(self.q1) - 1))
        j = int(np.clip(np.rint((q[1] - self.q2[0]) / GRID_STEP_RAD), 0, len(self.q2) - 1))
        return i, j


@dataclass(frozen=True)
class _Grid(_Axes):
    elbow: np.ndarray  # (n1, n2) forward [m] in the mount frame
    ee: np.ndarray


_GRIDS: dict[tuple, _Grid] = {}


def _key(arm: Arm) -> tuple:
    c = arm.chain
    return (c.l1, c.l2, *arm.lower, *arm.upper)


def _axes(arm: Arm) -> _Axes:
    c = arm.chain
    q1 = np.arange(arm.lower[0], arm.upper[0] + GRID_STEP_RAD / 2, GRID_STEP_RAD)
    q2 = np.arange(arm.lower[1], arm.upper[1] + GRID_STEP_RAD / 2, GRID_STEP_RAD)
    return _Axes(q1, q2, (c.l1 + c.l2) * GRID_STEP_RAD / 2 + c.l2 * GRID_STEP_RAD / 2)


def _forward_m(arm: Arm, q1: np.ndarray, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(elbow, end-effector) forward [m] in the mount frame at the cell centres ``(q1, q2)`` (same shapes)."""
    ee = forward_kinematics_batch(arm, np.column_stack([q1.ravel(), q2.ravel()]))[:, 0].reshape(q1.shape)
    return arm.chain.l1 * np.cos(q1), ee  # link 1 along its own axis, q1 from the forward axis


def _grid(arm: Arm) -> _Grid:
    key = _key(arm)
    if key not in _GRIDS:
        axes = _axes(arm)
        Q1, Q2 = np.meshgrid(axes.q1, axes.q2, indexing="ij")
        elbow, ee = _forward_m(arm, Q1, Q2)
        _GRIDS[key] = _Grid(axes.q1, axes.q2, axes.lipschitz_m, elbow, ee)
    return _GRIDS[key]


def _connected(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    if not (free[a] and free[b]):
        return False
    if _staircase_free(free, a, b):  # a free path in sight: connected, no labelling needed
        return True
    from scipy import ndimage  # the labelling: 60 ms of imports, only where the straight way is blocked

    labels, _ = ndimage.label(free)
    return bool(labels[a] == labels[b])


def _staircase(a: tuple[int, int], b: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(i, j)`` of the 4-connected staircase of cells along the straight line from ``a`` to ``b``."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1]))
    t = np.linspace(0.0, 1.0, n + 1)
    i = np.rint(a[0] + t * (b[0] - a[0])).astype(np.int64)
    j = np.rint(a[1] + t * (b[1] - a[1])).astype(np.int64)
    # Between consecutive cells that differ in both indices, the corner (new i, old j) joins them 4-wise.
    return np.concatenate([i, i[1:]]), np.concatenate([j, j[:-1]])


def _staircase_free(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the staircase of cells from ``a`` to ``b`` (:func:`_staircase`) is free.

    A sufficient condition for ``a`` and ``b`` to be connected (the cells form a 4-connected path).
    """
    return bool(np.all(free[_staircase(a, b)]))


def least_crossing(arm: Arm, wall_m: float, q_from, q_to, excepted_to: bool = True) -> Crossing | None:
    """``None`` when ``q_from`` and ``q_to`` are joined outside the wall, else the least-deep crossing.

    Args:
        arm: the arm (link lengths, joint ranges).
        wall_m: the wall plane's forward distance from the shoulder axis [m] (mount offset included).
        q_from: the posture the motion starts from [rad] (within range).
        q_to: the posture it ends at [rad] (within range).
        excepted_to: ``q_to``'s end-effector is the contact point (on the wall, excepted).
    """
    axes = _axes(arm)
    a, b = axes.index(q_from), axes.index(q_to)
    # The straight way first, on its own cells: free there, no grid is needed (the common case).
    i, j = _staircase(a, b)
    elbow, ee = _forward_m(arm, axes.q1[i], axes.q2[j])
    if np.all(np.maximum(elbow, ee) - wall_m <= axes.lipschitz_m + CONTACT_TOLERANCE_M):
        return None
    g = _grid(arm)
    depth = np.maximum(g.elbow, g.ee) - wall_m
    if _connected(depth <= g.lipschitz_m + CONTACT_TOLERANCE_M, a, b):
        return None
    # The endpoints at their own depth (the contact point excepted).
    ends = depth.copy()
    ends[a] = _posture_depth(arm, q_from, wall_m, False)
    ends[b] = _posture_depth(arm, q_to, wall_m, excepted_to)
    lo, hi = 0.0, float(np.max(ends)) + _DEPTH_TOLERANCE_M
    while hi - lo > _DEPTH_TOLERANCE_M:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if _connected(ends <= mid, a, b) else (mid, hi)
    # The bottleneck: the cells between the two thresholds next to both postures' sides at the lower one.
    from scipy import ndimage

    labels, _ = ndimage.label(ends <= lo)
    band = (ends > lo) & (ends <= hi)
    near_a = ndimage.binary_dilation(labels == labels[a]) & band if labels[a] else band
    near_b = ndimage.binary_dilation(labels == labels[b]) & band if labels[b] else band
    pinch = near_a & near_b if np.any(near_a & near_b) else near_a
    # Of those, the one its elbow limits most (the elbow cannot be folded away).
    i, j = np.unravel_index(int(np.argmax(np.where(pinch, g.elbow - g.ee, -np.inf))), ends.shape)
    q = np.array([g.q1[i], g.q2[j]])
    where = WALL_WHERE[0] if g.elbow[i, j] >= g.ee[i, j] - _DEPTH_TOLERANCE_M else WALL_WHERE[1]
    return Crossing(float(ends[i, j]), where, q)


def _posture_depth(arm: Arm, q, wall_m: float, excepted: bool) -> float:
    elbow = arm.chain.l1 * math.cos(q[0])
    if excepted:
        return elbow - wall_m
    return max(elbow, float(forward_kinematics_batch(arm, np.atleast_2d(q))[0, 0])) - wall_m


def transits(config: TranscriptionConfig) -> list[tuple[int, int, bool]]:
    """Free segments as (first knot, last knot, whether the segment ends in contact)."""
    out, k = [], 0
    for s in config.segments:
        if s.contact is Contact.FREE:
            out.append((k, k + s.n, not s.ends_at_rest))
        k += s.n
    return out


def wall_verdict(
    arm: Arm, config: TranscriptionConfig, knots: KnotValues, wall_forward_m: float, q_rest: np.ndarray,
    postures: ContactPostures,
) -> tuple[tuple[Violation, ...], tuple[str, ...]] | None:  # fmt: skip
    """The verdict of a task no motion can do without a link in the wall, or ``None``.

    In order:

    1. The rest posture, where the task holds it (its start, a release's end): a link past the
       wall there and no motion can start or end; the contact's joint ranges are then named too
       (:func:`_range_violations`) and nothing else is examined.
    2. Per elbow branch (the branch cannot change while the end-effector is on the wall inside
       the annulus): the contact postures at the pinned contact knots are the inverse kinematics
       of the wall point from the mount. For a branch within range, the elbow's depth at those
       postures (exact, at the knot's time), then every free transit (:func:`least_crossing`,
       the transit's time span).

    ``None`` when a branch keeps the links out everywhere, when no branch is within range (the
    range is the relaxed solve's to name), or when a wall point is out of reach.

    Returns:
        the violations and notes saying what blocks the task; or ``None``.
    """
    pinned = postures.pinned
    if pinned.size == 0:
        return None
    branches = None if postures.q is None else list(postures.q)  # None: outside the annulus, not this check
    rest = _rest_in_wall(arm, config, knots, wall_forward_m, q_rest)
    if rest is not None:
        ranges = _range_violations(arm, knots, pinned, branches) if branches is not None else ()
        return (rest[0], *ranges), (
            rest[1],
            "the other limits were not examined: no motion starts or ends at this rest",
        )
    if branches is None:
        return None
    found = []
    for q_branch, in_range in zip(branches, postures.in_range, strict=True):
        if in_range.all():
            result = _branch_verdict(arm, config, knots, wall_forward_m, q_rest, pinned, q_branch)
            if result is None:
                return None  # this branch keeps the links out of the wall
            found.append(result)
    if not found:
        return None
    _, violation, note = min(found, key=lambda f: f[0])
    if len(found) == 1:
        note += "; the other elbow branch is outside the joint ranges"
    return (violation,), (note,)


def _rest_in_wall(arm, config, knots, wall_forward_m, q_rest) -> tuple[Violation, str] | None:
    """The deepest link point of the rest posture past the wall where the task holds it, or ``None``."""
    held = [] if config.starts_in_contact else [0]
    if config.segments[-1].ends_at_rest:
        held.append(len(knots.t) - 1)
    if not held:
        return None
    elbow = arm.chain.l1 * math.cos(q_rest[0])
    ee = float(forward_kinematics_batch(arm, np.atleast_2d(q_rest))[0, 0])
    depth = max(elbow, ee) + knots.mount[held, 0] - wall_forward_m
    i = int(np.argmax(depth))
    if not depth[i] > CONTACT_TOLERANCE_M:
        return None
    where = WALL_WHERE[0] if elbow >= ee else WALL_WHERE[1]
    t = float(knots.t[held[i]])
    deg = np.degrees(q_rest)
    note = (
        f"the rest posture q = ({deg[0]:.1f}, {deg[1]:.1f}) deg puts the {where} {depth[i]:.4f} m past the wall"
        f" plane at t = {t:.2f} s: the wall stands too close to the wearer for it"
    )
    return Violation(Limit.WALL_COLLISION, where, float(depth[i]), 0.0, t, "m"), note


def _range_violations(arm: Arm, knots: KnotValues, pinned, branches) -> tuple[Violation, ...]:
    """The joint ranges the contact postures of the branch closest to its ranges would need (none if one fits).

    Exact: the inverse kinematics at the pinned contact knots; per joint, its worst angle past a stop.
    """
    lower, upper = np.asarray(arm.lower), np.asarray(arm.upper)
    excess = [np.maximum(np.maximum(q - upper, lower - q), 0.0) for q in branches]  # (K, 2) [rad] each
    best = int(np.argmin([float(np.max(e.sum(axis=1))) for e in excess]))
    q, e = branches[best], excess[best]
    out = []
    for j, name in enumerate(JOINT_NAMES):
        k = int(np.argmax(e[:, j]))
        if e[k, j] > RANGE_TOLERANCE_RAD:
            bound = upper[j] if q[k, j] > upper[j] else lower[j]
            out.append(
                Violation(Limit.JOINT_RANGE, name, float(q[k, j]), float(bound), float(knots.t[pinned[k]]), "rad")
            )
    return tuple(out)


def _branch_verdict(arm, config, knots, wall_forward_m, q_rest, pinned, postures):
    """(depth, violation, note) of one elbow branch's contact postures and transits, or ``None``."""
    elbow = arm.chain.l1 * np.cos(postures[:, 0]) + knots.mount[pinned, 0] - wall_forward_m
    i = int(np.argmax(elbow))
    if elbow[i] > CONTACT_TOLERANCE_M:
        t = float(knots.t[pinned[i]])
        deg = np.degrees(postures[i])
        note = (
            f"on the contact point the only in-range posture of this elbow branch, q = ({deg[0]:.1f}, {deg[1]:.1f})"
            f" deg, puts the elbow {elbow[i]:.4f} m past the wall plane at t = {t:.2f} s"
        )
        return float(elbow[i]), Violation(Limit.WALL_COLLISION, WALL_WHERE[0], float(elbow[i]), 0.0, t, "m"), note
    at = dict(zip(pinned.tolist(), postures, strict=True))
    worst = None
    for start, stop, to_contact in transits(config):
        q_contact = at[stop if to_contact else start]
        wall_m = wall_forward_m - float(np.min(knots.mount[start : stop + 1, 0]))  # the wall at its farthest
        crossing = least_crossing(arm, wall_m, q_rest, q_contact, excepted_to=True)
        if crossing is not None and (worst is None or crossing.depth_m > worst[0].depth_m):
            worst = (crossing, float(knots.t[start]), float(knots.t[stop]))
    if worst is None:
        return None
    crossing, t0, t1 = worst
    deg = np.degrees(crossing.q)
    violation = Violation(Limit.WALL_COLLISION, crossing.where, crossing.depth_m, 0.0, None, "m", time_span_s=(t0, t1))
    note = (
        f"no motion between the rest posture and the contact keeps the links out of the wall: the least-deep way"
        f" takes the {crossing.where} {crossing.depth_m:.4f} m past the wall plane at q = ({deg[0]:.1f},"
        f" {deg[1]:.1f}) deg, during t = {t0:.2f}-{t1:.2f} s"
    )
    return crossing.depth_m, violation, note
