"""The optimal-control planner: plans that do the task, verified, and precise reasons when none exists."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from srl_planner.core.errors import InputError
from srl_planner.core.limits import Limit
from srl_planner.core.params import SrlParams
from srl_planner.model.statics import static_torques_batch
from srl_planner.planning import (
    DEFAULT_Q_REST,
    MountMotion,
    Phase,
    PhaseKind,
    Planner,
    PlanningProblem,
    rnea_with_base_acceleration,
)
from srl_planner.planning.config import KnotValues
from srl_planner.planning.diagnostics import relaxation_violations
from srl_planner.planning.layout import SLACKS
from srl_planner.planning.trajectory import Trajectory

R, P, H, S, RE = PhaseKind.REACH, PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE, PhaseKind.RELEASE
KPS = 20.0  # [1/s] coarse grid: 50 ms steps keep the file fast; the limits are checked on every knot


@pytest.fixture(scope="module")
def planner(arm):
    return Planner(arm, knots_per_second=KPS, solver="fatrop")


def _sampled_speed(traj, samples: int = 200) -> np.ndarray:
    """(2,) max |v| over ``samples`` points of every interval of the planned cubic (the knots' q, v, a and
    the jerk that reaches the next knot's v), independent of :meth:`Trajectory.velocity_peaks`."""
    h = np.diff(traj.t)[:, None]
    v, a = traj.v, traj.a
    jerk = 2 * (v[1:] - v[:-1] - h * a[:-1]) / h**2
    dt = np.linspace(0.0, 1.0, samples + 1)[None, :, None] * h[:, None]
    return np.abs(v[:-1, None] + a[:-1, None] * dt + jerk[:, None] * dt**2 / 2).max(axis=(0, 1))


def _limits_hold(arm, traj, bound):
    tol = 1e-6
    assert np.all(np.abs(traj.tau) <= np.asarray(bound) * (1 + tol))
    assert np.all(traj.q >= np.asarray(arm.lower) - tol) and np.all(traj.q <= np.asarray(arm.upper) + tol)
    assert np.all(_sampled_speed(traj) <= np.asarray(arm.velocity_limit) * (1 + tol))  # between knots too


def test_velocity_peak_between_knots_is_the_quadratics_vertex():
    """Two knots at rest with a start acceleration A: v(dt) = A dt - A dt² / h peaks at A h / 4, at h / 2."""
    h, accel = 0.05, 8.0
    traj = Trajectory(
        t=[0.0, h], q=np.zeros((2, 2)), v=np.zeros((2, 2)), a=[[accel, -accel], [0.0, 0.0]], tau=np.zeros((2, 2)),
        force_on_env=np.zeros((2, 2)), phase=["reach", "reach"], mount_offset=np.zeros((2, 2)),
        mount_acceleration=np.zeros((2, 2)),
    )  # fmt: skip
    peak, when = traj.velocity_peaks()
    np.testing.assert_allclose(peak, [accel * h / 4] * 2, rtol=1e-12)
    np.testing.assert_allclose(when, [h / 2] * 2, rtol=1e-12)
    np.testing.assert_allclose(_sampled_speed(traj), peak, rtol=1e-4)


def test_velocity_limit_holds_between_knots_where_it_binds(arm):
    """A 0.16 s reach on 50 ms intervals: the shoulder runs at its 3 rad/s limit, on the knots and in between.

    The velocity rows at the knots alone let a plan keep its knots at the limit and reach 3.29 rad/s
    inside an interval; the planner bounds the middle Bernstein point of each interval's quadratic too.
    """
    problem = PlanningProblem((Phase(R, 0.16),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5, q_rest=(-1.0, 1.7))
    out = Planner(arm, knots_per_second=KPS, warm_start=False).solve(problem)
    assert out.feasible
    limit = np.asarray(arm.velocity_limit)
    assert np.abs(out.trajectory.v[:, 0]).max() >= 0.999 * limit[0]  # the limit binds
    assert np.all(_sampled_speed(out.trajectory) <= limit * (1 + 1e-6))
    row = [p for p in out.verification.peaks if p.limit is Limit.JOINT_VELOCITY and p.where == "shoulder"][0]
    assert row.peak == pytest.approx(_sampled_speed(out.trajectory)[0], rel=1e-6)


def test_a_relaxed_solution_that_needs_no_relaxation_and_passes_every_check_is_the_plan(arm, monkeypatch):
    """Policy step 3: the primary plan failed its check (here: rejected once, as a plan that grazes the
    wall between two constraint points is); the relaxed solve needs no slack and its plan passes: the plan."""
    problem = PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5, q_rest=(-1.0, 1.7))
    planner = Planner(arm, knots_per_second=KPS, warm_start=False)
    monkeypatch.setattr(Planner, "_accept", lambda *args: None)  # the primary's verification fails
    out = planner.solve(problem)
    assert out.feasible and not out.relaxed and out.verification.passed and not out.violations
    assert any("needed no relaxation" in n for n in out.notes) and out.stats.relaxed_status is not None
    _limits_hold(arm, out.trajectory, planner.torque_bound)


def _two_knot_reach(accel: float, h: float) -> Trajectory:
    """Two knots at rest, start acceleration ``accel`` on both joints: v = A dt - A dt²/h peaks at A h / 4."""
    return Trajectory(
        t=[0.0, h], q=np.zeros((2, 2)), v=np.zeros((2, 2)), a=[[accel, accel], [0.0, 0.0]], tau=np.zeros((2, 2)),
        force_on_env=np.zeros((2, 2)), phase=["reach", "reach"], mount_offset=np.zeros((2, 2)),
        mount_acceleration=np.zeros((2, 2)),
    )  # fmt: skip


def _no_contact_knots(traj: Trajectory) -> KnotValues:
    n, zeros = len(traj), np.zeros((len(traj), 2))
    h = np.r_[np.diff(traj.t), np.diff(traj.t)[-1:]]
    return KnotValues(traj.t, h, zeros, zeros, zeros, zeros, zeros, np.zeros(n), np.zeros((n, 2), dtype=bool))


@pytest.mark.parametrize("accel, broken", [(8.0, False), (16.0, True)])
def test_a_slack_that_widens_only_the_conservative_velocity_rows_is_no_violation(arm, accel, broken):
    """On a 1 s interval the middle Bernstein point ``A h / 2`` is twice the velocity peak ``A h / 4``.

    A = 8 rad/s²: the rows see 4 rad/s, the shoulder moves at 2 (limit 3): the relaxed solve's slack is a
    note, not a violation. A = 16: the shoulder reaches 4 rad/s, a violation at that peak.
    """
    traj = _two_knot_reach(accel, 1.0)
    slack = np.zeros(SLACKS.size)
    slack[4] = accel / 2 - arm.velocity_limit[0]  # what the shoulder's middle Bernstein row needs
    slack[0] = 1.0  # a torque slack with every torque at zero: no violation either
    bound = np.array([39.0, 25.0])
    violations, notes = relaxation_violations(
        arm, traj, slack, bound, (Limit.JOINT_TORQUE, Limit.JOINT_TORQUE), _no_contact_knots(traj), 10.0,
        np.zeros((1, 2)), np.array([True]),
    )  # fmt: skip
    named = {(v.limit, v.where) for v in violations}
    assert (Limit.JOINT_TORQUE, "shoulder") not in named
    assert any("shoulder joint_torque rows by 1 N·m" in n for n in notes)
    if broken:
        assert named == {(Limit.JOINT_VELOCITY, "shoulder")}
        assert violations[0].value == pytest.approx(accel / 4, rel=1e-12)
    else:
        assert not violations
        assert any("shoulder joint_velocity rows" in n and "Bernstein" in n and "2 rad/s against 3" in n for n in notes)


def test_a_coarse_grid_plans_a_task_its_velocity_rows_alone_refuse(arm, wearer):
    """light_panel_hold on 1 s intervals: the primary solve fails on the conservative interval rows, the relaxed
    solve widens only them (the motion peaks at 2.56 rad/s, limit 3): no violation, a verified plan."""
    from srl_planner.pipeline import problem_from_task
    from srl_planner.tasks import load_task, task_files

    path = next(p for p in task_files() if p.name == "light_panel_hold.toml")
    problem = problem_from_task(load_task(path), wearer)
    out = Planner(arm, knots_per_second=1.0, warm_start=False).solve(problem)
    assert out.feasible and out.verification.passed and not out.violations
    assert any("joint_velocity rows" in n and "no violation" in n for n in out.notes)
    _limits_hold(arm, out.trajectory, Planner(arm).torque_bound)


def test_reach_ends_on_target_at_rest(arm, planner):
    problem = PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5)
    out = planner.solve(problem)
    assert out.feasible and not out.relaxed and out.stats.success
    traj = out.trajectory
    np.testing.assert_allclose(arm.forward_kinematics(traj.q[-1]), [0.6, 0.1], atol=1e-6)
    np.testing.assert_allclose(traj.v[-1], 0.0, atol=1e-6)
    np.testing.assert_allclose(traj.q[0], DEFAULT_Q_REST, atol=1e-9)
    np.testing.assert_allclose(traj.v[0], 0.0, atol=1e-9)
    assert out.verification.passed and out.verification.torque_error_Nm <= 1e-8
    _limits_hold(arm, traj, planner.torque_bound)
    # Velocities agree with the positions: trapezoidal rule, exact to O(h³) per step on the cubic motion.
    h = np.diff(traj.t)[:, None]
    np.testing.assert_allclose(np.diff(traj.q, axis=0), h * 0.5 * (traj.v[1:] + traj.v[:-1]), atol=5e-3)


def test_hold_delivers_force_profile_with_sway(arm, planner):
    sway = MountMotion(forward_amplitude_m=0.01, up_amplitude_m=0.01, frequency_Hz=1.0)
    problem = PlanningProblem(
        (Phase(R, 1.0), Phase(P, 0.5, force_N=23.0), Phase(H, 1.0, force_N=23.0)),
        wall_forward_m=0.6,
        contact_up_m=0.1,
        friction=0.5,
        panel_mass_kg=1.0,
        mount_motion=sway,
    )
    out = planner.solve(problem)
    assert out.feasible, [v.message() for v in out.violations]
    traj = out.trajectory
    hold = traj.phase == "hold"
    np.testing.assert_allclose(traj.force_on_env[hold, 0], 23.0, atol=1e-3)
    np.testing.assert_allclose(traj.force_on_env[hold, 1], 1.0 * 9.81, atol=1e-3)  # panel weight carried
    press = traj.phase == "press"
    assert np.all(np.diff(traj.force_on_env[press, 0]) > 0) and traj.force_on_env[press, 0][-1] == pytest.approx(23.0)
    # The end-effector stays on its wall point in the world while the mount sways.
    np.testing.assert_allclose(traj.mount_offset, sway.position(traj.t), atol=1e-12)
    contact = traj.phase != "reach"
    ee_world = np.array([arm.forward_kinematics(q) for q in traj.q[contact]]) + traj.mount_offset[contact]
    np.testing.assert_allclose(ee_world, np.tile([0.6, 0.1], (contact.sum(), 1)), atol=1e-6)
    # Independent torque check with the mount acceleration and contact force.
    for k in np.flatnonzero(hold)[::5]:
        tau = rnea_with_base_acceleration(
            arm, traj.q[k], traj.v[k], traj.a[k], traj.force_on_env[k], traj.mount_acceleration[k]
        )
        np.testing.assert_allclose(traj.tau[k], tau, atol=1e-8)
    assert np.max(np.abs(traj.mount_acceleration)) > 0.3  # the sway does load the dynamics
    # On the wall the joint motion is the contact's: J v = -mount velocity exactly, and J a + dJ v = -mount
    # acceleration up to the cubic interpolation error (here checked against finite differences of J v).
    on_wall = np.flatnonzero(contact)
    for k in on_wall:
        np.testing.assert_allclose(arm.jacobian(traj.q[k]) @ traj.v[k], -sway.velocity(traj.t[k]), atol=1e-7)
    d = 1e-6
    for k in on_wall[1:-1:4]:
        q, v, a = traj.q[k], traj.v[k], traj.a[k]
        dJ = (arm.jacobian(q + d * v) - arm.jacobian(q - d * v)) / (2 * d)
        np.testing.assert_allclose(arm.jacobian(q) @ a + dJ @ v, -sway.acceleration(traj.t[k]), atol=1e-2)
    _limits_hold(arm, traj, planner.torque_bound)


def test_stroke_and_release(arm, planner):
    problem = PlanningProblem(
        (Phase(R, 1.0), Phase(P, 0.5, 15.0), Phase(S, 1.0, 15.0, to_up_m=0.35), Phase(RE, 1.0)),
        wall_forward_m=0.6,
        contact_up_m=0.05,
        friction=0.3,
    )
    out = planner.solve(problem)
    assert out.feasible
    traj = out.trajectory
    stroke = traj.phase == "stroke"
    np.testing.assert_allclose(traj.force_on_env[stroke], np.tile([15.0, 0.3 * 15.0], (stroke.sum(), 1)), atol=1e-9)
    ee = np.array([arm.forward_kinematics(q) for q in traj.q])
    np.testing.assert_allclose(ee[stroke, 0], 0.6, atol=1e-6)
    assert np.all(np.diff(ee[stroke, 1]) >= -1e-9)
    assert ee[np.flatnonzero(stroke)[-1], 1] == pytest.approx(0.35, abs=1e-6)
    np.testing.assert_allclose(traj.q[-1], DEFAULT_Q_REST, atol=1e-6)
    np.testing.assert_allclose(traj.v[-1], 0.0, atol=1e-6)
    np.testing.assert_allclose(traj.force_on_env[-1], 0.0, atol=1e-12)
    _limits_hold(arm, traj, planner.torque_bound)
    if any("fatrop did not converge" in n for n in out.notes):  # the structure now goes straight to IPOPT
        again = planner.solve(problem)
        assert again.feasible and again.stats.solver == "ipopt" and not again.notes


def test_impossible_push_names_shoulder_torque_close_to_statics(arm, planner):
    """120 N into the wall 0.5 m above the shoulder axis: the moment arm alone needs 60 N·m."""
    wall, up, force = 0.5, 0.5, 120.0
    problem = PlanningProblem((Phase(R, 1.0), Phase(P, 0.5, force), Phase(H, 0.5, force)), wall, up, 0.5)
    out = planner.solve(problem)
    assert not out.feasible and out.relaxed and not out.stats.success
    shoulder = [v for v in out.violations if v.limit is Limit.JOINT_TORQUE and v.where == "shoulder"]
    assert len(shoulder) == 1
    # Static estimate: the in-range IK branch holding the point with the force (v = a = 0 in the hold).
    branches = [s for s in arm.inverse_kinematics([wall, up]) if s.within_range]
    tau_static = static_torques_batch(arm, np.array([s.q for s in branches]), [force, 0.0])
    estimate = float(np.min(np.abs(tau_static[:, 0])))
    assert shoulder[0].value == pytest.approx(estimate, abs=1e-5)
    assert shoulder[0].bound == pytest.approx(39.0)
    assert shoulder[0].time_s >= 1.5  # at full force, after the press ramp
    assert "shoulder joint_torque would need" in shoulder[0].message()


def test_reach_out_of_annulus(planner):
    out = planner.solve(PlanningProblem((Phase(R, 1.0),), wall_forward_m=1.0, contact_up_m=0.2, friction=0.5))
    assert not out.feasible
    reach = [v for v in out.violations if v.limit is Limit.REACH]
    assert reach and reach[0].value == pytest.approx(np.hypot(1.0, 0.2)) and reach[0].bound == pytest.approx(0.9)


def test_reach_too_fast_for_the_joints_is_proven_before_any_solve(arm, planner):
    """0.1 s from rest to (0.6, 0.3) m: on every in-range elbow branch some joint's mean speed over the
    reach, |q_contact - q_rest| / 0.1 s, exceeds its limit; the verdict names that mean (a lower bound)."""
    out = planner.solve(PlanningProblem((Phase(R, 0.1),), wall_forward_m=0.6, contact_up_m=0.3, friction=0.5))
    assert not out.feasible and out.trajectory is None and out.stats.iterations == 0
    postures = [s.q for s in arm.inverse_kinematics([0.6, 0.3]) if s.within_range]
    means = [np.abs(q - np.asarray(DEFAULT_Q_REST)) / 0.1 for q in postures]
    best = min(means, key=lambda m: np.max(m / np.asarray(arm.velocity_limit)))
    found = {v.where: v for v in out.violations}
    assert {v.limit for v in out.violations} == {Limit.JOINT_VELOCITY}
    for j, name in enumerate(("shoulder", "elbow")):
        if best[j] > arm.velocity_limit[j]:
            assert found[name].value == pytest.approx(best[j], rel=1e-9) and found[name].time_span_s == (0.0, 0.1)
        else:
            assert name not in found


def test_contact_too_high_for_range(arm, planner):
    out = planner.solve(PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.15, contact_up_m=0.85, friction=0.5))
    assert not out.feasible
    rng = [v for v in out.violations if v.limit is Limit.JOINT_RANGE]
    assert rng and rng[0].where == "shoulder" and rng[0].bound == pytest.approx(arm.upper[0])
    assert rng[0].value > arm.upper[0]
    assert Limit.REACH not in {v.limit for v in out.violations}


def test_panel_too_heavy_for_friction(planner):
    problem = PlanningProblem(
        (Phase(R, 1.0), Phase(P, 0.5, 20.0), Phase(H, 0.5, 20.0)), 0.6, 0.1, 0.3, panel_mass_kg=3.0
    )
    out = planner.solve(problem)
    assert not out.feasible
    (fr,) = [v for v in out.violations if v.limit is Limit.FRICTION]
    assert fr.value == pytest.approx(3.0 * 9.81) and fr.bound == pytest.approx(0.3 * 20.0)


def test_solver_failure_is_never_feasible(arm):
    planner = Planner(arm, knots_per_second=KPS, max_iterations=2, solver="ipopt")
    out = planner.solve(PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5))
    assert not out.stats.success and not out.feasible
    assert out.trajectory is None or out.relaxed
    assert out.stats.status == "Maximum_Iterations_Exceeded"


def test_fatrop_failure_handed_to_ipopt_only_when_verified(arm):
    """fatrop capped at 2 iterations fails; feasible only if IPOPT then succeeds and the plan verifies."""
    planner = Planner(arm, knots_per_second=KPS, max_iterations=2, solver="fatrop")
    out = planner.solve(PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5))
    if out.feasible:
        assert out.stats.success and out.stats.solver == "ipopt" and out.verification.passed
        assert "fatrop did not converge" in " ".join(out.notes)
    else:
        assert not out.stats.success


def test_where_fatrop_fails_ipopt_solves_from_the_same_start_and_keeps_the_structure(arm, monkeypatch):
    """fatrop stopped after 3 iterations: IPOPT's own plan from the initial guess, and IPOPT at once next time."""
    from srl_planner.planning import solve

    monkeypatch.setattr(solve, "FATROP_MAX_ITERATIONS", 3)
    problem = PlanningProblem((Phase(R, 0.8),), wall_forward_m=0.58, contact_up_m=0.12, friction=0.5)
    planner = Planner(arm, knots_per_second=KPS, solver="fatrop", warm_start=False)
    out = planner.solve(problem)
    assert out.feasible and out.stats.solver == "ipopt" and out.verification.passed
    assert out.stats.iterations > 3 and "fatrop did not converge" in " ".join(out.notes)
    ipopt = Planner(arm, knots_per_second=KPS, solver="ipopt", warm_start=False).solve(problem)
    np.testing.assert_allclose(out.trajectory.q, ipopt.trajectory.q, rtol=0, atol=1e-12)  # the same solve
    again = planner.solve(problem)
    assert again.stats.solver == "ipopt" and again.stats.iterations == ipopt.stats.iterations  # no fatrop first
    assert not again.notes


def test_a_structure_fatrop_failed_on_goes_to_ipopt_at_once_in_the_next_process(arm, monkeypatch, tmp_path):
    """With the disk cache, the failure is remembered beside the built solvers: a new planner tries no fatrop."""
    from srl_planner.planning import cache, solve

    monkeypatch.setattr(solve, "FATROP_MAX_ITERATIONS", 3)
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.setenv("SRL_NO_COMPILE", "1")  # the interpreted functions: no compiler run in the test
    monkeypatch.setattr(cache, "MEMORY", {})
    problem = PlanningProblem((Phase(R, 0.8),), wall_forward_m=0.58, contact_up_m=0.12, friction=0.5)
    first = Planner(arm, knots_per_second=KPS, warm_start=False, disk_cache=True).solve(problem)
    assert first.stats.solver == "ipopt" and "fatrop did not converge" in " ".join(first.notes)
    (marker,) = tmp_path.glob("*.failed")
    cache.MEMORY.clear()  # a new process: nothing in memory, the marker on disk
    second = Planner(arm, knots_per_second=KPS, warm_start=False, disk_cache=True).solve(problem)
    assert second.stats.solver == "ipopt" and not second.notes
    assert second.stats.iterations < first.stats.iterations  # IPOPT's iterations only
    np.testing.assert_array_equal(second.trajectory.q, first.trajectory.q)
    marker.write_bytes(b"damaged")  # a damaged marker counts as absent (and is removed)
    cache.MEMORY.clear()
    third = Planner(arm, knots_per_second=KPS, warm_start=False, disk_cache=True).solve(problem)
    assert "fatrop did not converge" in " ".join(third.notes)


def test_a_stroke_goes_to_ipopt_at_once(arm):
    """A sliding stroke, where fatrop stalls: the default planner's plan is IPOPT's, with no fatrop attempt."""
    phases = (Phase(R, 1.0), Phase(P, 0.5, 15.0), Phase(S, 1.0, 15.0, to_up_m=0.35), Phase(RE, 1.0))
    problem = PlanningProblem(phases, wall_forward_m=0.6, contact_up_m=0.05, friction=0.3)
    out = Planner(arm, knots_per_second=KPS, warm_start=False).solve(problem)
    ipopt = Planner(arm, knots_per_second=KPS, solver="ipopt", warm_start=False).solve(problem)
    assert out.feasible and out.stats.solver == "ipopt" and out.stats.iterations == ipopt.stats.iterations
    np.testing.assert_allclose(out.trajectory.tau, ipopt.trajectory.tau, rtol=0, atol=1e-12)


def test_solver_cached_per_structure_and_fatrop_agrees(arm, planner):
    a = PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5)
    b = PlanningProblem((Phase(R, 1.0),), wall_forward_m=0.55, contact_up_m=0.2, friction=0.5)
    planner.solve(a)
    out = planner.solve(b)
    assert out.feasible and out.stats.cached
    np.testing.assert_allclose(arm.forward_kinematics(out.trajectory.q[-1]), [0.55, 0.2], atol=1e-6)
    assert out.stats.solver == "fatrop"
    ipopt = Planner(arm, knots_per_second=KPS, solver="ipopt").solve(b)
    assert ipopt.feasible and ipopt.stats.solver == "ipopt"
    np.testing.assert_allclose(ipopt.trajectory.tau, out.trajectory.tau, atol=1e-4)


def test_actuator_limit_named_when_tighter(arm):
    from srl_planner import Arm
    from srl_planner.actuation.hydraulics import joint_torque_capacity

    params = SrlParams.default().with_overrides({"hydraulics.clutch_torque_max_Nm": 10.0})
    weak = Arm.from_params(params)
    cap = joint_torque_capacity(params)
    assert cap[0] < 39.0
    planner = Planner(weak, knots_per_second=KPS)
    np.testing.assert_allclose(planner.torque_bound, np.minimum(cap, [39.0, 25.0]))
    problem = PlanningProblem((Phase(R, 1.0), Phase(P, 0.5, 120.0), Phase(H, 0.5, 120.0)), 0.5, 0.5, 0.5)
    out = planner.solve(problem)
    names = {(v.limit, v.where) for v in out.violations}
    assert (Limit.CLUTCH_TORQUE, "shoulder") in names
    nominal = Planner(weak, knots_per_second=KPS, use_actuator_limits=False)
    np.testing.assert_allclose(nominal.torque_bound, [39.0, 25.0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(phases=(Phase(H, 1.0, 5.0),)), "phases\\[0\\]: the first phase must be .reach."),
        (dict(phases=(Phase(R, 1.0), Phase(H, 1.0, 5.0))), "must follow one of"),
        (dict(phases=(Phase(R, 1.0), Phase(P, 1.0, 5.0), Phase(H, 1.0, 6.0))), "force_N = 6"),
        (dict(wall_forward_m=-0.1), "wall_forward_m"),
        (dict(friction=-1.0), "friction"),
        (dict(panel_mass_kg=float("nan")), "panel_mass_kg"),
    ],
)
def test_problem_validation(kwargs, match):
    base = dict(phases=(Phase(R, 1.0),), wall_forward_m=0.6, contact_up_m=0.1, friction=0.5)
    base.update(kwargs)
    with pytest.raises(InputError, match=match):
        PlanningProblem(**base)


def test_phase_validation():
    with pytest.raises(InputError, match="stroke.to_up_m"):
        Phase(S, 1.0, 10.0)
    with pytest.raises(InputError, match="press.force_N"):
        Phase(P, 1.0, 0.0)
    with pytest.raises(InputError, match="reach.duration_s"):
        Phase(R, -1.0)
    with pytest.raises(InputError, match="mount_motion.frequency_Hz"):
        MountMotion(frequency_Hz=100.0)


def test_mount_motion_derivatives():
    m = MountMotion(0.02, 0.01, 1.3)
    t = np.linspace(0.0, 2.0, 11)
    d = 1e-6
    np.testing.assert_allclose(m.velocity(t), (m.position(t + d) - m.position(t - d)) / (2 * d), atol=1e-7)
    np.testing.assert_allclose(m.acceleration(t), (m.velocity(t + d) - m.velocity(t - d)) / (2 * d), atol=1e-6)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    wall=st.floats(min_value=0.2, max_value=0.95),
    up=st.floats(min_value=-0.6, max_value=0.8),
    force=st.floats(min_value=1.0, max_value=80.0),
)
def test_feasible_plans_never_break_a_limit(arm, planner, wall, up, force):
    """Whatever the wall point and force: either a verified plan inside every limit, or named violations."""
    problem = PlanningProblem((Phase(R, 0.6), Phase(P, 0.3, force), Phase(H, 0.3, force)), wall, up, 0.5)
    out = planner.solve(problem)
    if out.feasible:
        assert out.stats.success and out.verification.passed and not out.relaxed
        _limits_hold(arm, out.trajectory, planner.torque_bound)
        np.testing.assert_allclose(out.trajectory.force_on_env[-1], [force, 0.0], atol=1e-9)
    else:
        assert out.violations or out.notes
        inner, outer = arm.reach_m
        for v in out.violations:
            if v.limit is Limit.JOINT_RANGE:
                j = ("shoulder", "elbow").index(v.where)
                assert v.value > arm.upper[j] or v.value < arm.lower[j]
            elif v.limit is Limit.REACH:
                assert v.value > outer or v.value < inner
            else:
                assert v.value > v.bound
