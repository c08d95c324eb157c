"""What the planner returns: the outcome of one task and its solver statistics."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..core.limits import Violation
from .trajectory import Trajectory
from .verify import Verification

__all__ = ["PlanStats", "PlanOutcome"]


@dataclass(frozen=True)
class PlanStats:
    """Solver statistics of one plan.

    Attributes:
        status: the solver's return status (e.g. ``"Solve_Succeeded"``).
        success: whether the solver reports success.
        iterations: solver iterations.
        solve_time_s: wall time of the solve [s].
        solve_cpu_s: CPU time of this process during the solve [s] (steadier than wall time on a busy machine).
        build_time_s: wall time to build (or load from the disk cache) this structure's solver [s].
        solver: solver name.
        cached: whether the solver was already built in this process.
        relaxed_status: status of the relaxed (slack) re-solve, ``None`` when not run.
    """

    status: str
    success: bool
    iterations: int
    solve_time_s: float
    solve_cpu_s: float
    build_time_s: float
    solver: str
    cached: bool
    relaxed_status: str | None = None


@dataclass(frozen=True)
class PlanOutcome:
    """Result of :meth:`Planner.solve`.

    Attributes:
        feasible: the solver succeeded and the verification passed. Never true for a failed solve.
        trajectory: the plan; when infeasible, the relaxed solve's trajectory (``relaxed`` true) or ``None``.
        relaxed: whether ``trajectory`` comes from the relaxed (slack) solve.
        stats: solver statistics.
        violations: the smallest relaxation that makes the task feasible, one per limit and joint.
        verification: checks of ``trajectory`` (``None`` without a trajectory).
        notes: further explanations.
    """

    feasible: bool
    trajectory: Trajectory | None
    relaxed: bool
    stats: PlanStats
    violations: tuple[Violation, ...] = ()
    verification: Verification | None = None
    notes: tuple[str, ...] = field(default=())
