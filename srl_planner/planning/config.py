"""The structure of one optimal-control problem, and the values of its knots.

:class:`TranscriptionConfig` is everything a built problem depends on besides
its parameters: the segments (phase kind, interval count, contact, force
ramp), whether a panel is carried, whether the task starts in contact, the
weights, and the signature of the arm's kinematic structure. It is frozen and
hashable: the key of the in-memory and on-disk caches (:mod:`.cache`).

:func:`knot_values` turns a :class:`~.problem.PlanningProblem` into the
numeric values of each knot (times, mount motion, prescribed forces, wall
targets): the one home of those formulas, read by the transcription's
parameters, the trajectory, the verification and the diagnosis alike.

Knot roles (:class:`Role`) say which constraints a knot carries:
``INIT_REST`` (at rest at ``q_rest``), ``INIT_CONTACT`` (at rest on the wall
point), ``FREE``, ``FIXED`` (end-effector pinned to its wall point in position
and velocity: sticking contact, the reach's and each stroke's last knot),
``SLIDE`` (on the wall plane, moving along the stroke) and ``REST_END``
(the release's end at rest at ``q_rest``).
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import numpy as np

from .problem import Phase, PhaseKind, PlanningProblem

__all__ = [
    "Contact",
    "Ramp",
    "Role",
    "CONTACT_ROLES",
    "Segment",
    "TranscriptionConfig",
    "KnotValues",
    "segments_for",
    "intervals_for",
    "knot_values",
    "JERK_WEIGHT",
    "SLACK_WEIGHT",
]

JERK_WEIGHT = 1e-6  # [s^5/rad²] small weight of the squared acceleration rate (jerk) in the objective
SLACK_WEIGHT = 1e3  # exact-penalty weight of the normalised slacks of the relaxed problem


class Contact(enum.Enum):
    """How the end-effector meets the wall during a segment."""

    FREE = 0
    STICK = 1
    SLIDE = 2


class Ramp(enum.Enum):
    """The normal force's profile over a segment."""

    NONE = 0
    UP = 1
    CONST = 2
    DOWN = 3


class Role(enum.IntEnum):
    """The constraints a knot carries (see the module docstring)."""

    INIT_REST = 0
    INIT_CONTACT = 1
    FREE = 2
    FIXED = 3
    SLIDE = 4
    REST_END = 5


CONTACT_ROLES = (Role.INIT_CONTACT, Role.FIXED, Role.SLIDE)  # the knots whose end-effector is on its wall point


@dataclass(frozen=True)
class Segment:
    """A stretch of the grid with one contact mode (a release is two segments)."""

    phase_index: int
    kind: PhaseKind
    n: int
    contact: Contact
    ramp: Ramp
    ends_at_rest: bool = False  # release return: ends at q_rest, v = 0


@dataclass(frozen=True)
class TranscriptionConfig:
    """What one built problem depends on besides its numeric parameters (hashable: the cache key).

    Attributes:
        segments: the grid's segments in order.
        has_panel: whether a panel is carried (its weight is a sticking tangential force).
        starts_in_contact: the first knot is at rest on the wall point instead of at ``q_rest``.
        relaxed: the diagnostic variant with one slack per limit family (:mod:`.diagnostics`).
        arm_structure: :meth:`~srl_planner.model.symbolic.SymbolicArm.structure_signature` of the arm.
        design_size: length of the arm's design vector (a parameter of the problem).
        jerk_weight: weight of the jerk term [s^5/rad²].
        slack_weight: exact-penalty weight of the slacks (relaxed only).
        every_interval_wall_rows: the links are kept out of the wall inside every free interval by
            constraint rows (``True``), or only inside the free intervals that begin or end at a
            contact knot, the others checked after the solve
            (:func:`.transcription.interval_wall_depth`; the primary solve, policy in :mod:`.solve`).
    """

    segments: tuple[Segment, ...]
    has_panel: bool
    starts_in_contact: bool
    relaxed: bool
    arm_structure: str
    design_size: int
    jerk_weight: float = JERK_WEIGHT
    slack_weight: float = SLACK_WEIGHT
    every_interval_wall_rows: bool = True

    @property
    def n_intervals(self) -> int:
        """Number of intervals N (knots: N + 1)."""
        return sum(s.n for s in self.segments)

    def with_relaxed(self, relaxed: bool) -> TranscriptionConfig:
        """The same structure, plain or relaxed."""
        return dataclasses.replace(self, relaxed=relaxed)

    def primary(self) -> TranscriptionConfig:
        """The structure of the planner's primary solve: the interval rows only next to contact.

        This structure itself where that leaves no row out (no free interval away from contact).
        """
        lean = dataclasses.replace(self, every_interval_wall_rows=False)
        return lean if (lean.wall_rows_between_knots() != self.free_intervals()).any() else self

    def wall_rows_between_knots(self) -> np.ndarray:
        """(N,) bool: the free intervals whose inside carries wall rows (:attr:`every_interval_wall_rows`)."""
        free = self.free_intervals()
        if self.every_interval_wall_rows:
            return free
        contact = np.isin(self.roles(), CONTACT_ROLES)
        return free & (contact[:-1] | contact[1:])

    def knot_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Per knot: index of its segment, and its fraction through the segment (knot 0: segment 0, 0)."""
        seg_of, frac = [0], [0.0]
        for i, s in enumerate(self.segments):
            seg_of += [i] * s.n
            frac += [j / s.n for j in range(1, s.n + 1)]
        return np.array(seg_of), np.array(frac)

    def roles(self) -> np.ndarray:
        """:class:`Role` of each knot (int array, N + 1)."""
        seg_of, frac = self.knot_segments()
        out = np.empty(len(seg_of), dtype=int)
        for k, (si, fr) in enumerate(zip(seg_of, frac, strict=True)):
            s = self.segments[si]
            end = k > 0 and fr == 1.0
            if k == 0:
                out[k] = Role.INIT_CONTACT if self.starts_in_contact else Role.INIT_REST
            elif s.contact is Contact.STICK or (s.kind is PhaseKind.REACH and end):
                out[k] = Role.FIXED
            elif s.contact is Contact.SLIDE:
                out[k] = Role.FIXED if end else Role.SLIDE
            elif s.ends_at_rest and end:
                out[k] = Role.REST_END
            else:
                out[k] = Role.FREE
        return out

    def free_intervals(self) -> np.ndarray:
        """(N,) bool: whether interval k (knot k to k + 1) is free motion (its segment has no contact)."""
        seg_of, _ = self.knot_segments()
        return np.array([self.segments[si].contact is Contact.FREE for si in seg_of[1:]], dtype=bool)

    def sticking(self) -> np.ndarray:
        """Per knot: whether it sticks to the wall (the friction cone applies)."""
        seg_of, _ = self.knot_segments()
        stick = np.array([self.segments[si].contact is Contact.STICK for si in seg_of])
        stick[0] = self.starts_in_contact and stick[0]
        return stick

    def labels(self) -> np.ndarray:
        """Phase label of each knot."""
        seg_of, _ = self.knot_segments()
        return np.array([self.segments[si].kind.value for si in seg_of], dtype=object)


def intervals_for(phase: Phase, knots_per_second: float) -> int:
    """Intervals of a phase: ``max(2, round(duration * knots_per_second))``."""
    return max(2, int(round(phase.duration_s * knots_per_second)))


def segments_for(problem: PlanningProblem, knots_per_second: float) -> tuple[Segment, ...]:
    """The grid's segments of ``problem`` (a release is a stick ramp-down then a free return)."""
    segs = []
    for i, phase in enumerate(problem.phases):
        n = intervals_for(phase, knots_per_second)
        kind = phase.kind
        if kind is PhaseKind.REACH:
            segs.append(Segment(i, kind, n, Contact.FREE, Ramp.NONE))
        elif kind is PhaseKind.PRESS:
            segs.append(Segment(i, kind, n, Contact.STICK, Ramp.UP))
        elif kind is PhaseKind.HOLD:
            segs.append(Segment(i, kind, n, Contact.STICK, Ramp.CONST))
        elif kind is PhaseKind.STROKE:
            segs.append(Segment(i, kind, n, Contact.SLIDE, Ramp.CONST))
        else:
            n1 = n // 2
            segs.append(Segment(i, kind, n1, Contact.STICK, Ramp.DOWN))
            segs.append(Segment(i, kind, n - n1, Contact.FREE, Ramp.NONE, ends_at_rest=True))
    return tuple(segs)


def _smoothstep(s: float) -> float:
    return 3 * s * s - 2 * s * s * s


@dataclass(frozen=True)
class KnotValues:
    """Numeric values of each of the N + 1 knots (arrays; (N + 1, 2) unless said).

    Attributes:
        t: (N + 1,) time [s].
        h: (N + 1,) length of the interval after the knot (the last knot: the last interval's) [s].
        mount, mount_velocity, mount_acceleration: mount offset [m], velocity [m/s], acceleration [m/s²].
        force_on_env: prescribed force on the environment (normal, tangential) [N].
        target: wall point (forward, up) in the world the end-effector is pinned to [m] (contact knots).
        direction: (N + 1,) sign of the stroke's motion (sliding knots), else 0.
        contact_mask: which target coordinates are pinned at each knot.
    """

    t: np.ndarray
    h: np.ndarray
    mount: np.ndarray
    mount_velocity: np.ndarray
    mount_acceleration: np.ndarray
    force_on_env: np.ndarray
    target: np.ndarray
    direction: np.ndarray
    contact_mask: np.ndarray


def knot_values(config: TranscriptionConfig, problem: PlanningProblem, gravity_m_s2: float) -> KnotValues:
    """Times, mount motion, forces and wall targets of every knot of ``problem`` on ``config``'s grid."""
    segs = config.segments
    per_phase = [sum(x.n for x in segs if x.phase_index == i) for i in range(len(problem.phases))]
    h_seg = np.array([problem.phases[s.phase_index].duration_s / per_phase[s.phase_index] for s in segs])
    seg_of, frac = config.knot_segments()
    h_int = np.repeat(h_seg, [s.n for s in segs])
    t = np.concatenate([[0.0], np.cumsum(h_int)])
    h = np.append(h_int, h_int[-1])
    mm = problem.mount_motion
    y_cur = problem.contact_up_m
    F_cur = problem.initial_force_N if problem.initial_force_N is not None else 0.0
    seg_y, seg_F, seg_dir = [], [], []
    for s in segs:
        seg_y.append(y_cur)
        phase = problem.phases[s.phase_index]
        if s.kind is PhaseKind.PRESS:
            F_cur = phase.force_N
        seg_F.append(F_cur)
        if s.kind is PhaseKind.STROKE:
            seg_dir.append(float(np.sign(phase.to_up_m - y_cur)))
            y_cur = phase.to_up_m
        else:
            seg_dir.append(0.0)
    roles = config.roles()
    n = len(t)
    force = np.zeros((n, 2))
    target = np.zeros((n, 2))
    direction = np.zeros(n)
    mask = np.zeros((n, 2), dtype=bool)
    weight = problem.panel_mass_kg * gravity_m_s2
    for k in range(n):
        si = int(seg_of[k])
        s = segs[si]
        contact = s.contact if (k > 0 or config.starts_in_contact) else Contact.FREE
        factor = 0.0
        if contact is not Contact.FREE:
            fr = float(frac[k])
            factor = {Ramp.UP: _smoothstep(fr), Ramp.CONST: 1.0, Ramp.DOWN: 1.0 - _smoothstep(fr)}[s.ramp]
        Fn = seg_F[si] * factor
        if contact is Contact.STICK:
            force[k] = (Fn, weight * factor)
        elif contact is Contact.SLIDE:
            force[k] = (Fn, problem.friction * Fn * seg_dir[si])
            direction[k] = seg_dir[si]
        y = seg_y[si]
        if contact is Contact.SLIDE and roles[k] == Role.FIXED:
            y = seg_y[si + 1] if si + 1 < len(seg_y) else y_cur
        target[k] = (problem.wall_forward_m, y)
        if roles[k] in (Role.FIXED, Role.INIT_CONTACT):
            mask[k] = True
        elif roles[k] == Role.SLIDE:
            mask[k, 0] = True
    return KnotValues(
        t=t,
        h=h,
        mount=mm.position(t),
        mount_velocity=mm.velocity(t),
        mount_acceleration=mm.acceleration(t),
        force_on_env=force,
        target=target,
        direction=direction,
        contact_mask=mask,
    )
