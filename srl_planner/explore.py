"""Design exploration: sweep design parameters over the task library.

A *design* is a set of parameter overrides (``{"arm.link1_length_m": 0.5}``, keys as in
:meth:`~srl_planner.params.SrlParams.with_overrides`). :func:`evaluate_design` plans every
task with that design and returns a :class:`DesignRow`: how many tasks are feasible, how
many match their ``[expect]`` verdict, and the worst margin of every limit family.

Two evaluators (:class:`Evaluator`):

* ``PIPELINE`` (default): the full pipeline, :func:`srl_planner.pipeline.plan_task` —
  planner, allocation, verdict; what ``srl-plan check`` runs.
* ``STATICS``: static feasibility of each task's contact points (inverse kinematics, joint
  ranges, joint torque at the peak force with the panel's weight, the actuation chain's
  torque capacity, the friction cone): milliseconds a design, for wide sweeps and tests.

:func:`run_sweep` evaluates many designs on a local process pool (default) or on an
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
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError, SrlError
from .feasibility import Limit
from .params import SrlParams

__all__ = [
    "Evaluator",
    "DesignVariable",
    "DESIGN_VARIABLES",
    "DesignRow",
    "evaluate_design",
    "default_sweep",
    "grid_sweep",
    "run_sweep",
    "plot_coverage",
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


def _note_margin(row_margin: dict, row_where: dict, limit: str, margin: float, where: str) -> None:
    if limit not in row_margin or margin < row_margin[limit]:
        row_margin[limit] = margin
        row_where[limit] = where


def _statics_task(task, params: SrlParams, arm, wearer, capacity, capacity_limits, margins, where_of):
    """Judge one task statically, note its margins and return whether it is feasible."""
    from .errors import ReachError

    g = 9.81  # [m/s²]
    force_n = task.peak_force_N
    weight = task.contact.panel_mass_kg * g
    heights = [task.contact.height_m] + [p.to_height_m for p in task.phases if p.to_height_m is not None]
    torque_bound = np.minimum(arm.torque_limit, capacity)
    bound_limit = [Limit.JOINT_TORQUE if arm.torque_limit[i] <= capacity[i] else capacity_limits[i] for i in range(2)]
    ok = True
    if force_n > 0.0 or weight > 0.0:
        need = weight / force_n if force_n > 0.0 else math.inf
        friction_margin = 1.0 - need / task.contact.friction if task.contact.friction > 0 else -math.inf
        _note_margin(margins, where_of, Limit.FRICTION.value, friction_margin, f"{task.name}: contact")
        ok &= friction_margin >= 0.0
    mount_height = wearer.mount_height_m
    for h in heights:
        point = (task.wearer.wall_distance_m - params.mount.forward_m, h - mount_height)
        try:
            branches = arm.inverse_kinematics(point)
        except ReachError:
            r = math.hypot(*point)
            _note_margin(margins, where_of, Limit.REACH.value, 1.0 - r / arm.reach_m[1], f"{task.name}: {h:g} m")
            ok = False
            continue
        _note_margin(
            margins, where_of, Limit.REACH.value, 1.0 - math.hypot(*point) / arm.reach_m[1], f"{task.name}: {h:g} m"
        )
        best = None
        for s in branches:
            if not s.within_range:
                continue
            tau = arm.static_torques(s.q, (force_n, weight))
            ratio = np.abs(tau) / torque_bound
            if best is None or ratio.max() < best[0].max():
                best = (ratio, s)
        if best is None:
            _note_margin(margins, where_of, Limit.JOINT_RANGE.value, -1.0, f"{task.name}: {h:g} m")
            ok = False
            continue
        ratio, _ = best
        for i, name in enumerate(("shoulder", "elbow")):
            _note_margin(margins, where_of, bound_limit[i].value, 1.0 - ratio[i], f"{task.name}: {name}")
        ok &= bool(np.all(ratio <= 1.0 + 1e-9))
    return ok


def _pipeline_task(result, margins, where_of):
    for peak in result.peaks:
        if peak.bound and math.isfinite(peak.bound) and peak.bound > 0:
            _note_margin(
                margins, where_of, peak.limit.value, 1.0 - peak.peak / peak.bound, f"{result.task.name}: {peak.where}"
            )
    return bool(result.feasible)


def evaluate_design(overrides: dict, task_paths, evaluator: Evaluator = Evaluator.PIPELINE) -> DesignRow:
    """Judge one design (parameter ``overrides``) on the tasks in ``task_paths``.

    A task that cannot be judged (an invalid file, a solver that fails with a
    ``RuntimeError``, a numerical error) counts as infeasible and its message is kept in
    :attr:`DesignRow.errors` (shown in :func:`format_table`).

    Raises:
        ParameterError: an unknown key or a value out of range in ``overrides``.

    """
    from .tasks import load_task

    evaluator = Evaluator(evaluator)
    start = time.perf_counter()
    base = SrlParams.default()
    params = base.with_overrides(dict(overrides)) if overrides else base
    names, feasible, expected, errors = [], [], [], {}
    margins: dict = {}
    where_of: dict = {}
    if evaluator is Evaluator.PIPELINE:
        from .pipeline import Pipeline

        pipeline = Pipeline(params if overrides else None)
    else:
        from .actuation.hydraulics import joint_torque_capacity, joint_torque_capacity_limits
        from .model.arm import Arm
        from .model.wearer import Wearer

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
            m, w = (margins, where_of) if exp else ({}, {})
            if evaluator is Evaluator.PIPELINE:
                ok = _pipeline_task(pipeline.plan(task), m, w)
            else:
                ok = _statics_task(task, params, arm, wearer, capacity, capacity_limits, m, w)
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
        worst_margin=margins,
        worst_where=where_of,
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


class _Progress:
    """A tqdm progress bar with ETA on stderr, from 0/N designs."""

    def __init__(self, total: int, enabled: bool, stream=None):
        from tqdm import tqdm

        self.bar = tqdm(
            total=total,
            file=stream or sys.stderr,
            disable=not enabled,
            desc="explore",
            bar_format="{desc}: {percentage:3.0f}%|{bar:30}| {n_fmt}/{total_fmt} designs [{elapsed}<{remaining}]",
        )
        self.bar.refresh()  # 0/N at once, before the first design is done

    def step(self) -> None:
        self.bar.update(1)
        if self.bar.n >= self.bar.total:
            self.bar.close()


def run_sweep(
    designs: list[dict],
    task_paths,
    *,
    evaluator: Evaluator = Evaluator.PIPELINE,
    scheduler: str | None = None,
    client=None,
    workers: int | None = None,
    progress: bool = True,
    stream=None,
) -> list[DesignRow]:
    """Evaluate ``designs`` on ``task_paths``; rows in the order of ``designs``.

    Args:
        designs: parameter overrides, one dict per design.
        task_paths: task files.
        evaluator: :class:`Evaluator`.
        scheduler: address of a running Dask scheduler (``"tcp://host:8786"``); the work
            goes to its workers.
        client: a ``distributed.Client`` to use instead of ``scheduler``.
        workers: local process-pool size (default: the number of CPUs); 1 runs in-process.
        progress: draw the progress bar.
        stream: where the progress bar goes (default: stderr).

    """
    if not designs:
        raise InputError("run_sweep needs at least one design")
    paths = [str(p) for p in task_paths]
    if not paths:
        raise InputError("run_sweep needs at least one task file")
    evaluator = Evaluator(evaluator)
    bar = _Progress(len(designs), progress, stream)
    rows: list[DesignRow | None] = [None] * len(designs)
    if scheduler is not None or client is not None:
        from distributed import Client, as_completed

        own = client is None
        if own:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
        try:
            futures = [client.submit(evaluate_design, d, paths, evaluator, pure=False) for d in designs]
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                rows[index[fut.key]] = fut.result()
                bar.step()
        finally:
            if own:
                client.close()
        return rows  # type: ignore[return-value]
    if workers == 1:
        for i, d in enumerate(designs):
            rows[i] = evaluate_design(d, paths, evaluator)
            bar.step()
        return rows  # type: ignore[return-value]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures import as_completed as cf_completed

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(evaluate_design, d, paths, evaluator): i for i, d in enumerate(designs)}
        for fut in cf_completed(futures):
            rows[futures[fut]] = fut.result()
            bar.step()
    return rows  # type: ignore[return-value]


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


def plot_coverage(rows: list[DesignRow], path: str | Path) -> Path:
    """Feasible-task coverage vs each varied parameter (default design marked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    base = next((r for r in rows if not r.overrides), None)
    keys = sorted({k for r in rows for k in r.overrides})
    if not keys:
        raise InputError("plot_coverage needs rows that vary at least one parameter")
    defaults = SrlParams.default()
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.2), squeeze=False, sharey=True)
    for ax, key in zip(axes[0], keys, strict=True):
        section, name = key.split(".")
        default_value = getattr(getattr(defaults, section), name)
        pts = [(r.overrides[key], r.n_feasible) for r in rows if set(r.overrides) == {key}]
        if base is not None:
            pts.append((default_value, base.n_feasible))
        pts.sort()
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-")
        if base is not None:
            ax.plot([default_value], [base.n_feasible], "r*", ms=12, label="default")
        ax.set_xlabel(key, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("feasible tasks")
    n = len(rows[0].tasks) if rows else 0
    axes[0, 0].set_ylim(-0.5, n + 0.5)
    fig.suptitle(f"Feasible-task coverage ({rows[0].evaluator.value} evaluator, {n} tasks)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
