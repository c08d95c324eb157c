"""Named layouts of the problem's parameters and decision variables (no hand-sliced flat vectors).

Parameters of a built problem: a *global* vector (:func:`global_layout`: the arm's
design vector, the limits, the rest posture) and one column per knot
(:data:`KNOT`: interval length, prescribed force, mount motion, wall target,
stroke direction), all from :mod:`.config`. Decision variables per knot
(:data:`STAGE`): ``q, v, a_prev`` (the state) then ``a, jerk`` (the
controls; the last knot has none: its acceleration is ``a_prev``). The relaxed
problem puts its slacks (:data:`SLACKS`) first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Layout", "KNOT", "STAGE", "STATE_SIZE", "SLACKS", "global_layout"]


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
