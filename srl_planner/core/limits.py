"""Limits and verdicts: which limit, where, by how much, when, against which capacity.

The limit names are shared by every layer, the task files' ``[expect]`` table
and the JSON reports: ``reach``, ``joint_range``, ``joint_torque``,
``joint_velocity``, ``friction``, ``line_pressure``, ``clutch_torque``,
``motor_torque``, ``wall_collision``.

A plan's limit table is a tuple of :class:`LimitPeak` records, one per limit and
place, each with its value, bound, unit, time and the capacity the bound is
(nominal rating or actuator capacity). The arm's rows are built by
:func:`trajectory_limit_table` (numpy), the
actuation chain's by :meth:`srl_planner.actuation.allocation.BatchAllocation.peaks`;
the report's peaks and the verdict's violations (:func:`violations_of`) both read
these records, so they cannot disagree.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

__all__ = [
    "Limit",
    "Capacity",
    "Violation",
    "LimitPeak",
    "Verdict",
    "violations_of",
    "sticking_knots",
    "trajectory_limit_table",
]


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


class Capacity(enum.StrEnum):
    """Which capacity a bound is."""

    NOMINAL = "nominal"  # the component's rating (arm parameters, pressure rating, clutch and motor maxima)
    ACTUATOR = "actuator"  # what the actuation chain can deliver at the joint (tighter than the nominal rating)


def json_time(t_s: float) -> float:
    """A time [s] for the JSON reports: rounded to 1 ns (the knots' sums carry 1e-14 s of rounding)."""
    return round(float(t_s), 9)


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
        relaxed: found on the relaxed plan of an infeasible task (e.g. its allocation).
        time_span_s: ``(start, end)`` [s] of the phase the case must happen in, when no plan
            gives its instant (``time_s`` is then ``None``): e.g. a reach that cannot avoid the wall.
    """

    limit: Limit
    where: str
    value: float
    bound: float
    time_s: float | None = None
    unit: str = ""
    relaxed: bool = False
    time_span_s: tuple[float, float] | None = None

    @property
    def exceedance(self) -> float:
        """How far ``value`` exceeds ``bound``, relative to the bound: ``(value - bound) / |bound|``."""
        if self.bound == 0.0:
            return float("inf") if self.value > 0.0 else 0.0
        return (self.value - self.bound) / abs(self.bound)

    def message(self) -> str:
        """Readable sentence, e.g. "shoulder joint_torque would need 47.2 N·m at t = 1.31 s (limit 39 N·m)"."""
        at = f" at t = {self.time_s:.2f} s" if self.time_s is not None else ""
        if self.time_s is None and self.time_span_s is not None:
            at = f" during t = {self.time_span_s[0]:.2f}-{self.time_span_s[1]:.2f} s"
        unit = f" {self.unit}" if self.unit else ""
        relaxed = " in the relaxed plan" if self.relaxed else ""
        return (
            f"{self.where} {self.limit.value} would need {self.value:.4g}{unit}{at}{relaxed}"
            f" (limit {self.bound:.4g}{unit})"
        )

    def to_json(self) -> dict:
        """JSON-ready dict ``{"limit", "where", "value", "bound", "unit", "time_s", "relaxed"[, "time_span_s"]}``."""
        return {
            "limit": self.limit.value,
            "where": self.where,
            "value": float(self.value),
            "bound": float(self.bound),
            "unit": self.unit,
            "time_s": None if self.time_s is None else json_time(self.time_s),
            "relaxed": self.relaxed,
            **({} if self.time_span_s is None else {"time_span_s": [json_time(x) for x in self.time_span_s]}),
        }


@dataclass(frozen=True)
class LimitPeak:
    """Worst use of one limit along a plan: one row of the limit table.

    Attributes:
        limit, where: as in :class:`Violation` (for a joint torque bounded by the
            actuation chain, ``limit`` is the chain's binding limit, e.g. ``clutch_torque``).
        peak: largest value used (absolute where the limit is symmetric).
        bound: the limit.
        time_s: when the peak happens [s].
        unit: SI unit of ``peak`` and ``bound``.
        capacity: which capacity ``bound`` is (:class:`Capacity`).
        relative_tolerance, absolute_tolerance: slack allowed before the row counts as a
            violation (a solver's tolerance; zero for computed, not optimised, values).
    """

    limit: Limit
    where: str
    peak: float
    bound: float
    time_s: float
    unit: str = ""
    capacity: Capacity = Capacity.NOMINAL
    relative_tolerance: float = 0.0
    absolute_tolerance: float = 0.0

    @property
    def exceeded(self) -> bool:
        """Whether ``peak`` is beyond ``bound`` (with the row's tolerance)."""
        return self.peak > self.bound * (1.0 + self.relative_tolerance) + self.absolute_tolerance

    def violation(self) -> Violation:
        """Return the row as a :class:`Violation`."""
        return Violation(self.limit, self.where, self.peak, self.bound, self.time_s, self.unit)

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
            "unit": self.unit,
            "capacity": self.capacity.value,
            "time_s": json_time(self.time_s),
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


def violations_of(table) -> tuple[Violation, ...]:
    """The violations of a limit table (rows whose peak exceeds their bound)."""
    return tuple(row.violation() for row in table if row.exceeded)


# Slack of the arm's rows: the planner's solver tolerance on its constraints.
SOLVER_RELATIVE_TOLERANCE = 1e-6
SOLVER_ABSOLUTE_TOLERANCE = 1e-9
MIN_NORMAL_FORCE_N = 1e-9  # [N] a knot below this normal force that needs no tangential force carries no cone


def _loaded(force_on_env):
    """(N,) bool: knots that carry a force: a normal force above :data:`MIN_NORMAL_FORCE_N`, or any tangential one.

    A knot that needs a tangential force (a panel's weight) with next to no normal force breaks its cone
    (``|f_t| > mu F_n``): it is checked, never skipped.
    """
    import numpy as np

    f = np.asarray(force_on_env, dtype=float)
    return (f[:, 0] > MIN_NORMAL_FORCE_N) | (np.abs(f[:, 1]) > SOLVER_ABSOLUTE_TOLERANCE)


def sticking_knots(trajectory):
    """(N,) bool: knots where the pad sticks to the wall under load.

    Press, hold and the release's force ramp, carrying a force (:func:`_loaded`); strokes slide.
    """
    import numpy as np

    from .phases import STICKING_PHASES, PhaseKind

    kinds = STICKING_PHASES | {PhaseKind.RELEASE}
    phase = np.array([PhaseKind(p) in kinds for p in trajectory.phase], dtype=bool)
    return phase & _loaded(trajectory.force_on_env)


def _worst_friction_knot(tangential_N, cone_N, loaded) -> int:
    """The knot of the friction row: largest breach [N] if any, else largest use of the cone."""
    import numpy as np

    excess = np.where(loaded, tangential_N - cone_N, -np.inf)
    k = int(np.argmax(excess))
    if excess[k] > SOLVER_ABSOLUTE_TOLERANCE:
        return k
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(tangential_N > 0.0, tangential_N / cone_N, 0.0)
    index = np.flatnonzero(loaded)
    order = np.lexsort((cone_N[index], tangential_N[index], use[index]))  # last key sorts first
    return int(index[order[-1]])


def trajectory_limit_table(
    arm, trajectory, torque_bound, torque_bound_limits, friction: float | None = None, sticking=None
) -> tuple[LimitPeak, ...]:
    """The arm's rows of a plan's limit table: joint torque, velocity and range per joint, and friction.

    Args:
        arm: the :class:`~srl_planner.model.arm.Arm` (joint ranges and velocity limits).
        trajectory: the :class:`~srl_planner.planning.trajectory.Trajectory`.
        torque_bound: (2,) joint-torque bound [N·m], ``min(nominal, actuator capacity)``.
        torque_bound_limits: (2,) :class:`Limit` that sets each bound: ``JOINT_TORQUE`` where the
            nominal rating binds (capacity ``nominal``), the actuation chain's limit
            (``line_pressure``, ``clutch_torque``, ``motor_torque``) where its capacity binds
            (capacity ``actuator``).
        friction: the contact's Coulomb coefficient; ``None``: no friction row.
        sticking: (N,) bool, the knots where the contact sticks (default :func:`sticking_knots`).

    Rows: torque ``|tau|`` against the bound [N·m]; velocity ``|v|`` over the whole motion
    (between knots too: :meth:`~srl_planner.planning.trajectory.Trajectory.velocity_peaks`) against
    the nominal limit [rad/s]; range ``|q - centre|`` against half the range [rad] (the margin is the
    distance to the nearest stop); friction: the tangential force ``|f_t|`` [N] against
    ``friction * F_n`` [N] at the loaded sticking knot that breaks the cone by the most
    newtons, or, when none breaks it, at the knot that uses the largest fraction of it
    (ties: the largest load). Each row holds the peak's time.
    """
    import numpy as np

    t = np.asarray(trajectory.t)
    rows: list[LimitPeak] = []
    v_peak, v_time = trajectory.velocity_peaks()  # over the whole motion, not only the knots
    tol = {"relative_tolerance": SOLVER_RELATIVE_TOLERANCE, "absolute_tolerance": SOLVER_ABSOLUTE_TOLERANCE}
    for j, name in enumerate(("shoulder", "elbow")):
        limit = Limit(torque_bound_limits[j])
        capacity = Capacity.NOMINAL if limit is Limit.JOINT_TORQUE else Capacity.ACTUATOR
        tau = np.abs(trajectory.tau[:, j])
        k = int(np.argmax(tau))
        rows.append(LimitPeak(limit, name, float(tau[k]), float(torque_bound[j]), float(t[k]), "N·m", capacity, **tol))
        rows.append(
            LimitPeak(
                Limit.JOINT_VELOCITY, name, float(v_peak[j]), float(arm.velocity_limit[j]), float(v_time[j]), "rad/s",
                **tol,
            )
        )  # fmt: skip
        centre, half = (arm.upper[j] + arm.lower[j]) / 2, (arm.upper[j] - arm.lower[j]) / 2
        off = np.abs(trajectory.q[:, j] - centre)
        k = int(np.argmax(off))
        rows.append(LimitPeak(Limit.JOINT_RANGE, name, float(off[k]), float(half), float(t[k]), "rad", **tol))
    if friction is not None:
        f = np.asarray(trajectory.force_on_env)
        stick = sticking_knots(trajectory) if sticking is None else np.asarray(sticking, dtype=bool)
        loaded = stick & _loaded(f)
        if np.any(loaded):
            k = _worst_friction_knot(np.abs(f[:, 1]), friction * f[:, 0], loaded)
            tangential, cone = float(abs(f[k, 1])), float(friction * f[k, 0])
            row = LimitPeak(Limit.FRICTION, "contact", tangential, cone, float(t[k]), "N")
            rows.append(dataclasses.replace(row, absolute_tolerance=SOLVER_ABSOLUTE_TOLERANCE))
    return tuple(rows)
