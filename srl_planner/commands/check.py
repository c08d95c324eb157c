"""``srl-plan check [PATHS...]``: plan every task and compare with its ``[expect]``.

The check judges verdicts and peaks: the force-tracking simulation, which never changes a
verdict, runs only with ``--track``.

A task without an ``[expect]`` table is planned and reported as *unchecked* (not a
failure). An invalid file (unreadable, malformed, too large a grid) is reported in
its row and the other files are still checked. On a terminal, a progress bar with
ETA runs on stderr (``--quiet`` hides it; without a terminal one line per task).

Exit 0 when every checked task matches, 1 on any mismatch, 2 when a file is invalid.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass

from ..core.errors import InputError, SrlError
from ._options import add_knots_per_second, add_quiet, knots_per_second, load_params_arg, planner_options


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
    checked: bool = True

    @property
    def status(self) -> str:
        """``ok``, ``unchecked`` (no ``[expect]``), ``MISMATCH`` or ``INVALID``."""
        if self.error:
            return "INVALID"
        if not self.checked:
            return "unchecked"
        return "ok" if self.match else "MISMATCH"

    def to_json(self) -> dict:
        """JSON-ready dict of the row."""
        return {
            "file": self.file,
            "task": self.task,
            "expected": self.expected,
            "got": self.got,
            "limits": list(self.limits),
            "match": self.match,
            "checked": self.checked,
            "status": self.status,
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
    parser.add_argument(
        "--track", action="store_true", help="also simulate each feasible task's force tracking (slower; as `plan`)"
    )
    add_knots_per_second(parser)
    add_quiet(parser)


def _verdict_text(feasible: bool, limits) -> str:
    return "feasible" if feasible else "infeasible(" + ",".join(limits) + ")"


def check_tasks(
    paths, *, params=None, progress=None, knots_per_second: float | None = None, track: bool = False
) -> list[CheckRow]:
    """Plan each task file under ``paths`` and compare with its expectation.

    Args:
        paths: task files or folders (default: the packaged library).
        params: the design (default: ``robots/srl_2dof.toml``).
        progress: called as ``progress(index, total, path)`` before each task and
            ``progress(total, total, None)`` at the end.
        knots_per_second: the planner's grid density [1/s] (default: the planner's).
        track: also simulate each feasible plan's force tracking (as ``plan`` does); the verdicts and
            peaks never depend on it.
    """
    import time

    from ..core.params import SrlParams
    from ..report import limit_names
    from ..task_bounds import DEFAULT_KNOTS_PER_SECOND, check_task_for_design, check_task_size
    from ..tasks import load_task, task_files

    kps = DEFAULT_KNOTS_PER_SECOND if knots_per_second is None else float(knots_per_second)
    files = task_files(list(paths) if paths else None)
    if not files:  # nothing judged is not "all match"
        raise InputError(f"no task files (*.toml) in {', '.join(map(str, paths))}")
    design = params or SrlParams.default()
    pipeline = None
    rows: list[CheckRow] = []
    for i, path in enumerate(files):
        if progress:
            progress(i, len(files), path)
        start = time.perf_counter()
        try:
            task = load_task(path)
            check_task_size(task, kps)
            check_task_for_design(task, design)
        except SrlError as exc:
            rows.append(CheckRow(str(path), path.stem, "-", "invalid", (), False, str(exc), 0.0))
            continue
        try:
            if pipeline is None:
                from ..pipeline import Pipeline

                pipeline = Pipeline(params, planner_options=planner_options(kps))
            result = pipeline.plan(task, track=track)
        except SrlError as exc:
            rows.append(CheckRow(str(path), task.name, "-", "invalid", (), False, str(exc), 0.0))
            continue
        got = limit_names(result)
        json_peaks = result.to_json()["peaks"]
        elapsed = time.perf_counter() - start
        got_text = _verdict_text(result.feasible, got)
        if task.expect is None:
            rows.append(
                CheckRow(
                    str(path), task.name, "unchecked", got_text, tuple(got), True, None, elapsed, json_peaks, False
                )
            )
            continue
        expected = tuple(x.value for x in task.expect.limits)
        match = result.feasible == task.expect.feasible and set(expected) <= set(got)
        rows.append(
            CheckRow(
                str(path),
                task.name,
                _verdict_text(task.expect.feasible, expected),
                got_text,
                tuple(got),
                match,
                None,
                elapsed,
                json_peaks,
            )
        )
    if progress:
        progress(len(files), len(files), None)
    return rows


GOLDEN_REL_TOL = 1e-3  # relative tolerance on golden peak values
GOLDEN_ABS_TOL = {"joint_torque_Nm": 1e-3, "line_pressure_Pa": 100.0, "clutch_torque_Nm": 1e-4}  # [N·m], [Pa], [N·m]


def _finite_number(value) -> bool:
    """Whether a golden value is a finite number (not a bool, text, NaN, an infinity, or an int beyond float)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer of more than about 309 digits
        return False


def compare_with_golden(rows: list[CheckRow], golden: dict) -> list[str]:
    """Messages for every feasible task whose peaks moved from the stored golden values.

    A value matches when ``|new - old| <= GOLDEN_ABS_TOL[key] + GOLDEN_REL_TOL * |old|``: the
    solver converges to 1e-8, so a move beyond 0.1 % is a change of the model, not noise. A golden
    value that is not a finite number (missing, ``NaN``, ``Infinity``, text) matches nothing.
    """
    problems: list[str] = []
    for r in rows:
        if r.got != "feasible" or r.peaks is None or not r.checked:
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
                finite = _finite_number(o)
                if not (finite and abs(n - o) <= abs_tol + GOLDEN_REL_TOL * abs(o)):  # NaN never matches
                    problems.append(f"{r.task}: {name} = {n:.6g}, golden {f'{o:.6g}' if finite else repr(o)}")
    return problems


def table(rows: list[CheckRow]) -> str:
    """The check table as printed."""
    width = max([len(r.task) for r in rows] + [4])
    lines = [f"{'task':<{width}}  {'expected':<28} {'got':<40} {'time':>6}  result"]
    for r in rows:
        lines.append(f"{r.task:<{width}}  {r.expected:<28} {r.got:<40} {r.time_s:5.1f}s  {r.status}")
        if r.error:
            lines.append(f"{'':<{width}}  {r.error}")
    checked = [r for r in rows if r.checked]
    ok = sum(r.match for r in checked)
    unchecked = len(rows) - len(checked)
    lines.append(
        f"{ok}/{len(checked)} tasks match their expectation"
        + (f"; {unchecked} unchecked (no [expect] table)" if unchecked else "")
    )
    return "\n".join(lines)


class _Progress:
    """The progress of ``check``: a tqdm bar on a terminal, else one line per task; nothing with ``--quiet``."""

    def __init__(self, quiet: bool):
        from ..progress import stderr_is_tty

        self.quiet = quiet
        self.tty = stderr_is_tty()
        self.bar = None

    def __call__(self, index: int, total: int, path) -> None:
        if self.quiet:
            return
        if not self.tty:
            if path is not None:
                print(f"[{index + 1}/{total}] {path.name}", file=sys.stderr, flush=True)
            return
        if self.bar is None:
            from ..progress import progress_bar

            self.bar = progress_bar(total, desc="check", unit="task")
        self.bar.n = index
        self.bar.set_postfix_str(path.name if path is not None else "")
        self.bar.refresh()
        if path is None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    """Run ``check``; returns the exit code."""
    from ..core.inputs import read_regular_file
    from ..report.outputs import write_file_atomic

    kps = knots_per_second(args)
    params = load_params_arg(args.params) if args.params else None
    golden_in = None
    if args.golden:  # read before the work: a bad file fails at once
        try:
            golden_in = json.loads(read_regular_file(args.golden, what="golden-values file"))
        except ValueError as exc:
            raise SrlError(f"{args.golden}: cannot read golden values (not JSON: {exc})") from None
        if not isinstance(golden_in, dict):
            raise SrlError(f"{args.golden}: golden values must be a JSON object of tasks")
        for task, entry in golden_in.items():  # the layout too, before the work
            if not isinstance(entry, dict):
                raise SrlError(f"{args.golden}: {task}: expected an object of peak values, got {type(entry).__name__}")
            for key in GOLDEN_ABS_TOL:
                if not isinstance(entry.get(key), (list, dict)):
                    raise SrlError(f"{args.golden}: {task}.{key}: expected a list or an object of peak values")
    rows = check_tasks(
        args.paths, params=params, progress=_Progress(args.quiet), knots_per_second=kps, track=args.track
    )
    if args.write_golden:
        golden = {r.task: r.peaks for r in rows if r.match and r.peaks is not None and r.got == "feasible"}
        write_file_atomic(args.write_golden, json.dumps(golden, indent=2, sort_keys=True) + "\n")
        print(f"wrote {len(golden)} golden rows to {args.write_golden}", file=sys.stderr)
    moved: list[str] = []
    if golden_in is not None:
        try:
            moved = compare_with_golden(rows, golden_in)
        except (KeyError, TypeError, AttributeError) as exc:
            raise SrlError(f"{args.golden}: golden values do not have the expected layout ({exc!r})") from None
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
