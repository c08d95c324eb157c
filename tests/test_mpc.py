"""The receding-horizon MPC: model, QP, limits, fallback, and behaviour in a small plant (tests/mpc_plant.py)."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mpc_plant import Measurement, PlanOpenLoop, Plant, hold_setup, hold_trajectory, planned_forces, planned_mount

from srl_planner.actuation.allocation import Allocator
from srl_planner.core.errors import InputError
from srl_planner.mpc import (
    ContactModel,
    MpcController,
    MpcModel,
    MpcOptions,
    RandomPelvisMotion,
    linearise_knot,
)
from srl_planner.mpc.linearise import ND

Q_HOLD = np.array([-0.714, 2.065])  # [rad] the panel task's hold posture
T0, T1 = 0.4, 1.0  # [s] the hold window the tests run


@pytest.fixture(scope="module")
def hold_plan(arm):
    return hold_trajectory(arm, Q_HOLD, force_N=23.0, press_s=0.3, hold_s=1.0)


@pytest.fixture(scope="module")
def model(arm, hold_plan):
    return MpcModel(arm, hold_plan, MpcOptions(), span_s=(T0, T1))


def _plant(arm, plan, model, extra=None):
    c = model.contact
    q0, v0, wall, anchor = hold_setup(arm, plan, c, T0)
    plant = Plant(
        arm,
        wall,
        c.normal_stiffness_N_m,
        c.normal_damping_Ns_m,
        c.tangential_stiffness_N_m,
        c.tangential_damping_Ns_m,
        c.friction,
        planned_mount(plan, extra),
    )
    return plant, q0, v0, anchor, planned_forces(arm.params, plan.tau[-1])


def _forward_dynamics(arm, contact, q_ref, v_ref, tau, f_ref, acc, x, dtau, d):
    """Independent forward dynamics of the arm in contact (exact contact law, pin.aba)."""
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
    return np.r_[v, pin.aba(model, data, q, v, tau + dtau - J.T @ f - Jc.T @ (acc + d[4:6]))]


def test_linearisation_matches_finite_differences(arm):
    contact = ContactModel.from_params(arm.params, 0.5)
    q, v = np.array([-0.71, 2.06]), np.array([0.1, -0.2])
    tau, f, acc = np.array([0.4, -9.8]), np.array([23.0, 1.0]), np.array([0.2, -0.1])
    lin = linearise_knot(arm, contact, q, v, tau, f, acc)
    x0, h = np.r_[q, v], 1e-6

    def fd(column):
        return lambda e: (column(h * e) - column(-h * e)) / (2 * h)

    args = (arm, contact, q, v, tau, f, acc)
    A = np.column_stack(
        [fd(lambda s: _forward_dynamics(*args, x0 + s, np.zeros(2), np.zeros(ND)))(e) for e in np.eye(4)]
    )
    B = np.column_stack([fd(lambda s: _forward_dynamics(*args, x0, s, np.zeros(ND)))(e) for e in np.eye(2)])
    E = np.column_stack([fd(lambda s: _forward_dynamics(*args, x0, np.zeros(2), s))(e) for e in np.eye(ND)[:7]])
    assert np.allclose(lin.A, A, rtol=1e-6, atol=1e-6 * np.abs(A).max())
    assert np.allclose(lin.B, B, rtol=1e-6, atol=1e-8)
    assert np.allclose(lin.E[:, :7], E, rtol=1e-6, atol=1e-6 * np.abs(E).max())


def test_no_disturbance_reproduces_the_plan(arm, hold_plan, model):
    plant, q0, v0, anchor, force0 = _plant(arm, hold_plan, model)
    controller = MpcController(model)
    out = plant.run(controller, T0, T1, q0, v0, anchor, force0)
    assert controller.report().fallbacks == 0
    assert np.max(np.abs(out["f"][:, 0] - 23.0)) < 1e-3
    assert np.max(np.abs(out["tau_demand"] - hold_plan.tau[-1])) < 1e-3


def _dense_qp(values):
    P = values.P.toarray()
    P = np.triu(P) + np.triu(P, 1).T
    A = values.A.toarray()
    return P, values.q, A, values.l, values.u


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_osqp_solution_matches_a_dense_solver(arm, hold_plan, seed):
    import osqp

    options = MpcOptions(horizon_s=0.04, knots=4)
    small = MpcModel(arm, hold_plan, options, span_s=(T0, T0 + 0.1))
    rng = np.random.default_rng(seed)
    problem = small.problem
    disturbance = np.zeros((options.knots + 1, ND))
    disturbance[:, :6] = rng.normal(0.0, [3e-3, 1e-3, 2e-2, 1e-2, 0.5, 0.2])
    dx0 = rng.normal(0.0, [2e-3, 2e-3, 2e-2, 2e-2])
    force_now = problem.force_ref[0] + rng.uniform(0.0, 30.0, 4)
    values = problem.values(0, dx0, disturbance, force_now, 0.5)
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
    # check primal feasibility and the multipliers' signs (sufficient for a convex QP).
    y = result.y
    upper = y > 1e-7
    lower = y < -1e-7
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


@settings(max_examples=25, deadline=None)
@given(
    dq=st.tuples(*[st.floats(-0.05, 0.05)] * 2),
    dv=st.tuples(*[st.floats(-2.0, 2.0)] * 2),
    force=st.floats(0.0, 80.0),
    pressure=st.tuples(*[st.floats(5e4, 3.1e6)] * 4),
    mount=st.tuples(*[st.floats(-0.03, 0.03)] * 2),
    mount_acc=st.tuples(*[st.floats(-5.0, 5.0)] * 2),
)
def test_applied_input_never_exceeds_a_hard_limit(arm, model, dq, dv, force, pressure, mount, mount_acc):
    controller = MpcController(model)
    allocator = Allocator(arm.params, rate_limit=False)
    for step in range(3):
        m = Measurement(
            t_s=T0 + 0.01 * step,
            q=Q_HOLD + np.array(dq),
            v=np.array(dv),
            force_N=force,
            pressure_Pa=np.array(pressure),
            mount_offset_m=np.array(mount),
            mount_velocity_m_s=np.zeros(2),
            mount_acceleration_m_s2=np.array(mount_acc),
        )
        tau = controller.joint_torque_demand(m)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= arm.torque_limit + 1e-12)
        assert all(allocator.allocate(tau).reached)  # inside the cylinders' box and the motor budget


def test_infeasible_qp_falls_back_and_says_so(arm, model):
    controller = MpcController(model)
    fast = np.array([20.0, -20.0])  # [rad/s] far beyond the velocity limits: no input brings it back in 10 ms
    m = Measurement(T0, Q_HOLD, fast, 23.0, np.full(4, 1e5), np.zeros(2), np.zeros(2), np.zeros(2))
    tau = controller.joint_torque_demand(m)
    report = controller.report()
    assert report.fallbacks == 1 and report.fallback_times_s == (T0,)
    assert report.solves[0].status != "solved"
    assert np.all(np.abs(tau) <= arm.torque_limit)
    assert report.to_json()["fallbacks"] == 1


@pytest.mark.parametrize("seed", [3, 4])
def test_mpc_band_narrower_than_open_loop_under_unplanned_motion(arm, hold_plan, model, seed):
    motion = RandomPelvisMotion(seed=seed).sample(T1 - T0 + 0.01, t0_s=T0)
    plant, q0, v0, anchor, force0 = _plant(arm, hold_plan, model, motion)
    widths = {}
    for controller in (PlanOpenLoop(hold_plan), MpcController(model)):
        out = plant.run(controller, T0, T1, q0, v0, anchor, force0)
        error = out["f"][out["t"] >= T0 + 0.1, 0] - 23.0
        widths[controller.name] = error.max() - error.min()
        assert np.all(np.abs(out["tau_demand"]) <= arm.torque_limit)
        assert np.all(np.abs(out["v"]) <= arm.velocity_limit)
    assert widths["mpc"] < widths["open_loop"]


def test_options_are_validated():
    with pytest.raises(InputError, match="mpc.knots"):
        MpcOptions(knots=1)
    with pytest.raises(InputError, match="mpc.horizon_s"):
        MpcOptions(horizon_s=float("nan"))
    with pytest.raises(InputError, match="mpc.rate_Hz"):
        MpcOptions(rate_Hz=2000.0)
    assert MpcOptions(horizon_s=0.3, knots=30).dt_s == pytest.approx(0.01)
