"""Benchmark the receding-horizon MPC on the panel task under the wearer's unplanned motion, in the coupled simulation.

Plans ``tasks/panel_hold_mpc_random.toml`` (the panel task of ``panel_hold_drilling.toml`` with
``controller = "mpc"``), then runs ``--runs`` seeded runs (seed = run index,
:class:`srl_planner.mpc.RandomPelvisMotion` with the task's RMS: 0.1-2 Hz, 5 mm forward, 2 mm up,
on top of the planned sway) of each controller in the coupled 1.5 kHz simulation
(:func:`srl_planner.simulation.run.simulate`: Pinocchio arm on the moving mount, four Table-1
lines with their clutch lags, the four-clutch allocator every tick, the unilateral wall):
plan + open loop, plan + load-cell PI (the arm's gains, :func:`srl_planner.wearer.tracking.arm_gains`)
and the MPC. The MPC predicts with the plant's lines: the clutch lags and each line's mode on
``k2`` (``--line-model compliant``, the default; ``rigid``: the lines' rigid reflected inertia
and damping behind the lags; ``ideal``: the arm alone, commands applied at once;
:mod:`srl_planner.mpc.actuator`). ``--ideal-lines`` runs the same on lines that apply their
force command at once (and the MPC with the ideal model).

Each run is a window of the hold (``--run-s``, default 0.3 s, starting ``--start-s`` into the
hold) so 1000 runs fit in a few minutes on 2 shared cores; the wall is placed so the plan is an
equilibrium at the window's start (every run starts settled), and the first ``--settle-s`` of
each run is left out of the band. Drilling is off unless ``--drilling`` (its 30 Hz band would
hide the unplanned motion's).

Prints one JSON line: ``{"mpc": {knots, horizon_s, rate_Hz, solve_median_s, solve_p99_s,
osqp_iterations_median, ...}, "comparison": {controller: {band_N, band_width_median_N, rms_N,
min_force_N, contact_lost_runs, peak_pressure_Pa, limits_exceeded_runs, ...}}, ...}`` (solve
times: OSQP ``update`` + ``solve`` of every re-solve, wall clock and ``solve_cpu_*`` the CPU time
of the thread that makes the calls (on a shared machine the wall clock also counts the waits for a
core); ``steady_*`` leave out each run's first solve, which has no previous solution to start from
(it starts from the solution map of the controller's switch-on solve,
:mod:`srl_planner.mpc.switch_on`; ``first_solve_*`` are those solves); ``setup_solve_s`` (median
over runs; ``setup_solve_max_s``) is that switch-on solve, made when each run's controller is set
up, before its first tick, and not among the solve times; ``load_average``: the machine's 1-minute
load at the start and the end, next to the timings).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from pathlib import Path

import numpy as np

from srl_planner.actuation.hydraulics import HydraulicChain
from srl_planner.mpc import LineFidelity, MpcOptions, RandomPelvisMotion
from srl_planner.mpc.coupled import add_unplanned_motion, mpc_model_for, simulate_mpc
from srl_planner.pipeline import Pipeline, problem_from_task
from srl_planner.planning.trajectory import Trajectory
from srl_planner.simulation.contact import WallContact
from srl_planner.simulation.plant import CoupledArm, PlantOptions
from srl_planner.simulation.reference import ContactReference, environment
from srl_planner.tasks import load_task
from srl_planner.wearer.tracking import TrackingSetup, arm_gains

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "tasks" / "panel_hold_mpc_random.toml"
CONTROLLERS = ("open_loop", "force_pi", "mpc")
_STATE: dict = {}  # what every worker shares (filled before the pool forks)


def _window(trajectory, t0: float, t1: float) -> Trajectory:
    keep = (trajectory.t >= t0 - 1e-9) & (trajectory.t <= t1 + 1e-9)
    return Trajectory(**{name: getattr(trajectory, name)[keep] for name in Trajectory.__dataclass_fields__})


def _prepare(args) -> dict:
    task = load_task(TASK)
    pipeline = Pipeline()
    result = pipeline.plan(task)
    if not result.feasible:
        raise SystemExit(f"{TASK.name} is not feasible")
    trajectory, arm = result.trajectory, pipeline.arm
    sway = problem_from_task(task, pipeline.wearer).mount_motion
    contact = WallContact(friction=task.contact.friction)
    # the arm's PI gains, as the pipeline tunes them for this plan
    gains = arm_gains(TrackingSetup.build(arm, trajectory, contact=contact, mount_motion=sway).loops, arm.params)
    hold = np.flatnonzero(trajectory.phase.astype(str) == "hold")
    t0 = float(trajectory.t[hold[0]]) + args.start_s
    knots = _window(trajectory, t0, t0 + args.run_s)
    q0 = knots.q[0]
    force0 = float(knots.force_on_env[0, 0])
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q0)
    wall = float(pad[0] + sway.position(knots.t[0])[0] - force0 / contact.k_N_m)  # the plan is an equilibrium at t0
    plant = CoupledArm(arm, contact=contact, wall_forward_m=wall, options=PlantOptions(ideal_lines=args.ideal_lines))
    reference = ContactReference.from_trajectory(knots, plant.dt_s)
    setup = TrackingSetup(arm, arm.params, plant, reference, None, gains)
    options = MpcOptions(
        horizon_s=args.horizon_s,
        knots=args.knots,
        rate_Hz=args.rate_Hz,
        force_bias_time_constant_s=args.force_bias_time_constant_s,
    )
    began = time.perf_counter()
    fidelity = LineFidelity.IDEAL if args.ideal_lines else LineFidelity(args.line_model)
    model = mpc_model_for(setup, trajectory, options, fidelity)
    build_s = time.perf_counter() - began
    base = environment(reference, 1, mount_motion=sway)
    if args.drilling:
        from srl_planner.simulation.contact import DrillingVibration

        drill = environment(reference, 1, drilling=DrillingVibration(), sway=False)
        base = base + drill
    return {
        "task": task,
        "setup": setup,
        "model": model,
        "env": base,
        "options": options,
        "build_s": build_s,
        "window_s": [float(reference.t_s[0]), float(reference.t_s[-1])],
        "chain": HydraulicChain.from_params(arm.params),
        "settle_s": args.settle_s,
    }


def _limits_exceeded(run, arm, chain: HydraulicChain) -> bool:
    cmd = run.command_N
    line_torque = run.line_force_N @ chain.B.T  # the torques the lines put on the joints [N·m]
    pressure = run.pressure_Pa
    return bool(
        np.any(cmd < chain.force_min_N * (1 - 1e-9))
        or np.any(cmd > chain.force_max_N * (1 + 1e-9))
        or np.any(cmd.sum(axis=1) > chain.motor_force_budget_N * (1 + 1e-9))
        or np.any(np.abs(line_torque) > arm.torque_limit + 1e-9)
        or np.any(pressure > chain.pressure_rating_Pa * (1 + 1e-9))
        or np.any(np.abs(run.v) > arm.velocity_limit)
        or np.any(run.q < arm.lower)
        or np.any(run.q > arm.upper)
    )


def _one(seed: int) -> dict:
    s = _STATE
    setup, task = s["setup"], s["task"]
    motion = RandomPelvisMotion(rms_m=task.wearer.random_rms_m, seed=seed)
    env, _ = add_unplanned_motion(s["env"], setup.reference, 1, motion)
    late = setup.reference.t_s >= setup.reference.t_s[0] + s["settle_s"]
    out = {}
    for name in CONTROLLERS:
        began = time.perf_counter()
        if name == "mpc":
            run, report = simulate_mpc(setup, s["model"], env)
        else:
            run, report = setup.run(name, env), None
        elapsed = time.perf_counter() - began
        e = run.error_N[late]
        out[name] = {
            "low": float(np.min(e)),
            "high": float(np.max(e)),
            "ms": float(np.mean(e * e)),
            "min": float(np.min(run.force_N[late])),
            "lost": run.contact_lost_s is not None or bool(np.any(run.force_N <= 0.0)),
            "pressure": float(np.max(run.pressure_Pa)),
            "exceeded": _limits_exceeded(run, setup.arm, s["chain"]),
            "diverged": run.diverged,
            "sim_s": elapsed,
        }
        if report is not None:
            out[name]["solves"] = [(x.solve_time_s, x.iterations, x.fallback, x.cpu_time_s) for x in report.solves]
            out[name]["setup"] = (report.setup_solve_s, report.setup_iterations)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--run-s", type=float, default=0.3)
    parser.add_argument("--start-s", type=float, default=1.0, help="start of the runs after the hold begins [s]")
    parser.add_argument("--settle-s", type=float, default=0.05)
    parser.add_argument("--horizon-s", type=float, default=0.2)
    parser.add_argument("--knots", type=int, default=20)
    parser.add_argument("--rate-Hz", type=float, default=100.0)
    parser.add_argument(
        "--force-bias-time-constant-s",
        type=float,
        default=MpcOptions().force_bias_time_constant_s,
        help="the MPC's force-bias low-pass [s] (0: no bias estimate)",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ideal-lines", action="store_true", help="lines that apply the force command at once")
    parser.add_argument("--drilling", action="store_true", help="add the task's drilling vibration")
    parser.add_argument(
        "--line-model",
        choices=[f.value for f in LineFidelity],
        default=LineFidelity.COMPLIANT.value,
        help="how the MPC models the Table 1 lines (ignored with --ideal-lines)",
    )
    parser.add_argument("--progress", action="store_true", help="progress on stderr")
    args = parser.parse_args()

    load_start = os.getloadavg()[0]
    _STATE.update(_prepare(args))
    began = time.perf_counter()
    seeds = range(args.runs)
    if args.workers > 1:
        with multiprocessing.get_context("fork").Pool(args.workers) as pool:
            results = []
            for i, r in enumerate(pool.imap(_one, seeds, chunksize=5)):
                results.append(r)
                if args.progress and i % 50 == 0:
                    print(f"run {i}/{args.runs}", file=sys.stderr, flush=True)
    else:
        results = [_one(seed) for seed in seeds]
    wall_s = time.perf_counter() - began
    comparison = {}
    for name in CONTROLLERS:
        rs = [r[name] for r in results]
        low, high = np.array([r["low"] for r in rs]), np.array([r["high"] for r in rs])
        comparison[name] = {
            "band_N": [float(low.min()), float(high.max())],
            "band_width_median_N": float(np.median(high - low)),
            "band_width_p99_N": float(np.percentile(high - low, 99)),
            "rms_N": float(np.sqrt(np.mean([r["ms"] for r in rs]))),
            "min_force_N": float(min(r["min"] for r in rs)),
            "contact_lost_runs": int(sum(r["lost"] for r in rs)),
            "peak_pressure_Pa": float(max(r["pressure"] for r in rs)),
            "limits_exceeded_runs": int(sum(r["exceeded"] for r in rs)),
            "diverged_runs": int(sum(r["diverged"] for r in rs)),
            "sim_s_per_run": float(np.mean([r["sim_s"] for r in rs])),
        }
    narrower = [r["mpc"]["high"] - r["mpc"]["low"] < r["open_loop"]["high"] - r["open_loop"]["low"] for r in results]
    comparison["mpc"]["narrower_than_open_loop_runs"] = int(sum(narrower))
    solves = [x for r in results for x in r["mpc"]["solves"]]
    steady = [x for r in results for x in r["mpc"]["solves"][1:]]
    times = np.array([x[0] for x in solves])
    options = _STATE["options"]
    line = {
        "mpc": {
            "knots": options.knots,
            "horizon_s": options.horizon_s,
            "solve_median_s": float(np.median(times)),
            "solve_p99_s": float(np.percentile(times, 99)),
            "osqp_iterations_median": float(np.median([x[1] for x in solves])),
            "osqp_iterations_p99": float(np.percentile([x[1] for x in solves], 99)),
            "line_model": _STATE["model"].lines.fidelity.value,
            "rate_Hz": options.rate_Hz,
            "force_bias_time_constant_s": options.force_bias_time_constant_s,
            "solve_cpu_median_s": float(np.median([x[3] for x in solves])),
            "solve_cpu_p99_s": float(np.percentile([x[3] for x in solves], 99)),
            "steady_solve_median_s": float(np.median([x[0] for x in steady])),
            "steady_solve_p99_s": float(np.percentile([x[0] for x in steady], 99)),
            "solve_max_s": float(times.max()),
            "first_solve_median_s": float(np.median([r["mpc"]["solves"][0][0] for r in results])),
            "first_solve_max_s": float(max(r["mpc"]["solves"][0][0] for r in results)),
            "setup_solve_s": float(np.median([r["mpc"]["setup"][0] for r in results])),
            "setup_solve_max_s": float(max(r["mpc"]["setup"][0] for r in results)),
            "setup_iterations_median": float(np.median([r["mpc"]["setup"][1] for r in results])),
            "solves": int(times.size),
            "fallbacks": int(sum(x[2] for x in solves)),
            "model_build_s": _STATE["build_s"],
        },
        "comparison": comparison,
        "runs": args.runs,
        "run_s": args.run_s,
        "window_s": _STATE["window_s"],
        "lines": "ideal" if args.ideal_lines else "table1",
        "drilling": bool(args.drilling),
        "disturbance": {
            "band_Hz": [0.1, 2.0],
            "rms_m": list(_STATE["task"].wearer.random_rms_m),
            "on_top_of": "planned sway",
        },
        "wall_s": wall_s,
        "workers": args.workers,
        "load_average": [load_start, os.getloadavg()[0]],
    }
    print(json.dumps(line))


if __name__ == "__main__":
    main()
