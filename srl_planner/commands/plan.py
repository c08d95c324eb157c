"""``srl-plan plan TASK.toml [--out DIR] [--json]``: plan one task.

Everything that can be refused is refused before the work starts: the task file
(regular file, schema, size of the planner grid), ``--params``, and ``--out``
(a folder that can be written). Stage lines go to stderr (``--quiet`` silences
them); stdout holds the summary or the JSON document only.

Exit 0 feasible, 1 infeasible, 2 invalid input.
"""

from __future__ import annotations

import argparse
import json

from ._options import add_knots_per_second, add_quiet, knots_per_second, load_params_arg, planner_options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options of ``plan``."""
    parser.add_argument("task", help="task file (TOML)")
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="write plan.json, trajectory.csv, plots and scene.html into DIR (outputs of earlier runs are replaced)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    parser.add_argument("--params", metavar="FILE", help="parameter file (default: robots/srl_2dof.toml)")
    parser.add_argument("--no-scene", action="store_true", help="with --out, skip scene.html")
    add_knots_per_second(parser)
    add_quiet(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="print the solver's iteration log")


def run(args: argparse.Namespace) -> int:
    """Run ``plan``; returns the exit code."""
    from ..core.params import SrlParams
    from ..progress import Stages
    from ..task_bounds import check_task_for_design, check_task_size
    from ..tasks import load_task

    stages = Stages("plan", quiet=args.quiet)
    kps = knots_per_second(args)
    task = load_task(args.task)
    intervals = check_task_size(task, kps)
    params = load_params_arg(args.params) if args.params else None
    check_task_for_design(task, params or SrlParams.default())
    out = None
    if args.out:
        from ..report.outputs import OutputDir

        out = OutputDir(args.out, command="plan", on_wait=stages.note).prepare()

    stages.start("loading the arm, the wearer and the planner")
    from ..pipeline import Pipeline
    from ..report import summary

    pipeline = Pipeline(params, planner_options={**planner_options(kps), "verbose": args.verbose, "log": stages.start})
    stages.start(f"planning {task.name} ({task.duration_s:g} s, {intervals} intervals)")
    result = pipeline.plan(task)
    written = {}
    if out is not None:
        from ..report.plan_document import write_plan_outputs

        stages.start(f"writing into {out.path}")
        written = write_plan_outputs(result, out, scene=not args.no_scene, knots_per_second=kps, intervals=intervals)
    stages.done()
    if args.json:
        from ..report.plan_document import plan_document

        print(json.dumps(plan_document(result, knots_per_second=kps, intervals=intervals)))
    else:
        print(summary(result))
        for name, path in written.items():
            print(f"  wrote {name}: {path}")
    return 0 if result.feasible else 1
