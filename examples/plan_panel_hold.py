"""Plan the paper's panel-holding task end to end and write its report.

Run: python examples/plan_panel_hold.py [OUT_DIR]
"""

import sys

from srl_planner.core.limits import Limit
from srl_planner.core.resources import tasks_dir
from srl_planner.pipeline import plan_task
from srl_planner.report import summary, write_report

result = plan_task(tasks_dir() / "panel_hold_drilling.toml")
print(summary(result))
print("feasible:", result.feasible)
elbow = result.peak(Limit.JOINT_TORQUE, "elbow")
print(f"elbow torque peak {elbow.peak:.2f} N·m at t = {elbow.time_s:.2f} s (limit {elbow.bound:g})")
if len(sys.argv) > 1:
    for name, path in write_report(result, sys.argv[1]).items():
        print(f"wrote {name}: {path}")
