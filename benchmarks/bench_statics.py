"""Statics speed: one JSON line with medians of repeated runs.

{"capability_map_100x100": {"median_s", "points_per_s"}, "max_force_point": {"median_s"}}
"""

import json
import statistics
import time

import numpy as np

from srl_planner import Arm
from srl_planner.model.statics import capability_map


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    arm = Arm.default()
    fwd, up = np.linspace(-0.9, 0.9, 100), np.linspace(-0.9, 0.9, 100)
    grid_s = median_time(lambda: capability_map(arm, fwd, up, (1.0, 0.0)), 30)
    q = np.array([-0.7, 2.0])
    point_s = median_time(lambda: arm.max_force(q, (1.0, 0.0)), 2000)
    print(
        json.dumps(
            {
                "capability_map_100x100": {"median_s": grid_s, "points_per_s": 1e4 / grid_s},
                "max_force_point": {"median_s": point_s},
            }
        )
    )


if __name__ == "__main__":
    main()
