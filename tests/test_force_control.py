"""The three force controllers: simulation consistency, tuning rule, stability ranges, behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal as sps

from srl_planner.actuation.force_control import (
    TUNING_GAIN_MARGIN_DB,
    TUNING_PHASE_MARGIN_DEG,
    Controller,
    PIGains,
    closed_loop,
    continuous_max_stable_gain,
    loop_frequency_response,
    loop_margins,
    max_stable_gain,
    open_loop_gain,
    paper_experiment_reference,
    pressure_reference_gain,
    rise_time_s,
    simulate,
    tune_pi,
)
from srl_planner.actuation.line_model import LineModel, LoadCase, LoadImpedance, Signal
from srl_planner.errors import InputError
from srl_planner.params import SrlParams

PAPER_RISE_S = {Controller.OPEN_LOOP: 0.081, Controller.FORCE_PI: 0.056, Controller.PRESSURE_PI: 0.070}
PI = (Controller.FORCE_PI, Controller.PRESSURE_PI)


@pytest.fixture(scope="module")
def params() -> SrlParams:
    return SrlParams.default()


@pytest.fixture(scope="module")
def model(params) -> LineModel:
    return LineModel.from_params(params)  # compliant test load


@pytest.fixture(scope="module")
def tuned(model):
    return {c: tune_pi(model, c) for c in PI}


@pytest.fixture(scope="module")
def experiment(model, tuned):
    ref = paper_experiment_reference(model.dt_s)
    sims = {c: simulate(model, c, ref.force_ref_N, gains=tuned[c].gains if c in tuned else None) for c in Controller}
    return ref, sims


def test_static_gains(model, params):
    assert open_loop_gain(model) * model.current_gain_N_per_A == pytest.approx(1.0)
    assert pressure_reference_gain(model) == pytest.approx(1.0 / params.hydraulics.slave_area_m2)


@pytest.mark.parametrize("controller", list(Controller))
def test_simulation_equals_linear_closed_loop(model, tuned, controller):
    """The sample-by-sample loop (no current limits) equals dlsim of the closed-loop matrices."""
    gains = tuned[controller].gains if controller in tuned else None
    n = 600
    rng = np.random.default_rng(3)
    ref = 200.0 + np.cumsum(rng.normal(0.0, 2.0, n))
    xe = 1e-3 * np.sin(np.linspace(0.0, 6.0, n))
    ve = rng.normal(0.0, 1e-3, n)
    sim = simulate(model, controller, ref, gains=gains, env_displacement_m=xe, env_velocity_m_s=ve, limit_current=False)
    cl = closed_loop(model, controller, gains)
    # same initial state as simulate: the equilibrium at the first sample, found here by running
    # the closed loop to steady state on the first input
    u0 = np.array([ref[0], xe[0], ve[0]])
    x0 = np.linalg.solve(np.eye(cl.A.shape[0]) - cl.A, cl.B @ u0)
    _, y, _ = sps.dlsim((cl.A, cl.B, cl.C, cl.D, cl.dt_s), np.column_stack([ref, xe, ve]), x0=x0)
    i = cl.outputs.index(Signal.LOAD_CELL_FORCE)
    j = cl.outputs.index(Signal.MASTER_PRESSURE)
    np.testing.assert_allclose(sim.load_cell_force_N, y[:, i], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(sim.master_pressure_Pa, y[:, j], rtol=1e-9, atol=1e-3)


@pytest.mark.parametrize("controller", PI)
def test_tuning_rule_is_met_and_maximal(model, tuned, controller):
    t = tuned[controller]
    assert t.gains.ki_per_s == pytest.approx(t.gains.kp / model.line.clutch_time_constant_s)
    assert t.margins.phase_margin_deg >= TUNING_PHASE_MARGIN_DEG - 1e-6
    assert t.margins.gain_margin_dB >= TUNING_GAIN_MARGIN_DB - 1e-6
    # 2 % more gain breaks one of the two margins
    more = loop_margins(model, controller, t.gains.scaled(1.02))
    assert more.phase_margin_deg < TUNING_PHASE_MARGIN_DEG or more.gain_margin_dB < TUNING_GAIN_MARGIN_DB


@pytest.mark.parametrize("controller", PI)
def test_gain_margin_eigenvalues_agree_with_frequency_response(model, controller):
    """Root-locus instability gain = 1/|L| at the -180 deg crossing (Nyquist), proportional loop."""
    g_max = max_stable_gain(model, controller, PIGains(1.0, 0.0))
    f = np.linspace(1.0, 749.0, 30001)
    L = loop_frequency_response(model, controller, PIGains(1.0, 0.0), f)
    crossings = np.nonzero((np.diff(np.sign(L.imag)) != 0) & (L.real[:-1] < 0))[0]
    # interpolate each crossing of the negative real axis between its two samples
    at_axis = [L[i] + (L[i + 1] - L[i]) * L[i].imag / (L[i].imag - L[i + 1].imag) for i in crossings]
    g_nyquist = min(1.0 / abs(z.real) for z in at_axis)
    assert g_max == pytest.approx(g_nyquist, rel=1e-3)
    for g, stable in ((0.99 * g_max, True), (1.01 * g_max, False)):
        radius = np.max(np.abs(np.linalg.eigvals(closed_loop(model, controller, PIGains(g, 0.0)).A)))
        assert bool(radius < 1.0) is stable


@pytest.mark.parametrize("load_case", list(LoadCase))
def test_pressure_loop_tolerates_more_gain(params, load_case):
    m = LineModel.from_params(params, load_case)
    force = max_stable_gain(m, Controller.FORCE_PI, PIGains(1.0, 0.0))
    pressure = max_stable_gain(m, Controller.PRESSURE_PI, PIGains(1.0, 0.0))
    assert math.isfinite(force)
    assert pressure > 2.0 * force
    # the continuous-time root locus (paper Fig. 7) tells the same, sampling changes little
    force_c = continuous_max_stable_gain(m, Controller.FORCE_PI)
    pressure_c = continuous_max_stable_gain(m, Controller.PRESSURE_PI)
    assert pressure_c > 2.0 * force_c
    assert force == pytest.approx(force_c, rel=0.15) and pressure == pytest.approx(pressure_c, rel=0.15)
    tuned_force = tune_pi(m, Controller.FORCE_PI).gains
    tuned_pressure = tune_pi(m, Controller.PRESSURE_PI).gains
    assert tuned_pressure.kp > tuned_force.kp


def test_rise_times_order_and_magnitude(experiment):
    ref, sims = experiment
    rise = {c: rise_time_s(s.t_s, s.load_cell_force_N, ref.step_time_s, ref.low_N, ref.high_N) for c, s in sims.items()}
    for c, r in rise.items():
        assert 0.5 * PAPER_RISE_S[c] < r < 1.5 * PAPER_RISE_S[c]
    # the collocated pressure loop, allowed the higher gain, is the fastest
    assert rise[Controller.PRESSURE_PI] < rise[Controller.OPEN_LOOP]
    assert rise[Controller.PRESSURE_PI] < rise[Controller.FORCE_PI]


def test_rise_time_of_a_first_order_lag():
    tau = 0.01
    t = np.linspace(0.0, 0.2, 20001)
    y = np.where(t < 0.05, 0.0, 1.0 - np.exp(-(t - 0.05) / tau))
    assert rise_time_s(t, y, 0.05, 0.0, 1.0) == pytest.approx(tau * math.log(9.0), rel=1e-5)


@pytest.mark.parametrize("controller", list(Controller))
def test_error_decays_after_step(model, tuned, controller):
    dt = model.dt_s
    t = np.arange(0.0, 2.5, dt)
    ref = np.where(t < 0.1, 50.0, 250.0)
    sim = simulate(model, controller, ref, gains=tuned[controller].gains if controller in tuned else None)
    err = np.abs(sim.force_error_N)
    windows = [err[(t >= a) & (t < a + 0.4)].max() for a in (0.1, 0.5, 0.9, 1.3, 1.7, 2.1)]
    assert windows[0] > 100.0
    assert all(b <= a for a, b in zip(windows, windows[1:], strict=False))
    assert windows[-1] < 0.01 * 200.0
    assert not sim.saturated.any()


@pytest.mark.parametrize("controller", PI)
def test_pi_rejects_a_moving_wall(params, controller):
    """Blocked output, wall pushed 1 mm towards the arm: the PI restores the force."""
    m = LineModel.from_params(params, LoadCase.BLOCKED)
    t = np.arange(0.0, 3.0, m.dt_s)
    xe = np.where(t < 0.2, 0.0, -1e-3)
    sim = simulate(m, controller, np.full(t.size, 200.0), env_displacement_m=xe, env_velocity_m_s=np.zeros(t.size))
    err = np.abs(sim.force_error_N)
    assert err[(t > 0.2) & (t < 0.3)].max() > 20.0
    assert err[t > 2.5].max() < 1.0


def test_open_loop_is_a_force_source_under_wall_motion(model, params):
    """Constant clutch force, the wall moving at v: F_lc = F_c - (b1 + b2) v once steady."""
    dt = model.dt_s
    t = np.arange(0.0, 3.0, dt)
    v = 0.02  # [m/s]
    sim = simulate(
        model,
        Controller.OPEN_LOOP,
        np.full(t.size, 200.0),
        env_displacement_m=v * t,
        env_velocity_m_s=np.full(t.size, v),
    )
    expected = 200.0 - (params.line.b1_Ns_m + params.line.b2_Ns_m) * v
    assert sim.load_cell_force_N[-1] == pytest.approx(expected, rel=1e-6)


def test_current_limits_mark_saturation(model):
    t = np.arange(0.0, 0.5, model.dt_s)
    too_much = 1.5 * model.hydraulics.clutch_current_max_A * model.current_gain_N_per_A
    sim = simulate(model, Controller.FORCE_PI, np.where(t < 0.1, 50.0, too_much))
    assert sim.saturated.any()
    assert sim.clutch_current_A.max() <= model.hydraulics.clutch_current_max_A + 1e-12
    assert sim.clutch_current_A.min() >= 0.0


def test_experiment_reference(model):
    ref = paper_experiment_reference(model.dt_s)
    assert ref.force_ref_N[0] == 50.0
    hold = (ref.t_s >= ref.step_time_s) & (ref.t_s < ref.chirp_start_s)
    assert np.all(ref.force_ref_N[hold] == 250.0)
    chirp = ref.force_ref_N[ref.t_s >= ref.chirp_start_s]
    assert chirp.max() == pytest.approx(350.0, abs=0.5) and chirp.min() == pytest.approx(150.0, abs=0.5)


def test_result_arrays_are_read_only(experiment):
    _, sims = experiment
    with pytest.raises(ValueError):
        sims[Controller.OPEN_LOOP].load_cell_force_N[0] = 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"force_ref_N": np.ones((3, 2))}, "force_ref_N"),
        ({"force_ref_N": np.array([1.0, np.nan])}, "force_ref_N"),
        ({"force_ref_N": np.ones(5), "env_displacement_m": np.ones(4)}, "env_displacement_m"),
    ],
)
def test_bad_simulation_input(model, kwargs, match):
    with pytest.raises(InputError, match=match):
        simulate(model, Controller.OPEN_LOOP, **kwargs)


def test_no_equilibrium_without_load_spring(model):
    soft = model.with_load(LoadImpedance(m3_kg=1.0, b3_Ns_m=10.0, k3_N_m=0.0))
    with pytest.raises(InputError, match="k3_N_m"):
        simulate(soft, Controller.OPEN_LOOP, np.ones(10))


def test_open_loop_has_no_tuning(model):
    with pytest.raises(InputError, match="open_loop"):
        tune_pi(model, Controller.OPEN_LOOP)


def test_bad_gains():
    with pytest.raises(InputError, match="kp"):
        PIGains(-1.0, 1.0)
