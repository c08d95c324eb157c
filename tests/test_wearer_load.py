"""The wearer's load: mount wrench statics and dynamics, and whole-body inverse dynamics."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from srl_planner.core.errors import InputError, JointRangeError
from srl_planner.model.wearer import Wearer
from srl_planner.planning.trajectory import Trajectory
from srl_planner.report.plots import plot_wearer_load
from srl_planner.wearer.load import (
    REPORTED_JOINTS,
    SupportModel,
    mount_wrench,
    trajectory_wearer_load,
    wearer_load,
)


@pytest.fixture(scope="module")
def wearer():
    return Wearer.default()


@pytest.fixture(scope="module")
def support(wearer):
    return SupportModel(wearer)


def _random_states(arm, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(arm.lower, arm.upper)
        yield q, rng.normal(0, 1.5, 2), rng.normal(0, 4.0, 2), rng.normal(0, 30.0, 2), rng.normal(0, 3.0, 2)


def _com_points(arm, q):
    """Closed-form centres of mass (3-D, mount frame) of link 1 and link 2."""
    c = arm.chain
    u1 = np.array([np.cos(q[0]), 0.0, np.sin(q[0])])
    u2 = np.array([np.cos(q[0] + q[1]), 0.0, np.sin(q[0] + q[1])])
    return c.c1 * u1, c.l1 * u1 + c.c2 * u2, c.l1 * u1 + c.l2 * u2


def test_mount_wrench_balances_weight_and_wall_reaction(wearer):
    arm = wearer.arm
    c = arm.chain
    m0 = arm.params.arm.mount_mass_kg
    gravity = np.array([0.0, 0.0, -c.g])
    for q, _, _, f, _ in _random_states(arm, 25, seed=1):
        w = mount_wrench(arm, q, force_on_env=f)
        p1, p2, pee = _com_points(arm, q)
        f3 = np.array([f[0], 0.0, f[1]])
        # Forces on the arm (links + fixed part): weights, the wall's -f, the wearer's -w.
        total_force = (c.m1 + c.m2 + m0) * gravity - f3 - w.force_N
        total_moment = np.cross(p1, c.m1 * gravity) + np.cross(p2, c.m2 * gravity) + np.cross(pee, -f3) - w.moment_Nm
        np.testing.assert_allclose(total_force, 0.0, atol=1e-9)
        np.testing.assert_allclose(total_moment, 0.0, atol=1e-9)


def test_mount_force_is_weight_minus_momentum_rate(wearer):
    """Newton on the whole arm: wearer's push = m g - f - sum m_i a_ci (a_ci by finite differences)."""
    arm = wearer.arm
    c = arm.chain
    m0 = arm.params.arm.mount_mass_kg
    gravity = np.array([0.0, 0.0, -c.g])
    h = 1e-4
    for q, v, a, f, a0 in _random_states(arm, 10, seed=2):
        q = np.clip(q, arm.lower + 0.01, arm.upper - 0.01)

        def coms(t, q=q, v=v, a=a, a0=a0):
            qt = q + v * t + 0.5 * a * t * t
            p1, p2, _ = _com_points(arm, qt)
            base = 0.5 * np.array([a0[0], 0.0, a0[1]]) * t * t
            return p1 + base, p2 + base

        (p1m, p2m), (p10, p20), (p1p, p2p) = coms(-h), coms(0.0), coms(h)
        acc1 = (p1p - 2 * p10 + p1m) / h**2
        acc2 = (p2p - 2 * p20 + p2m) / h**2
        acc0 = np.array([a0[0], 0.0, a0[1]])
        f3 = np.array([f[0], 0.0, f[1]])
        expected = -((c.m1 * acc1 + c.m2 * acc2 + m0 * acc0) - (c.m1 + c.m2 + m0) * gravity + f3)
        w = mount_wrench(arm, q, v, a, f, a0)
        np.testing.assert_allclose(w.force_N, expected, atol=1e-5)


def _whole_body_added(wearer, support, q, v, a, f, a0):
    """Added human joint torques from Pinocchio RNEA on the whole-body model (human + arm)."""
    model = wearer.model
    data = model.createData()
    human = wearer.human_model
    q_full = wearer.configuration(q)
    v_full = np.zeros(model.nv)
    a_full = np.zeros(model.nv)
    v_full[wearer.arm_v_index] = v
    a_full[wearer.arm_v_index] = a
    rotation_base = pin.Quaternion(q_full[3:7]).toRotationMatrix()
    a_base = rotation_base.T @ np.array([a0[0], 0.0, a0[1]])  # free-flyer acceleration is in its own frame
    a_full[:3] = a_base
    pin.framesForwardKinematics(model, data, q_full)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    joint = model.frames[wearer.ee_frame_id].parentJoint
    at_ee = pin.SE3(np.eye(3), data.oMf[wearer.ee_frame_id].translation)
    force_on_arm = pin.Force(np.array([-f[0], 0.0, -f[1]]), np.zeros(3))
    fext[joint] = data.oMi[joint].actInv(at_ee.act(force_on_arm))
    tau_with = pin.rnea(model, data, q_full, v_full, a_full, fext).copy()
    hdata = human.createData()
    a_h = np.zeros(human.nv)
    a_h[:3] = a_base
    tau_without = pin.rnea(human, hdata, q_full[: human.nq], np.zeros(human.nv), a_h).copy()
    nv_h = human.nv
    added = support.joint_torques(tau_with[:nv_h]) - support.joint_torques(tau_without)
    return added, tau_with[nv_h:]


def test_added_torques_equal_whole_body_inverse_dynamics(wearer, support):
    arm = wearer.arm
    for q, v, a, f, a0 in _random_states(arm, 12, seed=3):
        w = mount_wrench(arm, q, v, a, f, a0)
        expected, _ = _whole_body_added(wearer, support, q, v, a, f, a0)
        np.testing.assert_allclose(support.added_torques(w), expected, atol=1e-9)


def test_whole_body_arm_rows_match_arm_inverse_dynamics(wearer, support):
    arm = wearer.arm
    for q, v, a, f, _ in _random_states(arm, 5, seed=4):
        _, tau_arm = _whole_body_added(wearer, support, q, v, a, f, (0.0, 0.0))
        np.testing.assert_allclose(tau_arm, arm.inverse_dynamics(q, v, a, f), atol=1e-9)


def test_support_carries_the_body_weight(wearer, support):
    human = wearer.human_model
    data = human.createData()
    q = support.q
    zero = np.zeros(human.nv)
    tau0 = pin.rnea(human, data, q, zero, zero)
    np.testing.assert_allclose((support.P @ tau0)[:6], 0.0, atol=1e-9)
    wrenches = support.foot_wrenches(tau0)
    pin.framesForwardKinematics(human, data, q)
    total = np.zeros(3)
    for name, wrench in zip(("left_foot", "right_foot"), wrenches, strict=True):
        total += data.oMf[human.getFrameId(name)].rotation @ wrench[:3]
    np.testing.assert_allclose(total, [0.0, 0.0, wearer.human_mass_kg * 9.81], atol=1e-8)


def test_added_load_signs_and_lumbar(wearer, support):
    """Pushing the wall forward loads the ankles in plantar flexion; nothing crosses the lumbar joints."""
    q = wearer.arm.inverse_kinematics((0.45, 0.15))[0].q
    load = wearer_load(wearer, q, force_on_env=(23.0, 0.0), support=support)
    names = list(load.joint_names)
    tau = load.added_torque_Nm[0]
    ankles = tau[[names.index("right_ankle_Z"), names.index("left_ankle_Z")]]
    # Sagittal moment about the ankles: the backward reaction at mount height minus the arm weight's lever.
    mw = mount_wrench(wearer.arm, q, force_on_env=(23.0, 0.0))
    assert np.all(np.sign(ankles) == np.sign(ankles[0])) and abs(ankles.sum()) > 10.0
    assert abs(ankles.sum()) < abs(mw.force_N[0]) * wearer.mount_height_m + abs(mw.force_N[2]) * 0.3
    np.testing.assert_allclose(tau[[names.index("middle_lumbar_Z"), names.index("middle_lumbar_X")]], 0.0, atol=1e-9)


def test_trajectory_load_peaks_and_json(wearer, support, tmp_path):
    arm = wearer.arm
    n = 7
    t = np.linspace(0.0, 0.6, n)
    q0 = arm.inverse_kinematics((0.45, 0.15))[0].q
    q = q0 + np.outer(np.sin(t), [0.1, -0.1])
    force = np.outer(np.linspace(0.0, 23.0, n), [1.0, 0.0])
    mount_acc = np.outer(np.cos(t), [0.2, 0.05])
    traj = Trajectory(
        t=t,
        q=q,
        v=np.zeros((n, 2)),
        a=np.zeros((n, 2)),
        tau=np.zeros((n, 2)),
        force_on_env=force,
        phase=np.array(["press"] * n, dtype=object),
        mount_offset=np.zeros((n, 2)),
        mount_acceleration=mount_acc,
    )
    load = trajectory_wearer_load(wearer, traj, support=support)
    for k in (0, 3, n - 1):
        one = wearer_load(wearer, q[k], force_on_env=force[k], mount_acceleration=mount_acc[k], support=support)
        np.testing.assert_allclose(load.added_torque_Nm[k], one.added_torque_Nm[0], atol=1e-12)
    j = list(REPORTED_JOINTS).index("right_ankle_Z")
    k = int(np.argmax(np.abs(load.added_torque_Nm[:, j])))
    doc = json.loads(json.dumps(load.to_json()))
    assert doc["joints"]["right_ankle_Z"]["time_s"] == pytest.approx(t[k])
    assert doc["joints"]["right_ankle_Z"]["fraction_of_limit"] == pytest.approx(abs(load.added_torque_Nm[k, j]) / 126.0)
    assert set(doc["joints"]) == set(REPORTED_JOINTS)
    assert plot_wearer_load(load, tmp_path / "load.png").stat().st_size > 1000


def test_bad_input(wearer):
    with pytest.raises(InputError, match="force_on_env"):
        mount_wrench(wearer.arm, (0.0, 0.5), force_on_env=(1.0, 2.0, 3.0))
    with pytest.raises(InputError, match="mount_acceleration"):
        mount_wrench(wearer.arm, (0.0, 0.5), mount_acceleration=(np.nan, 0.0))
    with pytest.raises(JointRangeError, match="elbow"):
        mount_wrench(wearer.arm, (0.0, 3.0))
