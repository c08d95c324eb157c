"""Vectorised statics and force capability against Pinocchio and a linear programme."""

import numpy as np
import pytest
from conftest import random_in_range
from scipy.optimize import linprog

from srl_planner.model import statics


def test_batch_functions_match_pinocchio(arm, rng):
    Q = random_in_range(arm, rng, 40)
    F = rng.uniform(-60, 60, size=(40, 2))
    fk = statics.forward_kinematics_batch(arm, Q)
    J = statics.jacobian_batch(arm, Q)
    g = statics.gravity_torques_batch(arm, Q)
    tau = statics.static_torques_batch(arm, Q, F)
    for i, q in enumerate(Q):
        np.testing.assert_allclose(fk[i], arm.forward_kinematics(q), atol=1e-12)
        np.testing.assert_allclose(J[i], arm.jacobian(q), atol=1e-12)
        np.testing.assert_allclose(g[i], arm.gravity_torques(q), atol=1e-12)
        np.testing.assert_allclose(tau[i], arm.static_torques(q, F[i]), atol=1e-10)


def lp_max_force(arm, q, d):
    """max lam s.t. -tau_max <= g + J^T d lam <= tau_max, lam >= 0 (scipy HiGHS)."""
    g = arm.gravity_torques(q)
    a = arm.jacobian(q).T @ (np.asarray(d) / np.linalg.norm(d))
    tmax = arm.torque_limit
    res = linprog(
        c=[-1.0],
        A_ub=np.vstack([a, -a]).reshape(4, 1),
        b_ub=np.concatenate([tmax - g, tmax + g]),
        bounds=[(0, None)],
        method="highs",
    )
    return -res.fun if res.status == 0 else np.nan


def test_max_force_equals_linear_programme(arm, rng):
    for q in random_in_range(arm, rng, 200):
        angle = rng.uniform(-np.pi, np.pi)
        d = np.array([np.cos(angle), np.sin(angle)])
        ours = arm.max_force(q, d)
        ref = lp_max_force(arm, q, d)
        if np.isfinite(ref) and ref > 1e6:
            continue  # direction with (near) zero torque image: unbounded LP
        np.testing.assert_allclose(ours, ref, rtol=1e-7, atol=1e-7)


def test_max_force_saturates_a_joint_exactly(arm, rng):
    for q in random_in_range(arm, rng, 50):
        d = np.array([1.0, 0.0])
        lam = arm.max_force(q, d)
        tau = arm.static_torques(q, lam * d)
        ratio = np.abs(tau) / arm.torque_limit
        assert ratio.max() == pytest.approx(1.0, abs=1e-9)


def test_posture_that_cannot_be_held_is_nan():
    from srl_planner import Arm, SrlParams

    heavy = SrlParams.default().with_overrides({"arm.link2_mass_kg": 20.0, "arm.total_mass_kg": 22.2})
    arm = Arm.from_params(heavy)
    # Horizontal arm: gravity needs 44.1 N.m at the elbow (limit 25) and 135.3 N.m at the shoulder
    # (limit 39). Pushing forward adds no joint torque there, so nothing helps: nan.
    assert np.isnan(arm.max_force([0.0, 0.0], [1.0, 0.0]))
    # Pushing down on a support: the reaction lifts the arm. Feasible for lam in [107.0, 153.3] N;
    # the largest is set by the elbow: (44.15 + 25) / 0.45.
    g_el = 20.0 * 9.81 * 0.225
    assert arm.max_force([0.0, 0.0], [0.0, -1.0]) == pytest.approx((g_el + 25.0) / 0.45, rel=1e-9)


def test_capability_map_agrees_with_pointwise(arm):
    fwd = np.linspace(0.1, 0.85, 12)
    up = np.linspace(-0.6, 0.6, 11)
    cmap = statics.capability_map(arm, fwd, up, (1.0, 0.0))
    assert cmap.force_N.shape == (11, 12)
    checked = 0
    for iy, z in enumerate(up):
        for ix, x in enumerate(fwd):
            if np.hypot(x, z) > 0.9:
                assert np.isnan(cmap.force_N[iy, ix])
                continue
            best = np.nan
            for sol in arm.inverse_kinematics((x, z)):
                if sol.within_range:
                    f = arm.max_force(sol.q, (1.0, 0.0))
                    best = f if np.isnan(best) else max(best, f)
            np.testing.assert_allclose(cmap.force_N[iy, ix], best, rtol=1e-9)
            checked += np.isfinite(best)
    assert checked > 50


def test_capability_map_is_vectorised(arm):
    # 100 x 100 grid: well under a second (exact timing is in benchmarks, this only guards the shape).
    cmap = statics.capability_map(arm, np.linspace(-0.9, 0.9, 100), np.linspace(-0.9, 0.9, 100))
    assert cmap.force_N.shape == (100, 100)
    assert np.isfinite(cmap.force_N).sum() > 1000
