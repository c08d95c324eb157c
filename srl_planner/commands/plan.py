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


def run(args: argparse.Namespace) -> int:
    """Run ``plan``; returns the exit code."""
    from ..params import load_params
    from ..tasks import load_task

    task = load_task(args.task)
    params = load_params(args.params) if args.params else None

    from ..pipeline import plan_task
    from ..report import summary, write_report

    result = plan_task(task, params=params)
    written = write_report(result, args.out, scene=not args.no_scene) if args.out else {}
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        print(summary(result))
        for name, path in written.items():
            print(f"  wrote {name}: {path}")
    return 0 if result.feasible else 1
