"""The phase vocabulary of a wall-force task: kinds, ordering rules and bounds.

One definition shared by the task files (:mod:`srl_planner.tasks`), the planner
(:mod:`srl_planner.planning.problem`) and every reader of a planned
:class:`~srl_planner.planning.trajectory.Trajectory` (its ``phase`` array holds
:class:`PhaseKind` values). Pure Python: importing it loads no numerical library.

Order: ``reach`` first (free motion from rest onto the wall), then ``press`` (the
normal force ramps from zero), any number of ``hold`` and ``stroke`` (the force is
kept), and optionally a final ``release``. Nothing follows a release.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

from .errors import InputError

__all__ = [
    "PhaseKind",
    "FORCE_PHASES",
    "CONTACT_PHASES",
    "STICKING_PHASES",
    "MAX_FORCE_N",
    "MIN_DURATION_S",
    "MAX_DURATION_S",
    "MAX_PHASES",
    "PHASE_RULE",
    "phase_sequence_problem",
    "PhaseSpan",
    "phase_spans",
]

MAX_FORCE_N = 500.0  # [N] input sanity bound on a phase's normal force (assumption; far above the arm's capability)
MIN_DURATION_S = 0.01  # [s] shortest phase accepted
MAX_DURATION_S = 60.0  # [s] longest phase accepted
MAX_PHASES = 20  # longest phase sequence accepted
PHASE_RULE = (
    "phases run: reach, press, then any number of hold or stroke at the press force, and optionally a release last"
)


class PhaseKind(enum.StrEnum):
    """What the arm does during a phase (the value is the task files' spelling)."""

    REACH = "reach"
    PRESS = "press"
    HOLD = "hold"
    STROKE = "stroke"
    RELEASE = "release"


# Phases that carry a positive normal force (``force_N`` required, in (0, MAX_FORCE_N]).
FORCE_PHASES = frozenset({PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE})
# Phases whose knots are on the wall (the release leaves it in its second half).
CONTACT_PHASES = frozenset({PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE, PhaseKind.RELEASE})
# Phases in which the pad does not slide along the wall.
STICKING_PHASES = frozenset({PhaseKind.PRESS, PhaseKind.HOLD})

_MAY_FOLLOW = {
    PhaseKind.PRESS: frozenset({PhaseKind.REACH}),
    PhaseKind.HOLD: FORCE_PHASES,
    PhaseKind.STROKE: FORCE_PHASES,
    PhaseKind.RELEASE: FORCE_PHASES,
}


def phase_sequence_problem(
    kinds: Sequence[PhaseKind],
    forces_N: Sequence[float],
    *,
    require_contact: bool = False,
    initial_force_N: float | None = None,
) -> tuple[int, str, str] | None:
    """The first broken ordering rule of a phase sequence, or ``None``.

    Args:
        kinds: the phase kinds in order.
        forces_N: each phase's normal force [N] (ignored for reach and release).
        require_contact: the sequence must reach the wall (a ``press`` after the reach),
            as a task file must.
        initial_force_N: ``None`` (the sequence starts at rest, with a reach), or the normal
            force [N] of a sequence that starts in contact: its first phase is then a hold or
            a stroke at that force, or a release.

    Returns:
        ``(index, key, message)``: the offending phase, the key that is wrong
        (``"kind"`` or ``"force_N"``) and a sentence saying the rule (an order error
        ends with :data:`PHASE_RULE`).
    """
    found = _first_broken_rule(kinds, forces_N, require_contact, initial_force_N)
    if found is None or found[1] != "kind":
        return found
    return (found[0], found[1], f"{found[2]} ({PHASE_RULE})")


def _first_broken_rule(
    kinds: Sequence[PhaseKind], forces_N: Sequence[float], require_contact: bool, initial_force_N: float | None
) -> tuple[int, str, str] | None:
    if not kinds:
        return (0, "kind", "at least one phase (a reach) is needed")
    if initial_force_N is not None:
        force = float(initial_force_N)
        first = kinds[0]
        if first not in (PhaseKind.HOLD, PhaseKind.STROKE, PhaseKind.RELEASE):
            return (
                0,
                "kind",
                f"a sequence starting in contact begins with a hold, stroke or release, got {first.value!r}",
            )
        if first is not PhaseKind.RELEASE and abs(float(forces_N[0]) - force) > 1e-9:
            return (0, "force_N", f"force_N = {float(forces_N[0]):g} N must equal the initial {force:g} N")
    elif kinds[0] is not PhaseKind.REACH:
        return (0, "kind", f"the first phase must be 'reach' (free motion from rest), got {kinds[0].value!r}")
    else:
        force = 0.0
    for i in range(1, len(kinds)):
        kind, before = kinds[i], kinds[i - 1]
        if kind is PhaseKind.REACH:
            return (i, "kind", "'reach' is allowed only as the first phase")
        if before is PhaseKind.RELEASE:
            return (i, "kind", "no phase may follow 'release' (it ends at rest off the wall)")
        if kind is PhaseKind.PRESS and before is not PhaseKind.REACH:
            return (i, "kind", "'press' is allowed only right after 'reach' (it ramps the force up from zero)")
        if before not in _MAY_FOLLOW[kind]:
            allowed = ", ".join(sorted(k.value for k in _MAY_FOLLOW[kind]))
            return (
                i,
                "kind",
                f"{kind.value!r} must follow one of: {allowed}; got {before.value!r} (put a 'press' phase before it)",
            )
        if kind is PhaseKind.PRESS:
            force = float(forces_N[i])
        elif kind in FORCE_PHASES and abs(float(forces_N[i]) - force) > 1e-9:
            return (
                i,
                "force_N",
                f"{kind.value} keeps the contact force: force_N = {float(forces_N[i]):g} N must equal the current"
                f" {force:g} N (use a 'press' phase to change it)",
            )
    if require_contact and len(kinds) < 2:
        return (len(kinds) - 1, "kind", "a task needs at least 'reach' and 'press' phases")
    return None


@dataclass(frozen=True)
class PhaseSpan:
    """One phase of a planned trajectory on its time axis.

    Attributes:
        kind: the phase's label (a :class:`PhaseKind` value).
        start_s: time [s] of its first knot.
        end_s: time [s] of the next phase's first knot (of the last knot for the last phase).
    """

    kind: str
    start_s: float
    end_s: float


def phase_spans(t_s: Sequence[float], labels: Sequence[str]) -> tuple[PhaseSpan, ...]:
    """The runs of equal labels in knot order, each from its first knot to the next run's first knot.

    Args:
        t_s: (N,) knot times [s], increasing.
        labels: (N,) each knot's phase label (``Trajectory.phase``).
    """
    if len(t_s) != len(labels):
        raise InputError(f"phase_spans: {len(t_s)} knot times but {len(labels)} phase labels")
    names = [str(label) for label in labels]
    if not names:
        return ()
    starts = [0] + [i for i in range(1, len(names)) if names[i] != names[i - 1]]
    ends = starts[1:] + [len(names) - 1]
    return tuple(PhaseSpan(names[a], float(t_s[a]), float(t_s[b])) for a, b in zip(starts, ends, strict=True))
