"""Force tracking of the panel task on the coupled arm: the three controllers at 1.5 kHz; prints one JSON line.

Plans ``tasks/panel_hold_drilling.toml`` once (not timed), then times, per repeat, the three
controllers' runs over the plan's contact segment with the task's sway and the drilling:

* ``simulate_s``: the three runs on a fresh plant (its step matrices, one matrix exponential
  per grid point of the arm's configuration and contact mode, included), median over repeats;
* ``setup_s``: building the plant, the reference and the arm's gains (bench tuning, loop
  margins on the coupled linearisation), median;
* ``simulate_cpu_s``: the same in process CPU time (``time.process_time``: the time on one
  core, without the waits of a machine shared with other jobs), median;
* ``per_tick_us``: ``simulate_s`` / (3 x ticks); ``per_tick_cpu_us`` likewise.

One core: BLAS threads are limited to one before numpy loads (small matrices; the machine is shared).

Run: ``python benchmarks/bench_tracking.py [--repeats N]``
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from srl_planner.actuation.force_control import Controller  # noqa: E402
from srl_planner.core.resources import tasks_dir  # noqa: E402
from srl_planner.pipeline import Pipeline, problem_from_task  # noqa: E402
from srl_planner.simulation.contact import DrillingVibration, WallContact  # noqa: E402
from srl_planner.simulation.plant import CoupledArm  # noqa: E402
from srl_planner.tasks import load_task  # noqa: E402
from srl_planner.wearer.tracking import TrackingSetup  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    task = load_task(tasks_dir() / "panel_hold_drilling.toml")
    pipeline = Pipeline()
    result = pipeline.plan(task)
    motion = problem_from_task(task, pipeline.wearer).mount_motion
    contact = WallContact(friction=task.contact.friction)
    setup_s, simulate_s, simulate_cpu_s = [], [], []
    ticks = 0
    for _ in range(args.repeats):
        start = time.perf_counter()
        setup = TrackingSetup.build(pipeline.arm, result.trajectory, contact=contact, mount_motion=motion)
        setup_s.append(time.perf_counter() - start)
        # a fresh plant: no step matrices cached from the gains' linearisation or an earlier repeat
        setup.plant = CoupledArm(
            pipeline.arm, contact=contact, wall_forward_m=setup.plant.wall_forward_m, options=setup.plant.options
        )
        env = setup.environment(mount_motion=motion, drilling=DrillingVibration())
        start, cpu = time.perf_counter(), time.process_time()
        runs = [setup.run(c, env) for c in Controller]
        simulate_s.append(time.perf_counter() - start)
        simulate_cpu_s.append(time.process_time() - cpu)
        ticks = len(setup.reference)
        assert all(r.stable for r in runs)
    median = float(np.median(simulate_s))
    median_cpu = float(np.median(simulate_cpu_s))
    print(
        json.dumps(
            {
                "benchmark": "tracking_panel_hold_drilling",
                "controllers": [c.value for c in Controller],
                "simulated_s": round(ticks / 1500.0, 4),
                "ticks_per_controller": ticks,
                "simulate_s": median,
                "simulate_s_all": [round(x, 4) for x in simulate_s],
                "simulate_cpu_s": median_cpu,
                "per_tick_us": 1e6 * median / (3 * ticks),
                "per_tick_cpu_us": 1e6 * median_cpu / (3 * ticks),
                "load_average_1min": os.getloadavg()[0],
                "setup_s": float(np.median(setup_s)),
                "repeats": args.repeats,
            }
        )
    )


if __name__ == "__main__":
    main()
