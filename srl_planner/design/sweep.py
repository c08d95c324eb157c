"""Design exploration: sweep design parameters over the task library.

A *design* is a set of parameter overrides (``{"arm.link1_length_m": 0.5}``, keys as in
:meth:`~srl_planner.core.params.SrlParams.with_overrides`). :func:`evaluate_design` plans every
task with that design and returns a :class:`DesignRow`: how many tasks are feasible, how
many match their ``[expect]`` verdict, and the worst margin of every limit family.

Two evaluators (:class:`Evaluator`):

* ``PIPELINE`` (default): the full pipeline, :func:`srl_planner.pipeline.plan_task` —
  planner, allocation, verdict; what ``srl-plan check`` runs.
* ``STATICS``: static feasibility of each task's contact points (inverse kinematics, joint
  ranges, joint torque at the peak force with the panel's weight, the actuation chain's
  torque capacity, the friction cone): milliseconds a design, for wide sweeps and tests.

:func:`srl_planner.design.pool.run_sweep` evaluates many designs on a local process pool (default) or on an
existing Dask ``distributed`` cluster (``scheduler`` address or a ``Client``), with a
progress bar on stderr. Results come back in the order of the designs.

Design variables of the default sweep (:data:`DESIGN_VARIABLES`): link lengths, the slave
cylinder stroke (which sets both joint pulley radii, ``r = stroke / range``), the mount
height on the pelvis and the line pressure rating.
"""

from __future__ import annotations

import enum
import itertools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import InputError, ReachError, SrlError
from ..core.limits import Limit
from ..core.params import SrlParams
from ..model.geometry import arm_plane, gravity_m_s2
from ..model.statics import static_torques_batch

__all__ = [
    "Evaluator",
    "DesignVariable",
    "DESIGN_VARIABLES",
    "DesignRow",
    "evaluate_design",
    "default_sweep",
    "grid_sweep",
    "format_table",
]


class Evaluator(enum.StrEnum):
    """How a design is judged on a task."""

    PIPELINE = "pipeline"
    STATICS = "statics"


@dataclass(frozen=True)
class DesignVariable:
    """A parameter the sweep varies.

    Attributes:
        key: dotted parameter key (``params.with_overrides``).
        values: values of the default sweep (SI, unit in the key).
        note: what it changes.

    """

    key: str
    values: tuple[float, ...]
    note: str


DESIGN_VARIABLES = (
    DesignVariable("arm.link1_length_m", (0.35, 0.40, 0.50, 0.55), "upper link length"),
    DesignVariable("arm.link2_length_m", (0.35, 0.40, 0.50, 0.55), "lower link length"),
    DesignVariable("hydraulics.slave_stroke_m", (0.034, 0.054), "slave stroke; joint pulley radii r = stroke / range"),
    DesignVariable("mount.up_m", (-0.10, 0.10), "shoulder axis height above the pelvis frame"),
    DesignVariable("hydraulics.pressure_rating_Pa", (2.5e6, 4.0e6), "rolling-diaphragm pressure rating"),
)


@dataclass(frozen=True)
class DesignRow:
    """One design judged on the task library.

    Attributes:
        overrides: the design's parameter overrides (empty: the default design).
        evaluator: how tasks were judged.
        tasks: task names, in the order given.
        feasible: per task, whether it is feasible with this design.
        expected: per task, its ``[expect] feasible`` verdict.
        worst_margin: per limit family, the smallest ``1 - peak / bound`` over the tasks the
            library expects to be feasible (negative: violated by that fraction); the tasks
            built to fail would otherwise hide every design difference.
        worst_where: per limit family, ``"task: where"`` of that worst margin.
        errors: per task that could not be judged, the error message.
        elapsed_s: wall time of the evaluation [s].

    """

    overrides: dict
    evaluator: Evaluator
    tasks: tuple[str, ...]
    feasible: tuple[bool, ...]
    expected: tuple[bool, ...]
    worst_margin: dict = field(default_factory=dict)
    worst_where: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    @property
    def n_feasible(self) -> int:
        """Number of feasible tasks."""
        return sum(self.feasible)

    @property
    def n_matching(self) -> int:
        """Number of tasks whose verdict matches its ``[expect]``."""
        return sum(f == e for f, e in zip(self.feasible, self.expected, strict=True))

    def to_json(self) -> dict:
        """JSON-ready dict."""
        return {
            "overrides": dict(self.overrides),
            "evaluator": self.evaluator.value,
            "n_tasks": len(self.tasks),
            "n_feasible": self.n_feasible,
            "n_matching_expect": self.n_matching,
            "feasible": dict(zip(self.tasks, self.feasible, strict=True)),
            "worst_margin": {k: float(v) for k, v in self.worst_margin.items()},
            "worst_where": dict(self.worst_where),
            "errors": dict(self.errors),
            "elapsed_s": float(self.elapsed_s),
        }


# Margins closer than this (relative to peak/bound) are a tie, which keeps the earlier task (the tasks' order):
# two tasks with the same motion (e.g. one plan tracked by two controllers) have peaks equal within the solver's
# re-solve spread (2.4e-7 relative, :mod:`..planning.solve`), and where they tie, the worst place must not flip
# with solver settings.
_MARGIN_TIE = 1e-6


@dataclass
class _Worst:
    """Per limit family: the least margin, where it is, and the margin of that place (ties keep the earlier)."""

    margin: dict = field(default_factory=dict)
    where: dict = field(default_factory=dict)
    place_margin: dict = field(default_factory=dict)

    def note(self, limit: str, margin: float, where: str) -> None:
        """Note ``margin`` (``1 - peak/bound``) of ``limit`` at ``where``."""
        if limit not in self.margin or margin < self.margin[limit]:
            self.margin[limit] = margin
        placed = self.place_margin.get(limit)
        if placed is None or margin < placed - _MARGIN_TIE * max(1.0, abs(1.0 - placed)):
            self.where[limit] = where
            self.place_margin[limit] = margin


def _statics_task(task, arm, wearer, capacity, capacity_limits, worst: _Worst):
    """Judge one task statically, note its margins and return whether it is feasible."""
    force_n = task.peak_force_N
    weight = task.contact.panel_mass_kg * gravity_m_s2(arm)
    heights = [task.contact.height_m] + [p.to_height_m for p in task.phases if p.to_height_m is not None]
    torque_bound = np.minimum(arm.torque_limit, capacity)
    bound_limit = [Limit.JOINT_TORQUE if arm.torque_limit[i] <= capacity[i] else capacity_limits[i] for i in range(2)]
    ok = True
    if force_n > 0.0 or weight > 0.0:
        need = weight / force_n if force_n > 0.0 else math.inf
        friction_margin = 1.0 - need / task.contact.friction if task.contact.friction > 0 else -math.inf
        worst.note(Limit.FRICTION.value, friction_margin, f"{task.name}: contact")
        ok &= friction_margin >= 0.0
    plane = arm_plane(wearer)
    for h in heights:
        point = plane.point(task.wearer.wall_distance_m, h)
        try:
            branches = arm.inverse_kinematics(point)
        except ReachError:
            r = math.hypot(*point)
            worst.note(Limit.REACH.value, 1.0 - r / arm.reach_m[1], f"{task.name}: {h:g} m")
            ok = False
            continue
        worst.note(Limit.REACH.value, 1.0 - math.hypot(*point) / arm.reach_m[1], f"{task.name}: {h:g} m")
        q = np.array([s.q for s in branches if s.within_range]).reshape(-1, 2)
        if not len(q):
            worst.note(Limit.JOINT_RANGE.value, -1.0, f"{task.name}: {h:g} m")
            ok = False
            continue
        ratios = np.abs(static_torques_batch(arm, q, (force_n, weight))) / torque_bound
        ratio = ratios[int(np.argmin(ratios.max(axis=1)))]
        for i, name in enumerate(("shoulder", "elbow")):
            worst.note(bound_limit[i].value, 1.0 - ratio[i], f"{task.name}: {name}")
        ok &= bool(np.all(ratio <= 1.0 + 1e-9))
    return ok


def _pipeline_task(result, worst: _Worst):
    for peak in result.peaks:
        if peak.bound and math.isfinite(peak.bound) and peak.bound > 0:
            worst.note(peak.limit.value, 1.0 - peak.peak / peak.bound, f"{result.task.name}: {peak.where}")
    return bool(result.feasible)


def evaluate_design(
    overrides: dict, task_paths, evaluator: Evaluator = Evaluator.PIPELINE, *, pipeline=None
) -> DesignRow:
    """Judge one design (parameter ``overrides``) on the tasks in ``task_paths``.

    ``pipeline``: a :class:`~srl_planner.pipeline.Pipeline` of this design to reuse (its
    planner keeps its solvers); by default one is built.

    A task that cannot be judged (an invalid file, a solver that fails with a
    ``RuntimeError``, a numerical error) counts as infeasible and its message is kept in
    :attr:`DesignRow.errors` (shown in :func:`format_table`).

    Raises:
        ParameterError: an unknown key or a value out of range in ``overrides``.

    """
    from ..tasks import load_task

    evaluator = Evaluator(evaluator)
    start = time.perf_counter()
    base = SrlParams.default()
    params = base.with_overrides(dict(overrides)) if overrides else base
    names, feasible, expected, errors = [], [], [], {}
    worst = _Worst()
    if evaluator is Evaluator.PIPELINE:
        from ..pipeline import Pipeline

        if pipeline is None:
            pipeline = Pipeline(params if overrides else None)
        elif pipeline.params != params:
            raise InputError("evaluate_design: the pipeline's design differs from the overrides")
    else:
        from ..actuation.hydraulics import joint_torque_capacity, joint_torque_capacity_limits
        from ..model.arm import Arm
        from ..model.wearer import Wearer

        arm = Arm.default() if not overrides else Arm.from_params(params)
        wearer = Wearer(arm)
        capacity = joint_torque_capacity(params)
        capacity_limits = joint_torque_capacity_limits(params)
    for path in task_paths:
        name = Path(path).stem
        exp = False
        try:
            task = load_task(path)
            name = task.name
            exp = task.expect is not None and bool(task.expect.feasible)
            noted = worst if exp else _Worst()
            if evaluator is Evaluator.PIPELINE:
                ok = _pipeline_task(pipeline.plan(task, track=False), noted)  # verdicts and peaks only
            else:
                ok = _statics_task(task, arm, wearer, capacity, capacity_limits, noted)
        except SrlError as exc:
            errors[name] = str(exc)
            ok = False
        except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:
            # A solver failure on one task must not end a sweep of hundreds of designs;
            # it is recorded, counted infeasible and shown in the table.
            errors[name] = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
            ok = False
        names.append(name)
        feasible.append(bool(ok))
        expected.append(exp)
    return DesignRow(
        overrides=dict(overrides),
        evaluator=evaluator,
        tasks=tuple(names),
        feasible=tuple(feasible),
        expected=tuple(expected),
        worst_margin=worst.margin,
        worst_where=worst.where,
        errors=errors,
        elapsed_s=time.perf_counter() - start,
    )


def default_sweep(variables: tuple[DesignVariable, ...] = DESIGN_VARIABLES) -> list[dict]:
    """List the default design, then each variable at each of its values with the others at default."""
    designs: list[dict] = [{}]
    for var in variables:
        designs += [{var.key: float(v)} for v in var.values]
    return designs


def grid_sweep(grid: dict) -> list[dict]:
    """Every combination of ``{key: [values]}`` (a full factorial)."""
    if not grid:
        raise InputError("grid_sweep needs at least one parameter with values")
    keys = list(grid)
    for k in keys:
        if not grid[k]:
            raise InputError(f"grid_sweep: parameter {k} has no values")
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in keys))]


def _design_label(row: DesignRow) -> str:
    if not row.overrides:
        return "default"
    return ", ".join(f"{k.split('.')[-1]}={v:g}" for k, v in row.overrides.items())


def format_table(rows: list[DesignRow]) -> str:
    """Readable table: design, feasible count, matches, worst margins."""
    limits = sorted({k for r in rows for k in r.worst_margin})
    head = (
        f"{'design':<34} {'feasible':>9} {'match':>6} "
        + " ".join(f"{name[:13]:>13}" for name in limits)
        + f" {'errors':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = " ".join(
            f"{100 * r.worst_margin[name]:12.1f}%" if name in r.worst_margin else f"{'-':>13}" for name in limits
        )
        lines.append(
            f"{_design_label(r):<34} {r.n_feasible:>4}/{len(r.tasks):<4} {r.n_matching:>6} {cells} {len(r.errors):>6}"
        )
    for r in rows:
        for task, message in r.errors.items():
            lines.append(f"error: {_design_label(r)}: {task}: {message[:160]}")
    lines.append("margins: worst 1 - peak/bound over the tasks expected feasible (negative: violated)")
    return "\n".join(lines)
