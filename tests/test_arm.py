"""Arm model: kinematics, statics and inverse dynamics against independent computations."""

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_in_range

from srl_planner import Arm, InputError, JointRangeError, ReachError, SrlParams
from srl_planner.core.resources import robots_dir
from srl_planner.model import build_urdf


def closed_form_gravity(q, p: SrlParams):
    """Textbook 2-link gravity torques from the parameter file (independent of the URDF)."""
    a = p.arm
    g = 9.81
    l1, l2, m1, m2 = a.link1_length_m, a.link2_length_m, a.link1_mass_kg, a.link2_mass_kg
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    tau2 = m2 * g * (l2 / 2) * c12
    tau1 = (m1 * l1 / 2 + m2 * l1) * g * c1 + tau2
    return np.array([tau1, tau2])


def test_model_matches_parameters(arm):
    p = arm.params
    assert arm.model.nq == 2
    assert arm.mass_kg == pytest.approx(2.7, abs=1e-12)
    assert [arm.model.names[i] for i in (1, 2)] == ["shoulder", "elbow"]
    assert arm.model.existFrame("srl_mount") and arm.model.existFrame("srl_ee")
    np.testing.assert_allclose(arm.model.effortLimit, [39.0, 25.0])
    np.testing.assert_allclose(np.degrees(arm.model.lowerPositionLimit), [-70.0, -30.0])
    np.testing.assert_allclose(np.degrees(arm.model.upperPositionLimit), [45.0, 150.0])
    np.testing.assert_allclose(np.degrees(p.limits.range_rad), [115.0, 180.0])


def test_packaged_urdf_is_generated_from_parameters(arm):
    text = (robots_dir() / "srl_2dof.urdf").read_text()
    assert text == build_urdf(SrlParams.default()), (
        "regenerate: python -m srl_planner.model.urdf > robots/srl_2dof.urdf"
    )


def test_angle_convention(arm):
    # q = 0: arm straight forward along the horizontal.
    np.testing.assert_allclose(arm.forward_kinematics([0.0, 0.0]), [0.9, 0.0], atol=1e-12)
    # Positive shoulder angle lifts the arm; positive elbow angle turns link 2 upward.
    assert arm.forward_kinematics([0.3, 0.0])[1] > 0
    p = arm.forward_kinematics([0.0, math.pi / 2])
    np.testing.assert_allclose(p, [0.45, 0.45], atol=1e-12)


def test_gravity_matches_closed_form(arm, rng):
    for q in random_in_range(arm, rng, 50):
        np.testing.assert_allclose(arm.gravity_torques(q), closed_form_gravity(q, arm.params), atol=1e-12)


def test_jacobian_matches_finite_differences(arm, rng):
    h = 1e-6
    for q in random_in_range(arm, rng, 30) * 0.98:
        J = arm.jacobian(q)
        J_fd = np.empty((2, 2))
        for j in range(2):
            dq = np.zeros(2)
            dq[j] = h
            J_fd[:, j] = (arm.forward_kinematics(q + dq) - arm.forward_kinematics(q - dq)) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-8)


def test_static_torques_equal_rnea_with_external_force(arm, rng):
    model, data = arm.model, arm.model.createData()
    for q in random_in_range(arm, rng, 30):
        f = rng.uniform(-80, 80, size=2)
        # Independent path: RNEA with the reaction -f applied at srl_ee, expressed in its parent joint frame.
        pin.framesForwardKinematics(model, data, q)
        frame = model.frames[arm.ee_frame_id]
        jMf = frame.placement
        R_world_f = data.oMf[arm.ee_frame_id].rotation
        f_local = pin.Force(R_world_f.T @ np.array([-f[0], 0.0, -f[1]]), np.zeros(3))
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[frame.parentJoint] = jMf.act(f_local)
        tau_rnea = pin.rnea(model, data, q, np.zeros(2), np.zeros(2), fext)
        np.testing.assert_allclose(arm.static_torques(q, f), tau_rnea, atol=1e-10)
        np.testing.assert_allclose(arm.inverse_dynamics(q, [0, 0], [0, 0], f), tau_rnea, atol=1e-10)


def test_inverse_dynamics_matches_mass_matrix_form(arm, rng):
    for q in random_in_range(arm, rng, 20):
        v, a, f = rng.normal(size=2), rng.normal(size=2), rng.uniform(-30, 30, 2)
        M = pin.crba(arm.model, arm.model.createData(), q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(arm.model, arm.model.createData(), q, v)
        expected = M @ a + nle + arm.jacobian(q).T @ f
        np.testing.assert_allclose(arm.inverse_dynamics(q, v, a, f), expected, atol=1e-10)


@pytest.mark.parametrize("branch_index", [0, 1])
def test_inverse_kinematics_round_trips_on_both_branches(arm, rng, branch_index):
    for _ in range(100):
        q = rng.uniform([-math.pi, 0.05], [math.pi, math.pi - 0.05])
        if branch_index == 1:
            q[1] = -q[1]
        c = arm.chain
        point = np.array(
            [c.l1 * math.cos(q[0]) + c.l2 * math.cos(q[0] + q[1]), c.l1 * math.sin(q[0]) + c.l2 * math.sin(q[0] + q[1])]
        )
        sol = arm.inverse_kinematics(point)[branch_index]
        np.testing.assert_allclose(sol.q, q, atol=1e-9)
        assert sol.branch == ("elbow_down" if branch_index == 0 else "elbow_up")
        assert sol.within_range == arm.in_range(q)
        if sol.within_range:
            np.testing.assert_allclose(arm.forward_kinematics(sol.q), point, atol=1e-12)


def test_inverse_kinematics_reports_range(arm):
    down, up = arm.inverse_kinematics((0.43, 0.144))
    assert down.within_range and not up.within_range


def test_unreachable_point_raises_with_distance_and_range(arm):
    with pytest.raises(ReachError, match=r"1\.2000 m .*\[0\.0000, 0\.9000\] m"):
        arm.inverse_kinematics((1.2, 0.0))


def test_angle_outside_range_raises_with_value_and_range(arm):
    with pytest.raises(JointRangeError, match=r"shoulder angle q1 = 60\.00 deg .*\[-70, 45\] deg"):
        arm.static_torques([math.radians(60), 0.0], [0.0, 0.0])
    with pytest.raises(JointRangeError, match=r"elbow .*\[-30, 150\]"):
        arm.forward_kinematics([0.0, math.radians(-40)])


@pytest.mark.parametrize("bad", [[math.nan, 0.0], [0.0, math.inf], [0.1], "ab"])
def test_non_finite_or_malformed_configuration_raises(arm, bad):
    with pytest.raises(InputError):
        arm.gravity_torques(bad)


def test_nan_force_and_point_raise(arm):
    with pytest.raises(InputError, match="force_on_env"):
        arm.static_torques([0.0, 0.5], [math.nan, 0.0])
    with pytest.raises(InputError, match="point"):
        arm.inverse_kinematics([math.nan, 0.2])
    with pytest.raises(InputError, match="direction"):
        arm.max_force([0.0, 0.5], [0.0, 0.0])


def test_modified_design_builds_its_own_model():
    p = SrlParams.default().with_overrides({"arm.link1_length_m": 0.5, "arm.link2_length_m": 0.4})
    other = Arm.from_params(p)
    np.testing.assert_allclose(other.forward_kinematics([0.0, 0.0]), [0.9, 0.0], atol=1e-12)
    assert other.chain.l1 == pytest.approx(0.5)
