"""The one numeric dynamics home (srl_planner.model.dynamics) against the implementations it replaced.

The references below are the pre-consolidation code paths, kept verbatim in spirit: a fresh
copy of the Pinocchio model per call with gravity ``g - a_base`` (the planner's old
``rnea_with_base_acceleration`` and the wearer load's old ``_ArmDynamics``). The home holds
one private model whose gravity it sets per call; both must agree to 1e-10 at random states.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from conftest import random_in_range

from srl_planner.model.dynamics import ArmDynamics, rnea_with_base_acceleration
from srl_planner.wearer.load import mount_wrench


def _reference_rnea(arm, q, v, a, f, a_base):
    """A fresh model copy per call: gravity ``g - a_base``, ``-f`` at ``srl_ee``; returns (tau, model, data)."""
    model = pin.Model(arm.model)
    g_eff = arm.model.gravity.linear - np.array([a_base[0], 0.0, a_base[1]])
    model.gravity = pin.Motion(g_eff, np.zeros(3))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    ee = model.getFrameId("srl_ee")
    joint = model.frames[ee].parentJoint
    at_ee = pin.SE3(np.eye(3), data.oMf[ee].translation)
    fext[joint] = data.oMi[joint].actInv(at_ee.act(pin.Force(np.array([-f[0], 0.0, -f[1]]), np.zeros(3))))
    tau = pin.rnea(model, data, q, v, a, fext).copy()
    return tau, model, data, g_eff


def _states(arm, rng, n=40):
    q = random_in_range(arm, rng, n)
    v = rng.uniform(-3.0, 3.0, (n, 2))
    a = rng.uniform(-20.0, 20.0, (n, 2))
    f = rng.uniform(-60.0, 60.0, (n, 2))
    a_base = rng.uniform(-3.0, 3.0, (n, 2))
    return zip(q, v, a, f, a_base, strict=True)


def test_inverse_dynamics_equals_the_per_call_model_copy(arm, rng):
    for q, v, a, f, ab in _states(arm, rng):
        tau_ref, *_ = _reference_rnea(arm, q, v, a, f, ab)
        np.testing.assert_allclose(rnea_with_base_acceleration(arm, q, v, a, f, ab), tau_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(arm.inverse_dynamics(q, v, a, f, ab), tau_ref, rtol=0, atol=1e-10)


def test_mount_wrench_equals_the_per_call_model_copy(arm, rng):
    fixed = arm.model.inertias[0]
    shoulder = arm.model.getJointId("shoulder")
    for q, v, a, f, ab in _states(arm, rng):
        _, _, data, g_eff = _reference_rnea(arm, q, v, a, f, ab)
        supplied = data.oMi[shoulder].act(data.f[shoulder])
        fixed_force = -fixed.mass * g_eff
        w = mount_wrench(arm, q, v, a, f, ab)
        np.testing.assert_allclose(w.force_N, -supplied.linear - fixed_force, rtol=0, atol=1e-10)
        np.testing.assert_allclose(w.moment_Nm, -supplied.angular - np.cross(fixed.lever, fixed_force), atol=1e-10)


def test_the_home_never_touches_the_arm_model(arm, rng):
    g = arm.model.gravity.linear.copy()
    dyn = ArmDynamics(arm.model)
    q, v, a, f, ab = next(iter(_states(arm, rng, 1)))
    dyn.inverse_dynamics(q, v, a, f, ab)
    np.testing.assert_array_equal(arm.model.gravity.linear, g)
    # A still arm under a wall force is the statics tau = g(q) + J^T f.
    np.testing.assert_allclose(
        dyn.inverse_dynamics(q, np.zeros(2), np.zeros(2), f), arm.static_torques(q, f), rtol=0, atol=1e-10
    )


def test_symbolic_twin_matches_the_numeric_home(arm, rng):
    from srl_planner.model.symbolic import SymbolicArm

    sym = SymbolicArm(arm)
    for q, v, a, f, ab in _states(arm, rng, 10):
        tau = np.array(sym.inverse_dynamics(q, v, a, f, ab)).ravel()
        np.testing.assert_allclose(tau, arm.dynamics.inverse_dynamics(q, v, a, f, ab), rtol=0, atol=1e-9)
