"""Time and memory of `srl-plan plan` on the largest task the size check accepts (MAX_INTERVALS).

Each case is a task of exactly MAX_INTERVALS intervals at the default grid, planned in a fresh
process (`srl-plan plan --quiet`); the process's wall time, CPU time (user + system) and peak
resident memory are read from `os.wait4`. Prints one JSON line: per case the medians over
`--runs` runs. The budget the bound is meant to hold: 60 s and 2 GB on two cores.

    python benchmarks/bench_task_size.py [--runs 1] [--cases feasible_hold,infeasible_hold]
        [--intervals 250,365,500,730]

``--intervals`` runs every case at each size (a case that does not fit a size is left out) and
adds ``"curve": {case: [{"intervals", "wall_s", "cpu_s", "max_rss_MB"}, ...]}``: how the cost
grows with the task's length. ``cases`` keeps the figures at the largest size.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from srl_planner.task_bounds import DEFAULT_KNOTS_PER_SECOND, MAX_INTERVALS, task_intervals
from srl_planner.tasks import load_task

HEAD = """name = "{name}"
[wearer]
wall_distance_m = 0.55
motion = "sway"
sway_amplitude_m = 0.01
sway_frequency_Hz = 0.5
[contact]
height_m = 1.20
friction = 0.5
"""


def phase(kind, duration_s, force_N=None, to_height_m=None):
    text = f'[[phase]]\nkind = "{kind}"\nduration_s = {duration_s:.2f}\n'
    if force_N is not None:
        text += f"force_N = {force_N}\n"
    if to_height_m is not None:
        text += f"to_height_m = {to_height_m}\n"
    return text


def cases(n: int) -> dict[str, str]:
    """Tasks of exactly ``n`` intervals at the default grid: a feasible hold, an infeasible hold, strokes."""
    s = n / DEFAULT_KNOTS_PER_SECOND  # [s] total duration
    hold = s - 2.3
    out = {
        "feasible_hold": HEAD.format(name="feasible_hold")
        + phase("reach", 1.0)
        + phase("press", 0.3, 23.0)
        + phase("hold", hold, 23.0)
        + phase("release", 1.0),
        "infeasible_hold": HEAD.format(name="infeasible_hold")
        + phase("reach", 1.0)
        + phase("press", 0.3, 200.0)
        + phase("hold", hold, 200.0)
        + phase("release", 1.0),
    }
    reach_s = (n - 16 * 35 - 100) / DEFAULT_KNOTS_PER_SECOND  # 16 strokes of 35 intervals, press and release 50
    if reach_s < 0.3:
        return out
    strokes = HEAD.format(name="strokes") + phase("reach", reach_s) + phase("press", 0.5, 20.0)
    for i in range(16):
        strokes += phase("stroke", 0.35, 20.0, 1.3 if i % 2 == 0 else 1.1)
    out["strokes_20_phases"] = strokes + phase("release", 0.5)
    return out


def run_once(path: Path) -> dict:
    exe = Path(sys.executable).with_name("srl-plan")
    start = time.perf_counter()
    proc = subprocess.Popen([str(exe), "plan", "--quiet", str(path)], stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    return {
        "exit": os.waitstatus_to_exitcode(status),
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "max_rss_MB": usage.ru_maxrss / 1024.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--cases", default="feasible_hold,strokes_20_phases,infeasible_hold")
    parser.add_argument("--intervals", default=str(MAX_INTERVALS), help="comma-separated task sizes")
    args = parser.parse_args()
    sizes = sorted(int(v) for v in args.intervals.split(","))
    result = {"benchmark": "task_size", "max_intervals": MAX_INTERVALS, "runs": args.runs, "cases": {}}
    curve: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for size in sizes:
            for name, text in cases(size).items():
                if name not in args.cases.split(","):
                    continue
                path = Path(tmp) / f"{name}_{size}.toml"
                path.write_text(text)
                n = task_intervals(load_task(path))
                runs = [run_once(path) for _ in range(args.runs)]
                keys = ("wall_s", "cpu_s", "max_rss_MB")
                figures = {k: round(statistics.median(r[k] for r in runs), 2) for k in keys}
                result["cases"][name] = {"intervals": n, "exit": runs[0]["exit"], **figures}
                curve.setdefault(name, []).append({"intervals": n, **figures})
    if len(sizes) > 1:
        result["curve"] = curve
    print(json.dumps(result))


if __name__ == "__main__":
    main()
