"""Drilling sensitivity of the panel task: the force band per controller against the drilling source; prints JSON.

The drilling source (:mod:`srl_planner.simulation.contact`, :class:`DrillingVibration`) is an
assumption with a stated rationale (bit rotation 1 800 rpm -> 30 Hz; the handle's declared
2.5 m/s² unweighted by ISO 5349-1 and taken as the pad's peak acceleration, 6.5 m/s²). This
script shows what the result depends on: ``tasks/panel_hold_drilling.toml`` planned once, then
the three controllers on the coupled arm (task sway included) with

* ``frequency_sweep``: the source's acceleration at frequencies from 5 to 100 Hz;
* ``amplitude_sweep``: the source's frequency at peak accelerations from 1 to 15 m/s²;
* ``sway_alone``: no drilling (the floor the sway sets).

Per point and controller: ``band_N`` [below, above] over the measured window, ``rms_N``,
``min_force_N``, ``contact_lost_s``. Per frequency, ``accel_for_2N_m_s2``: the peak pad
acceleration that would put the load-cell loop's band at ±2 N (the paper's), by scaling the
band's half-width linearly from the point (the loop is linear while the contact holds; the
sway's share, < 0.03 N, is neglected).

Run: ``python benchmarks/bench_drilling.py [--quick]`` (about a minute; ``--quick``: fewer points).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402

from srl_planner.actuation.force_control import Controller  # noqa: E402
from srl_planner.core.resources import tasks_dir  # noqa: E402
from srl_planner.pipeline import Pipeline, problem_from_task  # noqa: E402
from srl_planner.simulation.contact import (  # noqa: E402
    DRILL_FREQUENCY_HZ,
    PAD_ACCELERATION_M_S2,
    DrillingVibration,
    WallContact,
)
from srl_planner.tasks import load_task  # noqa: E402
from srl_planner.wearer.tracking import TrackingSetup  # noqa: E402

PAPER_BAND_N = 2.0  # [N] the paper's "roughly ±2 N" around 23 N


def _figures(setup: TrackingSetup, env) -> dict:
    out = {}
    for c in Controller:
        run = setup.run(c, env)
        lo, hi = run.band_N()
        out[c.value] = {
            "band_N": [round(lo, 4), round(hi, 4)],
            "rms_N": round(run.rms_N(), 4),
            "min_force_N": round(run.min_force_N(), 3),
            "contact_lost_s": run.contact_lost_s,
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer points")
    args = parser.parse_args()
    task = load_task(tasks_dir() / "panel_hold_drilling.toml")
    pipeline = Pipeline()
    result = pipeline.plan(task)
    motion = problem_from_task(task, pipeline.wearer).mount_motion
    setup = TrackingSetup.build(
        pipeline.arm, result.trajectory, contact=WallContact(friction=task.contact.friction), mount_motion=motion
    )
    freqs = (
        [10.0, 20.0, 25.0, 30.0, 40.0, 60.0]
        if args.quick
        else [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 60.0, 80.0, 100.0]
    )
    accels = [2.0, PAD_ACCELERATION_M_S2, 10.0] if args.quick else [1.0, 2.0, 4.0, PAD_ACCELERATION_M_S2, 10.0, 15.0]
    source = DrillingVibration()
    doc = {
        "benchmark": "drilling_sensitivity_panel_hold_drilling",
        "source": source.to_json(),
        "gains": {c.value: {"kp": g[1].kp, "ki_per_s": g[1].ki_per_s} for c, g in setup.gains.items()},
        "sway_alone": _figures(setup, setup.environment(mount_motion=motion)),
        "frequency_sweep": [],
        "amplitude_sweep": [],
    }
    for f in freqs:
        d = DrillingVibration.from_acceleration(PAD_ACCELERATION_M_S2, f)
        fig = _figures(setup, setup.environment(mount_motion=motion, drilling=d))
        half = max(abs(x) for x in fig["force_pi"]["band_N"])
        doc["frequency_sweep"].append(
            {
                "frequency_Hz": f,
                "acceleration_m_s2": round(PAD_ACCELERATION_M_S2, 3),
                "amplitude_mm": round(1e3 * d.amplitude_m, 5),
                "controllers": fig,
                "accel_for_2N_m_s2": round(PAD_ACCELERATION_M_S2 * PAPER_BAND_N / half, 3),
            }
        )
    for a in accels:
        d = DrillingVibration.from_acceleration(a, DRILL_FREQUENCY_HZ)
        doc["amplitude_sweep"].append(
            {
                "frequency_Hz": DRILL_FREQUENCY_HZ,
                "acceleration_m_s2": round(a, 3),
                "amplitude_mm": round(1e3 * d.amplitude_m, 5),
                "controllers": _figures(setup, setup.environment(mount_motion=motion, drilling=d)),
            }
        )
    print(json.dumps(doc))


if __name__ == "__main__":
    main()
