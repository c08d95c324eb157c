"""Static hydrostatic chain: joint pulley, pressures, clutch torques, capacity and bad input."""

import math

import numpy as np
import pytest

from srl_planner.actuation.hydraulics import (
    CYLINDERS,
    HydraulicChain,
    joint_torque_capacity,
    joint_torque_capacity_limits,
)
from srl_planner.core.errors import ParameterError
from srl_planner.core.limits import Limit
from srl_planner.core.params import SrlParams


@pytest.fixture(scope="module")
def params() -> SrlParams:
    return SrlParams.default()


def test_chain_constants_from_the_paper(params):
    chain = HydraulicChain.from_params(params)
    # joint pulley = stroke / range: 44 mm / 115° and 44 mm / 180°
    assert chain.joint_pulley_radius_m[0] == pytest.approx(0.044 / math.radians(115.0))
    assert chain.joint_pulley_radius_m[1] == pytest.approx(0.044 / math.pi)
    assert chain.joint_pulley_radius_m[0] == pytest.approx(0.0219, abs=5e-5)
    assert chain.joint_pulley_radius_m[1] == pytest.approx(0.0140, abs=5e-5)
    # clutch torque per cylinder force: 826/671 * 6 mm
    assert chain.kappa_m == pytest.approx(826e-6 / 671e-6 * 0.006)
    assert chain.force_min_N == pytest.approx(50e3 * 671e-6)
    assert chain.force_max_pressure_N == pytest.approx(3.1e6 * 671e-6)
    assert chain.force_max_clutch_N == pytest.approx(14.0 / chain.kappa_m)
    assert chain.B.shape == (2, 4) and len(CYLINDERS) == 4


def test_chain_steps_compose_and_invert(params, rng):
    chain = HydraulicChain.from_params(params)
    force = rng.uniform(chain.force_min_N, chain.force_max_N, size=(7, 4))
    p = chain.pressure_Pa(force)
    np.testing.assert_allclose(p * 671e-6, force)
    np.testing.assert_allclose(chain.master_force_N(force), p * 826e-6)
    torque = chain.clutch_torque_Nm(force)
    np.testing.assert_allclose(torque, p * 826e-6 * 0.006)
    current = chain.current_A(torque)
    np.testing.assert_allclose(chain.clutch_torque_from_current_Nm(current), torque)
    np.testing.assert_allclose(chain.current_A(14.0), 3.5)
    # sign convention: + cylinders drive positive torque
    tau = chain.joint_torque_Nm(force)
    r1, r2 = chain.joint_pulley_radius_m
    np.testing.assert_allclose(tau[:, 0], r1 * (force[:, 0] - force[:, 1]))
    np.testing.assert_allclose(tau[:, 1], r2 * (force[:, 2] - force[:, 3]))


def test_rated_torques_sit_at_the_working_pressure(params):
    """DESIGN §4: 39 N·m / 21.9 mm ≈ 25 N·m / 14.0 mm ≈ 1.78 kN, ≈ 2.65 MPa (preload ignored)."""
    chain = HydraulicChain.from_params(params, preload_Pa=0.0)
    net = np.array([39.0, 25.0]) / np.asarray(chain.joint_pulley_radius_m)
    np.testing.assert_allclose(net, 1780.0, rtol=0.005)
    np.testing.assert_allclose(chain.pressure_Pa(net), 2.65e6, rtol=0.005)
    np.testing.assert_allclose(chain.pressure_Pa(net), params.working_pressure_Pa)


def test_capacity_independent_computation(params):
    """Capacity recomputed by hand from the raw parameter values."""
    h = params.hydraulics
    for preload in (None, 0.0, 200e3):
        p_min = h.min_pressure_Pa if preload is None else preload
        f_pressure = h.pressure_rating_Pa * h.slave_area_m2
        f_clutch = h.clutch_torque_max_Nm / h.clutch_pulley_radius_m / h.master_area_m2 * h.slave_area_m2
        f_up = min(f_pressure, f_clutch)
        expected = (f_up - p_min * h.slave_area_m2) * np.asarray(params.joint_pulley_radius_m)
        np.testing.assert_allclose(joint_torque_capacity(params, preload), expected, rtol=1e-12)
    # default: clutch binds (14 N·m clutch -> 2.82 MPa < 3.1 MPa), 40.8 / 26.1 N·m, above 39 / 25
    cap = joint_torque_capacity(params)
    assert joint_torque_capacity_limits(params) == (Limit.CLUTCH_TORQUE, Limit.CLUTCH_TORQUE)
    assert cap[0] == pytest.approx(40.82, abs=0.01) and cap[1] == pytest.approx(26.08, abs=0.01)
    assert np.all(cap > np.asarray(params.limits.torque_Nm))


def test_capacity_limit_switches_with_the_clutch(params):
    strong = params.with_overrides({"hydraulics.clutch_torque_max_Nm": 40.0})
    assert joint_torque_capacity_limits(strong) == (Limit.LINE_PRESSURE, Limit.LINE_PRESSURE)
    h = strong.hydraulics
    expected = (h.pressure_rating_Pa - h.min_pressure_Pa) * h.slave_area_m2 * np.asarray(strong.joint_pulley_radius_m)
    np.testing.assert_allclose(joint_torque_capacity(strong), expected)
    # the paper's 4 N·m test-bench clutch: far below the rated joint torques
    bench = params.with_overrides({"hydraulics.clutch_torque_max_Nm": 4.0})
    assert joint_torque_capacity_limits(bench) == (Limit.CLUTCH_TORQUE, Limit.CLUTCH_TORQUE)
    assert np.all(joint_torque_capacity(bench) < 13.0)
    weak_motor = params.with_overrides({"hydraulics.motor_torque_max_Nm": 10.0})
    assert joint_torque_capacity_limits(weak_motor) == (Limit.MOTOR_TORQUE, Limit.MOTOR_TORQUE)
    chain = HydraulicChain.from_params(weak_motor)
    up = 10.0 / chain.kappa_m - 3 * chain.force_min_N
    np.testing.assert_allclose(
        joint_torque_capacity(weak_motor), (up - chain.force_min_N) * np.asarray(chain.joint_pulley_radius_m)
    )


@pytest.mark.parametrize("preload", [3.1e6, 5e6, -1.0, math.nan, math.inf])
def test_bad_preload_is_an_error(params, preload):
    with pytest.raises(ParameterError, match="min_pressure_Pa"):
        joint_torque_capacity(params, preload)


def test_preload_above_rating_in_params_is_an_error(params):
    with pytest.raises(ParameterError, match="min_pressure_Pa"):
        params.with_overrides({"hydraulics.min_pressure_Pa": 4e6})


@pytest.mark.parametrize(
    "key", ["hydraulics.slave_area_m2", "hydraulics.master_area_m2", "hydraulics.clutch_pulley_radius_m"]
)
@pytest.mark.parametrize("value", [0.0, -1e-4])
def test_non_positive_area_or_radius_in_params_is_an_error(params, key, value):
    with pytest.raises(ParameterError, match=key):
        params.with_overrides({key: value})


@pytest.mark.parametrize("field", ["slave_area_m2", "master_area_m2", "clutch_pulley_radius_m", "clutch_torque_max_Nm"])
@pytest.mark.parametrize("value", [0.0, -2.0, math.nan])
def test_non_positive_values_in_the_chain_are_errors(params, field, value):
    import dataclasses

    chain = HydraulicChain.from_params(params)
    with pytest.raises(ParameterError, match=field):
        dataclasses.replace(chain, **{field: value})


def test_non_positive_joint_pulley_is_an_error(params):
    import dataclasses

    chain = HydraulicChain.from_params(params)
    with pytest.raises(ParameterError, match="joint_pulley_radius_m.elbow"):
        dataclasses.replace(chain, joint_pulley_radius_m=(0.02, 0.0))


def test_motor_too_weak_for_preload_is_an_error(params):
    with pytest.raises(ParameterError, match="motor_torque_max_Nm"):
        HydraulicChain.from_params(params.with_overrides({"hydraulics.motor_torque_max_Nm": 0.5}), 1e6)
