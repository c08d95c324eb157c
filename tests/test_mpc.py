"""The receding-horizon MPC: model, QP, limits, fallback, and behaviour in the coupled 1.5 kHz simulation.

The behaviour tests run the MPC through :func:`srl_planner.simulation.run.simulate` on the
coupled arm (:class:`~srl_planner.simulation.plant.CoupledArm`), with the simulation's own
:class:`~srl_planner.simulation.controllers.Measurement` and its allocator every tick: a still
hold at the panel posture, the wall placed so the plan is an exact equilibrium (as in
``tests/test_tracking.py``).
"""

import numpy as np
import pinocchio as pin
import pytest
from conftest import still_hold
from hypothesis import given, settings
from hypothesis import strategies as st

from srl_planner.actuation.hydraulics import HydraulicChain
from srl_planner.core.errors import InputError
from srl_planner.mpc import (
    ArmWithLines,
    ContactModel,
    LineActuator,
    LineFidelity,
    MpcController,
    MpcModel,
    MpcOptions,
    RandomPelvisMotion,
    linearise_knot,
)
from srl_planner.mpc.coupled import add_unplanned_motion, mpc_model_for, simulate_mpc
from srl_planner.mpc.linearise import ND
from srl_planner.mpc.report import MpcReport, MpcSolve
from srl_planner.simulation.contact import WallContact
from srl_planner.simulation.controllers import LineLoopController, Measurement
from srl_planner.simulation.plant import CoupledArm, PlantOptions
from srl_planner.simulation.reference import ContactReference
from srl_planner.wearer.tracking import TrackingSetup

FORCE_N = 23.0  # [N] the paper's panel holding force
HOLD_S = 0.6  # [s] length of the simulated hold
SETTLE_S = 0.1  # [s] the first part of a disturbed run left out of the band (the motion starts moving)


@pytest.fixture(scope="module")
def q_hold(arm):
    return arm.inverse_kinematics((0.43, 0.144))[0].q  # the panel task's hold posture


def _hold(arm, q, duration_s=HOLD_S, dt=0.01):
    """A still hold at ``q`` pushing FORCE_N into the wall."""
    return still_hold(arm, q, FORCE_N, duration_s, dt)


@pytest.fixture(scope="module")
def hold_plan(arm, q_hold):
    return _hold(arm, q_hold)


def _setup(arm, q, plan, ideal: bool) -> TrackingSetup:
    contact = WallContact()
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q)
    plant = CoupledArm(
        arm, contact=contact, wall_forward_m=pad[0] - FORCE_N / contact.k_N_m, options=PlantOptions(ideal_lines=ideal)
    )
    return TrackingSetup(arm, arm.params, plant, ContactReference.from_trajectory(plan, plant.dt_s), None, {})


@pytest.fixture(scope="module")
def setups(arm, q_hold, hold_plan):
    return {ideal: _setup(arm, q_hold, hold_plan, ideal) for ideal in (True, False)}


@pytest.fixture(scope="module")
def models(setups, hold_plan):
    """The MPC of each plant, predicting with the plant's lines (Table 1, or applied at once)."""
    return {ideal: mpc_model_for(setup, hold_plan, MpcOptions()) for ideal, setup in setups.items()}


@pytest.fixture(scope="module")
def model(models):
    return models[False]


def _measurement(t, q, v, force, pressure, mount=(0.0, 0.0), mount_acc=(0.0, 0.0)):
    return Measurement(
        t_s=t,
        q=np.asarray(q, dtype=float),
        v=np.asarray(v, dtype=float),
        force_N=float(force),
        pressure_Pa=np.asarray(pressure, dtype=float),
        mount_offset_m=np.asarray(mount, dtype=float),
        mount_velocity_m_s=np.zeros(2),
        mount_acceleration_m_s2=np.asarray(mount_acc, dtype=float),
    )


def _forward_dynamics(arm, contact, q_ref, v_ref, tau, f_ref, acc, x, dtau, d, lines=None):
    """Independent forward dynamics of the arm in contact (exact contact law, pin.aba).

    With ``lines``: the rigid lines' inertia added to CRBA's mass matrix and their damping,
    solved densely (no armature, no ABA).
    """
    model, data = arm.model, arm.data
    q, v = x[:2], x[2:]

    def ee(qq):
        pin.framesForwardKinematics(model, data, qq)
        J = pin.computeFrameJacobian(model, data, qq, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
        return data.oMf[arm.ee_frame_id].translation[[0, 2]].copy(), J

    p, J = ee(q)
    p0, J0 = ee(q_ref)
    K = np.diag([contact.normal_stiffness_N_m, contact.tangential_stiffness_N_m])
    D = np.diag([contact.normal_damping_Ns_m, contact.tangential_damping_Ns_m])
    f = f_ref + K @ (p - p0 + d[0:2]) + D @ (J @ v - J0 @ v_ref + d[2:4]) + np.array([d[6], 0.0])
    Jc = pin.jacobianCenterOfMass(model, data, q)[[0, 2]] * data.mass[0]
    drive = tau + dtau - J.T @ f - Jc.T @ (acc + d[4:6])
    if lines is None:
        return np.r_[v, pin.aba(model, data, q, v, drive)]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T + lines.inertia_kg_m2
    return np.r_[v, np.linalg.solve(M, drive - lines.damping_Nms_rad @ v - pin.nonLinearEffects(model, data, q, v))]


def test_rigid_lines_load_the_joints_with_their_reflected_inertia_and_damping(arm):
    """(m1 + m2) r² and (b1 + b2) r² per cylinder, two cylinders a joint (Table 1 on the 21.9/14.0 mm pulleys)."""
    lines = LineActuator.from_params(arm.params, LineFidelity.RIGID)
    r = np.asarray(arm.params.joint_pulley_radius_m)
    line = arm.params.line
    assert np.allclose(lines.inertia_kg_m2, np.diag(2 * (line.m1_kg + line.m2_kg) * r**2), rtol=1e-12, atol=0.0)
    assert np.allclose(lines.damping_Nms_rad, np.diag(2 * (line.b1_Ns_m + line.b2_Ns_m) * r**2), rtol=1e-12, atol=0.0)
    assert np.diag(lines.inertia_kg_m2) == pytest.approx([0.0102, 0.0042], abs=1e-4)
    assert np.diag(lines.damping_Nms_rad) == pytest.approx([0.296, 0.121], abs=1e-3)
    assert lines.clutch_time_constant_s == line.clutch_time_constant_s
    ideal = LineActuator.from_params(arm.params, LineFidelity.IDEAL)
    assert ideal.ideal and not np.any(ideal.inertia_kg_m2) and not np.any(ideal.damping_Nms_rad)
    assert np.array_equal(np.asarray(arm.model.armature), np.zeros(2))  # the arm's own model is left as it is
    assert np.allclose(ArmWithLines(arm, lines).model.armature, np.diag(lines.inertia_kg_m2))


@pytest.mark.parametrize("with_lines", [False, True])
def test_linearisation_matches_finite_differences(arm, with_lines):
    contact = ContactModel.from_params(arm.params, 0.5)
    q, v = np.array([-0.71, 2.06]), np.array([0.1, -0.2])
    tau, f, acc = np.array([0.4, -9.8]), np.array([23.0, 1.0]), np.array([0.2, -0.1])
    lines = LineActuator.from_params(arm.params, LineFidelity.RIGID) if with_lines else None
    lin = linearise_knot(ArmWithLines(arm, lines) if with_lines else arm, contact, q, v, tau, f, acc)
    x0, h = np.r_[q, v], 1e-6

    def fd(column):
        return lambda e: (column(h * e) - column(-h * e)) / (2 * h)

    args = (arm, contact, q, v, tau, f, acc)

    def forward(x, dtau, d):
        return _forward_dynamics(*args, x, dtau, d, lines=lines)

    A = np.column_stack([fd(lambda s: forward(x0 + s, np.zeros(2), np.zeros(ND)))(e) for e in np.eye(4)])
    B = np.column_stack([fd(lambda s: forward(x0, s, np.zeros(ND)))(e) for e in np.eye(2)])
    E = np.column_stack([fd(lambda s: forward(x0, np.zeros(2), s))(e) for e in np.eye(ND)[:7]])
    assert np.allclose(lin.A, A, rtol=1e-6, atol=1e-6 * np.abs(A).max())
    assert np.allclose(lin.B, B, rtol=1e-6, atol=1e-8)
    assert np.allclose(lin.E[:, :7], E, rtol=1e-6, atol=1e-6 * np.abs(E).max())


@pytest.mark.parametrize("ideal", [True, False])
def test_no_disturbance_reproduces_the_plan(setups, hold_plan, models, ideal):
    """From the plan's equilibrium, with no disturbance: force and torques within 1e-3 of the plan.

    On each plant with the MPC of its own lines: the Table 1 lines (lag, rigid inertia and
    damping in the model), and lines that apply the command at once.
    """
    setup = setups[ideal]
    run, report = simulate_mpc(setup, models[ideal], setup.environment())
    assert not run.diverged and report.fallbacks == 0 and len(report.solves) > 50
    assert np.max(np.abs(run.force_N - FORCE_N)) < 1e-3
    assert np.max(np.abs(run.tau_demand_Nm - hold_plan.tau[0])) < 1e-3
    assert run.contact_lost_s is None


def test_mpc_is_a_line_loop_controller(model):
    """The simulation sends the QP's forces as the clutch commands (the QP's limits are the applied input's)."""
    assert isinstance(MpcController(model), LineLoopController)


def _dense_qp(values):
    P = values.P.toarray()
    P = np.triu(P) + np.triu(P, 1).T
    A = values.A.toarray()
    return P, values.q, A, values.l, values.u


@pytest.mark.parametrize(
    ("seed", "fidelity"), [(0, LineFidelity.COMPLIANT), (1, LineFidelity.RIGID), (2, LineFidelity.IDEAL)]
)
def test_osqp_solution_matches_a_dense_solver(arm, hold_plan, seed, fidelity):
    import osqp

    options = MpcOptions(horizon_s=0.04, knots=4)
    lines = LineActuator.from_params(arm.params, fidelity)
    small = MpcModel(arm, hold_plan, options, span_s=(0.1, 0.2), lines=lines)
    rng = np.random.default_rng(seed)
    problem = small.problem
    disturbance = np.zeros((options.knots + 1, ND))
    disturbance[:, :6] = rng.normal(0.0, [3e-3, 1e-3, 2e-2, 1e-2, 0.5, 0.2])
    dx0 = rng.normal(0.0, [2e-3, 2e-3, 2e-2, 2e-2])
    clutch = problem.force_ref[0] + rng.uniform(0.0, 30.0, 4)
    before = problem.force_ref[0] + rng.uniform(0.0, 30.0, 4)
    line = np.r_[rng.normal(0.0, 3e-4, 4), rng.normal(0.0, 3e-3, 4)]  # stretches [m], velocities [m/s]
    actuator = np.r_[line, clutch] if lines.compliant else clutch
    values = problem.values(0, dx0, actuator, disturbance, before, 0.5)
    solver = osqp.OSQP()
    solver.setup(
        values.P,
        values.q,
        values.A,
        values.l,
        values.u,
        verbose=False,
        eps_abs=1e-9,
        eps_rel=1e-9,
        max_iter=200000,
        polishing=True,
    )
    result = solver.solve(raise_error=False)
    assert result.info.status == "solved"
    P, q, A, lo, up = _dense_qp(values)
    # Exact KKT check on OSQP's active set: solve the equality-constrained QP densely, then
    # check primal feasibility and the multipliers' signs (sufficient for a convex QP). The
    # equality rows (the dynamics) are active whatever their multiplier (the last knot's
    # clutch forces cost nothing: their rows have a zero multiplier).
    y = result.y
    equal_rows = np.isclose(lo, up)
    upper = (y > 1e-7) & ~equal_rows
    lower = ((y < -1e-7) | equal_rows) & ~upper
    active = upper | lower
    bound = np.where(upper, up, lo)[active]
    n, m = P.shape[0], int(active.sum())
    kkt = np.block([[P, A[active].T], [A[active], np.zeros((m, m))]])
    solution = np.linalg.lstsq(kkt, np.r_[-q, bound], rcond=None)[0]
    z, multipliers = solution[:n], solution[n:]
    assert np.allclose(kkt @ solution, np.r_[-q, bound], atol=1e-8)
    residual = A @ z
    span = np.maximum(1.0, np.abs(np.where(np.isfinite(up), up, 0.0)))
    assert np.all(residual <= up + 1e-7 * span) and np.all(residual >= lo - 1e-7 * span)
    equality = np.isclose(lo, up)[active]
    assert np.all(multipliers[upper[active] & ~equality] >= -1e-7)
    assert np.all(multipliers[lower[active] & ~equality] <= 1e-7)
    cost = 0.5 * z @ P @ z + q @ z
    cost_osqp = 0.5 * result.x @ P @ result.x + q @ result.x
    assert cost_osqp == pytest.approx(cost, rel=1e-6, abs=1e-8)
    forces_osqp, _, _ = problem.unscale(result.x)
    forces_exact, _, _ = problem.unscale(z)
    assert np.allclose(forces_osqp, forces_exact, atol=1e-3)  # [N]


def _assert_inside_the_limits(arm, forces_N: np.ndarray, chain: HydraulicChain) -> None:
    forces_N = np.atleast_2d(forces_N)
    assert np.all(np.isfinite(forces_N))
    assert np.all(forces_N >= chain.force_min_N * (1 - 1e-12)) and np.all(forces_N <= chain.force_max_N * (1 + 1e-12))
    assert np.all(forces_N.sum(axis=1) <= chain.motor_force_budget_N * (1 + 1e-12))
    assert np.all(np.abs(forces_N @ chain.B.T) <= arm.torque_limit + 1e-9)


@settings(max_examples=25, deadline=None)
@given(
    dq=st.tuples(*[st.floats(-0.05, 0.05)] * 2),
    dv=st.tuples(*[st.floats(-2.0, 2.0)] * 2),
    force=st.floats(0.0, 80.0),
    pressure=st.tuples(*[st.floats(5e4, 3.1e6)] * 4),
    mount=st.tuples(*[st.floats(-0.03, 0.03)] * 2),
    mount_acc=st.tuples(*[st.floats(-5.0, 5.0)] * 2),
)
def test_commands_never_exceed_a_hard_limit(arm, q_hold, model, dq, dv, force, pressure, mount, mount_acc):
    """Whatever the measurement, the clutch commands stay in the box, the motor budget and the torque limits."""
    chain = HydraulicChain.from_params(arm.params)
    controller = MpcController(model)
    for step in range(3):
        m = _measurement(0.1 + 0.01 * step, q_hold + np.array(dq), dv, force, pressure, mount, mount_acc)
        tau = controller.joint_torque_demand(m)
        command = controller.clutch_force_command_N(m, np.full(4, chain.force_min_N))
        assert np.all(np.abs(tau) <= arm.torque_limit + 1e-12)
        _assert_inside_the_limits(arm, command, chain)


@pytest.fixture(scope="module")
def disturbed_runs(setups, hold_plan, models):
    """MPC (predicting with the plant's lines) and open loop on both line models, unplanned motion of two seeds."""
    out = {}
    for seed in (3, 4):
        motion = RandomPelvisMotion(seed=seed)
        for ideal, setup in setups.items():
            env, _ = add_unplanned_motion(setup.environment(), setup.reference, 1, motion)
            run, report = simulate_mpc(setup, models[ideal], env)
            out[seed, ideal] = {"mpc": run, "open_loop": setup.run("open_loop", env), "report": report}
    return out


def test_applied_input_never_exceeds_a_hard_limit_in_the_simulation(arm, disturbed_runs):
    """Under the unplanned motion, every clutch command, joint angle and velocity of the MPC's runs is in its limits."""
    chain = HydraulicChain.from_params(arm.params)
    for runs in disturbed_runs.values():
        run = runs["mpc"]
        assert not run.diverged and runs["report"].fallbacks == 0
        _assert_inside_the_limits(arm, run.command_N, chain)
        assert np.all(run.q >= arm.lower) and np.all(run.q <= arm.upper)
        assert np.all(np.abs(run.v) <= arm.velocity_limit)
        assert np.all(run.force_N > 0.0)


@pytest.mark.parametrize("seed", [3, 4])
def test_mpc_band_narrower_than_open_loop_under_unplanned_motion(disturbed_runs, seed):
    """On the Table 1 lines (lags, line modes: what the MPC now models), its band beats open loop's by a third."""
    runs = disturbed_runs[seed, False]
    late = runs["mpc"].reference.t_s >= SETTLE_S
    width = {name: np.ptp(runs[name].error_N[late]) for name in ("mpc", "open_loop")}
    assert width["mpc"] < 0.67 * width["open_loop"]


def test_infeasible_qp_falls_back_and_says_so(arm, q_hold, model):
    controller = MpcController(model)
    fast = np.array([20.0, -20.0])  # [rad/s] far beyond the velocity limits: no input brings it back in 10 ms
    m = _measurement(0.1, q_hold, fast, FORCE_N, np.full(4, 1e5))
    tau = controller.joint_torque_demand(m)
    report = controller.report()
    assert report.fallbacks == 1 and report.fallback_times_s == (0.1,)
    assert report.solves[0].status != "solved"
    assert np.all(np.abs(tau) <= arm.torque_limit)
    assert report.to_json()["fallbacks"] == 1


def test_only_a_claim_of_infeasibility_is_retried_from_the_plan(arm, q_hold, model):
    """A warm solve out of iterations falls back at once (a retry would double it); an infeasible one is retried."""
    controller = MpcController(model)
    starts = []  # every warm start the controller gives OSQP: two in a tick that retries
    warm_start = controller._solver.warm_start
    controller._solver.warm_start = lambda **kw: starts.append(1) or warm_start(**kw)
    pressure = np.full(4, 1e5)
    controller.joint_torque_demand(_measurement(0.0, q_hold, (0.0, 0.0), FORCE_N, pressure))
    assert controller.report().solves[-1].status == "solved"  # the next solves are warm
    controller._solver.update_settings(max_iter=5)
    starts.clear()
    controller.joint_torque_demand(_measurement(0.01, q_hold, (0.0, 0.0), FORCE_N, pressure))
    capped = controller.report().solves[-1]
    assert capped.status == "maximum iterations reached" and capped.fallback
    assert capped.iterations == 5 and len(starts) == 1  # not retried: 10 iterations with the retry
    controller._solver.update_settings(max_iter=1000)
    starts.clear()
    fast = np.array([20.0, -20.0])  # [rad/s] beyond the velocity limits: no input brings it back in 10 ms
    controller.joint_torque_demand(_measurement(0.02, q_hold, fast, FORCE_N, pressure))
    infeasible = controller.report().solves[-1]
    assert "infeasible" in infeasible.status and infeasible.fallback
    assert len(starts) == 2  # the warm start, then the retry from the plan


def test_the_report_counts_the_solves_over_the_period():
    solves = tuple(MpcSolve(0.01 * i, "solved", 25, t, False) for i, t in enumerate((0.004, 0.012, 0.009, 0.031)))
    report = MpcReport(solves=solves, period_s=0.01)
    assert report.deadline_misses == 2
    doc = report.to_json()
    assert doc["deadline_misses"] == 2 and doc["period_s"] == 0.01 and doc["solve_max_s"] == 0.031
    assert MpcReport(solves=solves).to_json()["deadline_misses"] is None


def test_iteration_cap_falls_back_through_a_whole_run(arm, setups, hold_plan):
    """OSQP capped at 1 iteration: every solve falls back, the run completes and the report counts them."""
    setup = setups[False]
    capped = mpc_model_for(setup, hold_plan, MpcOptions(max_iter=1))
    run, report = simulate_mpc(setup, capped, setup.environment())
    assert report.fallbacks == len(report.solves) > 50
    assert all(s.status == "maximum iterations reached" for s in report.solves)
    assert not run.diverged and np.all(np.isfinite(run.force_N))
    _assert_inside_the_limits(arm, run.command_N, HydraulicChain.from_params(arm.params))


def test_options_are_validated():
    with pytest.raises(InputError, match="mpc.knots"):
        MpcOptions(knots=1)
    with pytest.raises(InputError, match="mpc.horizon_s"):
        MpcOptions(horizon_s=float("nan"))
    with pytest.raises(InputError, match="mpc.rate_Hz"):
        MpcOptions(rate_Hz=2000.0)
    with pytest.raises(InputError, match="mpc.acceleration_memory_s"):
        MpcOptions(acceleration_memory_s=0.0)
    assert MpcOptions(horizon_s=0.3, knots=30).dt_s == pytest.approx(0.01)


@pytest.mark.parametrize("ideal", [False, True])
def test_the_plans_stacked_discretisation_is_the_per_knot_one(models, ideal):
    from srl_planner.mpc.linearise import discretise, linearise_knot

    p = models[ideal].plan
    for k in (0, len(p) // 2, len(p) - 1):
        lin = linearise_knot(
            p.dynamics, p.contact, p.q[k], p.v[k], p.arm_torque[k], p.force[k], p.mount_acceleration[k],
            in_contact=bool(p.in_contact[k]),
        )  # fmt: skip
        single = discretise(lin, p.dt_s, p.lines, p.arm_torque[k], p.v[k])
        for stacked, one in zip((p.Ad[k], p.Bu[k], p.c[k], p.Ed[k], p.Ed1[k]), single, strict=True):
            np.testing.assert_allclose(stacked, one, rtol=1e-12, atol=1e-15)
