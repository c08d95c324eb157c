"""Time of :func:`srl_planner.viz.export_html` for a panel-holding motion; prints one JSON line.

The plan is ``tasks/panel_hold_drilling.toml`` planned by the pipeline (planned
once, outside the timing). ``export_s`` is the median wall time over the repeats
of the whole export (server start, scene and animation, static page, server
stop); ``animate_s`` the median of building the scene and the animation into a
server already running.

Run: ``python benchmarks/bench_viz_export.py``
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

from srl_planner import viz
from srl_planner.core.resources import tasks_dir
from srl_planner.pipeline import plan_task

REPEATS = 5


def main() -> None:
    result = plan_task(tasks_dir() / "panel_hold_drilling.toml")
    traj = result.trajectory
    export, build = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.html"
        for _ in range(REPEATS):
            start = time.perf_counter()
            viz.export_html(result, path)
            export.append(time.perf_counter() - start)
        size = path.stat().st_size
        with viz.MeshcatServer() as server:
            vis = viz.connect(server)
            for _ in range(REPEATS):
                start = time.perf_counter()
                viz.animate(vis, result)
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
