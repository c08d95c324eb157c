"""The MPC's model of the actuation lines against the coupled plant's own Table 1 lines.

The coupled plant (:class:`~srl_planner.simulation.plant.CoupledArm`: four full Table 1 lines,
clutch lags, the Pinocchio arm on the wall) is driven open loop with a sequence of clutch
commands held 10 ms each; the MPC's discrete model (:class:`~srl_planner.mpc.linearise.LinearisedPlan`)
predicts the same sequence from the same start. Its line observer
(:class:`~srl_planner.mpc.actuator.ActuatorObserver`), run on the same commands and the plant's
joint velocities, is checked against the plant's line forces.
"""

import numpy as np
import pytest
from conftest import still_hold

from srl_planner.core.errors import InputError
from srl_planner.mpc import ActuatorObserver, ContactModel, LineActuator, LineFidelity, MpcModel, MpcOptions
from srl_planner.simulation.contact import WallContact
from srl_planner.simulation.plant import CoupledArm

FORCE_N = 23.0  # [N] the paper's panel holding force
KNOTS = 10
# clutch command steps on top of the plan's allocation [N], one row a 10 ms knot: the shoulder's
# + cylinder, then the elbow's, then back to the plan
STEPS_N = np.array([[30.0, 0, 0, 0]] * 3 + [[0, 0, 20.0, 0]] * 3 + [[0, 0, 0, 0]] * 4)


@pytest.fixture(scope="module")
def bench(arm):
    """The plant at the panel posture, the wall placed so the plan is an equilibrium, and its open-loop run."""
    q = arm.inverse_kinematics((0.43, 0.144))[0].q
    plan = still_hold(arm, q, FORCE_N, 0.2)
    contact = WallContact()
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q)
    plant = CoupledArm(arm, contact=contact, wall_forward_m=pad[0] - FORCE_N / contact.k_N_m)
    ideal = LineActuator.from_params(arm.params, LineFidelity.IDEAL)
    model = MpcModel(arm, plan, MpcOptions(), contact=ContactModel.from_wall(contact), span_s=(0.0, 0.1), lines=ideal)
    start = model.problem.force_ref[0]
    commands = start + STEPS_N
    z = plant.initial_state(q, np.zeros(2), start)
    anchor = float(plant.kinematics(q)[0][1])
    env = np.zeros((1, 9))
    ticks = round(model.plan.dt_s / plant.dt_s)
    force, line_torque, velocity = [], [], []
    for u in commands:
        for _ in range(ticks):
            velocity.append(z[2:4].copy())
            z, anchor = plant.advance(z, u, env, anchor, plant.contact_forces(z, env[0], anchor))
            line_torque.append(plant.T @ z)
        force.append(plant.contact_forces(z, env[0], anchor)[0])
    return {
        "arm": arm,
        "plan": plan,
        "contact": contact,
        "start": start,
        "commands": commands,
        "force": np.array(force),
        "line_torque": np.array(line_torque),
        "velocity": np.array(velocity),
        "ticks": ticks,
        "dt": plant.dt_s,
    }


def _prediction_error_N(bench, fidelity: LineFidelity) -> float:
    """Largest |predicted - plant| normal force [N] over the knots of the command sequence."""
    arm = bench["arm"]
    lines = LineActuator.from_params(arm.params, fidelity)
    contact = ContactModel.from_wall(bench["contact"])
    model = MpcModel(arm, bench["plan"], MpcOptions(), contact=contact, span_s=(0.0, 0.1), lines=lines)
    p = model.plan
    observer = ActuatorObserver(lines)
    observer.start(bench["start"], np.zeros(2))
    line0 = observer.line_states() if lines.compliant else np.zeros(0)
    s = np.r_[np.zeros(4), line0, bench["start"]]
    predicted = []
    for k, u in enumerate(bench["commands"]):
        s = p.Ad[k] @ s + p.Bu[k] @ u + p.c[k]
        predicted.append(p.force[k + 1, 0] + p.force_x[k + 1, 0] @ s[:4])
    return float(np.max(np.abs(np.array(predicted) - bench["force"])))


def test_the_compliant_line_model_predicts_the_coupled_plant(bench):
    """The lines in the model: the force predicted 100 ms ahead within 0.01 N of the plant's (it moves 2 N)."""
    assert np.ptp(bench["force"]) > 1.5  # the sequence moves the contact force
    errors = {f: _prediction_error_N(bench, f) for f in LineFidelity}
    assert errors[LineFidelity.COMPLIANT] < 0.01  # [N] (measured: 0.001)
    # the rigid lines' torque leads the plant's by the 26 Hz line mode (0.64 N); the arm alone also by the lag (1.4 N)
    assert errors[LineFidelity.COMPLIANT] < 0.1 * errors[LineFidelity.RIGID] < errors[LineFidelity.IDEAL]


def test_the_observer_follows_the_plant_lines(bench):
    """The lag and line model run on the commands and the joint velocities: line torque within 0.02 N·m."""
    arm = bench["arm"]
    observer = ActuatorObserver(LineActuator.from_params(arm.params))
    observer.start(bench["start"], np.zeros(2))
    estimate, lagged = [], []
    for k, v in enumerate(bench["velocity"]):
        observer.advance(bench["dt"], bench["commands"][k // bench["ticks"]], v)
        estimate.append(observer.line_torque_Nm())
        lagged.append(observer.lines.B @ observer.clutch_N)
    truth = bench["line_torque"]
    error = np.max(np.abs(np.array(estimate) - truth))
    assert np.ptp(truth[:, 0]) > 0.5  # [N·m] the line torque moves
    # the joint velocity held over each tick is what is left (measured: 0.008 N·m); the clutch
    # force alone (the rigid lines' torque at rest) is 0.31 N·m off
    assert error < 0.02
    assert error < 0.1 * np.max(np.abs(np.array(lagged) - truth))


def test_the_line_model_is_static_exact_and_checked(arm):
    """Held at a command, the lines settle on it with the torque B F_c; a bad construction is named."""
    lines = LineActuator.from_params(arm.params)
    observer = ActuatorObserver(lines)
    force = np.array([120.0, 40.0, 90.0, 35.0])
    observer.start(force, np.zeros(2))
    for _ in range(30):
        observer.advance(1.0 / 1500.0, force, np.zeros(2))
    assert np.allclose(observer.line_torque_Nm(), lines.B @ force, rtol=1e-12, atol=1e-12)
    assert np.allclose(observer.clutch_N, force, rtol=1e-12, atol=0.0)
    assert np.allclose(observer.line_states()[4:], 0.0, atol=1e-12)  # the lines at rest
    with pytest.raises(InputError, match="torque_map_m"):
        LineActuator(lines.torque_map_m[:1], lines.line, LineFidelity.COMPLIANT)
    with pytest.raises(InputError, match="fidelity"):
        LineActuator(lines.torque_map_m, lines.line, "stiff")
