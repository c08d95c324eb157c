"""The MPC's switch-on (:mod:`srl_planner.mpc.switch_on`): the first window solved at set-up and its solution map.

A still hold at the panel posture on the Table 1 lines (as in ``tests/test_mpc.py``), the wall
placed so the plan is an exact equilibrium.
"""

import numpy as np
import osqp
import pytest
import scipy.sparse as sparse
from conftest import still_hold

from srl_planner.mpc import MpcController, MpcOptions, RandomPelvisMotion
from srl_planner.mpc.coupled import add_unplanned_motion, mpc_model_for, simulate_mpc
from srl_planner.mpc.linearise import ND
from srl_planner.simulation.contact import WallContact
from srl_planner.simulation.plant import CoupledArm
from srl_planner.simulation.reference import ContactReference
from srl_planner.wearer.tracking import TrackingSetup

FORCE_N = 23.0  # [N] the paper's panel holding force


@pytest.fixture(scope="module")
def setup(arm):
    q = arm.inverse_kinematics((0.43, 0.144))[0].q
    plan = still_hold(arm, q, FORCE_N, 0.3, 0.01)
    contact = WallContact()
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q)
    plant = CoupledArm(arm, contact=contact, wall_forward_m=pad[0] - FORCE_N / contact.k_N_m)
    setup = TrackingSetup(arm, arm.params, plant, ContactReference.from_trajectory(plan, plant.dt_s), None, {})
    return setup, mpc_model_for(setup, plan, MpcOptions())


def _first_window(model, bias_N: float):
    """The first window's QP at the plan, with a constant normal-force bias ``bias_N`` [N] over the horizon."""
    observer = MpcController(model)._observer  # lines settled on the plan, as at the switch-on
    ref = model.problem.force_ref[0]
    disturbance = np.zeros((model.problem.N + 1, ND))
    disturbance[:, 6] = bias_N
    actuator = np.r_[observer.line_states(), ref]
    return model.problem.values(0, np.zeros(4), actuator, disturbance, ref, model.contact.friction)


def _tight_solution(values) -> tuple[np.ndarray, np.ndarray]:
    solver = osqp.OSQP()
    solver.setup(values.P, values.q, values.A, values.l, values.u, verbose=False, eps_abs=1e-10, eps_rel=1e-10)
    solver.update_settings(max_iter=200000, polishing=True)
    result = solver.solve(raise_error=False)
    assert result.info.status == "solved"
    return np.array(result.x), np.array(result.y)


def test_the_solution_map_is_exact_at_the_plan_and_a_closer_start_off_it(setup):
    """Against OSQP to 1e-10: the map at the plan's data is the QP's solution; at a 0.5 N force bias it is
    the stationary point of the plan's active set (KKT residual zero) and nearer the new solution than the plan's.
    """
    _, model = setup
    switch_on = MpcController(model)._switch_on
    assert switch_on.solved and switch_on.iterations > 0 and switch_on.setup_time_s > 0.0
    at_plan = _first_window(model, 0.0)
    x, y = switch_on.predict(at_plan)
    x_ref, y_ref = _tight_solution(at_plan)
    np.testing.assert_allclose(x, x_ref, atol=1e-7 * np.abs(x_ref).max())
    np.testing.assert_allclose(y, y_ref, atol=1e-7 * np.abs(y_ref).max())
    biased = _first_window(model, 0.5)
    x, y = switch_on.predict(biased)
    x_ref, _ = _tight_solution(biased)
    P = biased.P + sparse.triu(biased.P, 1).T  # OSQP holds the upper triangle
    np.testing.assert_allclose(P @ x + biased.q + biased.A.T @ y, 0.0, atol=1e-9)  # stationary
    dynamics = model.problem.layout.rows("dynamics").ravel()
    np.testing.assert_allclose((biased.A @ x)[dynamics], biased.l[dynamics], atol=1e-9)
    assert np.abs(x - x_ref).max() < 0.5 * np.abs(switch_on.x - x_ref).max()


def test_the_first_solve_starts_from_the_switch_on_and_is_faster(setup, monkeypatch):
    """Under unplanned motion the first solve needs fewer iterations than from the plan; the switch-on is reported."""
    setup_, model = setup
    env, _ = add_unplanned_motion(setup_.environment(), setup_.reference, 1, RandomPelvisMotion(seed=3))
    run, report = simulate_mpc(setup_, model, env)
    assert report.setup_solve_s > 0.0 and report.setup_iterations > 0
    assert report.to_json()["setup_solve_s"] == report.setup_solve_s
    assert report.fallbacks == 0 and not run.diverged
    monkeypatch.setattr("srl_planner.mpc.switch_on.SwitchOnStart.predict", lambda self, values: None)
    _, cold = simulate_mpc(setup_, model, env)
    assert report.solves[0].iterations < cold.solves[0].iterations
    assert report.solves[0].status == cold.solves[0].status == "solved"
