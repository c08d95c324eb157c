"""Benchmark the receding-horizon MPC on the panel task under the wearer's unplanned motion.

Plans ``tasks/panel_hold_drilling.toml``, then runs ``--runs`` seeded runs (seed = run
index, :class:`srl_planner.mpc.RandomPelvisMotion` with its stated defaults: 0.1-2 Hz,
5 mm RMS forward, 2 mm up, on top of the planned sway) of each controller in the test
plant of ``tests/mpc_plant.py`` (rigid arm from Pinocchio, unilateral spring-damper wall
with a sticking pad, the four-clutch allocation every tick, 1.5 kHz): plan + open loop,
plan + a load-cell PI through J^T (the plant's stand-in until the coupled simulation's
PI is wired), and the MPC. Each run is a window of the hold (``--run-s``, default 0.3 s,
starting ``--start-s`` into the hold) so 1000 runs fit on 2 shared cores; the first
``--settle-s`` of each run is left out of the band.

Prints one JSON line: ``{"mpc": {knots, horizon_s, rate_Hz, solve_median_s, solve_p99_s,
osqp_iterations_median, ...}`` (solve times of ``update`` + ``solve`` over every re-solve; the
``steady_*`` figures leave out each run's first solve, which starts from the plan, not from a
previous solution: with 0.3 s runs it is one solve in 30), "comparison": {controller: {band_N, rms_N, min_force_N,
contact_lost_runs, peak_pressure_Pa, limits_exceeded_runs, ...}}, ...}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from mpc_plant import PlanForcePi, PlanOpenLoop, Plant, hold_setup, planned_forces, planned_mount  # noqa: E402

from srl_planner.actuation.hydraulics import HydraulicChain  # noqa: E402
from srl_planner.mpc import MpcController, MpcModel, MpcOptions, RandomPelvisMotion  # noqa: E402
from srl_planner.pipeline import plan_task  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--run-s", type=float, default=0.3)
    parser.add_argument("--start-s", type=float, default=1.0, help="start of the runs after the hold begins [s]")
    parser.add_argument("--settle-s", type=float, default=0.05)
    parser.add_argument("--horizon-s", type=float, default=0.2)
    parser.add_argument("--knots", type=int, default=20)
    parser.add_argument("--rate-Hz", type=float, default=100.0)
    parser.add_argument("--progress", action="store_true", help="print progress on stderr every 50 runs")
    args = parser.parse_args()

    result = plan_task(ROOT / "tasks" / "panel_hold_drilling.toml")
    trajectory, arm = result.trajectory, result.wearer.arm
    hold = np.flatnonzero(trajectory.phase.astype(str) == "hold")
    t0 = float(trajectory.t[hold[0]]) + args.start_s
    t1 = t0 + args.run_s
    options = MpcOptions(horizon_s=args.horizon_s, knots=args.knots, rate_Hz=args.rate_Hz)
    began = time.perf_counter()
    model = MpcModel(arm, trajectory, options, friction=result.task.contact.friction, span_s=(t0, t1))
    build_s = time.perf_counter() - began
    contact = model.contact
    chain = HydraulicChain.from_params(arm.params)
    q0, v0, wall, anchor = hold_setup(arm, trajectory, contact, t0)
    tau0 = np.array([np.interp(t0, trajectory.t, trajectory.tau[:, j]) for j in range(2)])
    force0 = planned_forces(arm.params, tau0)
    controllers = {
        "open_loop": PlanOpenLoop(trajectory),
        "force_pi": PlanForcePi(trajectory, arm),
        "mpc": MpcController(model),
    }
    stats = {
        name: {"low": [], "high": [], "rms": [], "min": [], "lost": 0, "pressure": 0.0, "exceeded": 0}
        for name in controllers
    }
    solve_times, iterations, fallbacks, steady_times = [], [], 0, []
    sim_s = dict.fromkeys(controllers, 0.0)
    for seed in range(args.runs):
        if args.progress and seed % 50 == 0:
            print(f"run {seed}/{args.runs}", file=sys.stderr, flush=True)
        motion = RandomPelvisMotion(seed=seed).sample(args.run_s + 0.01, t0_s=t0)
        plant = Plant(
            arm,
            wall,
            contact.normal_stiffness_N_m,
            contact.normal_damping_Ns_m,
            contact.tangential_stiffness_N_m,
            contact.tangential_damping_Ns_m,
            contact.friction,
            planned_mount(trajectory, motion),
        )
        for name, controller in controllers.items():
            began = time.perf_counter()
            out = plant.run(controller, t0, t1, q0, v0, anchor, force0)
            sim_s[name] += time.perf_counter() - began
            reference = np.interp(out["t"], trajectory.t, trajectory.force_on_env[:, 0])
            window = out["t"] >= t0 + args.settle_s
            error = out["f"][window, 0] - reference[window]
            s = stats[name]
            s["low"].append(error.min())
            s["high"].append(error.max())
            s["rms"].append(np.sqrt(np.mean(error**2)))
            s["min"].append(out["f"][window, 0].min())
            s["lost"] += bool(np.any(out["f"][:, 0] <= 0.0))
            pressure = chain.pressure_Pa(out["F"])
            s["pressure"] = max(s["pressure"], float(pressure.max()))
            exceeded = (
                np.any(np.abs(out["tau"]) > arm.torque_limit + 1e-9)
                or np.any(np.abs(out["v"]) > arm.velocity_limit)
                or np.any(out["q"] < arm.lower)
                or np.any(out["q"] > arm.upper)
                or np.any(pressure > chain.pressure_rating_Pa * (1 + 1e-9))
                or np.any(pressure < chain.preload_Pa * (1 - 1e-9))
            )
            s["exceeded"] += bool(exceeded)
            if name == "mpc":
                report = controller.report()
                solve_times.extend(x.solve_time_s for x in report.solves)
                steady_times.extend(x.solve_time_s for x in report.solves[1:])  # warm-started from a solve
                iterations.extend(x.iterations for x in report.solves)
                fallbacks += report.fallbacks
    comparison = {}
    for name, s in stats.items():
        low, high = np.array(s["low"]), np.array(s["high"])
        comparison[name] = {
            "band_N": [float(low.min()), float(high.max())],
            "band_width_median_N": float(np.median(high - low)),
            "rms_N": float(np.sqrt(np.mean(np.square(s["rms"])))),
            "min_force_N": float(np.min(s["min"])),
            "contact_lost_runs": int(s["lost"]),
            "peak_pressure_Pa": s["pressure"],
            "limits_exceeded_runs": int(s["exceeded"]),
            "sim_s_per_run": sim_s[name] / args.runs,
        }
    times = np.array(solve_times)
    line = {
        "mpc": {
            "knots": options.knots,
            "horizon_s": options.horizon_s,
            "rate_Hz": options.rate_Hz,
            "solve_median_s": float(np.median(times)),
            "solve_p99_s": float(np.percentile(times, 99)),
            "osqp_iterations_median": float(np.median(iterations)),
            "steady_solve_p99_s": float(np.percentile(steady_times, 99)),
            "steady_solve_median_s": float(np.median(steady_times)),
            "solves": int(times.size),
            "fallbacks": int(fallbacks),
            "model_build_s": build_s,
        },
        "comparison": comparison,
        "runs": args.runs,
        "run_s": args.run_s,
        "window_s": [t0, t1],
        "disturbance": {"band_Hz": [0.1, 2.0], "rms_m": [0.005, 0.002], "on_top_of": "planned sway"},
    }
    print(json.dumps(line))


if __name__ == "__main__":
    main()
