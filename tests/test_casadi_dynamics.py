"""Symbolic (CasADi) dynamics against Pinocchio at random states."""

import numpy as np
import pinocchio as pin
import pytest

from srl_planner import Arm
from srl_planner.core.errors import InputError
from srl_planner.model.dynamics import rnea_with_base_acceleration
from srl_planner.model.symbolic import SymbolicArm

TOL = 1e-9


@pytest.fixture(scope="module")
def sym(arm):
    return SymbolicArm(arm)


def _states(arm, rng, n=20):
    q = rng.uniform(np.asarray(arm.lower), np.asarray(arm.upper), size=(n, 2))
    v = rng.normal(scale=3.0, size=(n, 2))  # [rad/s]
    a = rng.normal(scale=20.0, size=(n, 2))  # [rad/s²]
    f = rng.normal(scale=50.0, size=(n, 2))  # [N]
    ab = rng.normal(scale=3.0, size=(n, 2))  # [m/s²]
    return q, v, a, f, ab


def test_kinematics_match_pinocchio(arm, sym, rng):
    q, *_ = _states(arm, rng)
    for qk in q:
        pin.framesForwardKinematics(arm.model, arm.data, qk)
        p = arm.data.oMf[arm.ee_frame_id].translation
        np.testing.assert_allclose(np.array(sym.ee_position(qk)).ravel(), [p[0], p[2]], atol=TOL)
        J6 = pin.computeFrameJacobian(arm.model, arm.data, qk, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(np.array(sym.ee_jacobian(qk)), J6[[0, 2], :], atol=TOL)


def test_ee_acceleration_matches_pinocchio(arm, sym, rng):
    q, v, a, _, _ = _states(arm, rng)
    for k in range(len(q)):
        pin.forwardKinematics(arm.model, arm.data, q[k], v[k], a[k])
        pin.updateFramePlacements(arm.model, arm.data)
        acc = pin.getFrameClassicalAcceleration(arm.model, arm.data, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(np.array(sym.ee_acceleration(q[k], v[k], a[k])).ravel(), acc[[0, 2]], atol=TOL)


def test_inverse_dynamics_match_rnea_with_contact_force(arm, sym, rng):
    q, v, a, f, _ = _states(arm, rng)
    for k in range(len(q)):
        tau = np.array(sym.inverse_dynamics(q[k], v[k], a[k], f[k], [0.0, 0.0])).ravel()
        np.testing.assert_allclose(tau, arm.inverse_dynamics(q[k], v[k], a[k], f[k]), atol=TOL)


def test_mount_acceleration_is_a_base_acceleration(arm, sym, rng):
    """RNEA on a model whose base accelerates equals RNEA with gravity - a_base (Pinocchio, free-flyer check)."""
    q, v, a, f, ab = _states(arm, rng)
    for k in range(len(q)):
        tau = np.array(sym.inverse_dynamics(q[k], v[k], a[k], f[k], ab[k])).ravel()
        np.testing.assert_allclose(tau, rnea_with_base_acceleration(arm, q[k], v[k], a[k], f[k], ab[k]), atol=TOL)
    # Independent check: the arm on a free-flyer base with prescribed base acceleration and no rotation.
    ff = pin.buildModelFromXML(arm.urdf_xml, pin.JointModelFreeFlyer())
    data = ff.createData()
    for k in range(3):
        qf = np.concatenate([[0, 0, 0, 0, 0, 0, 1], q[k]])
        vf = np.concatenate([np.zeros(6), v[k]])
        af = np.concatenate([[ab[k, 0], 0.0, ab[k, 1]], np.zeros(3), a[k]])
        tau_ff = pin.rnea(ff, data, qf, vf, af)[6:]
        tau = np.array(sym.inverse_dynamics(q[k], v[k], a[k], [0.0, 0.0], ab[k])).ravel()
        np.testing.assert_allclose(tau, tau_ff, atol=TOL)


def test_mass_matrix_and_forward_dynamics_match_crba_and_aba(arm, sym, rng):
    q, v, _, _, _ = _states(arm, rng)
    for k in range(len(q)):
        M = pin.crba(arm.model, arm.data, q[k])
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(np.array(sym.mass_matrix(q[k])), M, atol=TOL)
        tau = rng.normal(scale=10.0, size=2)
        a_fd = np.array(sym.forward_dynamics(q[k], v[k], tau, [0.0, 0.0], [0.0, 0.0])).ravel()
        np.testing.assert_allclose(a_fd, pin.aba(arm.model, arm.data, q[k], v[k], tau), atol=TOL)


def test_follows_a_changed_design(rng):
    """No second copy of the geometry: a longer link 1 changes the symbolic model too."""
    from srl_planner.core.params import SrlParams

    arm = Arm.from_params(SrlParams.default().with_overrides({"arm.link1_length_m": 0.5}))
    sym = SymbolicArm(arm)
    q = np.array([0.3, 0.4])
    np.testing.assert_allclose(np.array(sym.ee_position(q)).ravel(), arm.forward_kinematics(q), atol=TOL)
    v, a = np.array([0.5, -1.0]), np.array([2.0, 3.0])
    np.testing.assert_allclose(
        np.array(sym.inverse_dynamics(q, v, a, [10.0, 5.0], [0.0, 0.0])).ravel(),
        arm.inverse_dynamics(q, v, a, [10.0, 5.0]),
        atol=TOL,
    )


def test_rejects_non_revolute_joint(arm):
    ff = Arm.default()
    ff.model = pin.buildModelFromXML(arm.urdf_xml, pin.JointModelFreeFlyer())
    with pytest.raises(InputError, match="nq == nv|revolute"):
        SymbolicArm(ff)
