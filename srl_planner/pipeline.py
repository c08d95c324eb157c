"""The end-to-end pipeline: task -> planner -> allocation -> verdict.

:func:`plan_task` is the one function a script calls. A :class:`Pipeline` holds
what is expensive to build (the arm, the wearer, the planner with its cached
solvers) so that planning many tasks of one design reuses it.

Geometry (task -> arm plane, the sway): :mod:`srl_planner.model.geometry`. Limits:
the plan's limit table (:func:`srl_planner.core.limits.trajectory_limit_table` for
the arm, the allocation's rows for the actuation chain) gives both the report's
peaks and, for a verified plan, the verdict's violations.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from .actuation.allocation import BatchAllocation, allocate_batch
from .actuation.line_model import LineModel
from .core.controllers import ExtraController
from .core.errors import InputError, SrlError
from .core.forked import Standby, standby
from .core.limits import Limit, LimitPeak, Verdict, Violation, trajectory_limit_table, violations_of
from .core.params import SrlParams
from .core.phases import PhaseKind
from .model import JOINT_NAMES
from .model.arm import Arm
from .model.geometry import MountMotion, arm_plane
from .model.wearer import Wearer
from .mpc.options import MpcOptions
from .planning import Phase, Planner, PlanningProblem, PlanOutcome
from .planning.trajectory import Trajectory
from .task_bounds import check_task_for_design, check_task_size
from .tasks import Task, load_task
from .wearer import bench_gains
from .wearer.load import SupportModel, WearerLoad, trajectory_wearer_load
from .wearer.tracking import DrillingVibration, TrackingReport, tracking_report

__all__ = ["Pipeline", "PlanResult", "plan_task", "problem_from_task", "trajectory_peaks"]


def problem_from_task(task: Task, wearer: Wearer) -> PlanningProblem:
    """The planner's view of a task, in arm-plane coordinates from the shoulder axis."""
    plane = arm_plane(wearer)
    phases = tuple(
        Phase(
            kind=p.kind,
            duration_s=p.duration_s,
            force_N=p.force_N,
            to_up_m=None if p.to_height_m is None else plane.up_m(p.to_height_m),
        )
        for p in task.phases
    )
    return PlanningProblem(
        phases=phases,
        wall_forward_m=plane.wall_forward_m(task.wearer.wall_distance_m),
        contact_up_m=plane.up_m(task.contact.height_m),
        friction=task.contact.friction,
        panel_mass_kg=task.contact.panel_mass_kg,
        mount_motion=MountMotion.from_task(task),
    )


def trajectory_peaks(
    arm: Arm, traj: Trajectory, friction: float | None = None, planner: Planner | None = None
) -> list[LimitPeak]:
    """The arm's rows of the limit table along a trajectory (torque, velocity, range, friction).

    The torque bound is the planner's (``min(nominal, actuator capacity)``), or the nominal
    rating without a planner. Rows as in :func:`~srl_planner.core.limits.trajectory_limit_table`.
    """
    if planner is None:
        bound, limits = arm.torque_limit, (Limit.JOINT_TORQUE, Limit.JOINT_TORQUE)
    else:
        bound, limits = planner.torque_bound, planner.torque_limit_names
    return list(trajectory_limit_table(arm, traj, bound, limits, friction))


@dataclass(frozen=True)
class PlanResult:
    """Everything the pipeline found for one task.

    Attributes:
        task: the task planned.
        feasible: the verdict (planner feasible, verified, and allocation exact).
        verdict: violations with the limit, where, the value needed, the bound and the time.
        trajectory: the planned (or, when infeasible, the relaxed) trajectory; ``None`` if none.
        allocation: clutch forces, pressures, torques and currents along the trajectory.
        peaks: the limit table: worst use of every limit with its bound, unit, capacity and time.
        planner: the planner's outcome (solver statistics, verification).
        solve_time_s: wall time of planning + allocation [s].
        wearer: the wearer model used.
        wearer_load: the wearer's added load (feasible plans only).
        tracking: the force-tracking report (feasible plans with a contact only).
    """

    task: Task
    feasible: bool
    verdict: Verdict
    trajectory: Trajectory | None
    allocation: BatchAllocation | None
    peaks: tuple[LimitPeak, ...]
    planner: PlanOutcome
    solve_time_s: float
    wearer: Wearer
    wearer_load: WearerLoad | None = None
    tracking: TrackingReport | None = None

    @property
    def extras(self) -> dict[str, WearerLoad | TrackingReport]:
        """The further reports present, by name (``"wearer_load"``, ``"tracking"``)."""
        found = {"wearer_load": self.wearer_load, "tracking": self.tracking}
        return {name: report for name, report in found.items() if report is not None}

    def peak(self, limit: Limit, where: str | None = None) -> LimitPeak:
        """The worst case of ``limit`` (optionally at ``where``)."""
        cands = [p for p in self.peaks if p.limit is limit and (where is None or p.where == where)]
        if not cands:
            raise KeyError(f"no peak recorded for {limit.value} {where or ''}".strip())
        return min(cands, key=lambda p: p.margin)

    def to_json(self) -> dict:
        """The report: ``{"task", "feasible", "violations", "peaks", "limits", "solve_time_s", ...}``."""

        def peak_values(limit: Limit) -> list[float]:
            return [float(p.peak) for p in self.peaks if p.limit is limit]

        # The joint-torque rows (their limit is the chain's when the actuator capacity binds).
        tau = {p.where: float(p.peak) for p in self.peaks if p.where in JOINT_NAMES and p.unit == "N·m"}
        stats = self.planner.stats
        report = {
            "task": self.task.name,
            "feasible": self.feasible,
            "violations": [v.to_json() for v in self.verdict.violations],
            "peaks": {
                "joint_torque_Nm": tau,
                "line_pressure_Pa": peak_values(Limit.LINE_PRESSURE),
                "clutch_torque_Nm": peak_values(Limit.CLUTCH_TORQUE),
            },
            "limits": [p.to_json() for p in self.peaks],
            "solve_time_s": float(self.solve_time_s),
            "solver": {
                "name": stats.solver,
                "status": stats.status,
                "iterations": stats.iterations,
                "solve_s": stats.solve_time_s,
            },
            "notes": list(self.verdict.notes),
        }
        for name, extra in self.extras.items():
            report[name] = extra.to_json()
        return report


# The planner's own default solver and fallback policy (srl_planner.planning.solve).
DEFAULT_PLANNER_OPTIONS: dict = {}


def _tracking_extras(task: Task) -> dict:
    """The MPC's options when the task selects it, and the wearer's unplanned motion when it asks for it."""
    extras: dict = {}
    if task.controller is ExtraController.MPC:
        extras["mpc"] = task.mpc if task.mpc is not None else MpcOptions()
    if task.wearer.motion == "random":
        from .mpc.disturbance import RandomPelvisMotion

        w = task.wearer
        extras["unplanned_motion"] = RandomPelvisMotion(rms_m=w.random_rms_m, seed=w.random_seed)
    return extras


class Pipeline:
    """Arm, wearer, planner and allocator for one design, reused across tasks.

    Args:
        params: the design (default: ``robots/srl_2dof.toml``).
        planner_options: keyword arguments of :class:`~srl_planner.planning.Planner`,
            default ``DEFAULT_PLANNER_OPTIONS``.
    """

    def __init__(self, params: SrlParams | str | Path | None = None, *, planner_options: dict | None = None):
        if isinstance(params, (str, Path)):  # a parameter file
            from .core.params import load_params

            params = load_params(params)
        if params is not None and not isinstance(params, SrlParams):
            raise InputError(
                f"Pipeline: params must be SrlParams or a parameter file path, got {type(params).__name__}"
            )
        options = DEFAULT_PLANNER_OPTIONS if planner_options is None else planner_options
        if not isinstance(options, Mapping):
            raise InputError(f"Pipeline: planner_options must be a mapping, got {type(options).__name__}")
        allowed = [n for n in inspect.signature(Planner).parameters if n != "arm"]
        unknown = sorted(set(options) - set(allowed))
        if unknown:
            raise InputError(f"Pipeline: unknown planner option {unknown[0]!r}; allowed: {', '.join(allowed)}")
        self.params = params or SrlParams.default()
        self.arm = Arm.default() if params is None else Arm.from_params(self.params)
        self.wearer = Wearer(self.arm)
        self.support = SupportModel(self.wearer)
        self.planner = Planner(self.arm, **options)
        self._pending: Standby | None = None  # a plan's tuning child that did not track (:class:`_Tracker`)

    def plan(self, task: Task, *, track: bool = True) -> PlanResult:
        """Plan one task; never raises for an infeasible task (the verdict says why).

        ``track``: also simulate the force tracking of a feasible plan (its report only: the verdict
        never depends on it; ``check`` and ``explore`` judge verdicts and peaks without it).
        """
        if not isinstance(task, Task):
            raise InputError(
                f"Pipeline.plan: task must be a Task (srl_planner.tasks.load_task(path) reads a file),"
                f" got {type(task).__name__}"
            )
        start = time.perf_counter()
        check_task_size(task, self.planner.knots_per_second)  # bounded work, before anything is built
        check_task_for_design(task, self.params)
        problem = problem_from_task(task, self.wearer)
        tracks = track and any(p.kind is not PhaseKind.REACH for p in task.phases)
        tracker = None
        try:
            tracker = _Tracker(self, task, problem) if tracks else None
            result = self._plan(task, problem, tracker, start)
        except BaseException:
            if tracker is not None:
                tracker.cancel()
            raise
        if tracker is not None:
            tracker.finish()
        return result

    def _plan(self, task: Task, problem: PlanningProblem, tracker: _Tracker | None, start: float) -> PlanResult:
        """:meth:`plan`'s work once the task is checked; ``tracker``: the tracking, if the task has one."""
        outcome = self.planner.solve(problem)
        if tracker is not None:
            tracker.solved()
        traj = outcome.trajectory
        violations: list[Violation] = list(outcome.violations)
        notes: list[str] = list(outcome.notes)  # the planner's explanations (screens, diagnosis, fallbacks)
        allocation = None
        peaks: list[LimitPeak] = []
        log = self.planner.log or (lambda stage: None)
        if traj is not None:
            log("allocating")
            peaks = trajectory_peaks(self.arm, traj, task.contact.friction, self.planner)
            allocation = allocate_batch(self.params, traj.tau, traj.t)
            peaks.extend(allocation.peaks())
            if outcome.feasible:
                # A verified plan's violations are the limit table's exceeded rows.
                violations.extend(violations_of(peaks))
            else:  # every limit the relaxed plan's actuation exceeds too, marked as such
                violations.extend(replace(v, relaxed=True) for v in violations_of(allocation.peaks()))
        violations.sort(key=lambda v: v.exceedance, reverse=True)  # worst (relative to its bound) first
        feasible = bool(outcome.feasible) and not violations
        load = report = None
        if feasible:
            # The wearer's load and the force tracking are reported for plans that hold every limit.
            load = trajectory_wearer_load(self.wearer, traj, support=self.support)
            if tracker is not None:
                log("tracking")
                report = tracker.report(traj)
        if not outcome.feasible and not violations:
            # The planner failed without a diagnosis: never call that a success.
            status = outcome.stats.status
            notes.append(f"the planner found no solution (solver status {status}) and no relaxation explains it")
        elapsed = time.perf_counter() - start
        return PlanResult(
            task=task,
            feasible=feasible,
            verdict=Verdict(feasible=feasible, violations=tuple(violations), notes=tuple(notes)),
            trajectory=traj,
            allocation=allocation,
            peaks=tuple(peaks),
            planner=outcome,
            solve_time_s=elapsed,
            wearer=self.wearer,
            wearer_load=load,
            tracking=report,
        )


class _Tracker:
    """The force tracking of one task's plan (:func:`tracking_report`), prepared while the planner works.

    Its PI gains start from the bench gains, which depend on the line alone. When they are not
    known yet (a new design, an empty cache: about 2.5 s of imports and tuning), a child forked
    before the solve (:func:`~srl_planner.core.forked.standby`) tunes them at once and then runs
    the tracking on the planned trajectory, sent to it; the bench gains come back with the report
    and are kept in this process. A plan that is not tracked (infeasible) leaves its child to the
    pipeline's next plan, which takes the bench gains from it. Where
    forking is not possible a thread tunes them meanwhile
    (:func:`~srl_planner.wearer.bench_gains.prefetch_bench_gains`), joined once the planner is done.
    The report is the same to the last bit either way (the same code on the same data).
    """

    def __init__(self, pipeline: Pipeline, task: Task, problem: PlanningProblem):
        self._arm = pipeline.arm
        self._options = {
            "params": pipeline.params,
            "drilling": DrillingVibration() if task.wearer.drilling else None,
            "selected": task.controller,
            "mount_motion": problem.mount_motion,
            "friction": task.contact.friction,
            **_tracking_extras(task),
        }
        self._pipeline = pipeline
        self._bench = LineModel.from_params(pipeline.params)
        self._child = self._thread = None
        pending, pipeline._pending = pipeline._pending, None
        if not bench_gains.known(self._bench):
            if pending is not None:  # an earlier plan's tuning: taken (waited for), not done again
                bench_gains.keep_json(self._bench, pending.prepared())
            if not bench_gains.known(self._bench):
                self._child = standby(lambda: bench_gains.tuned_json(self._bench), self._tracked)
                if self._child is None:
                    self._thread = bench_gains.prefetch_bench_gains(pipeline.params)
        elif pending is not None:
            pending.cancel()

    def _tracked(self, traj: Trajectory) -> tuple[TrackingReport, dict]:
        """The report of ``traj``, and the bench gains (:func:`~srl_planner.wearer.bench_gains.tuned_json`)."""
        return tracking_report(self._arm, traj, **self._options), bench_gains.tuned_json(self._bench)

    def solved(self) -> None:
        """The planner is done: a prefetch thread may finish (before the tracking forks its runs)."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def report(self, traj: Trajectory) -> TrackingReport:
        """The tracking report of ``traj`` (by the prepared child if there is one)."""
        if self._child is None:
            return tracking_report(self._arm, traj, **self._options)
        child, self._child = self._child, None
        report, known = child.result(traj)
        bench_gains.keep_json(self._bench, known)
        return report

    def finish(self) -> None:
        """The plan is done: a child that did not track is left to the pipeline's next plan (not waited for).

        That plan takes its bench gains (:meth:`__init__`); a child still pending when the
        pipeline is dropped or the process exits is stopped then (its tuning lost, as not needed).
        """
        self.solved()
        if self._child is not None:
            self._pipeline._pending, self._child = self._child, None

    def cancel(self) -> None:
        """The plan failed: a child is stopped (it unwinds first)."""
        self.solved()
        if self._child is not None:
            child, self._child = self._child, None
            child.cancel()


def plan_task(
    task: Task | str | Path, *, params: SrlParams | None = None, pipeline: Pipeline | None = None
) -> PlanResult:
    """Plan a task (a :class:`~srl_planner.tasks.Task` or a task file path).

    Args:
        task: the task, or the path of a task file.
        params: the design (default: ``robots/srl_2dof.toml``); ignored when ``pipeline`` is given.
        pipeline: a :class:`Pipeline` to reuse (its planner caches solvers across tasks).
    """
    if not isinstance(task, Task):
        if not isinstance(task, (str, Path)):
            raise InputError(f"plan_task: task must be a Task or a task file path, got {type(task).__name__}")
        task = load_task(task)
    if pipeline is None:
        pipeline = Pipeline(params)
    elif params is not None and params != pipeline.params:
        raise SrlError("plan_task: params differ from the pipeline's; pass one or the other")
    return pipeline.plan(task)
