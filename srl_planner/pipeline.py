"""The end-to-end pipeline: task -> planner -> allocation -> verdict.

:func:`plan_task` is the one function a script calls. A :class:`Pipeline` holds
what is expensive to build (the arm, the wearer, the planner with its cached
solvers) so that planning many tasks of one design reuses it.

Geometry: the task gives the wall's horizontal distance from the pelvis frame
and the contact height above the ground; the planner works in the arm plane
from the shoulder axis, so ``wall_forward_m = wall_distance_m - mount.forward_m``
and ``contact_up_m = height_m - mount_height_m`` (the mount height comes from
the wearer model standing on the ground).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .actuation.allocation import BatchAllocation, allocate_batch
from .errors import SrlError
from .feasibility import Limit, LimitPeak, Verdict, Violation
from .model import JOINT_NAMES, Arm
from .model.wearer import Wearer
from .params import SrlParams
from .planning import MountMotion, Phase, PhaseKind, Planner, PlanningProblem
from .planning.trajectory import Trajectory
from .tasks import PhaseKindName, Task, load_task
from .tracking import DrillingVibration, tracking_report
from .wearer_load import SupportModel, trajectory_wearer_load

__all__ = ["Pipeline", "PlanResult", "plan_task", "problem_from_task", "trajectory_peaks"]

_PHASE_KIND = {
    PhaseKindName.REACH: PhaseKind.REACH,
    PhaseKindName.PRESS: PhaseKind.PRESS,
    PhaseKindName.HOLD: PhaseKind.HOLD,
    PhaseKindName.STROKE: PhaseKind.STROKE,
    PhaseKindName.RELEASE: PhaseKind.RELEASE,
}


def problem_from_task(task: Task, wearer: Wearer) -> PlanningProblem:
    """The planner's view of a task, in arm-plane coordinates from the shoulder axis."""
    mount = wearer.arm.params.mount
    mount_height = wearer.mount_height_m
    phases = tuple(
        Phase(
            kind=_PHASE_KIND[p.kind],
            duration_s=p.duration_s,
            force_N=p.force_N,
            to_up_m=None if p.to_height_m is None else p.to_height_m - mount_height,
        )
        for p in task.phases
    )
    w = task.wearer
    motion = MountMotion(
        forward_amplitude_m=w.sway_amplitude_m,
        up_amplitude_m=w.sway_vertical_amplitude_m,
        frequency_Hz=w.sway_frequency_Hz,
    )
    return PlanningProblem(
        phases=phases,
        wall_forward_m=w.wall_distance_m - mount.forward_m,
        contact_up_m=task.contact.height_m - mount_height,
        friction=task.contact.friction,
        panel_mass_kg=task.contact.panel_mass_kg,
        mount_motion=motion,
    )


def trajectory_peaks(arm: Arm, traj: Trajectory, friction: float | None = None) -> list[LimitPeak]:
    """Worst use of the joint limits along a trajectory (torque, velocity, range, friction).

    Joint range is reported symmetrically: ``peak = |q - centre|``, ``bound`` = half the
    range, so the margin is the distance to the nearest stop [rad].
    """
    peaks: list[LimitPeak] = []
    t = traj.t
    for j, name in enumerate(JOINT_NAMES):
        k = int(np.argmax(np.abs(traj.tau[:, j])))
        peaks.append(LimitPeak(Limit.JOINT_TORQUE, name, abs(traj.tau[k, j]), float(arm.torque_limit[j]), t[k], "N·m"))
        k = int(np.argmax(np.abs(traj.v[:, j])))
        peaks.append(
            LimitPeak(Limit.JOINT_VELOCITY, name, abs(traj.v[k, j]), float(arm.velocity_limit[j]), t[k], "rad/s")
        )
        centre, half = (arm.upper[j] + arm.lower[j]) / 2, (arm.upper[j] - arm.lower[j]) / 2
        k = int(np.argmax(np.abs(traj.q[:, j] - centre)))
        peaks.append(LimitPeak(Limit.JOINT_RANGE, name, abs(traj.q[k, j] - centre), float(half), t[k], "rad"))
    if friction is not None:
        stick = np.isin(traj.phase.astype(str), ("press", "hold"))
        normal = traj.force_on_env[:, 0]
        loaded = stick & (normal > 1e-6)
        if np.any(loaded):
            index = np.flatnonzero(loaded)
            ratio = np.abs(traj.force_on_env[index, 1]) / normal[index]
            k = int(index[np.argmax(ratio)])
            peaks.append(LimitPeak(Limit.FRICTION, "contact", float(ratio.max()), float(friction), t[k], ""))
    return peaks


@dataclass(frozen=True)
class PlanResult:
    """Everything the pipeline found for one task.

    Attributes:
        task: the task planned.
        feasible: the verdict (planner feasible, verified, and allocation exact).
        verdict: violations with the limit, where, the value needed, the bound and the time.
        trajectory: the planned (or, when infeasible, the relaxed) trajectory; ``None`` if none.
        allocation: clutch forces, pressures, torques and currents along the trajectory.
        peaks: worst use of every limit with its margin and time.
        planner: the planner's outcome (solver statistics, verification).
        solve_time_s: wall time of planning + allocation [s].
        wearer: the wearer model used.
        extras: further reports by name (``"wearer_load"``, ``"tracking"``): objects with
            ``to_json()`` and optionally ``plot(path)``.
    """

    task: Task
    feasible: bool
    verdict: Verdict
    trajectory: Trajectory | None
    allocation: BatchAllocation | None
    peaks: tuple[LimitPeak, ...]
    planner: Any
    solve_time_s: float
    wearer: Wearer
    extras: dict[str, Any] = field(default_factory=dict)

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

        tau = {p.where: float(p.peak) for p in self.peaks if p.limit is Limit.JOINT_TORQUE}
        stats = getattr(self.planner, "stats", None)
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
            "solver": None
            if stats is None
            else {
                "name": getattr(stats, "solver", None),
                "status": getattr(stats, "status", None),
                "iterations": getattr(stats, "iterations", None),
                "solve_s": getattr(stats, "solve_time_s", None),
            },
            "notes": list(self.verdict.notes),
        }
        for name, extra in self.extras.items():
            report[name] = extra.to_json()
        return report


# The planner's own default solver and fallback policy (srl_planner.planning.solve).
DEFAULT_PLANNER_OPTIONS: dict = {}


class Pipeline:
    """Arm, wearer, planner and allocator for one design, reused across tasks.

    Args:
        params: the design (default: ``robots/srl_2dof.toml``).
        planner_options: keyword arguments of :class:`~srl_planner.planning.Planner`,
            default ``DEFAULT_PLANNER_OPTIONS``.
    """

    def __init__(self, params: SrlParams | None = None, *, planner_options: dict | None = None):
        self.params = params or SrlParams.default()
        self.arm = Arm.default() if params is None else Arm.from_params(self.params)
        self.wearer = Wearer(self.arm)
        self.support = SupportModel(self.wearer)
        self.planner = Planner(self.arm, **(DEFAULT_PLANNER_OPTIONS if planner_options is None else planner_options))

    def plan(self, task: Task) -> PlanResult:
        """Plan one task; never raises for an infeasible task (the verdict says why)."""
        start = time.perf_counter()
        problem = problem_from_task(task, self.wearer)
        outcome = self.planner.solve(problem)
        traj = outcome.trajectory
        violations: list[Violation] = list(outcome.violations)
        notes: list[str] = []
        allocation = None
        peaks: list[LimitPeak] = []
        log = self.planner.log or (lambda stage: None)
        if traj is not None:
            log("allocating")
            peaks = trajectory_peaks(self.arm, traj, task.contact.friction)
            allocation = allocate_batch(self.params, traj.tau, traj.t)
            peaks.extend(allocation.peaks())
            if outcome.feasible:
                violations.extend(allocation.violations())
        feasible = bool(outcome.feasible) and not violations
        extras: dict[str, Any] = {}
        if feasible:
            # The wearer's load and the force tracking are reported for plans that hold every limit.
            extras["wearer_load"] = trajectory_wearer_load(self.wearer, traj, support=self.support)
            if any(p.kind is not PhaseKindName.REACH for p in task.phases):
                log("tracking")
                drilling = DrillingVibration() if task.wearer.drilling else None
                extras["tracking"] = tracking_report(
                    self.arm, traj, params=self.params, drilling=drilling, selected=task.controller
                )
        if not outcome.feasible and not violations:
            # The planner failed without a diagnosis: never call that a success.
            status = getattr(outcome.stats, "status", "unknown")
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
            extras=extras,
        )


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
        task = load_task(task)
    if pipeline is None:
        pipeline = Pipeline(params)
    elif params is not None and params != pipeline.params:
        raise SrlError("plan_task: params differ from the pipeline's; pass one or the other")
    return pipeline.plan(task)
