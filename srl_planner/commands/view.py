"""``srl-plan view TASK.toml``: plan a task and play it in meshcat, served on 127.0.0.1.

Prints the viewer's URL, then serves until Ctrl-C (or for ``--duration-s``
seconds) and stops the server. Exit 0 feasible, 1 infeasible (the relaxed
plan is still shown), 2 invalid input.
"""

from __future__ import annotations

import argparse
import math
import time

from ..core import interrupt
from ..core.errors import InputError
from ._options import add_knots_per_second, add_quiet, knots_per_second, load_params_arg, planner_options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the task path and the server options to ``parser``."""
    parser.add_argument("task", help="task file (TOML)")
    parser.add_argument(
        "--port", type=int, default=None, help="web server port on 127.0.0.1 (default: first free from 7000)"
    )
    parser.add_argument("--no-browser", action="store_true", help="print the URL only; do not open a browser")
    parser.add_argument("--duration-s", type=float, default=None, help="serve for this many seconds, then exit")
    parser.add_argument("--params", metavar="FILE", help="parameter file (default: robots/srl_2dof.toml)")
    parser.add_argument("--paused", action="store_true", help="load the animation without playing it")
    add_knots_per_second(parser)
    add_quiet(parser)


def run(args: argparse.Namespace) -> int:
    """Plan the task, serve its animation, stop the server; returns the exit code."""
    if args.duration_s is not None and not (math.isfinite(args.duration_s) and args.duration_s >= 0.0):
        raise InputError(f"--duration-s = {args.duration_s!r} must be a finite number of seconds >= 0")
    if args.port is not None and not (1 <= args.port <= 65535):
        raise InputError(f"--port = {args.port!r} must be a TCP port in [1, 65535]")

    from ..core.params import SrlParams
    from ..progress import Stages
    from ..task_bounds import check_task_for_design, check_task_size
    from ..tasks import load_task

    stages = Stages("view", quiet=args.quiet)
    kps = knots_per_second(args)
    task = load_task(args.task)
    intervals = check_task_size(task, kps)
    params = load_params_arg(args.params) if args.params else None
    check_task_for_design(task, params or SrlParams.default())
    stages.start("loading the arm, the wearer and the planner")
    from ..pipeline import Pipeline
    from ..viz import show

    pipeline = Pipeline(params, planner_options=planner_options(kps))
    stages.start(f"planning {task.name} ({task.duration_s:g} s, {intervals} intervals)")
    result = pipeline.plan(task)
    if result.trajectory is None:  # judged before any plan (out of reach, say): the verdict, nothing to draw
        from ..report import summary

        stages.done()
        print(summary(result))
        print("nothing to show: no plan was made")
        return 1
    stages.start("starting the meshcat server")
    verdict = "feasible" if result.feasible else "NOT feasible (showing the relaxed plan)"
    print(f"{task.name}: {verdict}")
    with show(result, port=args.port, open_browser=not args.no_browser, play=not args.paused) as view:
        stages.done()
        try:
            if args.duration_s is None:
                print("serving; press Ctrl-C to stop", flush=True)
                while view.server.running:
                    time.sleep(0.5)
            else:
                deadline = time.monotonic() + args.duration_s
                while view.server.running and time.monotonic() < deadline:
                    time.sleep(min(0.2, max(0.0, deadline - time.monotonic())))
        except KeyboardInterrupt:  # the way to stop the server: not an interrupted command
            interrupt.handled()
    print("meshcat server stopped")
    return 0 if result.feasible else 1
