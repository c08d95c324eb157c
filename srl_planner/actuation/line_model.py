"""Lumped dynamics of one MR-hydrostatic actuation line (paper Section III-A, Table 1).

Model (paper Fig. 6), every quantity reflected to the linear displacement of the
output (slave cylinder), SI units:

* ``x1`` [m]: clutch output rotor + master piston, mass ``m1``, viscous ``b1`` to ground;
* ``x2`` [m]: fluid column, mass ``m2``, viscous ``b2`` to ground;
* ``x3`` [m]: output assembly + slave piston + external load, mass ``m3``;
* ``k1`` between 1 and 2 (cable, master diaphragm and volume), ``k2`` between 2 and 3
  (slave diaphragm and volume);
* the load: spring ``k3`` and damper ``b3`` from ``x3`` to the environment, whose far end is
  at ``x_env`` (0 on the test bench; the wearer's motion in use), or a blocked output
  (``x3 = x_env``, a rigid wall);
* input: clutch force command ``F_cmd`` [N] (current × :attr:`LineModel.current_gain_N_per_A`),
  through the magnetic build-up lag ``tau dF_c/dt = F_cmd - F_c``.

Free-body equations (``v = dx/dt``)::

    m1 dv1/dt = F_c - k1 (x1 - x2) - b1 v1
    m2 dv2/dt = k1 (x1 - x2) - k2 (x2 - x3) - b2 v2
    m3 dv3/dt = k2 (x2 - x3) - k3 (x3 - x_env) - b3 (v3 - v_env)       (compliant load)

Named signals (:class:`Signal`), each a physical quantity of the bench:

* ``F_master = k1 (x1 - x2)`` [N]: the force the master side applies to the fluid column,
  i.e. the line pressure near the master cylinder times the slave area (reflected units:
  ``P = F_master / A_slave``; :attr:`Signal.MASTER_PRESSURE` is ``P`` in Pa);
* ``F_k2 = k2 (x2 - x3)`` [N]: the force through the slave-side stiffness, the force the line
  applies to the output mass ``m3``;
* ``F_lc`` [N]: the force the load cell reads. On the bench (paper Section IV-A) the load cell
  sits between the line's output and the external impedance (mass, spring, damper), so it reads
  the force that goes INTO the spring and damper of the load, ``F_lc = k3 (x3 - x_env) + b3
  (v3 - v_env) = F_k2 - m3 dv3/dt``: ``m3`` (output assembly, slave piston and the load's mass
  that moves with it) is on the line side of the sensor. This is the default
  (:attr:`LoadImpedance.mass_before_load_cell_kg` = ``m3``). A smaller
  ``mass_before_load_cell_kg`` puts part of ``m3`` behind the sensor
  (``F_lc = F_k2 - m_before dv3/dt``; 0 reads ``F_k2``). A blocked output has no ``m3``:
  the load cell between output and wall reads ``F_k2``.

What the paper's equations (1)-(7) are, derived from the free-body equations above
(and checked in ``tests/test_line_model.py`` to 1e-9): with ``Z1 = m1 s² + b1 s``,
``Z2 = m2 s² + b2 s``, ``A = k1/(Z1 + k1)`` (3), ``B = Z1 k1/(Z1 + k1)`` (4) is the
impedance of the clutch side seen from ``x2`` through ``k1``, ``D = X2/F_master`` (6) is the
admittance of the fluid + output + load seen at ``x2``, and ``C = F_k2/F_master`` (5). Hence

* eq. (1) ``A/(B D + 1)`` (times the lag) is ``F_master/F_cmd``: the master-side force, i.e.
  the pressure signal — not the end-effector force the paper's text calls ``H_F``;
* eq. (2) ``A C/(B D + 1)`` (times the lag) is ``F_k2/F_cmd``: the force through ``k2`` on
  the output mass — not the pressure the text calls ``H_P``; the load cell's reading follows
  from it as ``F_lc = F_k2 (b3 s + k3)/Z3``.

The labels of (1) and (2) are swapped; :func:`paper_transfer_functions` names them by the
signal they really are.
"""

from __future__ import annotations

import enum
import math
import tomllib
from dataclasses import dataclass, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize
from scipy import signal as sps

from ..errors import InputError, ParameterError
from ..params import HydraulicParams, LineParams, LoadParams, SrlParams

__all__ = [
    "LoadCase",
    "Signal",
    "Input",
    "LoadImpedance",
    "StateSpace",
    "LineModel",
    "Bandwidth",
    "BackdriveMotion",
    "Backdrivability",
    "paper_transfer_functions",
    "zoh_discretize",
    "siso",
    "force_bandwidth",
    "backdrivability",
    "load_line_file",
]


class LoadCase(enum.StrEnum):
    """What the output pushes on."""

    BLOCKED = "blocked"  # rigid wall: x3 = x_env
    COMPLIANT = "compliant"  # Z3 = m3 s² + b3 s + k3


class Signal(enum.StrEnum):
    """Named outputs of the line model (units in the value's docstring)."""

    CLUTCH_FORCE = "clutch_force"  # [N] F_c after the magnetic lag, reflected to the output
    MASTER_FORCE = "master_force"  # [N] k1 (x1 - x2) = pressure × slave area
    MASTER_PRESSURE = "master_pressure"  # [Pa] line pressure near the master cylinder
    K2_FORCE = "k2_force"  # [N] k2 (x2 - x3): force the output applies to the load
    LOAD_CELL_FORCE = "load_cell_force"  # [N] force the load cell reads
    OUTPUT_DISPLACEMENT = "output_displacement"  # [m] x3
    OUTPUT_VELOCITY = "output_velocity"  # [m/s] v3


class Input(enum.IntEnum):
    """Columns of the input vector ``u``."""

    CLUTCH_FORCE_COMMAND = 0  # [N] F_cmd, reflected to the output
    ENV_DISPLACEMENT = 1  # [m] far end of the load (wall) relative to the arm's base
    ENV_VELOCITY = 2  # [m/s] its velocity (used by the load damper b3)


@dataclass(frozen=True)
class LoadImpedance:
    """External load Z3 = m3 s² + b3 s + k3 on the output [kg, N·s/m, N/m].

    Attributes:
        m3_kg: moving mass at the output (output assembly, slave piston and load) [kg], > 0.
        b3_Ns_m: load damper to the environment [N·s/m], >= 0.
        k3_N_m: load spring to the environment [N/m], >= 0.
        mass_before_load_cell_kg: part of ``m3`` on the line side of the load cell [kg],
            in [0, m3]. ``None`` (default): all of ``m3``, the bench's placement (paper
            Section IV-A: the load cell measures the interaction force between the line and
            the impedance), so it reads the spring and damper force
            ``k3 (x3 - x_env) + b3 (v3 - v_env)``; 0: it reads the force through ``k2``.

    """

    m3_kg: float
    b3_Ns_m: float
    k3_N_m: float
    mass_before_load_cell_kg: float | None = None

    def __post_init__(self) -> None:
        if self.mass_before_load_cell_kg is None and isinstance(self.m3_kg, (int, float)):
            object.__setattr__(self, "mass_before_load_cell_kg", self.m3_kg)
        checks = (
            ("m3_kg", self.m3_kg, lambda v: v > 0.0, "(0, inf)"),
            ("b3_Ns_m", self.b3_Ns_m, lambda v: v >= 0.0, "[0, inf)"),
            ("k3_N_m", self.k3_N_m, lambda v: v >= 0.0, "[0, inf)"),
        )
        for name, value, ok, allowed in checks:
            _check_number(f"test_load.{name}", value, ok, allowed)
        _check_number(
            "test_load.mass_before_load_cell_kg",
            self.mass_before_load_cell_kg,
            lambda v: 0.0 <= v <= self.m3_kg,
            f"[0, m3_kg = {self.m3_kg:g}]",
        )
        for f in fields(self):
            object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @classmethod
    def from_params(cls, load: LoadParams) -> LoadImpedance:
        """Build the load of a parameter set (``[test_load]``: the paper's compliant test load)."""
        return cls(m3_kg=load.m3_kg, b3_Ns_m=load.b3_Ns_m, k3_N_m=load.k3_N_m)

    def impedance(self, s: np.ndarray | complex) -> np.ndarray:
        """Z3(s) = m3 s² + b3 s + k3 [N/m] (paper eq. 7)."""
        s = np.asarray(s)
        return self.m3_kg * s**2 + self.b3_Ns_m * s + self.k3_N_m


def _check_number(key: str, value: Any, ok, allowed: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"expected a number, got {value!r}", key=key)
    if not math.isfinite(value) or not ok(float(value)):
        raise ParameterError(f"value {value!r} is outside the allowed range {allowed}", key=key)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class StateSpace:
    """Linear model ``dx/dt = A x + B u``, ``y = C x + D u`` (or its discrete form).

    Attributes:
        A, B, C, D: read-only matrices (SI units of the named states, inputs, outputs).
        states: state names, e.g. ``("x1", "x2", "v1", "v2", "F_c")``.
        inputs: the :class:`Input` columns of ``B`` and ``D``.
        outputs: the :class:`Signal` rows of ``C`` and ``D``.
        dt_s: sample time [s] if discrete (zero-order hold), ``None`` if continuous.

    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[Input, ...]
    outputs: tuple[Signal, ...]
    dt_s: float | None = None

    def output_row(self, signal: Signal) -> tuple[np.ndarray, np.ndarray]:
        """(C row, D row) of one named output."""
        i = self.outputs.index(Signal(signal))
        return self.C[i], self.D[i]


def zoh_discretize(ss: StateSpace, dt_s: float) -> StateSpace:
    """Zero-order-hold discretisation (``scipy.signal.cont2discrete``), keeping the signal names.

    ``C`` and ``D`` are unchanged by a zero-order hold.
    """
    if ss.dt_s is not None:
        raise InputError("zoh_discretize expects a continuous model (dt_s is None)")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise InputError(f"dt_s = {dt_s!r} must be a positive finite sample time [s]")
    Ad, Bd, _, _, _ = sps.cont2discrete((ss.A, ss.B, ss.C, ss.D), float(dt_s), method="zoh")
    return StateSpace(_readonly(Ad), _readonly(Bd), ss.C, ss.D, ss.states, ss.inputs, ss.outputs, float(dt_s))


def siso(ss: StateSpace, signal: Signal, source: Input = Input.CLUTCH_FORCE_COMMAND):
    """The python-control system (``control.StateSpace``) from one input to one named output.

    Continuous when ``ss.dt_s`` is ``None``, discrete with that sample time otherwise.
    """
    import control

    c, d = ss.output_row(signal)
    j = Input(source)
    dt = 0 if ss.dt_s is None else ss.dt_s
    return control.ss(ss.A, ss.B[:, [j]], c[None, :], [[d[j]]], dt)


@dataclass(frozen=True)
class LineModel:
    """One actuation line with its load: state-space model and frequency responses.

    Attributes:
        line: Table 1 parameters (``[line]``).
        hydraulics: cylinder areas and clutch data (``[hydraulics]``), for pressure and current.
        load: the external impedance, or ``None`` for a blocked output.

    """

    line: LineParams
    hydraulics: HydraulicParams
    load: LoadImpedance | None = None

    @classmethod
    def from_params(cls, params: SrlParams | None = None, load_case: LoadCase = LoadCase.COMPLIANT) -> LineModel:
        """Build the line of a parameter set with the blocked or the ``[test_load]`` output."""
        params = SrlParams.default() if params is None else params
        load = LoadImpedance.from_params(params.test_load) if LoadCase(load_case) is LoadCase.COMPLIANT else None
        return cls(params.line, params.hydraulics, load)

    def with_load(self, load: LoadImpedance | None) -> LineModel:
        """Return the same line on another load (``None``: blocked)."""
        return replace(self, load=load)

    # -- constants ----------------------------------------------------------------
    @property
    def load_case(self) -> LoadCase:
        """BLOCKED or COMPLIANT."""
        return LoadCase.BLOCKED if self.load is None else LoadCase.COMPLIANT

    @property
    def slave_area_m2(self) -> float:
        """Slave cylinder effective area [m²]: reflected force = pressure × this area."""
        return self.hydraulics.slave_area_m2

    @property
    def dt_s(self) -> float:
        """Controller sample time [s] (1/1.5 kHz in the paper)."""
        return 1.0 / self.line.controller_rate_Hz

    @property
    def current_gain_N_per_A(self) -> float:
        """Clutch force reflected to the output per ampere of clutch current [N/A].

        Assumption: torque linear in current through the rated point
        (``clutch_torque_max_Nm`` at ``clutch_current_max_A``); the cable force on the master
        piston is torque / pulley radius and is reflected to the output by
        ``A_slave / A_master`` (same pressure, areas in ratio).
        """
        h = self.hydraulics
        torque_per_A = h.clutch_torque_max_Nm / h.clutch_current_max_A
        return torque_per_A / h.clutch_pulley_radius_m * h.slave_area_m2 / h.master_area_m2

    # -- state space ------------------------------------------------------------
    def state_space(self) -> StateSpace:
        """Continuous model from the free-body equations (module docstring).

        The model is built once per instance (the instance is immutable, the arrays read-only).
        """
        return self._state_space

    @cached_property
    def _state_space(self) -> StateSpace:
        """Continuous model from the free-body equations (module docstring).

        States: blocked ``(x1, x2, v1, v2, F_c)``; compliant ``(x1, x2, x3, v1, v2, v3, F_c)``.
        Inputs: :class:`Input`. Outputs: every :class:`Signal` in declaration order.
        """
        p = self.line
        m1, k1, b1, m2, k2, b2, tau = (
            p.m1_kg,
            p.k1_N_m,
            p.b1_Ns_m,
            p.m2_kg,
            p.k2_N_m,
            p.b2_Ns_m,
            p.clutch_time_constant_s,
        )
        area = self.slave_area_m2
        outputs = tuple(Signal)
        if self.load is None:
            states = ("x1", "x2", "v1", "v2", "F_c")
            A = np.zeros((5, 5))
            B = np.zeros((5, 3))
            A[0, 2] = A[1, 3] = 1.0
            A[2] = [-k1 / m1, k1 / m1, -b1 / m1, 0.0, 1.0 / m1]
            A[3] = [k1 / m2, -(k1 + k2) / m2, 0.0, -b2 / m2, 0.0]
            B[3, Input.ENV_DISPLACEMENT] = k2 / m2
            A[4, 4] = -1.0 / tau
            B[4, Input.CLUTCH_FORCE_COMMAND] = 1.0 / tau
            C = np.zeros((len(outputs), 5))
            D = np.zeros((len(outputs), 3))
            rows = {
                Signal.CLUTCH_FORCE: ([0, 0, 0, 0, 1], [0, 0, 0]),
                Signal.MASTER_FORCE: ([k1, -k1, 0, 0, 0], [0, 0, 0]),
                Signal.MASTER_PRESSURE: ([k1 / area, -k1 / area, 0, 0, 0], [0, 0, 0]),
                Signal.K2_FORCE: ([0, k2, 0, 0, 0], [0, -k2, 0]),
                Signal.LOAD_CELL_FORCE: ([0, k2, 0, 0, 0], [0, -k2, 0]),
                Signal.OUTPUT_DISPLACEMENT: ([0, 0, 0, 0, 0], [0, 1, 0]),
                Signal.OUTPUT_VELOCITY: ([0, 0, 0, 0, 0], [0, 0, 1]),
            }
        else:
            L = self.load
            m3, b3, k3, mb = L.m3_kg, L.b3_Ns_m, L.k3_N_m, L.mass_before_load_cell_kg
            states = ("x1", "x2", "x3", "v1", "v2", "v3", "F_c")
            A = np.zeros((7, 7))
            B = np.zeros((7, 3))
            A[0, 3] = A[1, 4] = A[2, 5] = 1.0
            A[3] = [-k1 / m1, k1 / m1, 0.0, -b1 / m1, 0.0, 0.0, 1.0 / m1]
            A[4] = [k1 / m2, -(k1 + k2) / m2, k2 / m2, 0.0, -b2 / m2, 0.0, 0.0]
            A[5] = [0.0, k2 / m3, -(k2 + k3) / m3, 0.0, 0.0, -b3 / m3, 0.0]
            B[5, Input.ENV_DISPLACEMENT] = k3 / m3
            B[5, Input.ENV_VELOCITY] = b3 / m3
            A[6, 6] = -1.0 / tau
            B[6, Input.CLUTCH_FORCE_COMMAND] = 1.0 / tau
            C = np.zeros((len(outputs), 7))
            D = np.zeros((len(outputs), 3))
            k2_row = np.array([0, k2, -k2, 0, 0, 0, 0], dtype=float)
            # F_lc = F_k2 - mb dv3/dt, dv3/dt = row 5 of (A, B)
            rows = {
                Signal.CLUTCH_FORCE: ([0, 0, 0, 0, 0, 0, 1], [0, 0, 0]),
                Signal.MASTER_FORCE: ([k1, -k1, 0, 0, 0, 0, 0], [0, 0, 0]),
                Signal.MASTER_PRESSURE: ([k1 / area, -k1 / area, 0, 0, 0, 0, 0], [0, 0, 0]),
                Signal.K2_FORCE: (k2_row, [0, 0, 0]),
                Signal.LOAD_CELL_FORCE: (k2_row - mb * A[5], -mb * B[5]),
                Signal.OUTPUT_DISPLACEMENT: ([0, 0, 1, 0, 0, 0, 0], [0, 0, 0]),
                Signal.OUTPUT_VELOCITY: ([0, 0, 0, 0, 0, 1, 0], [0, 0, 0]),
            }
        for i, sig in enumerate(outputs):
            C[i], D[i] = rows[sig]
        return StateSpace(_readonly(A), _readonly(B), _readonly(C), _readonly(D), states, tuple(Input), outputs)

    def discrete(self, dt_s: float | None = None) -> StateSpace:
        """Zero-order-hold model at ``dt_s`` (default: the controller period, 1/1.5 kHz)."""
        if dt_s is None:
            return self._discrete_controller_rate
        return zoh_discretize(self.state_space(), dt_s)

    @cached_property
    def _discrete_controller_rate(self) -> StateSpace:
        return zoh_discretize(self.state_space(), self.dt_s)

    def frequency_response(
        self, frequency_Hz: np.ndarray, signal: Signal, source: Input = Input.CLUTCH_FORCE_COMMAND
    ) -> np.ndarray:
        """Complex response ``C (sI - A)^-1 B + D`` of ``signal`` to ``source`` at s = j 2π f (python-control)."""
        f = np.asarray(frequency_Hz, dtype=float)
        if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0.0):
            raise InputError("frequency_Hz must be a 1-D array of finite non-negative frequencies [Hz]")
        return np.asarray(siso(self.state_space(), signal, source)(2j * np.pi * f)).reshape(f.shape)

    def dc_gain(self, signal: Signal, source: Input = Input.CLUTCH_FORCE_COMMAND) -> float:
        """Return the static gain of ``signal`` per unit ``source`` (``-C A^-1 B + D``)."""
        ss = self.state_space()
        c, d = ss.output_row(signal)
        try:
            x = np.linalg.solve(ss.A, ss.B[:, Input(source)])
        except np.linalg.LinAlgError:
            raise InputError(
                f"the {self.load_case} line has no static equilibrium (load k3_N_m = 0); no DC gain"
            ) from None
        return float(-c @ x + d[Input(source)])

    def output_impedance(self, frequency_Hz: np.ndarray) -> np.ndarray:
        """Force [N] per metre needed to move the output with the clutch free (F_cmd = 0).

        The output is driven as a blocked output whose wall moves: ``-F_k2/x_env`` with the
        load removed; ``Z_out = k2 (Z2 + B)/(k2 + Z2 + B)`` in the paper's notation.
        """
        blocked = self.with_load(None)
        return -blocked.frequency_response(frequency_Hz, Signal.K2_FORCE, Input.ENV_DISPLACEMENT)


def paper_transfer_functions(line: LineParams, load: LoadImpedance | None, s: np.ndarray) -> dict[str, np.ndarray]:
    """Evaluate the paper's eqs. (1)-(7) literally at complex ``s``, named by their real signal.

    Returns ``{"eq1_master_force": (1), "eq2_k2_force": (2)}`` per newton of clutch force
    command (the paper's per-ampere form times the current gain). A blocked output
    (``load=None``) is the limit ``Z3 -> inf``: ``C = k2/(Z2 + k2)``, ``D = 1/(Z2 + k2)``.
    """
    s = np.asarray(s, dtype=complex)
    p = line
    lag = 1.0 / (p.clutch_time_constant_s * s + 1.0)
    Z1 = p.m1_kg * s**2 + p.b1_Ns_m * s
    Z2 = p.m2_kg * s**2 + p.b2_Ns_m * s
    A = p.k1_N_m / (Z1 + p.k1_N_m)  # (3)
    B = Z1 * p.k1_N_m / (Z1 + p.k1_N_m)  # (4)
    k2 = p.k2_N_m
    if load is None:
        C = k2 / (Z2 + k2)
        D = 1.0 / (Z2 + k2)
    else:
        Z3 = load.impedance(s)  # (7)
        C = Z3 * k2 / (Z2 * (Z3 + k2) + Z3 * k2)  # (5)
        D = (Z3 + k2) / (Z2 * (Z3 + k2) + Z3 * k2)  # (6)
    return {"eq1_master_force": lag * A / (B * D + 1.0), "eq2_k2_force": lag * A * C / (B * D + 1.0)}


@dataclass(frozen=True)
class Bandwidth:
    """Open-loop force bandwidth of one signal.

    Definition: the -3 dB frequency of ``|H(f)/H(0)|``, except that a resonance peak more than
    3 dB above the static gain met first caps the bandwidth at its frequency: past such a
    resonance the force falls behind the command by more than 90° and swings with the line's
    mode instead of following the command (the classical bandwidth of an underdamped mode).

    Attributes:
        bandwidth_Hz: ``min(minus_3dB_Hz, resonance_Hz)``.
        minus_3dB_Hz: first frequency where ``|H/H(0)|`` drops to -3 dB [Hz] (inf if never).
        resonance_Hz: first local peak of ``|H|`` more than 3 dB above ``|H(0)|`` below
            ``minus_3dB_Hz`` [Hz] (``None`` if there is none).
        peak_dB: height of that peak over the static gain [dB] (``None`` without a peak).
        limited_by: ``"-3 dB"`` or ``"resonance"``.

    """

    bandwidth_Hz: float
    minus_3dB_Hz: float
    resonance_Hz: float | None
    peak_dB: float | None
    limited_by: str


_PLUS_3DB = 10 ** (3.0 / 20.0)


def force_bandwidth(
    model: LineModel, signal: Signal = Signal.LOAD_CELL_FORCE, max_frequency_Hz: float = 1000.0
) -> Bandwidth:
    """Bandwidth (definition in :class:`Bandwidth`) of ``signal`` from the clutch command."""
    f = np.logspace(-2.0, math.log10(max_frequency_Hz), 1000)  # crossings refined below
    H0 = model.dc_gain(signal)
    mag = np.abs(model.frequency_response(f, signal)) / abs(H0)

    def rel(x: float) -> float:
        return float(np.abs(model.frequency_response(np.array([x]), signal)[0]) / abs(H0))

    below = np.nonzero(mag < 10 ** (-3.0 / 20.0))[0]
    if below.size:
        i = int(below[0])
        f3 = float(optimize.brentq(lambda x: rel(x) - 10 ** (-3.0 / 20.0), f[i - 1], f[i], xtol=1e-9))
    else:
        f3 = math.inf
    resonance: float | None = None
    peak_dB: float | None = None
    stop = below[0] if below.size else f.size - 1
    inner = np.nonzero(
        (mag[1:stop] > mag[: stop - 1]) & (mag[1:stop] >= mag[2 : stop + 1]) & (mag[1:stop] > _PLUS_3DB)
    )[0]
    if inner.size:
        j = int(inner[0]) + 1
        res = optimize.minimize_scalar(
            lambda x: -rel(x), bounds=(f[j - 1], f[j + 1]), method="bounded", options={"xatol": 1e-9}
        )
        resonance = float(res.x)
        peak_dB = float(20.0 * math.log10(rel(resonance)))
    if resonance is not None and resonance < f3:
        return Bandwidth(resonance, f3, resonance, peak_dB, "resonance")
    return Bandwidth(f3, f3, resonance, peak_dB, "-3 dB")


@dataclass(frozen=True)
class BackdriveMotion:
    """A sinusoidal motion imposed on the output with the clutch off.

    Defaults (assumption): the full slave stroke (44 mm, paper) at 1 Hz, a brisk voluntary
    motion of the wearer or a collision push-back.
    """

    amplitude_m: float = 0.022
    frequency_Hz: float = 1.0

    def __post_init__(self) -> None:
        _check_number("backdrive.amplitude_m", self.amplitude_m, lambda v: v > 0.0, "(0, inf)")
        _check_number("backdrive.frequency_Hz", self.frequency_Hz, lambda v: v > 0.0, "(0, inf)")

    @property
    def peak_velocity_m_s(self) -> float:
        """Peak velocity of the motion [m/s]."""
        return 2.0 * math.pi * self.frequency_Hz * self.amplitude_m

    @property
    def peak_acceleration_m_s2(self) -> float:
        """Peak acceleration of the motion [m/s²]."""
        return (2.0 * math.pi * self.frequency_Hz) ** 2 * self.amplitude_m


@dataclass(frozen=True)
class Backdrivability:
    """Force needed to backdrive the line with no clutch current.

    Attributes:
        peak_force_N: peak force of the motion, ``|Z_out(j ω)| × amplitude`` [N] (full model).
        rigid_estimate_N: rigid-chain estimate ``(m1 + m2) a + (b1 + b2) v`` at the peaks, in
            quadrature (they are 90° apart) [N].
        max_output_force_N: largest output force of the line, working pressure × slave area [N].
        ratio: ``peak_force_N / max_output_force_N``.
        motion: the imposed motion.

    """

    peak_force_N: float
    rigid_estimate_N: float
    max_output_force_N: float
    ratio: float
    motion: BackdriveMotion


def backdrivability(
    model: LineModel, max_output_force_N: float, motion: BackdriveMotion | None = None
) -> Backdrivability:
    """Backdrive force of the line (clutch free) for ``motion`` as a fraction of the maximum force.

    The reflected masses of clutch rotor and fluid and the viscous terms ``b1``, ``b2`` resist;
    the load ``m3`` is excluded (it is what is being moved, not the actuator).
    """
    motion = BackdriveMotion() if motion is None else motion
    _check_number("max_output_force_N", max_output_force_N, lambda v: v > 0.0, "(0, inf)")
    z = model.output_impedance(np.array([motion.frequency_Hz]))[0]
    peak = float(abs(z) * motion.amplitude_m)
    p = model.line
    rigid = math.hypot(
        (p.m1_kg + p.m2_kg) * motion.peak_acceleration_m_s2, (p.b1_Ns_m + p.b2_Ns_m) * motion.peak_velocity_m_s
    )
    return Backdrivability(peak, rigid, float(max_output_force_N), peak / max_output_force_N, motion)


_LOAD_KEYS = ("m3_kg", "k3_N_m", "b3_Ns_m")


def load_line_file(path: str | Path, base: SrlParams | None = None) -> tuple[LineParams, LoadImpedance]:
    """Line and load parameters from a TOML file that overrides ``base`` (``robots/`` default).

    Format::

        [line]        # any subset of the [line] keys of robots/srl_2dof.toml
        k2_N_m = 5.5e5                     # plain number, or {value = 5.5e5, source = "..."}
        [test_load]   # optional; if present, all of m3_kg, k3_N_m, b3_Ns_m
        m3_kg = 1.87
        k3_N_m = 12000.0
        b3_Ns_m = 20.0
        mass_before_load_cell_kg = 0.0     # optional

    Raises:
        ParameterError: naming the file and the key: unreadable file, unknown section or
            key, a missing load key, a non-number, a non-positive mass, stiffness or time
            constant (or another value outside its range).

    """
    base = SrlParams.default() if base is None else base
    path = Path(path)
    file = str(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError("file not found", file=file) from None
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"not a readable TOML file ({exc})", file=file) from None
    unknown = sorted(set(data) - {"line", "test_load"})
    if unknown:
        raise ParameterError("unknown section; allowed: line, test_load", file=file, key=unknown[0])

    def number(section: str, key: str, entry: Any) -> Any:
        if isinstance(entry, dict):
            if "value" not in entry:
                raise ParameterError("missing 'value'", file=file, key=f"{section}.{key}")
            return entry["value"]
        return entry

    line_table = data.get("line", {})
    if not isinstance(line_table, dict):
        raise ParameterError("expected a table", file=file, key="line")
    line_keys = [f.name for f in fields(LineParams)]
    extra = sorted(set(line_table) - set(line_keys))
    if extra:
        raise ParameterError(f"unknown key; allowed: {', '.join(line_keys)}", file=file, key=f"line.{extra[0]}")
    try:
        line = replace(base.line, **{k: number("line", k, v) for k, v in line_table.items()})
    except ParameterError as exc:
        raise ParameterError(str(exc), file=file) from None

    if "test_load" not in data:
        return line, LoadImpedance.from_params(base.test_load)
    load_table = data["test_load"]
    if not isinstance(load_table, dict):
        raise ParameterError("expected a table", file=file, key="test_load")
    allowed = (*_LOAD_KEYS, "mass_before_load_cell_kg")
    extra = sorted(set(load_table) - set(allowed))
    if extra:
        raise ParameterError(f"unknown key; allowed: {', '.join(allowed)}", file=file, key=f"test_load.{extra[0]}")
    for key in _LOAD_KEYS:
        if key not in load_table:
            raise ParameterError(
                f"missing key; a [test_load] needs {', '.join(_LOAD_KEYS)}", file=file, key=f"test_load.{key}"
            )
    try:
        load = LoadImpedance(**{k: number("test_load", k, v) for k, v in load_table.items()})
    except ParameterError as exc:
        raise ParameterError(str(exc), file=file) from None
    return line, load
