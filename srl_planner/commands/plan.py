"""``srl-plan plan TASK.toml [--out DIR] [--json]``: plan one task.

Exit 0 feasible, 1 infeasible, 2 invalid input.
"""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options of ``plan``."""
    parser.add_argument("task", help="task file (TOML)")
    parser.add_argument("--out", metavar="DIR", help="write plan.json, plots and scene.html into DIR")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    parser.add_argument("--params", metavar="FILE", help="parameter file (default: robots/srl_2dof.toml)")
    parser.add_argument("--no-scene", action="store_true", help="with --out, skip scene.html")
    parser.add_argument("-v", "--verbose", action="store_true", help="print the solver's iteration log")


def run(args: argparse.Namespace) -> int:
    """Run ``plan``; returns the exit code."""
    from ..params import load_params
    from ..tasks import load_task

    task = load_task(args.task)
    params = load_params(args.params) if args.params else None

    from ..pipeline import Pipeline, plan_task
    from ..planning.stages import StageLog
    from ..report import summary, write_report

    stages = StageLog("srl-plan plan")
    pipeline = Pipeline(params, planner_options={"verbose": args.verbose, "log": stages})
    result = plan_task(task, pipeline=pipeline)
    stages.close()
    written = write_report(result, args.out, scene=not args.no_scene) if args.out else {}
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        print(summary(result))
        for name, path in written.items():
            print(f"  wrote {name}: {path}")
    return 0 if result.feasible else 1
