"""``srl-plan demo``: the paper's panel-holding case, end to end.

First the statics of 23 N pushed into a wall at chest height (joint torques and
force capability on both elbow branches), then the whole pipeline on
``tasks/panel_hold_drilling.toml``: plan, allocation to the four clutches,
verdict, and the report (JSON, plots, meshcat scene) written to ``--out``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..model import JOINT_NAMES, Arm
from ..model.geometry import arm_plane_point
from ..model.wearer import Wearer

PANEL_FORCE_N = 23.0  # [N] paper, Section IV-D
WALL_DISTANCE_M = 0.55  # [m] from the pelvis frame, horizontal (assumption, as tasks/panel_hold_drilling.toml)
CONTACT_HEIGHT_M = 1.20  # [m] above the ground: chest height of the human model (assumption)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options of ``demo``."""
    parser.add_argument("--force-N", type=float, default=PANEL_FORCE_N, help="force pushed into the wall [N]")
    parser.add_argument("--height-m", type=float, default=CONTACT_HEIGHT_M, help="contact height above ground [m]")
    parser.add_argument("--wall-distance-m", type=float, default=WALL_DISTANCE_M, help="wall distance from pelvis [m]")
    parser.add_argument("--out", default="demo_out", metavar="DIR", help="report folder (default: demo_out)")
    parser.add_argument("--statics-only", action="store_true", help="print the statics table only")


def statics_table(
    arm: Arm, wearer: Wearer, force_N: float, height_m: float, wall_distance_m: float
) -> tuple[str, bool]:
    """The statics report for one wall point: text and whether it is within limits."""
    point = arm_plane_point(wearer, wall_distance_m, height_m)
    force = np.array([force_N, 0.0])  # pushed along the wall normal (+forward)
    lines = [
        f"Wearer: human {wearer.human_mass_kg:.1f} kg + arm {arm.mass_kg:.1f} kg = {wearer.mass_kg:.1f} kg;"
        f" shoulder axis {wearer.mount_height_m:.3f} m above the ground",
        f"Wall contact: {force_N:g} N into a wall {wall_distance_m:g} m ahead of the pelvis, {height_m:g} m up"
        f" -> ({point[0]:.3f}, {point[1]:.3f}) m from the shoulder axis",
        "",
        f"{'branch':<11} {'q1 [deg]':>9} {'q2 [deg]':>9} {'tau1 [N.m]':>11} {'tau2 [N.m]':>11}"
        f" {'ratio1':>7} {'ratio2':>7} {'Fmax [N]':>9}  verdict",
    ]
    ok_any = False
    for sol in arm.inverse_kinematics(point):
        q = sol.q
        deg = np.degrees(q)
        if not sol.within_range:
            lines.append(f"{sol.branch:<11} {deg[0]:9.1f} {deg[1]:9.1f}   outside the joint range")
            continue
        tau = arm.static_torques(q, force)
        ratio = np.abs(tau) / arm.torque_limit
        fmax = arm.max_force(q, (1.0, 0.0))
        ok = bool(np.all(ratio <= 1.0))
        ok_any |= ok
        lines.append(
            f"{sol.branch:<11} {deg[0]:9.1f} {deg[1]:9.1f} {tau[0]:11.2f} {tau[1]:11.2f}"
            f" {ratio[0]:7.2f} {ratio[1]:7.2f} {fmax:9.1f}  {'within limits' if ok else 'exceeds a torque limit'}"
        )
    limits = ", ".join(
        f"{n} {t:g} N.m, [{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
        for n, t, lo, hi in zip(JOINT_NAMES, arm.torque_limit, arm.lower, arm.upper, strict=False)
    )
    lines += ["", f"Limits: {limits}", f"Verdict: {'WITHIN LIMITS' if ok_any else 'NOT FEASIBLE'}"]
    return "\n".join(lines), ok_any


def run(args: argparse.Namespace) -> int:
    """Run the demo; returns the exit code."""
    from ..core.errors import InputError
    from ..core.params import SrlParams
    from ..core.phases import MAX_FORCE_N
    from ..task_bounds import min_wall_distance_m
    from ..tasks import HEIGHT_RANGE_M, WALL_DISTANCE_RANGE_M

    # the task files' ranges, the wall beyond the shoulder axis as there
    for name, hi, unit, lo in (
        ("force_N", MAX_FORCE_N, "N", 0.0),
        ("height_m", HEIGHT_RANGE_M[1], "m", HEIGHT_RANGE_M[0]),
        ("wall_distance_m", WALL_DISTANCE_RANGE_M[1], "m", min_wall_distance_m(SrlParams.default())),
    ):
        value = getattr(args, name)
        if not (math.isfinite(value) and lo < value <= hi):
            raise InputError(
                f"--{name.replace('_', '-')} {value:.6g} is outside the allowed range ({lo:g}, {hi:g}] {unit}"
            )
    from ..report.outputs import OutputDir

    out = None if args.statics_only else OutputDir(args.out, command="demo").prepare()  # refused before any work
    arm = Arm.default()
    wearer = Wearer(arm)
    print("== Statics: the paper's panel-holding case ==")
    text, ok = statics_table(arm, wearer, args.force_N, args.height_m, args.wall_distance_m)
    print(text)
    if out is None:
        return 0 if ok else 1

    from ..core.resources import tasks_dir
    from ..pipeline import Pipeline
    from ..progress import Stages
    from ..report import summary
    from ..report.plan_document import write_plan_outputs
    from ..task_bounds import DEFAULT_KNOTS_PER_SECOND, task_intervals
    from ..tasks import load_task

    print()
    print("== Pipeline: tasks/panel_hold_drilling.toml (plan -> allocation -> verdict) ==", flush=True)
    stages = Stages("demo")
    task = load_task(tasks_dir() / "panel_hold_drilling.toml")
    pipeline = Pipeline(arm.params, planner_options={"log": stages.start})
    stages.start(f"planning {task.name}")
    result = pipeline.plan(task)
    stages.start(f"writing into {out.path}")
    written = write_plan_outputs(result, out, knots_per_second=DEFAULT_KNOTS_PER_SECOND, intervals=task_intervals(task))
    stages.done()
    print(summary(result))
    print()
    for name, path in written.items():
        print(f"wrote {name}: {path}")
    return 0 if (ok and result.feasible) else 1
