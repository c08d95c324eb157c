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

Free-body equations (``v = dx/dt``; the line's in matrix form from
:mod:`~srl_planner.actuation.line_equations`, their one home)::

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
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..core.errors import InputError
from ..core.params import HydraulicParams, LineParams, SrlParams
from . import line_equations
from .line_load import LoadCase, LoadImpedance, check_number

__all__ = [
    "LoadCase",
    "Signal",
    "Input",
    "LoadImpedance",
    "StateSpace",
    "LineModel",
    "zoh_discretize",
    "siso",
    "modal_run",
    "check_number",
    # re-exported (lazily) from the response and file modules
]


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
    from scipy import signal as sps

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


def modal_run(A: np.ndarray, B: np.ndarray, U: np.ndarray, x0: np.ndarray, C: np.ndarray | None = None) -> np.ndarray:
    """States ``x_k`` (N, n) of ``x_{k+1} = A x_k + B u_k`` from ``x0`` for inputs ``U`` (N, m).

    In the eigenbasis ``A = V diag(lambda) V^-1`` each mode is a first-order recursion, run by
    ``scipy.signal.lfilter`` (C speed) with its initial condition; ``x = Re(V eta)``. Needs a
    diagonalisable ``A`` (the closed loops here have distinct eigenvalues). With ``C`` (p, n),
    only the outputs ``C x_k`` (N, p) are formed (``Re((C V) eta)``: less work for few rows).
    """
    from scipy import signal as sps

    lam, V = np.linalg.eig(A)
    VB = np.linalg.solve(V, B.astype(complex))
    UT = np.ascontiguousarray(U.T, dtype=float)
    drive = VB.real @ UT + 1j * (VB.imag @ UT)  # (n, N); real products: numpy's complex matmul is far slower
    eta0 = np.linalg.solve(V, x0.astype(complex))
    eta = np.empty_like(drive)
    for i in range(lam.size):
        eta[i], _ = sps.lfilter([0.0, 1.0], [1.0, -lam[i]], drive[i], zi=[eta0[i]])
    rows = V if C is None else np.asarray(C, dtype=float) @ V
    return (rows.real @ eta.real - rows.imag @ eta.imag).T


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
        k1, k2 = p.k1_N_m, p.k2_N_m  # the signals' springs (the equations: line_equations)
        area = self.slave_area_m2
        outputs = tuple(Signal)
        line, line_inputs = line_equations.absolute_matrices(p)  # the line's own states; inputs F_cmd, x3
        if self.load is None:  # blocked: x3 = x_env
            states = line_equations.ABSOLUTE
            A = line.copy()
            B = np.zeros((5, 3))
            B[:, Input.CLUTCH_FORCE_COMMAND] = line_inputs[:, 0]
            B[:, Input.ENV_DISPLACEMENT] = line_inputs[:, 1]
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
            own = [states.index(name) for name in line_equations.ABSOLUTE]  # the line's states among these
            A = np.zeros((7, 7))
            B = np.zeros((7, 3))
            A[np.ix_(own, own)] = line
            A[own, 2] = line_inputs[:, 1]  # the output x3 is a state
            B[own, Input.CLUTCH_FORCE_COMMAND] = line_inputs[:, 0]
            A[2, 5] = 1.0  # x3' = v3
            A[5] = [0.0, k2 / m3, -(k2 + k3) / m3, 0.0, 0.0, -b3 / m3, 0.0]
            B[5, Input.ENV_DISPLACEMENT] = k3 / m3
            B[5, Input.ENV_VELOCITY] = b3 / m3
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
