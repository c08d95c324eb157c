"""One phase vocabulary for task files and the planner; one limit table for reports and verdicts."""

from __future__ import annotations

import numpy as np
import pytest

from srl_planner.core.errors import InputError, TaskError
from srl_planner.core.limits import Capacity, Limit, trajectory_limit_table, violations_of
from srl_planner.core.phases import MAX_FORCE_N, PhaseKind, PhaseSpan, phase_sequence_problem, phase_spans
from srl_planner.planning import Phase, PlanningProblem
from srl_planner.planning import PhaseKind as PlanningPhaseKind
from srl_planner.planning.trajectory import Trajectory
from srl_planner.tasks import parse_task

R, P, H, S, RE = PhaseKind.REACH, PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE, PhaseKind.RELEASE


def _task(phases):
    return {
        "name": "t",
        "wearer": {"wall_distance_m": 0.55, "motion": "still"},
        "contact": {"height_m": 1.2, "friction": 0.5},
        "phase": phases,
        "expect": {"feasible": True},
    }


def test_tasks_and_planner_share_the_enum_and_the_force_bound():
    assert PlanningPhaseKind is PhaseKind
    assert MAX_FORCE_N == 500.0  # the task files' documented bound
    with pytest.raises(InputError, match=r"press\.force_N = 600.0 is outside the allowed range \[0, 500\]"):
        Phase(P, 1.0, 600.0)
    with pytest.raises(TaskError, match=r"\(0, 500\]"):
        parse_task(
            _task([{"kind": "reach", "duration_s": 1.0}, {"kind": "press", "duration_s": 1.0, "force_N": 600.0}])
        )


@pytest.mark.parametrize(
    "kinds, forces, index, key",
    [
        ((H,), (5.0,), 0, "kind"),
        ((R, H), (0.0, 5.0), 1, "kind"),
        ((R, P, P), (0.0, 5.0, 6.0), 2, "kind"),
        ((R, P, H), (0.0, 5.0, 6.0), 2, "force_N"),
        ((R, P, RE, H), (0.0, 5.0, 0.0, 5.0), 3, "kind"),
        ((R, R), (0.0, 0.0), 1, "kind"),
    ],
)
def test_the_same_rule_breaks_both_readers(kinds, forces, index, key):
    problem = phase_sequence_problem(kinds, forces)
    assert problem is not None and problem[:2] == (index, key)
    with pytest.raises(InputError, match=rf"phases\[{index}\]"):
        PlanningProblem(
            tuple(Phase(k, 1.0, f) for k, f in zip(kinds, forces, strict=True)),
            wall_forward_m=0.6,
            contact_up_m=0.1,
            friction=0.5,
        )
    rows = [
        {"kind": k.value, "duration_s": 1.0} | ({"force_N": f} if f > 0 else {})
        for k, f in zip(kinds, forces, strict=True)
    ]
    with pytest.raises(TaskError, match=rf"phase\[{index}\]\.{key}"):
        parse_task(_task(rows))


def test_a_valid_sequence_passes_and_a_task_needs_a_contact():
    assert phase_sequence_problem((R, P, H, S, H, RE), (0.0, 5.0, 5.0, 5.0, 5.0, 0.0)) is None
    assert phase_sequence_problem((R,), (0.0,)) is None  # the planner plans a free reach
    assert phase_sequence_problem((R,), (0.0,), require_contact=True) is not None


def _trajectory(tau, force, phase):
    n = len(phase)
    zeros = np.zeros((n, 2))
    return Trajectory(
        t=np.arange(n) * 0.1,
        q=zeros,
        v=zeros,
        a=zeros,
        tau=tau,
        force_on_env=force,
        phase=phase,
        mount_offset=zeros,
        mount_acceleration=zeros,
    )


def test_phase_spans_run_from_a_phase_first_knot_to_the_next_phase_first_knot():
    t = [0.0, 0.5, 1.0, 1.25, 1.5, 2.0]
    labels = [PhaseKind.REACH, PhaseKind.REACH, PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.HOLD, PhaseKind.RELEASE]
    assert phase_spans(t, labels) == (
        PhaseSpan("reach", 0.0, 1.0),
        PhaseSpan("press", 1.0, 1.25),
        PhaseSpan("hold", 1.25, 2.0),
        PhaseSpan("release", 2.0, 2.0),
    )
    assert phase_spans([], []) == ()
    with pytest.raises(InputError, match="2 knot times but 1 phase labels"):
        phase_spans([0.0, 1.0], ["reach"])


def test_limit_table_torque_bound_names_its_capacity_and_friction_is_in_newtons(arm):
    phase = ["reach", "press", "hold", "hold", "release"]
    tau = np.array([[1.0, 1.0], [10.0, 2.0], [30.0, 20.0], [30.5, 21.0], [2.0, 1.0]])
    force = np.array([[0.0, 0.0], [10.0, 3.0], [20.0, 6.0], [20.0, 11.0], [0.0, 0.0]])
    traj = _trajectory(tau, force, phase)
    assert all(isinstance(p, PhaseKind) for p in traj.phase) and traj.phase[2] == "hold"
    rows = trajectory_limit_table(
        arm, traj, np.array([30.0, 25.0]), (Limit.CLUTCH_TORQUE, Limit.JOINT_TORQUE), friction=0.5
    )
    shoulder = next(r for r in rows if r.where == "shoulder" and r.unit == "N·m")
    assert (shoulder.limit, shoulder.capacity, shoulder.peak, shoulder.time_s) == (
        Limit.CLUTCH_TORQUE,
        Capacity.ACTUATOR,
        30.5,
        pytest.approx(0.3),
    )
    elbow = next(r for r in rows if r.where == "elbow" and r.unit == "N·m")
    assert elbow.capacity is Capacity.NOMINAL and not elbow.exceeded
    friction = next(r for r in rows if r.limit is Limit.FRICTION)
    # knot 3 breaks the cone: 11 N tangential against 0.5 * 20 N
    assert (friction.peak, friction.bound, friction.unit) == (11.0, 10.0, "N")
    assert {v.limit for v in violations_of(rows)} == {Limit.CLUTCH_TORQUE, Limit.FRICTION}


def test_friction_row_without_a_breach_is_the_most_used_knot(arm):
    phase = ["reach", "press", "hold", "stroke"]
    force = np.array([[0.0, 0.0], [2.0, 0.8], [20.0, 8.0], [20.0, 15.0]])  # the stroke slides: not checked
    traj = _trajectory(np.zeros((4, 2)), force, phase)
    row = [r for r in trajectory_limit_table(arm, traj, arm.torque_limit, (Limit.JOINT_TORQUE,) * 2, 0.5)][-1]
    assert (row.limit, row.peak, row.bound, row.exceeded) == (Limit.FRICTION, 8.0, 10.0, False)


@pytest.mark.parametrize("normal_N", [0.0, 1e-12, 1e-9])
def test_a_panel_held_with_next_to_no_normal_force_breaks_the_cone(arm, normal_N):
    """The panel's weight needs a tangential force at every knot of the hold: a normal force of (almost) nothing
    cannot carry it, whatever how small, so the friction row is that knot's and it is exceeded."""
    phase = ["reach", "press", "hold", "hold", "release"]
    force = np.array([[0.0, 0.0], [normal_N, 14.715], [normal_N, 14.715], [normal_N, 14.715], [0.0, 0.0]])
    traj = _trajectory(np.zeros((5, 2)), force, phase)
    row = trajectory_limit_table(arm, traj, arm.torque_limit, (Limit.JOINT_TORQUE,) * 2, 0.6)[-1]
    assert row.limit is Limit.FRICTION and row.peak == 14.715 and row.exceeded
    assert row.bound == pytest.approx(0.6 * normal_N)
    quiet = _trajectory(np.zeros((5, 2)), np.zeros((5, 2)), phase)  # no force at all: no cone to check
    assert not any(
        r.limit is Limit.FRICTION
        for r in trajectory_limit_table(arm, quiet, arm.torque_limit, (Limit.JOINT_TORQUE,) * 2, 0.6)
    )
