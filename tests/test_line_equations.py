"""The line equations' one home (:mod:`srl_planner.actuation.line_equations`) and its consumers.

The two coordinate forms are one set of equations; the coupled plant's lines
(:class:`~srl_planner.simulation.plant.CoupledArm`, absolute form) and the MPC's line observer
(:class:`~srl_planner.mpc.actuator.ActuatorObserver`, stretch form, its own ``expm``) give the
same line response where both are exact: the joint the lines drive is locked.
"""

import numpy as np

from srl_planner.actuation import line_equations as le
from srl_planner.mpc import ActuatorObserver, LineActuator
from srl_planner.simulation.plant import CoupledArm, PlantOptions


def test_the_two_forms_are_one_set_of_equations(arm, rng):
    """``d/dt`` of the stretches from the absolute form equals the stretch form, for random states and inputs."""
    line = arm.params.line
    A, B = le.absolute_matrices(line)
    S = le.stretch_matrix(line, lag=True)
    for _ in range(5):
        s, command, x3, x3_dot = rng.normal(size=5), rng.normal(), rng.normal(), rng.normal()
        s_dot = A @ s + B @ [command, x3]
        stretch = le.TO_STRETCH @ np.r_[s, x3]
        np.testing.assert_allclose(le.TO_STRETCH @ np.r_[s_dot, x3_dot], S @ np.r_[stretch, command, x3_dot])
    # the paper's equations, term by term
    m1, k1, b1, k2 = line.m1_kg, line.k1_N_m, line.b1_Ns_m, line.k2_N_m
    assert le.force_balance(line)[0] @ [2.0, 1e-4, 0.0, 0.3, 0.0] == (2.0 - k1 * 1e-4 - b1 * 0.3) / m1
    assert le.output_force_row(line) @ [0.0, 0.0, 1e-4, 0.0, 0.0] == k2 * 1e-4
    e1, e2 = le.settled_stretches_m(line, 50.0)
    np.testing.assert_allclose(S[3:5, :5] @ [50.0, e1, e2, 0.0, 0.0], 0.0, atol=1e-9)  # at rest when settled


def test_the_plant_and_the_mpc_observer_give_the_same_line_response(arm):
    """Shoulder locked: its two lines, stepped in command, through the plant and through the observer (to 1e-9)."""
    plant = CoupledArm(arm, wall_forward_m=5.0, options=PlantOptions(locked=(True, False)))  # off the wall
    observer = ActuatorObserver(LineActuator.from_params(arm.params))
    q, start = np.array([0.4, 0.8]), np.array([60.0, 40.0, 50.0, 45.0])
    z = plant.initial_state(q, np.zeros(2), start)
    observer.start(start, np.zeros(2))
    env = np.zeros((1, 9))
    anchor = float(plant.kinematics(q)[0][1])
    commands = [start + [80.0, 0.0, 0.0, 0.0]] * 8 + [start + [0.0, 30.0, 0.0, 0.0]] * 8
    plant_torque, model_torque, pressure = [], [], []
    for command in commands:
        v = np.array([0.0, 0.0])  # the shoulder's velocity (locked); the elbow's lines are not compared
        observer.advance(plant.dt_s, command, v)
        z, anchor = plant.advance(z, command, env, anchor, plant.contact_forces(z, env[0], anchor))
        plant_torque.append((plant.T @ z)[0])
        model_torque.append(observer.line_torque_Nm()[0])
        pressure.append(plant.pressure_Pa(z, command)[:2] * plant.slave_area_m2)
    assert z[2] == 0.0 and np.ptp(plant_torque) > 0.3  # locked; the line torque moves [N·m]
    np.testing.assert_allclose(model_torque, plant_torque, rtol=0.0, atol=1e-9)
    # the master-side force k1 e1 of each shoulder line: the plant's pressure times the slave area
    stretches = observer.line_states()  # D e1 (2), D e2 (2), ...: the shoulder's difference first
    e1_plant = (np.array(pressure[-1]) / arm.params.line.k1_N_m) @ [1.0, -1.0]
    np.testing.assert_allclose(stretches[0], e1_plant, rtol=1e-9)
