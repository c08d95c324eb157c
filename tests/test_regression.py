"""Feasibility regression: every task in tasks/ gets its expected verdict, and the feasible
tasks' peak joint torques, line pressures and clutch torques stay at their golden values.

Golden tolerance: |new - old| <= abs + 1e-3 |old| with abs = 1e-3 N·m (joint torque),
100 Pa (pressure), 1e-4 N·m (clutch torque); see srl_planner.commands.check.compare_with_golden.
Regenerate after a deliberate model change with
``srl-plan check --write-golden tests/golden/peaks.json``.
"""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from srl_planner.commands.check import check_tasks, compare_with_golden
from srl_planner.resources import tasks_dir
from srl_planner.tasks import task_files

GOLDEN = json.loads((Path(__file__).parent / "golden" / "peaks.json").read_text())
TASKS = [p.stem for p in task_files()]


@pytest.fixture(scope="module")
def rows():
    return {r.task: r for r in check_tasks([tasks_dir()])}


@pytest.mark.parametrize("task", TASKS)
def test_task_matches_its_expectation(rows, task):
    row = rows[task]
    assert row.error is None, row.error
    assert row.match, f"{task}: expected {row.expected}, got {row.got}"


def test_peaks_match_golden_values(rows):
    problems = compare_with_golden(list(rows.values()), GOLDEN)
    assert not problems, "\n".join(problems)
    assert set(GOLDEN) == {t for t, r in rows.items() if r.got == "feasible"}


def test_a_moved_peak_is_reported_with_task_and_number(rows):
    row = rows["panel_hold_drilling"]
    moved = dict(row.peaks)
    moved["joint_torque_Nm"] = {**row.peaks["joint_torque_Nm"], "elbow": row.peaks["joint_torque_Nm"]["elbow"] * 1.01}
    problems = compare_with_golden([replace(row, peaks=moved)], GOLDEN)
    assert len(problems) == 1
    assert problems[0].startswith("panel_hold_drilling: joint_torque_Nm.elbow = ")


def test_an_infeasible_verdict_lists_every_limit_its_relaxed_plan_exceeds(rows):
    # 120 N at chest height: the elbow torque, and on the relaxed plan the elbow- line's pressure
    # (5.65 MPa vs 3.1), its clutch (28 vs 14 N·m) and the motor (33 vs 30 N·m).
    assert {"joint_torque", "line_pressure", "clutch_torque", "motor_torque"} <= set(rows["too_much_force"].limits)
