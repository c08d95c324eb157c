"""Write a self-contained meshcat page of a planned task (opens offline in any browser).

Run: python examples/export_scene.py [scene.html]
"""

import sys

from srl_planner.core.resources import tasks_dir
from srl_planner.pipeline import plan_task
from srl_planner.viz import export_html

result = plan_task(tasks_dir() / "light_panel_hold.toml")
path = export_html(result, sys.argv[1] if len(sys.argv) > 1 else "scene.html")
print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB); feasible={result.feasible}")
