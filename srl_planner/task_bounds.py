"""Checks of a loaded task made before anything is built: its size (bounded work) and its fit to a design.

The planner's memory and time grow with its grid, so a task's interval count is checked
against :data:`MAX_INTERVALS` before a problem is built; the wall must lie beyond the
shoulder axis of the design the task is planned with.
"""

from __future__ import annotations

from .core.errors import TaskError
from .tasks import WALL_DISTANCE_RANGE_M, Task

__all__ = [
    "DEFAULT_KNOTS_PER_SECOND",
    "MAX_INTERVALS",
    "task_intervals",
    "check_task_size",
    "check_task_for_design",
    "min_wall_distance_m",
]

DEFAULT_KNOTS_PER_SECOND = 100.0  # [1/s] the planner's default grid density
# Largest planner grid accepted: the library's largest task (panel_hold_drilling) needs 730.
# Measured with `srl-plan plan` (IPOPT), CPU time (user + system) and peak memory of the process,
# wall 0.55 m, sway 0.5 Hz, reach 1 s, press 0.3 s, hold, release 1 s:
#   feasible 23 N hold: 800 intervals 9 s, 0.47 GB; 4000 intervals 28 s, 1.2 GB
#   infeasible 200 N hold (the relaxed solve): 400: 25 s, 0.46 GB; 600: 44 s, 0.55 GB; 730: 58 s, 0.61 GB;
#   790 and 800: stopped past 90 s / 2.1 GB and 235 s / 2.3 GB (1030: 62 s, 0.74 GB: not monotonic).
# Raise it when the planner's cost is linear and bounded (benchmarks/bench_task_size.py re-measures).
MAX_INTERVALS = 730


def task_intervals(task: Task, knots_per_second: float = DEFAULT_KNOTS_PER_SECOND) -> int:
    """Number of planner grid intervals of ``task``: ``max(2, round(duration_s * knots_per_second))`` a phase.

    The same count as :func:`srl_planner.planning.config.intervals_for` (a test keeps them equal).
    """
    return sum(max(2, int(round(p.duration_s * knots_per_second))) for p in task.phases)


def check_task_size(
    task: Task, knots_per_second: float = DEFAULT_KNOTS_PER_SECOND, max_intervals: int = MAX_INTERVALS
) -> int:
    """The task's interval count, or :class:`TaskError` when it exceeds ``max_intervals``.

    Called before anything is built: the planner's memory and time grow with the grid.
    :data:`MAX_INTERVALS` keeps the library and, in the measurements listed with it,
    feasible plans well within 60 s and 2 GB; a relaxed (infeasible) solve can exceed that.
    """
    n = task_intervals(task, knots_per_second)
    if n > max_intervals:
        raise TaskError(
            f"task needs {n} intervals ({task.duration_s:g} s at {knots_per_second:g} knots per second);"
            f" at most {max_intervals}: shorten the phases or lower knots_per_second (--knots-per-second)",
            file=task.file,
            key="phase",
        )
    return n


def min_wall_distance_m(params) -> float:
    """The nearest wall [m] ahead of the pelvis a design takes (open bound): 1 mm beyond its shoulder axis."""
    return max(WALL_DISTANCE_RANGE_M[0], float(params.mount.forward_m) + 1e-3)


def check_task_for_design(task: Task, params) -> None:
    """Checks of the task that depend on the design ``params`` (:class:`~srl_planner.core.params.SrlParams`).

    The planner measures the wall from the shoulder axis, ``mount.forward_m`` in front of
    the pelvis frame: a wall closer than that (plus 1 mm) is inside the arm's mount.

    Raises:
        TaskError: naming the file, ``wearer.wall_distance_m`` and the range for this design.
    """
    forward = float(params.mount.forward_m)
    lo = min_wall_distance_m(params)
    wall = task.wearer.wall_distance_m
    if wall <= lo:
        raise TaskError(
            f"value {wall:g} is outside the allowed range ({lo:g}, 3] m for this design: the wall must be beyond"
            f" the shoulder axis, which is {forward:g} m in front of the pelvis (mount.forward_m)",
            file=task.file,
            key="wearer.wall_distance_m",
        )
