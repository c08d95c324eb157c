"""Named layouts of the problem's parameters and decision variables (no hand-sliced flat vectors).

Parameters of a built problem: a *global* vector (:func:`global_layout`: the arm's
design vector, the limits, the rest posture) and one column per knot
(:data:`KNOT`: interval length, prescribed force, mount motion, wall target,
stroke direction), all from :mod:`.config`. Decision variables per knot
(:data:`STAGE`): ``q, v, a_prev`` (the state) then ``a, jerk`` (the
controls; the last knot has none: its acceleration is ``a_prev``). The relaxed
problem (:data:`RELAXED_STAGE`) carries its slacks (:data:`SLACKS`) in every knot's state, each
knot's copy equal to the next one's: one slack over the whole horizon, as a constant state, so
every row still touches one knot's variables and the KKT system stays banded (global slack
variables touching every row made each IPOPT iteration 4-6 times as costly as the task's own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Layout", "KNOT", "STAGE", "STATE_SIZE", "SLACKS", "RELAXED_STAGE", "global_layout", "stage_layout", "state_size",
]  # fmt: skip


@dataclass(frozen=True)
class Layout:
    """Named consecutive fields of a vector: ``(name, size)`` pairs."""

    fields: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        """Length of the vector."""
        return sum(n for _, n in self.fields)

    def slice(self, name: str) -> slice:
        """Where ``name`` sits in the vector."""
        start = 0
        for field, n in self.fields:
            if field == name:
                return slice(start, start + n)
            start += n
        raise KeyError(name)

    def split(self, vec) -> dict:
        """``{name: vec[slice]}`` (numeric or symbolic; rows of a matrix)."""
        return {name: vec[self.slice(name)] for name, _ in self.fields}

    def pack(self, **values) -> np.ndarray:
        """The vector from named values (each of its field's size)."""
        parts = [np.asarray(values.pop(name), dtype=float).reshape(n) for name, n in self.fields]
        if values:
            raise KeyError(f"unknown fields: {sorted(values)}")
        return np.concatenate(parts)

    def pack_columns(self, count: int, **values) -> np.ndarray:
        """(size, count) matrix, one column per item, from named (count, field size) values."""
        parts = [np.asarray(values.pop(name), dtype=float).reshape(count, n) for name, n in self.fields]
        if values:
            raise KeyError(f"unknown fields: {sorted(values)}")
        return np.hstack(parts).T


def global_layout(design_size: int) -> Layout:
    """Global parameters: the arm's design vector, torque bound, joint range, velocity limit, rest posture."""
    return Layout(
        (
            ("design", design_size),  # SymbolicArm.design_vector
            ("torque_bound", 2),  # [N·m]
            ("q_lower", 2),  # [rad]
            ("q_upper", 2),  # [rad]
            ("v_max", 2),  # [rad/s]
            ("q_rest", 2),  # [rad]
            ("wall", 1),  # wall plane, forward [m] in the world
        )
    )


KNOT = Layout(
    (
        ("h", 1),  # [s] interval after the knot
        ("f", 2),  # [N] force on the environment (forward, up)
        ("m", 2),  # [m] mount offset
        ("md", 2),  # [m/s] mount velocity
        ("mdd", 2),  # [m/s²] mount acceleration
        ("target", 2),  # [m] wall point in the world
        ("dir", 1),  # stroke direction (+1 up, -1 down, 0)
    )
)

STAGE = Layout((("q", 2), ("v", 2), ("a_prev", 2), ("a", 2), ("jerk", 2)))
STATE_SIZE = 6  # q, v, a_prev: the last knot's variables

SLACKS = Layout(
    (
        ("torque", 2),  # [N·m]
        ("range", 2),  # [rad]
        ("velocity", 2),  # [rad/s]
        ("reach", 1),  # [m] contact residual
        ("wall", 1),  # [m] depth of a link point past the wall plane
    )
)

RELAXED_STAGE = Layout((("q", 2), ("v", 2), ("a_prev", 2), ("slack", SLACKS.size), ("a", 2), ("jerk", 2)))


def stage_layout(relaxed: bool) -> Layout:
    """A knot's decision variables: the state (``q, v, a_prev`` and, relaxed, the slacks), then ``a, jerk``."""
    return RELAXED_STAGE if relaxed else STAGE


def state_size(relaxed: bool) -> int:
    """Length of a knot's state (the variables the interval's gap rows carry to the next knot)."""
    return STATE_SIZE + (SLACKS.size if relaxed else 0)
