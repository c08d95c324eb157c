"""``srl-plan check [PATHS...]``: plan every task and compare with its ``[expect]``.

Exit 0 when every task matches, 1 on any mismatch, 2 when a file is invalid
(the other files are still checked).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import SrlError


@dataclass(frozen=True)
class CheckRow:
    """One task's check: what was expected, what was found, and whether they match."""

    file: str
    task: str
    expected: str
    got: str
    limits: tuple[str, ...]
    match: bool
    error: str | None
    time_s: float
    peaks: dict | None = None

    def to_json(self) -> dict:
        return {
            "file": self.file,
            "task": self.task,
            "expected": self.expected,
            "got": self.got,
            "limits": list(self.limits),
            "match": self.match,
            "error": self.error,
            "time_s": self.time_s,
        }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="*", help="task files or folders (default: the packaged tasks/)")
    parser.add_argument("--json", action="store_true", help="print one JSON object with every row")
    parser.add_argument("--params", metavar="FILE", help="parameter file (default: robots/srl_2dof.toml)")
    parser.add_argument("--write-golden", metavar="FILE", help="store the feasible tasks' peak values in FILE (JSON)")


def _verdict_text(feasible: bool, limits) -> str:
    return "feasible" if feasible else "infeasible(" + ",".join(limits) + ")"


def check_tasks(paths, *, params=None, progress=None) -> list[CheckRow]:
    """Plan each task file under ``paths`` and compare with its expectation."""
    import time

    from ..pipeline import Pipeline
    from ..report import limit_names
    from ..tasks import load_task, task_files

    files = task_files(list(paths) if paths else None)
    pipeline = None
    rows: list[CheckRow] = []
    for i, path in enumerate(files, 1):
        if progress:
            progress(f"[{i}/{len(files)}] {path.name}")
        start = time.perf_counter()
        try:
            task = load_task(path)
        except SrlError as exc:
            rows.append(CheckRow(str(path), path.stem, "-", "invalid", (), False, str(exc), 0.0))
            continue
        if pipeline is None:
            pipeline = Pipeline(params)
        result = pipeline.plan(task)
        got = limit_names(result)
        expected = tuple(x.value for x in task.expect.limits)
        match = result.feasible == task.expect.feasible and set(expected) <= set(got)
        json_peaks = result.to_json()["peaks"]
        rows.append(
            CheckRow(
                str(path),
                task.name,
                _verdict_text(task.expect.feasible, expected),
                _verdict_text(result.feasible, got),
                tuple(got),
                match,
                None,
                time.perf_counter() - start,
                json_peaks,
            )
        )
    return rows


def table(rows: list[CheckRow]) -> str:
    """The check table as printed."""
    width = max([len(r.task) for r in rows] + [4])
    lines = [f"{'task':<{width}}  {'expected':<28} {'got':<40} {'time':>6}  result"]
    for r in rows:
        result = "ok" if r.match else ("INVALID" if r.error else "MISMATCH")
        lines.append(f"{r.task:<{width}}  {r.expected:<28} {r.got:<40} {r.time_s:5.1f}s  {result}")
        if r.error:
            lines.append(f"{'':<{width}}  {r.error}")
    ok = sum(r.match for r in rows)
    lines.append(f"{ok}/{len(rows)} tasks match their expectation")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..params import load_params

    params = load_params(args.params) if args.params else None
    rows = check_tasks(args.paths, params=params, progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    if args.write_golden:
        golden = {r.task: r.peaks for r in rows if r.match and r.peaks is not None and r.got == "feasible"}
        Path(args.write_golden).write_text(json.dumps(golden, indent=2, sort_keys=True) + "\n")
        print(f"wrote {len(golden)} golden rows to {args.write_golden}", file=sys.stderr)
    if args.json:
        print(json.dumps({"rows": [r.to_json() for r in rows], "all_match": all(r.match for r in rows)}))
    else:
        print(table(rows))
    if any(r.error for r in rows):
        return 2
    return 0 if all(r.match for r in rows) else 1
