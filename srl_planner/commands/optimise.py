"""``srl-plan optimise TASK.toml``: the stance and mount that spare the wearer and the arm."""

from __future__ import annotations

import argparse
import json
import math

from ..core.errors import InputError, SolverError
from ..core.inputs import printable
from ._options import add_quiet

__all__ = ["add_arguments", "run", "format_recommendation"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the command's arguments."""
    from ..design.mounts import MOUNT_CANDIDATES

    parser.add_argument("task", help="task file (TOML)")
    parser.add_argument(
        "--mount",
        action="append",
        choices=[m.name for m in MOUNT_CANDIDATES],
        help="restrict the mount places searched (repeatable; default: all)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument(
        "--plan",
        action="store_true",
        help="also plan the task with the full pipeline at the default and recommended stance",
    )
    add_quiet(parser)


def _row(label: str, ev) -> str:
    if ev is None:
        return f"{label:<12} (no in-range inverse kinematics at the task's wall distance)"
    q = " ".join(f"{math.degrees(x):7.1f}" for x in ev.q)
    tau = " ".join(f"{x:6.1f}" for x in ev.arm_torque_Nm)
    return (
        f"{label:<12} {ev.mount.name:<15} {ev.branch:<10} {ev.wall_distance_m:6.3f} {q}   {tau}"
        f" {100 * ev.arm_torque_ratio:6.1f} {ev.worst_wearer_joint:>15} {100 * max(ev.wearer_fraction):5.1f}"
        f" {ev.objective:9.5f}  {'ok' if ev.feasible else '; '.join(ev.problems)}"
    )


def format_recommendation(recommendation, goal) -> str:
    """Format the default and recommended stances as a readable table."""
    head = (
        f"{'':<12} {'mount':<15} {'branch':<10} {'d [m]':>6} {'q1, q2 [deg]':>15}   {'tau [N.m]':>13}"
        f" {'arm %':>6} {'wearer worst':>15} {'%':>5} {'objective':>9}"
    )
    lines = [
        f"Contact {goal.height_m:g} m above the ground, force on the wall (forward, up) ="
        f" ({goal.force_on_env[0]:g}, {goal.force_on_env[1]:g}) N;"
        f" the task stands {goal.wall_distance_m:g} m from the wall",
        "",
        head,
        _row("default", recommendation.default),
        _row("recommended", recommendation.best),
    ]
    if recommendation.default is not None:
        before, after = recommendation.default.objective, recommendation.best.objective
        lines.append(f"\nobjective {before:.5f} -> {after:.5f} ({100 * (after - before) / before:+.1f} %)")
    lines.append("\nAll candidates (best of each mount and branch):")
    lines += [_row("", ev) for ev in recommendation.candidates]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Optimise the task's stance and print the comparison; returns the exit code.

    0: a stance recommended (with ``--plan``: and the task plans feasible at it); 1: no feasible stance on
    any mount (the reason printed, or ``{"task", "feasible": false, "reason"}`` with ``--json``), or with
    ``--plan`` the task plans infeasible at the recommended stance (its violations printed; the statics that
    recommended it do not see e.g. the joints' speed).
    """
    from ..design.mounts import MOUNT_CANDIDATES, goal_from_task
    from ..design.stance import optimise_stance, plan_stance

    try:
        from ..tasks import load_task
    except ImportError as exc:  # the task module is part of the package; a broken install says so
        raise InputError(f"task files cannot be read: {exc}") from None
    from ..progress import Stages
    from ..task_bounds import check_task_size

    stages = Stages("optimise", quiet=args.quiet)
    task = load_task(args.task)
    if args.plan:
        check_task_size(task)  # before any work: --plan runs the planner twice
    goal = goal_from_task(task)
    mounts = tuple(m for m in MOUNT_CANDIDATES if not args.mount or m.name in args.mount)
    stages.start(f"searching {len(mounts)} mount places and both elbow branches")
    try:
        recommendation = optimise_stance(goal, mounts=mounts)
    except SolverError as exc:  # a verdict on the task, not bad input: exit 1, and --json still prints one object
        stages.done()
        if args.json:
            print(json.dumps({"task": task.name, "feasible": False, "reason": str(exc)}))
        else:
            print(f"Task {task.name}: {printable(task.description)}")
            print(f"infeasible: {exc}")
        return 1
    planned = {}
    if args.plan:
        for label, stance in (("default", recommendation.default), ("recommended", recommendation.best)):
            if stance is not None:
                stages.start(f"planning {task.name} at the {label} stance")
                result = plan_stance(task, stance)
                planned[label] = {
                    "feasible": bool(result.feasible),
                    "violations": [v.to_json() for v in result.verdict.violations],
                }
    stages.done()
    if args.json:
        doc = {"task": task.name, "feasible": True, **recommendation.to_json()}
        if args.plan:
            doc["planned"] = planned
            doc["feasible"] = planned.get("recommended", {}).get("feasible") is not False  # as the exit code
        print(json.dumps(doc))
    else:
        print(f"Task {task.name}: {printable(task.description)}")
        print(format_recommendation(recommendation, goal))
        for label, verdict in planned.items():
            bad = "; ".join(f"{v['where']} {v['limit']}" for v in verdict["violations"])
            print(f"planned at the {label} stance: {'feasible' if verdict['feasible'] else 'infeasible: ' + bad}")
    return 1 if planned.get("recommended", {}).get("feasible") is False else 0
