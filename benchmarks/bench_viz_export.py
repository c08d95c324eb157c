"""Time of :func:`srl_planner.viz.export_html` for a panel-holding motion; prints one JSON line.

The trajectory is the hand-made panel-holding motion of the visualisation tests
(reach 1 s, press 0.3 s, hold 5 s with ±1 cm sway, release 1 s: 7.3 s at
50 Hz, 366 knots). ``export_s`` is the median wall time over the repeats of the
whole export (server start, scene and animation, static page, server stop);
``animate_s`` the median of building the scene and the animation into a server
already running.

Run: ``python benchmarks/bench_viz_export.py``
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from viz_trajectory import panel_trajectory  # noqa: E402

from srl_planner import viz  # noqa: E402
from srl_planner.model.wearer import Wearer  # noqa: E402

REPEATS = 5


def main() -> None:
    wearer = Wearer.default()
    traj = panel_trajectory(wearer, rate_Hz=50.0)
    wall = viz.pelvis_forward_world_m(wearer) + 0.55  # [m] tasks/panel_hold_drilling.toml
    export, build = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.html"
        for _ in range(REPEATS):
            start = time.perf_counter()
            viz.export_html(traj, path, wearer=wearer, wall_forward_world_m=wall)
            export.append(time.perf_counter() - start)
        size = path.stat().st_size
        with viz.MeshcatServer() as server:
            vis = viz.connect(server)
            for _ in range(REPEATS):
                start = time.perf_counter()
                viz.animate(vis, traj, wearer, wall_forward_world_m=wall)
                build.append(time.perf_counter() - start)
            vis.close()
    print(
        json.dumps(
            {
                "benchmark": "viz_export",
                "knots": len(traj),
                "duration_s": traj.duration_s,
                "export_s": round(statistics.median(export), 3),
                "animate_s": round(statistics.median(build), 3),
                "html_MB": round(size / 1e6, 2),
                "repeats": REPEATS,
            }
        )
    )


if __name__ == "__main__":
    main()
