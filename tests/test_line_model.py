"""Actuation-line model: state space vs the paper's formulas, DC gains, bandwidth, backdrive, input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal as sps

from srl_planner.actuation.line_file import load_line_file
from srl_planner.actuation.line_model import Input, LineModel, LoadCase, LoadImpedance, Signal, zoh_discretize
from srl_planner.actuation.line_response import (
    BackdriveMotion,
    backdrivability,
    force_bandwidth,
    paper_transfer_functions,
)
from srl_planner.core.errors import ParameterError
from srl_planner.core.params import SrlParams

PAPER_BLOCKED_HZ = 25.4  # paper, Section III-A
PAPER_COMPLIANT_HZ = 6.5  # paper, Section III-A
F_HZ = np.logspace(-1, 2, 400)  # 0.1-100 Hz


@pytest.fixture(scope="module")
def params() -> SrlParams:
    return SrlParams.default()


@pytest.fixture(scope="module", params=list(LoadCase))
def model(request, params) -> LineModel:
    return LineModel.from_params(params, request.param)


def _rel(a, b):
    return np.max(np.abs(a - b) / np.abs(b))


def test_state_space_equals_paper_equations(model):
    s = 2j * np.pi * F_HZ
    paper = paper_transfer_functions(model.line, model.load, s)
    assert _rel(model.frequency_response(F_HZ, Signal.MASTER_FORCE), paper["eq1_master_force"]) < 1e-9
    assert _rel(model.frequency_response(F_HZ, Signal.K2_FORCE), paper["eq2_k2_force"]) < 1e-9
    # the load cell reads what goes into the load's spring and damper: F_k2 (b3 s + k3)/Z3 (eq. 7);
    # a blocked output has no m3, its load cell reads F_k2
    if model.load is None:
        lc = paper["eq2_k2_force"]
    else:
        lc = paper["eq2_k2_force"] * (model.load.b3_Ns_m * s + model.load.k3_N_m) / model.load.impedance(s)
    assert _rel(model.frequency_response(F_HZ, Signal.LOAD_CELL_FORCE), lc) < 1e-9


def test_paper_eq1_is_not_the_force_on_the_load(model):
    """Eq. (1), called H_F (end-effector force) in the paper, is the master-side force."""
    s = 2j * np.pi * F_HZ
    eq1 = paper_transfer_functions(model.line, model.load, s)["eq1_master_force"]
    assert _rel(model.frequency_response(F_HZ, Signal.LOAD_CELL_FORCE), eq1) > 0.5


def test_blocked_is_the_stiff_load_limit(params):
    blocked = LineModel.from_params(params, LoadCase.BLOCKED)
    stiff = blocked.with_load(LoadImpedance(m3_kg=1.0, b3_Ns_m=0.0, k3_N_m=1e12))
    for sig in (Signal.MASTER_FORCE, Signal.LOAD_CELL_FORCE):
        assert _rel(stiff.frequency_response(F_HZ, sig), blocked.frequency_response(F_HZ, sig)) < 1e-4


def test_dc_gains(model):
    for sig in (Signal.CLUTCH_FORCE, Signal.MASTER_FORCE, Signal.K2_FORCE, Signal.LOAD_CELL_FORCE):
        assert model.dc_gain(sig) == pytest.approx(1.0, rel=1e-12)
    assert model.dc_gain(Signal.MASTER_PRESSURE) == pytest.approx(1.0 / model.slave_area_m2, rel=1e-12)
    expected_x3 = 0.0 if model.load is None else 1.0 / model.load.k3_N_m
    assert model.dc_gain(Signal.OUTPUT_DISPLACEMENT) == pytest.approx(expected_x3, abs=1e-15)


def test_bench_load_cell_reads_spring_and_damper(params):
    """The bench's load cell sits between the output and the impedance: k3 x3 + b3 v3."""
    m = LineModel.from_params(params)
    load = m.load
    assert load.mass_before_load_cell_kg == load.m3_kg
    s = 2j * np.pi * F_HZ
    x3 = m.frequency_response(F_HZ, Signal.OUTPUT_DISPLACEMENT)
    assert _rel(m.frequency_response(F_HZ, Signal.LOAD_CELL_FORCE), (load.k3_N_m + load.b3_Ns_m * s) * x3) < 1e-9
    # with the whole m3 behind the sensor it reads the force through k2
    behind = m.with_load(LoadImpedance(load.m3_kg, load.b3_Ns_m, load.k3_N_m, mass_before_load_cell_kg=0.0))
    k2 = m.frequency_response(F_HZ, Signal.K2_FORCE)
    assert _rel(behind.frequency_response(F_HZ, Signal.LOAD_CELL_FORCE), k2) < 1e-9


def test_current_gain_from_the_static_chain(params):
    m = LineModel.from_params(params)
    h = params.hydraulics
    cable_force_at_rated_current = h.clutch_torque_max_Nm / h.clutch_pulley_radius_m  # [N]
    pressure = cable_force_at_rated_current / h.master_area_m2  # [Pa]
    assert m.current_gain_N_per_A * h.clutch_current_max_A == pytest.approx(pressure * h.slave_area_m2, rel=1e-12)


def test_zoh_samples_the_continuous_step_response(model):
    """Discrete (scipy cont2discrete) step response = the continuous one (scipy lsim) at the samples."""
    ss = model.state_space()
    dt = model.dt_s
    d = zoh_discretize(ss, dt)
    assert d.dt_s == pytest.approx(1.0 / 1500.0)
    n = 300
    c, _ = ss.output_row(Signal.LOAD_CELL_FORCE)
    b = ss.B[:, [Input.CLUTCH_FORCE_COMMAND]]
    t = np.arange(n) * dt
    _, y_cont, _ = sps.lsim((ss.A, b, c[None, :], [[0.0]]), np.ones(n), t)
    x = np.zeros(ss.A.shape[0])
    y_disc = np.empty(n)
    for k in range(n):
        y_disc[k] = c @ x
        x = d.A @ x + d.B[:, Input.CLUTCH_FORCE_COMMAND]
    np.testing.assert_allclose(y_disc, y_cont, atol=1e-6)


def test_matrices_are_read_only(model):
    with pytest.raises(ValueError):
        model.state_space().A[0, 0] = 1.0


def test_output_impedance_closed_form(params):
    m = LineModel.from_params(params)
    p = m.line
    s = 2j * np.pi * F_HZ
    Z1 = p.m1_kg * s**2 + p.b1_Ns_m * s
    Z2 = p.m2_kg * s**2 + p.b2_Ns_m * s
    B = Z1 * p.k1_N_m / (Z1 + p.k1_N_m)
    expected = p.k2_N_m * (Z2 + B) / (p.k2_N_m + Z2 + B)
    assert _rel(m.output_impedance(F_HZ), expected) < 1e-9
    # well below the line's modes the line is a rigid mass on two dampers
    low = np.array([0.05])
    s0 = 2j * np.pi * low
    rigid = (p.m1_kg + p.m2_kg) * s0**2 + (p.b1_Ns_m + p.b2_Ns_m) * s0
    assert _rel(m.output_impedance(low), rigid) < 1e-3


def test_blocked_bandwidth_reproduces_paper(params):
    bw = force_bandwidth(LineModel.from_params(params, LoadCase.BLOCKED))
    assert bw.limited_by == "resonance"
    assert abs(bw.bandwidth_Hz / PAPER_BLOCKED_HZ - 1.0) < 0.10
    # the resonance is the maximum of |H| found independently on a dense grid
    f = np.linspace(24.0, 27.0, 30001)  # 1e-4 Hz steps around the peak
    H = LineModel.from_params(params, LoadCase.BLOCKED).frequency_response(f, Signal.LOAD_CELL_FORCE)
    assert bw.resonance_Hz == pytest.approx(f[np.argmax(np.abs(H))], abs=2e-4)
    assert bw.peak_dB > 3.0


def test_compliant_bandwidth_is_the_minus_3dB_point(params):
    m = LineModel.from_params(params)
    bw = force_bandwidth(m)
    assert bw.limited_by == "-3 dB" and bw.resonance_Hz is None
    h = abs(m.frequency_response(np.array([bw.bandwidth_Hz]), Signal.LOAD_CELL_FORCE)[0])
    assert 20 * math.log10(h / m.dc_gain(Signal.LOAD_CELL_FORCE)) == pytest.approx(-3.0, abs=1e-6)
    f = np.linspace(0.01, bw.bandwidth_Hz * 0.999, 2000)
    assert np.all(np.abs(m.frequency_response(f, Signal.LOAD_CELL_FORCE)) > 10 ** (-3 / 20))
    # the bench's load-cell reading (spring + damper force) reproduces the paper's 6.5 Hz
    assert abs(bw.bandwidth_Hz / PAPER_COMPLIANT_HZ - 1.0) < 0.10


def test_compliant_bandwidth_of_the_k2_force_is_lower(params):
    """The force through k2 (all of m3 behind the sensor) rolls off earlier: 5.7 Hz."""
    m = LineModel.from_params(params)
    k2 = force_bandwidth(m, Signal.K2_FORCE)
    assert 0.85 < k2.bandwidth_Hz / PAPER_COMPLIANT_HZ < 0.90
    assert k2.bandwidth_Hz < force_bandwidth(m).bandwidth_Hz


def test_stiffer_hose_raises_blocked_bandwidth(params):
    base = LineModel.from_params(params, LoadCase.BLOCKED)
    stiff = LineModel.from_params(params.with_overrides({"line.k2_N_m": 4 * params.line.k2_N_m}), LoadCase.BLOCKED)
    assert force_bandwidth(stiff).bandwidth_Hz > 1.3 * force_bandwidth(base).bandwidth_Hz


def test_backdrivability_in_paper_range(params):
    m = LineModel.from_params(params)
    fmax = max(params.working_pressure_Pa) * params.hydraulics.slave_area_m2
    bd = backdrivability(m, fmax)
    assert 0.02 <= bd.ratio <= 0.11  # paper's reference range for MR-hydrostatic actuation
    assert bd.peak_force_N == pytest.approx(bd.rigid_estimate_N, rel=0.02)  # 1 Hz is far below the modes
    twice = backdrivability(m, fmax, BackdriveMotion(amplitude_m=2 * bd.motion.amplitude_m))
    assert twice.peak_force_N == pytest.approx(2 * bd.peak_force_N, rel=1e-12)


def test_disturbance_input_is_a_moving_wall(params):
    """Blocked output, clutch free: a slow wall motion carries the line along without force."""
    m = LineModel.from_params(params, LoadCase.BLOCKED)
    assert m.dc_gain(Signal.LOAD_CELL_FORCE, Input.ENV_DISPLACEMENT) == pytest.approx(0.0, abs=1e-6)
    z = m.output_impedance(np.array([0.0, 1.0]))
    assert abs(z[0]) < 1e-6  # clutch free: no static stiffness at the output


# -- bad input ------------------------------------------------------------------


def _write(tmp_path, text):
    p = tmp_path / "line.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, key",
    [
        ("[line]\nm1_kg = 0.0\n", "line.m1_kg"),
        ("[line]\nm2_kg = -1.0\n", "line.m2_kg"),
        ("[line]\nk1_N_m = -2.0\n", "line.k1_N_m"),
        ("[line]\nk2_N_m = 0\n", "line.k2_N_m"),
        ("[line]\nclutch_time_constant_s = 0.0\n", "line.clutch_time_constant_s"),
        ("[line]\nmass_kg = 1.0\n", "line.mass_kg"),
        ("[test_load]\nm3_kg = 1.0\nb3_Ns_m = 20.0\n", "test_load.k3_N_m"),
        ("[test_load]\nk3_N_m = 1.0\nb3_Ns_m = 20.0\n", "test_load.m3_kg"),
        ("[test_load]\nm3_kg = -1.0\nk3_N_m = 1.0\nb3_Ns_m = 20.0\n", "test_load.m3_kg"),
        ("[test_load]\nm3_kg = 1.0\nk3_N_m = -1.0\nb3_Ns_m = 20.0\n", "test_load.k3_N_m"),
        ("[hose]\nk = 1\n", "hose"),
    ],
)
def test_bad_line_file_names_the_key(tmp_path, params, text, key):
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        load_line_file(_write(tmp_path, text), params)


def test_line_file_overrides(tmp_path, params):
    line, load = load_line_file(
        _write(
            tmp_path,
            '[line]\nk2_N_m = {value = 5.5e5, source = "assumption"}\n'
            "[test_load]\nm3_kg = 1.0\nk3_N_m = 8000.0\nb3_Ns_m = 10.0\n",
        ),
        params,
    )
    assert line.k2_N_m == 5.5e5 and line.m2_kg == params.line.m2_kg
    assert (load.m3_kg, load.k3_N_m, load.b3_Ns_m) == (1.0, 8000.0, 10.0)


def test_missing_line_file(tmp_path, params):
    with pytest.raises(ParameterError, match="file not found"):
        load_line_file(tmp_path / "nope.toml", params)


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"m3_kg": 0.0, "b3_Ns_m": 1.0, "k3_N_m": 1.0}, "m3_kg"),
        ({"m3_kg": 1.0, "b3_Ns_m": -1.0, "k3_N_m": 1.0}, "b3_Ns_m"),
        ({"m3_kg": 1.0, "b3_Ns_m": 1.0, "k3_N_m": 1.0, "mass_before_load_cell_kg": 2.0}, "mass_before_load_cell_kg"),
    ],
)
def test_bad_load_impedance(kwargs, key):
    with pytest.raises(ParameterError, match=key):
        LoadImpedance(**kwargs)
