"""Try a design change: longer links and a higher-rated diaphragm, on a task of the library.

Run: python examples/custom_design.py
"""

from srl_planner.core.params import SrlParams
from srl_planner.core.resources import tasks_dir
from srl_planner.pipeline import Pipeline
from srl_planner.tasks import load_task

task = load_task(tasks_dir() / "wall_out_of_reach.toml")  # wall 1.20 m ahead of the pelvis
for overrides in ({}, {"arm.link1_length_m": 0.55, "arm.link2_length_m": 0.55}):
    params = SrlParams.default().with_overrides(overrides)  # validated like the file
    result = Pipeline(params).plan(task)
    reasons = "; ".join(v.message() for v in result.verdict.violations) or "within every limit"
    print(f"{overrides or 'default design'}: feasible={result.feasible} ({reasons})")
