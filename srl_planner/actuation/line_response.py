"""What the line does for its user: force bandwidth, backdrivability (clutch off), the paper's eqs. (1)-(7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..core.errors import InputError
from ..core.params import LineParams
from .line_load import LoadImpedance, check_number
from .line_model import LineModel, Signal

__all__ = [
    "Bandwidth",
    "BackdriveMotion",
    "Backdrivability",
    "force_bandwidth",
    "backdrivability",
    "paper_transfer_functions",
]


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
_MINUS_3DB = 10 ** (-3.0 / 20.0)


def grid_start_Hz(relative, what: str, start_Hz: float = 1e-2) -> float:
    """Where a -3 dB search grid starts: ``start_Hz`` [Hz], lowered by decades while ``relative`` is below -3 dB there.

    ``relative(f)``: the magnitude relative to the static gain at ``f`` [Hz]. A very soft or very
    damped line passes -3 dB below the usual 0.01 Hz start.

    Raises:
        InputError: ``what`` is below -3 dB from 1e-9 Hz up (no bandwidth to find).
    """
    f = start_Hz
    while not relative(f) >= _MINUS_3DB:
        if f <= 1e-9:
            raise InputError(f"{what}: below -3 dB of its static value from 1e-9 Hz up: no bandwidth")
        f /= 10.0
    return f


def force_bandwidth(
    model: LineModel, signal: Signal = Signal.LOAD_CELL_FORCE, max_frequency_Hz: float = 1000.0
) -> Bandwidth:
    """Bandwidth (definition in :class:`Bandwidth`) of ``signal`` from the clutch command."""
    H0 = model.dc_gain(signal)
    if not (math.isfinite(H0) and abs(H0) > 0.0):
        raise InputError(
            f"{signal.value}: no static force per command (gain {H0:g} at 0 Hz), so no bandwidth relative to it;"
            " a load needs a stiffness k3_N_m > 0 to hold a static force"
        )

    def rel(x: float) -> float:
        return float(np.abs(model.frequency_response(np.array([x]), signal)[0]) / abs(H0))

    lowest = grid_start_Hz(rel, what=signal.value)
    f = np.logspace(math.log10(lowest), math.log10(max_frequency_Hz), 1000)  # crossings refined below
    mag = np.abs(model.frequency_response(f, signal)) / abs(H0)
    below = np.nonzero(mag < _MINUS_3DB)[0]
    if below.size:
        i = int(below[0])
        f3 = float(optimize.brentq(lambda x: rel(x) - _MINUS_3DB, f[i - 1], f[i], xtol=1e-9))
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
        check_number("backdrive.amplitude_m", self.amplitude_m, lambda v: v > 0.0, "(0, inf)")
        check_number("backdrive.frequency_Hz", self.frequency_Hz, lambda v: v > 0.0, "(0, inf)")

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
    check_number("max_output_force_N", max_output_force_N, lambda v: v > 0.0, "(0, inf)")
    z = model.output_impedance(np.array([motion.frequency_Hz]))[0]
    peak = float(abs(z) * motion.amplitude_m)
    p = model.line
    rigid = math.hypot(
        (p.m1_kg + p.m2_kg) * motion.peak_acceleration_m_s2, (p.b1_Ns_m + p.b2_Ns_m) * motion.peak_velocity_m_s
    )
    return Backdrivability(peak, rigid, float(max_output_force_N), peak / max_output_force_N, motion)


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
