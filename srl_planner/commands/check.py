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
        """JSON-ready dict of the row."""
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
    """Command-line options of ``check``."""
    parser.add_argument("paths", nargs="*", help="task files or folders (default: the packaged tasks/)")
    parser.add_argument("--json", action="store_true", help="print one JSON object with every row")
    parser.add_argument("--params", metavar="FILE", help="parameter file (default: robots/srl_2dof.toml)")
    parser.add_argument("--write-golden", metavar="FILE", help="store the feasible tasks' peak values in FILE (JSON)")
    parser.add_argument(
        "--golden", metavar="FILE", help="compare the feasible tasks' peaks with FILE; moved values fail"
    )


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


GOLDEN_REL_TOL = 1e-3  # relative tolerance on golden peak values
GOLDEN_ABS_TOL = {"joint_torque_Nm": 1e-3, "line_pressure_Pa": 100.0, "clutch_torque_Nm": 1e-4}  # [N·m], [Pa], [N·m]


def compare_with_golden(rows: list[CheckRow], golden: dict) -> list[str]:
    """Messages for every feasible task whose peaks moved from the stored golden values.

    A value matches when ``|new - old| <= GOLDEN_ABS_TOL[key] + GOLDEN_REL_TOL * |old|``: the
    solver converges to 1e-8, so a move beyond 0.1 % is a change of the model, not noise.
    """
    problems: list[str] = []
    for r in rows:
        if r.got != "feasible" or r.peaks is None:
            continue
        if r.task not in golden:
            problems.append(f"{r.task}: no golden values stored (srl-plan check --write-golden FILE)")
            continue
        old = golden[r.task]
        for key, abs_tol in GOLDEN_ABS_TOL.items():
            new_values = r.peaks[key]
            old_values = old[key]
            if isinstance(new_values, dict):
                pairs = [(f"{key}.{k}", new_values[k], old_values.get(k)) for k in new_values]
            else:
                if len(new_values) != len(old_values):
                    problems.append(f"{r.task}: {key} has {len(new_values)} values, golden {len(old_values)}")
                    continue
                pairs = [(f"{key}[{i}]", n, o) for i, (n, o) in enumerate(zip(new_values, old_values, strict=True))]
            for name, n, o in pairs:
                if o is None or abs(n - o) > abs_tol + GOLDEN_REL_TOL * abs(o):
                    problems.append(f"{r.task}: {name} = {n:.6g}, golden {o if o is None else f'{o:.6g}'}")
    return problems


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
    """Run ``check``; returns the exit code."""
    from ..params import load_params

    params = load_params(args.params) if args.params else None
    rows = check_tasks(args.paths, params=params, progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    if args.write_golden:
        golden = {r.task: r.peaks for r in rows if r.match and r.peaks is not None and r.got == "feasible"}
        Path(args.write_golden).write_text(json.dumps(golden, indent=2, sort_keys=True) + "\n")
        print(f"wrote {len(golden)} golden rows to {args.write_golden}", file=sys.stderr)
    moved: list[str] = []
    if args.golden:
        try:
            golden = json.loads(Path(args.golden).read_text())
        except (OSError, ValueError) as exc:
            raise SrlError(f"{args.golden}: cannot read golden values ({exc})") from None
        moved = compare_with_golden(rows, golden)
    if args.json:
        print(
            json.dumps(
                {"rows": [r.to_json() for r in rows], "all_match": all(r.match for r in rows), "golden_moved": moved}
            )
        )
    else:
        print(table(rows))
        for line in moved:
            print(f"golden moved: {line}")
    if any(r.error for r in rows):
        return 2
    return 0 if all(r.match for r in rows) and not moved else 1
