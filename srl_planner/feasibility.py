"""Verdicts: which limit, where, by how much, and when.

The limit names are shared by every layer, the task files' ``[expect]`` table
and the JSON reports: ``reach``, ``joint_range``, ``joint_torque``,
``joint_velocity``, ``friction``, ``line_pressure``, ``clutch_torque``,
``motor_torque``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

__all__ = ["Limit", "Violation", "LimitPeak", "Verdict"]


class Limit(enum.StrEnum):
    """A family of physical limits."""

    REACH = "reach"
    JOINT_RANGE = "joint_range"
    JOINT_TORQUE = "joint_torque"
    JOINT_VELOCITY = "joint_velocity"
    FRICTION = "friction"
    LINE_PRESSURE = "line_pressure"
    CLUTCH_TORQUE = "clutch_torque"
    MOTOR_TORQUE = "motor_torque"
    WALL_COLLISION = "wall_collision"


@dataclass(frozen=True)
class Violation:
    """One broken limit.

    Attributes:
        limit: the limit family.
        where: what broke it, e.g. ``"shoulder"``, ``"clutch 2"``, ``"contact"``.
        value: the value the task needs (in the limit's SI unit).
        bound: the limit it exceeds (same unit).
        time_s: time of the worst case [s] (``None`` for a static check).
        unit: the SI unit of ``value`` and ``bound``.
    """

    limit: Limit
    where: str
    value: float
    bound: float
    time_s: float | None = None
    unit: str = ""

    def message(self) -> str:
        """Readable sentence, e.g. "shoulder joint_torque would need 47.2 N·m at t = 1.31 s (limit 39)"."""
        at = f" at t = {self.time_s:.2f} s" if self.time_s is not None else ""
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.where} {self.limit.value} would need {self.value:.4g}{unit}{at} (limit {self.bound:.4g})"

    def to_json(self) -> dict:
        """JSON-ready dict ``{"limit", "where", "value", "bound", "time_s"}``."""
        return {
            "limit": self.limit.value,
            "where": self.where,
            "value": float(self.value),
            "bound": float(self.bound),
            "time_s": None if self.time_s is None else float(self.time_s),
        }


@dataclass(frozen=True)
class LimitPeak:
    """Worst use of one limit along a plan.

    Attributes:
        limit, where: as in :class:`Violation`.
        peak: largest value used (absolute where the limit is symmetric).
        bound: the limit.
        time_s: when the peak happens [s].
        unit: SI unit.
    """

    limit: Limit
    where: str
    peak: float
    bound: float
    time_s: float
    unit: str = ""

    @property
    def margin(self) -> float:
        """``bound - peak`` (negative when violated)."""
        return self.bound - self.peak

    @property
    def ratio(self) -> float:
        """``peak / bound``."""
        return self.peak / self.bound

    def to_json(self) -> dict:
        """JSON-ready dict."""
        return {
            "limit": self.limit.value,
            "where": self.where,
            "peak": float(self.peak),
            "bound": float(self.bound),
            "margin": float(self.margin),
            "time_s": float(self.time_s),
        }


@dataclass(frozen=True)
class Verdict:
    """Feasible or not, with every violation and the reasons."""

    feasible: bool
    violations: tuple[Violation, ...] = ()
    notes: tuple[str, ...] = field(default=())

    @property
    def limits(self) -> frozenset[Limit]:
        """The set of violated limit families."""
        return frozenset(v.limit for v in self.violations)
