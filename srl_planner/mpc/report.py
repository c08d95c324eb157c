"""What the receding-horizon controller did over one run: its re-solves and fallbacks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MpcReport", "MpcSolve"]


@dataclass(frozen=True)
class MpcSolve:
    """One re-solve: time [s], OSQP status, iterations, solve time [s], whether it fell back.

    ``solve_time_s`` is wall time (OSQP ``update`` + ``solve``); ``cpu_time_s`` the CPU time of the
    calling thread (OSQP runs in it) over the same calls, which on a shared machine leaves out the
    time the thread waited for a core, and the process's other threads (numpy's BLAS threads,
    which the process's CPU time would count).
    """

    t_s: float
    status: str
    iterations: int
    solve_time_s: float
    fallback: bool
    cpu_time_s: float = 0.0


@dataclass(frozen=True)
class MpcReport:
    """What the controller did over one run.

    Attributes:
        solves: every re-solve, in time order.
        fallbacks: how many solves fell back to the previous plan's shifted input.
        fallback_times_s: when [s].
        off_wall_s: time [s] the load cell read no force, the plan's torques applied instead.
        setup_solve_s: wall time [s] of the switch-on solve at the controller's set-up, before the
            first tick (:mod:`~srl_planner.mpc.switch_on`: OSQP's solve of the first window at the
            plan and the factorisation of its solution map); not one of ``solves``.
        setup_iterations: OSQP's iterations of that solve.
        period_s: the re-solve period [s] (``1 / rate_Hz``); ``None`` if not known.
    """

    solves: tuple[MpcSolve, ...]
    off_wall_s: float = 0.0
    setup_solve_s: float = 0.0
    setup_iterations: int = 0
    period_s: float | None = None

    @property
    def fallbacks(self) -> int:
        """Number of solves that fell back."""
        return sum(s.fallback for s in self.solves)

    @property
    def fallback_times_s(self) -> tuple[float, ...]:
        """Times [s] of the solves that fell back."""
        return tuple(s.t_s for s in self.solves if s.fallback)

    @property
    def deadline_misses(self) -> int | None:
        """How many solves took longer (wall clock) than the re-solve period; ``None`` without a period."""
        if self.period_s is None:
            return None
        return sum(s.solve_time_s > self.period_s for s in self.solves)

    def to_json(self) -> dict:
        """``{"solves", "fallbacks", "fallback_times_s", "solve_median_s", "solve_p99_s", "solve_cpu_*", ...}``.

        ``setup_solve_s`` and ``setup_iterations``: the switch-on solve, apart from the solves;
        ``period_s`` and ``deadline_misses``: the solves that took longer than the period (wall
        clock, like the solve times: they depend on the machine and its load).
        """
        times = np.array([s.solve_time_s for s in self.solves]) if self.solves else np.zeros(1)
        iters = np.array([s.iterations for s in self.solves]) if self.solves else np.zeros(1)
        cpu = np.array([s.cpu_time_s for s in self.solves]) if self.solves else np.zeros(1)
        return {
            "solves": len(self.solves),
            "fallbacks": self.fallbacks,
            "fallback_times_s": list(self.fallback_times_s),
            "solve_median_s": float(np.median(times)),
            "solve_p99_s": float(np.percentile(times, 99)),
            "osqp_iterations_median": float(np.median(iters)),
            "solve_cpu_median_s": float(np.median(cpu)),
            "solve_cpu_p99_s": float(np.percentile(cpu, 99)),
            "solve_max_s": float(np.max(times)),
            "period_s": self.period_s,
            "deadline_misses": self.deadline_misses,
            "off_wall_s": self.off_wall_s,
            "setup_solve_s": self.setup_solve_s,
            "setup_iterations": self.setup_iterations,
        }
