"""Wearer-aware stance optimisation: symbolic statics, feasibility, optimality against a grid."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from srl_planner.core.errors import InputError, ReachError, SolverError
from srl_planner.core.params import SrlParams
from srl_planner.design.stance import (
    DEFAULT_MOUNT,
    MOUNT_CANDIDATES,
    ContactGoal,
    _symbolic_statics,
    default_stance,
    evaluate_stance,
    optimise_stance,
    stance_bounds,
)
from srl_planner.model.arm import Arm
from srl_planner.model.wearer import Wearer
from srl_planner.wearer.load import mount_wrench

PANEL = ContactGoal(height_m=1.20, force_on_env=(23.0, 0.0), wall_distance_m=0.55)


@pytest.fixture(scope="module")
def panel_result():
    return optimise_stance(PANEL)


def test_symbolic_statics_match_pinocchio():
    arm = Arm.default()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(arm.lower, arm.upper)
        f = rng.normal(0.0, 30.0, 2)
        tau, wrench, (x, z) = _symbolic_statics(arm, ca.DM(q), tuple(f))
        np.testing.assert_allclose(np.array(tau).ravel(), arm.static_torques(q, f), atol=1e-9)
        np.testing.assert_allclose(np.array(wrench).ravel(), mount_wrench(arm, q, force_on_env=f).vector, atol=1e-9)
        np.testing.assert_allclose([float(x), float(z)], arm.forward_kinematics(q), atol=1e-12)


def test_stance_bounds_from_the_human_model():
    bounds = stance_bounds(Wearer.default())
    # Toes 0.230 m ahead of the pelvis frame + 0.05 m; shoulder-wrist 0.563 m + hand 0.08 + tool 0.25.
    assert bounds.min_wall_distance_m == pytest.approx(0.2804, abs=1e-3)
    assert bounds.max_wall_distance_m == pytest.approx(0.008 + 0.563 + 0.08 + 0.25, abs=1e-6)


def test_recommendation_is_feasible_and_no_worse_than_default(panel_result):
    best, default = panel_result.best, panel_result.default
    assert default is not None and default.feasible
    assert best.feasible
    assert best.objective <= default.objective + 1e-12
    # Independent feasibility check on a fresh arm placed at the recommended mount.
    arm = Arm.from_params(SrlParams.default().with_overrides(best.mount.overrides()))
    wearer = Wearer(arm)
    point = np.array([best.wall_distance_m - best.mount.forward_m, PANEL.height_m - wearer.mount_height_m])
    assert arm.in_range(best.q)
    np.testing.assert_allclose(arm.forward_kinematics(best.q), point, atol=1e-6)
    assert np.all(np.abs(arm.static_torques(best.q, PANEL.force_on_env)) <= arm.torque_limit + 1e-9)
    bounds = stance_bounds(Wearer.default())
    assert bounds.min_wall_distance_m - 1e-9 <= best.wall_distance_m <= bounds.max_wall_distance_m + 1e-7


def test_recommendation_beats_a_grid_search(panel_result):
    """Brute force over distance, branch and mount with the Pinocchio evaluation."""
    bounds = stance_bounds(Wearer.default())
    best_grid = np.inf
    for mount in MOUNT_CANDIDATES:
        arm = Arm.from_params(SrlParams.default().with_overrides(mount.overrides()))
        height = Wearer(arm).mount_height_m
        for d in np.linspace(bounds.min_wall_distance_m, bounds.max_wall_distance_m, 40):
            try:
                branches = arm.inverse_kinematics((d - mount.forward_m, PANEL.height_m - height))
            except ReachError:
                continue
            for s in branches:
                if s.within_range:
                    ev = evaluate_stance(PANEL, d, s.q, mount=mount)
                    if ev.feasible:
                        best_grid = min(best_grid, ev.objective)
    assert np.isfinite(best_grid)
    assert panel_result.best.objective <= best_grid + 1e-9


def test_candidates_cover_mounts_and_are_sorted(panel_result):
    objectives = [c.objective for c in panel_result.candidates]
    assert objectives == sorted(objectives)
    assert {c.mount.name for c in panel_result.candidates} <= {m.name for m in MOUNT_CANDIDATES}
    # Mirror-image mounts give the same objective.
    by_key = {(c.mount.name, c.branch): c.objective for c in panel_result.candidates}
    for branch in ("elbow_down", "elbow_up"):
        if ("right_hip", branch) in by_key and ("left_hip", branch) in by_key:
            assert by_key[("right_hip", branch)] == pytest.approx(by_key[("left_hip", branch)], rel=1e-6)


def test_default_stance_is_the_task_stance():
    ev = default_stance(PANEL)
    assert ev.mount == DEFAULT_MOUNT and ev.wall_distance_m == PANEL.wall_distance_m
    assert ev.to_json()["feasible"] is True


def test_bad_goals():
    with pytest.raises(InputError, match="ContactGoal"):
        ContactGoal(height_m=float("nan"), force_on_env=(23.0, 0.0), wall_distance_m=0.5)
    with pytest.raises(SolverError, match="no feasible stance"):
        optimise_stance(
            ContactGoal(height_m=2.4, force_on_env=(23.0, 0.0), wall_distance_m=0.5), mounts=(DEFAULT_MOUNT,)
        )


def test_cli_optimise_json(capsys):
    import json
    from pathlib import Path

    from srl_planner.cli import main

    task = Path(__file__).resolve().parents[1] / "tasks" / "panel_hold_drilling.toml"
    assert main(["optimise", str(task), "--json", "--mount", "right_hip"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["task"] == "panel_hold_drilling"
    assert doc["recommended"]["mount"] == "right_hip" and doc["recommended"]["feasible"]
    assert doc["recommended"]["objective"] <= doc["default"]["objective"]
    assert main(["optimise", str(task.with_name("missing.toml"))]) == 2


def test_cli_optimise_without_a_feasible_stance_is_a_verdict_exit_1(capsys):
    import json
    from pathlib import Path

    from srl_planner.cli import main

    task = Path(__file__).resolve().parents[1] / "tasks" / "too_much_force.toml"
    assert main(["optimise", str(task), "--json", "-q", "--mount", "right_hip"]) == 1
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["task"] == "too_much_force" and doc["feasible"] is False
    assert doc["reason"].startswith("no feasible stance for contact at 1.2 m with force [120.0, 0.0] N")
    assert captured.err == ""
    assert main(["optimise", str(task), "-q", "--mount", "right_hip"]) == 1
    assert "infeasible: no feasible stance" in capsys.readouterr().out


def test_cli_optimise_plan_exits_1_when_the_task_plans_infeasible_at_the_recommended_stance(capsys):
    """The statics recommend a stance for the paint stroke; planned there, its joints are too slow: a verdict."""
    import json
    from pathlib import Path

    from srl_planner.cli import main

    task = Path(__file__).resolve().parents[1] / "tasks" / "paint_wall_stroke.toml"
    assert main(["optimise", str(task), "--plan", "--json", "-q"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["planned"]["recommended"]["feasible"] is False and doc["feasible"] is False
    assert {v["limit"] for v in doc["planned"]["recommended"]["violations"]} == {"joint_velocity"}
