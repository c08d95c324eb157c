"""The three force controllers: simulation consistency, tuning rule, stability ranges, behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal as sps

from srl_planner.actuation.bench_reference import paper_experiment_reference, rise_time_s, step_metrics
from srl_planner.actuation.force_control import (
    Controller,
    PIGains,
    closed_loop,
    open_loop_gain,
    pressure_reference_gain,
    simulate,
)
from srl_planner.actuation.line_model import Input, LineModel, LoadCase, LoadImpedance, Signal
from srl_planner.actuation.loop_analysis import (
    continuous_max_stable_gain,
    load_mode,
    loop_frequency_response,
    max_stable_gain,
    spectral_radius,
    tight_loop_mode,
)
from srl_planner.actuation.pi_tuning import TUNING_GAIN_MARGIN_DB, evaluate_gains, pareto_front, tune_pi, tuned_pi_at
from srl_planner.core.errors import InputError
from srl_planner.core.params import SrlParams

PAPER_RISE_S = {Controller.OPEN_LOOP: 0.081, Controller.FORCE_PI: 0.056, Controller.PRESSURE_PI: 0.070}
PI = (Controller.FORCE_PI, Controller.PRESSURE_PI)
MEASURED = {Controller.FORCE_PI: Signal.LOAD_CELL_FORCE, Controller.PRESSURE_PI: Signal.MASTER_FORCE}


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


def test_fast_evaluator_equals_the_simulation(model, experiment):
    """The tuner's figures are those of the simulation and the bench reference."""
    ref, _ = experiment
    for controller in PI:
        gains = PIGains(1.0, 20.0)
        point = evaluate_gains(model, controller, gains)
        sim = simulate(model, controller, ref.force_ref_N, gains=gains)
        assert not point.saturated and not sim.saturated.any()
        assert point.chirp_rms_N == pytest.approx(ref.chirp_rms_error_N(sim.load_cell_force_N), rel=1e-9)
        assert point.rise_time_s == pytest.approx(ref.step(sim.load_cell_force_N).rise_time_s, abs=1e-12)


@pytest.mark.parametrize("controller", PI)
def test_tuned_loop_keeps_the_gain_margin(model, tuned, controller):
    t = tuned[controller]
    assert t.margins.gain_margin_dB >= TUNING_GAIN_MARGIN_DB - 1e-3
    assert spectral_radius(model, controller, t.gains.scaled(10 ** (TUNING_GAIN_MARGIN_DB / 20) * 0.999)) < 1.0


@pytest.mark.parametrize("controller", PI)
def test_the_report_of_stored_gains_is_the_tuning_s_own(model, tuned, controller):
    """``tuned_pi_at`` on the gains ``tune_pi`` found (as ``srl-plan actuator`` reads them from the gain store)
    gives back every figure of the tuning, to the last bit; other gains give other figures."""
    assert tuned_pi_at(model, controller, tuned[controller].gains) == tuned[controller]
    other = tuned_pi_at(model, controller, tuned[controller].gains.scaled(0.5))
    assert other.point.objective != tuned[controller].point.objective
    assert other.margins.gain_margin_dB > tuned[controller].margins.gain_margin_dB  # half the gains: more margin


@pytest.mark.parametrize("controller", PI)
def test_tuned_gains_are_a_local_optimum(model, tuned, controller):
    """No feasible neighbour (kp, ki +-5 %) has a lower objective on the paper's experiment."""
    t = tuned[controller]
    for dkp, dki in ((1.05, 1.0), (0.95, 1.0), (1.0, 1.05), (1.0, 0.95)):
        gains = PIGains(t.gains.kp * dkp, t.gains.ki_per_s * dki)
        g = max_stable_gain(model, controller, gains)
        if 20 * math.log10(g) < TUNING_GAIN_MARGIN_DB:
            continue
        assert evaluate_gains(model, controller, gains).objective >= t.point.objective - 1e-6


@pytest.mark.parametrize("controller", PI)
def test_margins_match_an_independent_frequency_response(model, tuned, controller):
    """python-control's margins = our own discrete frequency response of the same loop, and the root locus.

    Own: the ZOH plant ``c (zI - A)^-1 b`` by linear solves (scipy's ``cont2discrete`` matrices),
    the PI ``kp + ki dt z/(z - 1)``, on a dense grid up to Nyquist; crossings interpolated.
    """
    t = tuned[controller]
    ss = model.discrete()
    c, _ = ss.output_row(MEASURED[controller])
    b = ss.B[:, 0]
    w = np.linspace(1e-3, np.pi / ss.dt_s * 0.9999, 200001)
    z = np.exp(1j * w * ss.dt_s)
    n = ss.A.shape[0]
    x = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - ss.A[None], np.broadcast_to(b, (z.size, n))[..., None])
    L = (t.gains.kp + t.gains.ki_per_s * ss.dt_s * z / (z - 1.0)) * (x[..., 0] @ c)
    phase = np.unwrap(np.angle(L))
    # phase crossover: the phase passes -180 deg (mod 360) where |L| is largest below 1 (the binding one)
    k = np.nonzero(np.diff(np.floor((phase + np.pi) / (2 * np.pi))) != 0)[0]
    gms = [-20 * np.log10(np.abs(L[i] + (L[i + 1] - L[i]) * L[i].imag / (L[i].imag - L[i + 1].imag))) for i in k]
    assert min(gms) == pytest.approx(t.margins.gain_margin_dB, abs=0.1)
    assert t.gain_margin_eig_dB == pytest.approx(t.margins.gain_margin_dB, abs=0.1)
    # phase margin at the gain crossover
    i = int(np.nonzero(np.diff(np.sign(np.abs(L) - 1.0)))[0][0])
    pm = 180.0 + np.degrees(np.angle(L[i]))
    assert pm == pytest.approx(t.margins.phase_margin_deg, abs=0.1)
    mag = np.abs(L)
    w_c = w[i] + (w[i + 1] - w[i]) * (mag[i] - 1.0) / (mag[i] - mag[i + 1])
    assert w_c / (2 * np.pi) == pytest.approx(t.margins.crossover_Hz, rel=1e-4)


@pytest.mark.parametrize("controller", PI)
def test_gain_beyond_the_margin_diverges_in_simulation(model, tuned, controller):
    """Both gains 10 % past the root-locus limit: the discrete loop's error grows; 10 % inside it decays."""
    gains = tuned[controller].gains
    limit = max_stable_gain(model, controller, gains)
    assert 20 * math.log10(limit) >= TUNING_GAIN_MARGIN_DB - 1e-3
    t = np.arange(0.0, 3.0, model.dt_s)
    ref = np.where(t < 0.05, 50.0, 60.0)
    windows = np.array_split(np.arange(t.size // 4, t.size), 3)  # after the step transient
    peaks = {}
    for factor in (0.9, 1.1):
        sim = simulate(model, controller, ref, gains=gains.scaled(factor * limit), limit_current=False)
        err = np.abs(sim.force_error_N)
        peaks[factor] = [err[w].max() for w in windows]
    assert peaks[0.9][2] < peaks[0.9][1] < peaks[0.9][0]
    assert peaks[1.1][2] > 1.5 * peaks[1.1][1] > 2.25 * peaks[1.1][0]  # grows without bound


def test_load_cell_loop_rises_faster_and_tracks_the_chirp_better(tuned):
    """Issue 12 / paper Fig. 12: the tuned load-cell PI beats the open loop on the step and the chirp."""
    t = tuned[Controller.FORCE_PI]
    assert t.point.rise_time_s < t.open_loop.rise_time_s
    assert t.point.chirp_rms_N < t.open_loop.chirp_rms_N
    assert t.point.objective < t.open_loop.objective


def test_pressure_loop_rises_faster_only_by_overshooting(model, tuned):
    """At 6 dB a pressure PI rises faster than the open loop, but only with more overshoot.

    The tracking optimum (tuned) is slower than the open loop; the fastest 6 dB pressure PI
    (Pareto front) rises faster but overshoots more than the open loop does: with the master force
    held by the loop, the clutch damping b1 no longer damps the fluid + load mode.
    """
    t = tuned[Controller.PRESSURE_PI]
    front = pareto_front(model, Controller.PRESSURE_PI)
    margins = [p.gain_margin_dB for p in front]
    rises = [p.point.rise_time_s for p in front]
    assert margins == sorted(margins) and rises == sorted(rises)  # more margin costs rise time
    fastest = next(p.point for p in front if p.gain_margin_dB >= TUNING_GAIN_MARGIN_DB)
    assert fastest.rise_time_s < t.open_loop.rise_time_s
    assert fastest.overshoot_pct > t.open_loop.overshoot_pct
    assert max_stable_gain(model, Controller.PRESSURE_PI, fastest.gains) >= 10 ** (TUNING_GAIN_MARGIN_DB / 20) - 1e-6
    assert t.point.objective <= fastest.objective


def test_force_loop_is_closer_to_instability(tuned):
    """Paper: with the load cell the system is closer to instability (smaller phase margin at the same GM)."""
    force, pressure = tuned[Controller.FORCE_PI].margins, tuned[Controller.PRESSURE_PI].margins
    assert force.phase_margin_deg < 0.5 * pressure.phase_margin_deg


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


def test_pressure_loop_tolerates_more_gain_when_blocked(params):
    """Blocked output (load cell = force through k2): the paper's Fig. 7 ordering of the P-gain limits."""
    m = LineModel.from_params(params, LoadCase.BLOCKED)
    force = max_stable_gain(m, Controller.FORCE_PI, PIGains(1.0, 0.0))
    pressure = max_stable_gain(m, Controller.PRESSURE_PI, PIGains(1.0, 0.0))
    assert math.isfinite(force)
    assert pressure > 2.0 * force
    # the continuous-time root locus (paper Fig. 7) tells the same, sampling changes little
    force_c = continuous_max_stable_gain(m, Controller.FORCE_PI)
    pressure_c = continuous_max_stable_gain(m, Controller.PRESSURE_PI)
    assert pressure_c > 2.0 * force_c
    assert force == pytest.approx(force_c, rel=0.15) and pressure == pytest.approx(pressure_c, rel=0.15)


def test_rise_times_order_and_magnitude(experiment):
    ref, sims = experiment
    rise = {c: rise_time_s(s.t_s, s.load_cell_force_N, ref.step_time_s, ref.low_N, ref.high_N) for c, s in sims.items()}
    for c, r in rise.items():
        assert 0.5 * PAPER_RISE_S[c] < r < 1.5 * PAPER_RISE_S[c]
    assert rise[Controller.FORCE_PI] < rise[Controller.OPEN_LOOP]


def test_step_metrics_of_known_responses():
    """First-order lag: rise tau ln 9 (to one sample), no overshoot; second order: exp(-pi zeta/sqrt(1-zeta^2))."""
    tau, dt = 0.01, 1e-5
    t = np.arange(0.0, 0.2, dt)
    y = np.where(t < 0.05, 10.0, 10.0 + 2.0 * (1.0 - np.exp(-(t - 0.05) / tau)))
    m = step_metrics(t, y, 0.05, 10.0, 12.0)
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), abs=2 * dt)
    assert m.overshoot_pct == 0.0
    zeta, wn = 0.3, 60.0
    _, y2 = sps.step(sps.lti([wn**2], [1.0, 2 * zeta * wn, wn**2]), T=t)
    m2 = step_metrics(t, 50.0 + 200.0 * y2, 0.0, 50.0, 250.0)
    assert m2.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-3)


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
    # the wall's ramp enters through a zero-order hold: on average it lags v dt/2, which the load
    # spring (the load cell reads its force) turns into k3 v dt/2
    expected -= model.load.k3_N_m * v * dt / 2.0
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


def test_load_modes_match_the_rigid_line_closed_forms():
    """Open loop: the whole line on k3 damped by b1 + b2 + b3; a tight pressure loop: m2 + m3, b2 + b3 only.

    k1 and k2 are 23 times stiffer than the load spring, so the rigid-line closed forms
    ``f = sqrt(k3/M)/2π``, ``zeta = b/(2 sqrt(k3 M))`` hold to a few per cent.
    """
    m = LineModel.from_params()
    p, load = m.line, m.load

    def closed_form(mass, damping):
        return math.sqrt(load.k3_N_m / mass) / (2 * math.pi), damping / (2 * math.sqrt(load.k3_N_m * mass))

    f_ol, z_ol = closed_form(p.m1_kg + p.m2_kg + load.m3_kg, p.b1_Ns_m + p.b2_Ns_m + load.b3_Ns_m)
    f_p, z_p = closed_form(p.m2_kg + load.m3_kg, p.b2_Ns_m + load.b3_Ns_m)
    ol, tight = load_mode(m), tight_loop_mode(m, Controller.PRESSURE_PI)
    assert ol.frequency_Hz == pytest.approx(f_ol, rel=0.03) and ol.damping_ratio == pytest.approx(z_ol, rel=0.05)
    assert tight.frequency_Hz == pytest.approx(f_p, rel=0.03) and tight.damping_ratio == pytest.approx(z_p, rel=0.05)
    # root locus: a large proportional gain on the continuous pressure loop (below its own instability
    # it cannot go far, so check the direction) moves the load pair towards the zeros, losing damping
    ss = m.state_space()
    b = ss.B[:, Input.CLUTCH_FORCE_COMMAND]
    c, _ = ss.output_row(Signal.MASTER_FORCE)
    poles = np.linalg.eigvals(ss.A - 2.0 * np.outer(b, c))
    slow = min((r for r in poles if r.imag > 0), key=abs)
    assert tight.damping_ratio < -slow.real / abs(slow) < ol.damping_ratio


def test_time_to_90_includes_the_delay():
    dt, tau = 1e-4, 0.02
    t = np.arange(0.0, 1.0, dt)
    y = np.where(t < 0.1, 0.0, 1.0 - np.exp(-(t - 0.1) / tau))
    m = step_metrics(t, y, 0.1, 0.0, 1.0)
    assert m.time_to_90_s == pytest.approx(tau * math.log(10.0), abs=2 * dt)
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), abs=2 * dt)
