"""``srl-plan explore [PATHS…]``: sweep design parameters over the task library."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import InputError

__all__ = ["add_arguments", "run", "parse_vary"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the command's arguments."""
    from ..explore import DESIGN_VARIABLES, Evaluator

    defaults = "; ".join(f"{v.key} in {list(v.values)}" for v in DESIGN_VARIABLES)
    parser.add_argument("paths", nargs="*", default=["tasks"], help="task files or folders (default: tasks/)")
    parser.add_argument(
        "--vary",
        action="append",
        metavar="KEY=V1,V2,...",
        help=f"parameter values to sweep, full factorial when repeated (default, one at a time: {defaults})",
    )
    parser.add_argument(
        "--evaluator",
        choices=[e.value for e in Evaluator],
        default=Evaluator.PIPELINE.value,
        help="pipeline: plan every task (as `check`); statics: static contact feasibility only (fast)",
    )
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask distributed scheduler, e.g. tcp://host:8786"
    )
    parser.add_argument("--workers", type=int, default=None, help="local process-pool size (default: CPU count)")
    parser.add_argument("--out", metavar="DIR", help="write explore.json and coverage.png there")
    parser.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def parse_vary(items: list[str]) -> dict[str, list[float]]:
    """``["arm.link1_length_m=0.4,0.5"]`` -> ``{"arm.link1_length_m": [0.4, 0.5]}``."""
    grid: dict[str, list[float]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key or not values:
            raise InputError(f"--vary {item!r}: expected KEY=V1,V2,... e.g. arm.link1_length_m=0.4,0.5")
        try:
            grid[key.strip()] = [float(v) for v in values.split(",")]
        except ValueError:
            raise InputError(f"--vary {item!r}: values must be numbers separated by commas") from None
    return grid


def run(args: argparse.Namespace) -> int:
    """Run the sweep and print the table; returns the exit code."""
    from ..explore import Evaluator, default_sweep, format_table, grid_sweep, plot_coverage, run_sweep
    from ..params import SrlParams
    from ..tasks import task_files

    paths = task_files([Path(p) for p in args.paths])
    if not paths:
        raise InputError(f"no task files in {', '.join(args.paths)}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be >= 1")
    designs = default_sweep() if not args.vary else [{}] + grid_sweep(parse_vary(args.vary))
    for d in designs:  # fail fast on a bad key or value, before any work is sent out
        SrlParams.default().with_overrides(d)
    rows = run_sweep(
        designs,
        paths,
        evaluator=Evaluator(args.evaluator),
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
    )
    doc = {"evaluator": args.evaluator, "tasks": list(rows[0].tasks), "rows": [r.to_json() for r in rows]}
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "explore.json").write_text(json.dumps(doc, indent=2))
        if any(r.overrides for r in rows):
            plot_coverage(rows, out / "coverage.png")
    if args.json:
        print(json.dumps(doc))
    else:
        print(format_table(rows))
        if args.out:
            print(
                f"wrote {Path(args.out) / 'explore.json'}"
                + (" and coverage.png" if any(r.overrides for r in rows) else "")
            )
    return 0
