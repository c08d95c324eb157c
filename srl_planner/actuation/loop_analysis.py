"""Stability of the discrete force loops: margins (python-control), root-locus gain limits, bandwidth.

The loop gain of a PI loop is ``L(z) = C(z) P(z)``: the discrete PI
(:func:`~srl_planner.actuation.force_control.pi_system`) times the zero-order-hold plant from the
clutch force command to the measured signal, at the controller rate. Margins are python-control's
``stability_margins`` of ``L``; the root-locus scans (closed-loop eigenvalues against a gain
factor) are the independent check a frequency response cannot fool (they see every crossing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..core.errors import InputError
from .force_control import Controller, PIGains, closed_loop, measured_signal, pi_system
from .line_model import Input, LineModel, Signal, siso
from .line_response import grid_start_Hz

__all__ = [
    "LoopMargins",
    "loop_system",
    "loop_frequency_response",
    "loop_margins",
    "spectral_radius",
    "first_crossing",
    "max_stable_gain",
    "continuous_max_stable_gain",
    "closed_loop_bandwidth",
    "Mode",
    "load_mode",
    "tight_loop_mode",
]


def loop_system(model: LineModel, controller: Controller, gains: PIGains):
    """Discrete loop gain ``L = C(z) P(z)`` as a python-control system (measured signal per error)."""
    plant = siso(model.discrete(), measured_signal(controller))
    return pi_system(gains, model.dt_s) * plant


def loop_frequency_response(
    model: LineModel, controller: Controller, gains: PIGains, frequency_Hz: np.ndarray
) -> np.ndarray:
    """Complex ``L(z)`` at ``z = exp(j 2π f dt)`` (python-control evaluation)."""
    f = np.asarray(frequency_Hz, dtype=float)
    z = np.exp(2j * np.pi * f * model.dt_s)
    return np.asarray(loop_system(model, controller, gains)(z)).reshape(f.shape)


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of one loop (discrete, ZOH plant), from ``control.stability_margins``.

    Attributes:
        gain_margin_dB: ``20 log10`` of the factor on both PI gains that puts ``L`` through -1 at
            the phase crossover [dB]; ``None`` when the phase never crosses -180°.
        phase_margin_deg: phase margin at the gain crossover [deg]; ``None`` without a crossover.
        crossover_Hz: gain-crossover frequency ``|L| = 1`` [Hz] (``None`` without one).
        phase_crossover_Hz: frequency where the phase crosses -180° [Hz] (``None`` without one).

    """

    gain_margin_dB: float | None
    phase_margin_deg: float | None
    crossover_Hz: float | None
    phase_crossover_Hz: float | None


def _finite_or_none(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def loop_margins(model: LineModel, controller: Controller, gains: PIGains) -> LoopMargins:
    """Gain and phase margins and crossovers of the discrete loop (python-control)."""
    import warnings

    import control

    with warnings.catch_warnings():  # python-control says when it evaluates on a grid ('frd') instead
        warnings.filterwarnings("ignore", message="stability_margins: Falling back", category=UserWarning)
        gm, pm, _, w_pc, w_gc, _ = control.stability_margins(loop_system(model, controller, gains))
    gm_dB = 20.0 * math.log10(gm) if math.isfinite(gm) and gm > 0.0 else None
    return LoopMargins(
        gain_margin_dB=gm_dB,
        phase_margin_deg=_finite_or_none(pm),
        crossover_Hz=_finite_or_none(w_gc / (2.0 * math.pi)),
        phase_crossover_Hz=_finite_or_none(w_pc / (2.0 * math.pi)),
    )


def spectral_radius(model: LineModel, controller: Controller, gains: PIGains) -> float:
    """Largest closed-loop eigenvalue modulus of the discrete loop (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop(model, controller, gains).A))))


def first_crossing(excess, grid: np.ndarray, *, xtol: float, rtol: float = 1e-10) -> float:
    """The first ``g`` of an increasing ``grid`` where ``excess(g)`` reaches 0 (a root-locus scan).

    ``grid[0]`` if ``excess`` is already >= 0 there; else the first grid interval where it turns
    >= 0, refined by ``brentq``; ``inf`` if it stays negative over the grid.
    """
    if excess(grid[0]) >= 0.0:
        return float(grid[0])
    for lo, hi in zip(grid[:-1], grid[1:], strict=True):
        if excess(hi) >= 0.0:
            return float(optimize.brentq(excess, lo, hi, xtol=xtol, rtol=rtol))
    return math.inf


def max_stable_gain(model: LineModel, controller: Controller, gains: PIGains, limit: float = 1e6) -> float:
    """Smallest factor ``g`` on ``gains`` at which the discrete closed loop becomes unstable.

    A root-locus scan of the closed-loop eigenvalues over ``g`` in ``(0, limit]`` (log grid,
    then bisection of the first crossing of the unit circle). ``inf`` if stable throughout.
    With ``gains = PIGains(1, 0)`` this is the largest stable proportional gain [N/N].
    """
    measured_signal(controller)

    def excess(g: float) -> float:
        return spectral_radius(model, controller, gains.scaled(g)) - 1.0

    return first_crossing(excess, np.logspace(-4.0, math.log10(limit), 241), xtol=1e-12)


def continuous_max_stable_gain(model: LineModel, controller: Controller, limit: float = 1e6) -> float:
    """Largest stable proportional gain [N/N] of the continuous-time loop (no sampling).

    Root locus of ``A - g b c`` (the paper's Fig. 7): the smallest ``g`` in ``(0, limit]`` at
    which an eigenvalue reaches the imaginary axis; ``inf`` if none does.
    """
    measured = measured_signal(controller)
    ss = model.state_space()
    b = ss.B[:, Input.CLUTCH_FORCE_COMMAND]
    c, _ = ss.output_row(measured)

    def abscissa(g: float) -> float:
        return float(np.max(np.linalg.eigvals(ss.A - g * np.outer(b, c)).real))

    return first_crossing(abscissa, np.logspace(-4.0, math.log10(limit), 241), xtol=1e-12)


def closed_loop_bandwidth(model: LineModel, controller: Controller, gains: PIGains | None = None) -> float:
    """-3 dB frequency [Hz] of the load-cell force per force reference (discrete closed loop).

    The first frequency below Nyquist where ``|T(f)/T(0)|`` falls to ``10^(-3/20)``
    (python-control frequency response, the crossing refined by ``brentq``); ``inf`` if none.
    """
    from .line_model import siso

    system = siso(closed_loop(model, controller, gains), Signal.LOAD_CELL_FORCE)
    dt = model.dt_s

    def relative(f_Hz):
        return np.abs(system(np.exp(2j * np.pi * np.asarray(f_Hz) * dt))) / abs(system(1.0))

    lowest = grid_start_Hz(lambda x: float(relative(x)), what=f"the {controller.value} loop's load-cell force")
    f = np.logspace(math.log10(lowest), math.log10(0.4995 / dt), 800)  # the crossing is refined below
    below = np.nonzero(relative(f) < 10 ** (-3.0 / 20.0))[0]
    if below.size == 0:
        return math.inf
    i = int(below[0])
    return float(optimize.brentq(lambda x: relative(x) - 10 ** (-3.0 / 20.0), f[i - 1], f[i], xtol=1e-9))


@dataclass(frozen=True)
class Mode:
    """One lightly damped pole (or zero) pair ``s = -zeta w +- j w sqrt(1 - zeta²)``.

    Attributes:
        frequency_Hz: undamped natural frequency ``|s| / 2π`` [Hz].
        damping_ratio: ``-Re(s) / |s|`` [-].

    """

    frequency_Hz: float
    damping_ratio: float


def _slowest_pair(roots: np.ndarray) -> Mode:
    pairs = [r for r in np.asarray(roots) if np.isfinite(r) and r.imag > 1e-9 * max(1.0, abs(r))]
    if not pairs:
        raise InputError("the line model has no complex pole or zero pair (no oscillating load mode)")
    r = min(pairs, key=abs)
    return Mode(float(abs(r) / (2.0 * math.pi)), float(-r.real / abs(r)))


def load_mode(model: LineModel) -> Mode:
    """The slowest oscillating mode of the line and its load in open loop (continuous plant poles).

    On the paper's compliant load this is the whole line (m1 + m2 + m3) on the load spring k3,
    damped by b1 + b2 + b3: about 4.9 Hz, damping ratio 0.44.
    """
    return _slowest_pair(np.linalg.eigvals(model.state_space().A))


def tight_loop_mode(model: LineModel, controller: Controller) -> Mode:
    """The load mode a PI loop leaves as its gain grows without bound (root locus to the zeros).

    As the loop gain goes to infinity the closed-loop poles go to the open-loop zeros of the
    plant from the clutch command to the measured signal. For the pressure loop these are the
    zeros of the master force: the fluid and the load (m2 + m3) on k3, damped by b2 + b3 only,
    because the loop regulates the force on the fluid whatever the clutch rotor does, and so
    takes b1 (the clutch's damping) out of the load's motion: about 5.1 Hz, damping ratio 0.16
    on the paper's load. The invariant zeros are the finite generalised eigenvalues of the
    Rosenbrock pencil ``[[A, b], [c, d]] - s [[I, 0], [0, 0]]`` (continuous plant).
    """
    from scipy import linalg

    measured = measured_signal(controller)
    ss = model.state_space()
    n = ss.A.shape[0]
    b = ss.B[:, [Input.CLUTCH_FORCE_COMMAND]]
    c, d = ss.output_row(measured)
    pencil = np.block([[ss.A, b], [c[None, :], np.array([[d[Input.CLUTCH_FORCE_COMMAND]]])]])
    E = np.zeros((n + 1, n + 1))
    E[:n, :n] = np.eye(n)
    return _slowest_pair(linalg.eigvals(pencil, E))
