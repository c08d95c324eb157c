"""Planner speed: build time and median solve time, IPOPT and fatrop, printed as one JSON line.

(a) ``reach``: 100 knots of 10 ms, from the reference's rest posture (-1.0, 1.7) rad to a wall point within
    the torque limits.
(b) ``panel_hold``: reach 1 s, press 23 N in 0.5 s, hold 3 s carrying a 1 kg panel (10 ms knots, 450).
(c) ``panel_hold_100_knots``: the same on 100 knots (reach 0.3 s, press 0.2 s, hold 0.5 s).
(d) ``hold_100``: the Crocoddyl reference hold: 100 knots (1 s), starting in contact at rest at
    (0.430, 0.144) m pushing 23 N into the wall, no panel.

Each solver runs twice: on CasADi's interpreted functions of the expanded graph (``ipopt``,
``fatrop``: no disk cache) and on compiled functions (``ipopt_compiled``, ``fatrop_compiled``:
a fresh disk cache in a temporary folder; ``build_s`` is then generating C and compiling it,
``load_s`` loading the compiled solver back from the cache in a fresh planner). Without a C
compiler the compiled runs are left out.

With ``--crocoddyl`` (and the peer environment of ``../shared/peers/README.md`` at
``~/.cache/croc-env``), the Crocoddyl reference runs right after, in the same sitting, and each
task gets ``crocoddyl_s`` and ``ratio_to_crocoddyl`` (our solve median / theirs). On a machine whose
speed drifts between runs, ``--rounds R`` then measures the two in turn ``R`` more times (ours: the
default solver on compiled functions, the cache built in the first round; then the reference) and
adds ``rounds`` per task: each round's pair, the medians over the rounds, and their ratio
(``ratio_to_crocoddyl`` is then that one).

``solve_median_s`` is a cold solve from the planner's IK-based initial guess;
``warm_solve_median_s`` starts from the previous solution of the same structure
for a contact point 2 cm away. ``solve_median_cpu_s`` is the process CPU time of
the same solves (steadier than wall time when other jobs share the cores). The
top-level ``solver``/``build_s``/... of each task are those of the robust solver
(every run feasible and verified) with the smaller median CPU time.

Run: ``.venv/bin/python benchmarks/bench_planner.py [--crocoddyl [--rounds R]] [--tasks reach,hold_100]``
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from srl_planner import Arm
from srl_planner.planning import Phase, PhaseKind, Planner, PlanningProblem, cache, compiled

REPEATS = 11
PEERS = next(  # ../shared/peers beside the repository
    (
        p / "shared" / "peers" / "crocoddyl_reference.py"
        for p in Path(__file__).resolve().parents[1:4]
        if (p / "shared" / "peers" / "crocoddyl_reference.py").exists()
    ),
    Path("../shared/peers/crocoddyl_reference.py"),
)
CROC_PYTHON = Path.home() / ".cache" / "croc-env" / "bin" / "python"
CROC_TASK = {"reach": "reach", "hold_100": "hold_100"}  # our task -> the reference's


CROCODDYL_REST = (-1.0, 1.7)  # [rad] the rest posture of ../shared/peers/crocoddyl_reference.py's reach


def _problems():
    reach = [  # the reference's reach: from its rest posture (end-effector 0.587 m forward, behind the 0.6 m wall)
        PlanningProblem(
            (Phase(PhaseKind.REACH, 1.0),), wall_forward_m=0.6, contact_up_m=up, friction=0.5, q_rest=CROCODDYL_REST
        )
        for up in (0.10, 0.12)
    ]

    def holds(reach_s: float, press_s: float, hold_s: float) -> list[PlanningProblem]:
        phases = (
            Phase(PhaseKind.REACH, reach_s),
            Phase(PhaseKind.PRESS, press_s, force_N=23.0),
            Phase(PhaseKind.HOLD, hold_s, force_N=23.0),
        )
        return [
            PlanningProblem(phases, wall_forward_m=0.6, contact_up_m=up, friction=0.5, panel_mass_kg=1.0)
            for up in (0.10, 0.12)
        ]

    hold = holds(1.0, 0.5, 3.0)
    panel_100 = holds(0.3, 0.2, 0.5)
    in_contact = [
        PlanningProblem((Phase(PhaseKind.HOLD, 1.0, force_N=force),), 0.430, 0.144, friction=0.5, initial_force_N=force)
        for force in (23.0, 25.0)
    ]
    return {"reach": reach, "panel_hold": hold, "panel_hold_100_knots": panel_100, "hold_100": in_contact}


def _run(arm: Arm, solver: str, problems, disk: bool = False) -> dict:
    cache.MEMORY.clear()
    cold = Planner(arm, knots_per_second=100.0, solver=solver, warm_start=False, disk_cache=disk)
    t0 = time.perf_counter()
    first = cold.solve(problems[0])
    first_wall = time.perf_counter() - t0
    load = None
    if disk:  # a fresh planner in a process without the built solver: load it from the cache
        cache.MEMORY.clear()
        cold = Planner(arm, knots_per_second=100.0, solver=solver, warm_start=False, disk_cache=True)
        load = cold.solve(problems[0]).stats.build_time_s
    times, cpu, iters, ok = [], [], [], first.feasible
    for _ in range(REPEATS):
        out = cold.solve(problems[0])
        ok = ok and out.feasible and out.verification.passed
        times.append(out.stats.solve_time_s)
        cpu.append(out.stats.solve_cpu_s)
        iters.append(out.stats.iterations)
    warm = Planner(arm, knots_per_second=100.0, solver=solver, warm_start=True, disk_cache=disk)
    for built in cache.MEMORY.values():
        built.last_x = None  # the warm runs start from their own previous solution
    warm.solve(problems[0])
    warm_times, warm_iters = [], []
    for i in range(REPEATS):
        out = warm.solve(problems[(i + 1) % 2])
        ok = ok and out.feasible
        warm_times.append(out.stats.solve_time_s)
        warm_iters.append(out.stats.iterations)
    return {
        "build_s": round(first.stats.build_time_s, 4),
        **({"load_s": round(load, 4), "functions": "compiled"} if disk else {"functions": "interpreted"}),
        "first_call_s": round(first_wall, 4),
        "solve_median_s": round(statistics.median(times), 5),
        "solve_median_cpu_s": round(statistics.median(cpu), 5),
        "iterations": int(statistics.median(iters)),
        "warm_solve_median_s": round(statistics.median(warm_times), 5),
        "warm_iterations": int(statistics.median(warm_iters)),
        "knots": len(first.trajectory) if first.trajectory is not None else None,
        "robust": bool(ok),
        "solver": solver,
    }


@contextlib.contextmanager
def _fresh_disk_cache():
    """``$SRL_CACHE`` on a new temporary folder while inside; the variable and the in-memory cache restored."""
    before = os.environ.get("SRL_CACHE")
    with tempfile.TemporaryDirectory(prefix="srl-bench-") as folder:
        os.environ["SRL_CACHE"] = folder
        try:
            yield
        finally:
            if before is None:
                os.environ.pop("SRL_CACHE", None)
            else:
                os.environ["SRL_CACHE"] = before
            cache.MEMORY.clear()


def _compiled(arm: Arm, solver: str, problems) -> dict:
    """:func:`_run` on compiled functions, in a fresh disk cache."""
    with _fresh_disk_cache():
        return _run(arm, solver, problems, disk=True)


def _crocoddyl() -> dict:
    """The reference's JSON line, run now (same sitting), or {} when its environment is missing."""
    if not (CROC_PYTHON.exists() and PEERS.exists()):
        return {}
    out = subprocess.run([str(CROC_PYTHON), str(PEERS)], capture_output=True, text=True, check=False)
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    return json.loads(lines[-1]) if lines else {}


def _solve_median(planner: Planner, problem: PlanningProblem) -> float:
    """Median wall time [s] of ``REPEATS`` cold solves of ``problem`` (every one feasible and verified)."""
    times = []
    for _ in range(REPEATS):
        out = planner.solve(problem)
        if not (out.feasible and out.verification.passed):
            raise RuntimeError(f"bench_planner: a round's solve failed ({out.stats.status})")
        times.append(out.stats.solve_time_s)
    return statistics.median(times)


def _rounds(arm: Arm, tasks: dict, rounds: int) -> dict:
    """``rounds`` turns of (our default solver on compiled functions, the reference), per task."""
    per_task = {task: [] for task in tasks}
    with _fresh_disk_cache():
        planners = {}
        for task, problems in tasks.items():
            planners[task] = Planner(arm, knots_per_second=100.0, warm_start=False, disk_cache=True)
            planners[task].solve(problems[0])  # builds (or loads) once, outside the rounds
        if any(built.library is None for built in cache.MEMORY.values()):
            raise RuntimeError("bench_planner: --rounds needs compiled functions, and a compile failed")
        for _ in range(rounds):
            ours = {task: _solve_median(planners[task], tasks[task][0]) for task in tasks}
            theirs = _crocoddyl()
            for task in tasks:
                ref = theirs.get(CROC_TASK[task], {}).get("solve_median_s")
                per_task[task].append({"ours_s": round(ours[task], 5), "crocoddyl_s": ref})
    out = {}
    for task, pairs in per_task.items():
        ours = statistics.median(p["ours_s"] for p in pairs)
        refs = [p["crocoddyl_s"] for p in pairs if p["crocoddyl_s"] is not None]
        theirs = statistics.median(refs) if refs else None
        out[task] = {
            "pairs": pairs,
            "solve_median_s": round(ours, 5),
            "crocoddyl_s": theirs,
            "ratio_to_crocoddyl": round(ours / theirs, 3) if theirs else None,
        }
    return out


def main() -> int:
    arm = Arm.default()
    result = {}
    wanted = sys.argv[sys.argv.index("--tasks") + 1].split(",") if "--tasks" in sys.argv else None
    for task, problems in _problems().items():
        if wanted is not None and task not in wanted:
            continue
        runs = {name: _run(arm, name, problems) for name in ("ipopt", "fatrop")}
        if compiled.compiler() is not None:
            runs.update({f"{name}_compiled": _compiled(arm, name, problems) for name in ("ipopt", "fatrop")})
        robust = [r for r in runs.values() if r["robust"]]
        best = min(robust or runs.values(), key=lambda r: r["solve_median_cpu_s"])
        top = ("build_s", "load_s", "solve_median_s", "iterations", "solver", "functions")
        result[task] = {**{k: best[k] for k in top if k in best}, **runs}
    if "--crocoddyl" in sys.argv:
        reference = _crocoddyl()
        for task, theirs in CROC_TASK.items():
            if theirs in reference and task in result:
                ref = reference[theirs]
                result[task]["crocoddyl_s"] = ref["solve_median_s"]
                result[task]["crocoddyl_iterations"] = ref["iterations"]
                result[task]["ratio_to_crocoddyl"] = round(result[task]["solve_median_s"] / ref["solve_median_s"], 3)
        if "--rounds" in sys.argv and compiled.compiler() is not None:
            count = int(sys.argv[sys.argv.index("--rounds") + 1])
            tasks = {task: problems for task, problems in _problems().items() if task in CROC_TASK and task in result}
            for task, summary in _rounds(arm, tasks, count).items():
                result[task]["rounds"] = summary
                if summary["ratio_to_crocoddyl"] is not None:
                    result[task]["ratio_to_crocoddyl"] = summary["ratio_to_crocoddyl"]
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
