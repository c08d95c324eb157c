"""``srl-plan explore [PATHS…]``: sweep design parameters over the task library.

Default PATHS: the packaged task library (as ``check``). Exit 0 when every task of
every design was judged, 2 on invalid input (a missing path, a bad ``--vary``, no
Dask for ``--scheduler``) or when some task could not be judged (its error is in
the table).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..core.errors import InputError
from ..core.forked import cpu_count
from ._options import add_quiet

MAX_WORKERS_PER_CPU = 4  # --workers beyond it only adds processes (each a Python with CasADi) to the same CPUs

__all__ = ["add_arguments", "run", "parse_vary"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the command's arguments."""
    from ..design.sweep import DESIGN_VARIABLES, Evaluator

    defaults = "; ".join(f"{v.key} in {list(v.values)}" for v in DESIGN_VARIABLES)
    parser.add_argument(
        "paths", nargs="*", help="task files or folders (default: the packaged task library, as `check`)"
    )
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
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask distributed scheduler, e.g. tcp://host:8786 (needs: pip install 'srl-planner[dask]')",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local process-pool size (default: CPU count; at most 4 per CPU, never more than the designs)",
    )
    parser.add_argument("--out", metavar="DIR", help="write explore.json and coverage.png there")
    parser.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr (as --quiet)")
    add_quiet(parser)


def parse_vary(items: list[str]) -> dict[str, list[float]]:
    """``["arm.link1_length_m=0.4,0.5"]`` -> ``{"arm.link1_length_m": [0.4, 0.5]}``.

    A key given twice sweeps the values of both, in order, each once (``K=0.4 --vary K=0.5`` is ``K=0.4,0.5``).
    """
    grid: dict[str, list[float]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values:
            raise InputError(f"--vary {item!r}: expected KEY=V1,V2,... e.g. arm.link1_length_m=0.4,0.5")
        try:
            numbers = [float(v) for v in values.split(",")]
        except ValueError:
            raise InputError(f"--vary {item!r}: values must be numbers separated by commas") from None
        known = grid.setdefault(key.strip(), [])
        known.extend(v for v in numbers if v not in known)
    return grid


def _require_dask() -> None:
    """One clear line when ``--scheduler`` is used without the optional Dask dependency."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError(
            "--scheduler needs Dask distributed, an optional dependency: pip install 'srl-planner[dask]'"
        ) from None


def run(args: argparse.Namespace) -> int:
    """Run the sweep and print the table; returns the exit code."""
    from ..core.params import SrlParams
    from ..core.resources import tasks_dir
    from ..design.pool import run_sweep
    from ..design.sweep import Evaluator, default_sweep, format_table, grid_sweep
    from ..progress import Stages, stderr_is_tty
    from ..report.outputs import OutputDir
    from ..report.plots import plot_coverage
    from ..tasks import task_files

    quiet = args.quiet or args.no_progress
    stages = Stages("explore", quiet=quiet)
    given = [Path(p) for p in args.paths] if args.paths else [tasks_dir()]
    missing = [str(p) for p in given if not p.exists()]
    if missing:
        raise InputError(f"no such task file or folder: {', '.join(missing)}")
    paths = task_files(given)
    if not paths:
        raise InputError(f"no task files (*.toml) in {', '.join(map(str, given))}")
    if args.workers is not None:
        most = MAX_WORKERS_PER_CPU * cpu_count()
        if not 1 <= args.workers <= most:
            raise InputError(f"--workers {args.workers}: must be between 1 and {most} ({MAX_WORKERS_PER_CPU} per CPU)")
    if args.scheduler:
        _require_dask()
    designs = default_sweep() if not args.vary else [{}] + grid_sweep(parse_vary(args.vary))
    for d in designs:  # fail fast on a bad key or value, before any work is sent out
        SrlParams.default().with_overrides(d)
    out = OutputDir(args.out, command="explore", on_wait=stages.note).prepare() if args.out else None
    stages.start(f"{len(designs)} designs x {len(paths)} tasks, {args.evaluator} evaluator")
    rows = run_sweep(
        designs,
        paths,
        evaluator=Evaluator(args.evaluator),
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not quiet and stderr_is_tty(),
    )
    stages.done()
    doc = {"evaluator": args.evaluator, "tasks": list(rows[0].tasks), "rows": [r.to_json() for r in rows]}
    coverage = any(r.overrides for r in rows)
    if out is not None:
        with out.writing() as staging:
            staging.write("json", "explore.json", json.dumps(doc, indent=2) + "\n")
            if coverage:
                staging.produce("coverage", "coverage.png", lambda path: plot_coverage(rows, path))
    if args.json:
        print(json.dumps(doc))
    else:
        print(format_table(rows))
        if out is not None:
            print(f"wrote {out.path / 'explore.json'}" + (" and coverage.png" if coverage else ""))
    errors = sum(len(r.errors) for r in rows)
    if errors:
        print(f"srl-plan explore: {errors} task evaluations failed (see the table)", file=sys.stderr)
        return 2
    return 0
