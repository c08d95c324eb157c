"""The paper's three force controllers (Fig. 8), discrete at the controller rate (1.5 kHz).

Every controller computes a clutch force command ``F_cmd`` [N] (reflected to the output;
current = ``F_cmd / LineModel.current_gain_N_per_A``) once a sample and holds it (zero-order
hold) until the next sample; the plant is :meth:`LineModel.discrete` (exact ZOH).

* :attr:`Controller.OPEN_LOOP`: ``F_cmd = G1' F_ref`` with ``G1' = 1/H_lc(0)`` (static gain of
  the load-cell force), i.e. ``I = G1 F_ref`` with ``G1 = G1'/current_gain`` [A/N].
* :attr:`Controller.FORCE_PI`: PI on the load-cell error ``e = F_ref - F_lc``.
* :attr:`Controller.PRESSURE_PI`: PI on the master pressure, ``P_ref = G2 F_ref`` with
  ``G2 = H_P(0)/H_lc(0)`` [Pa/N] (``1/A_slave`` for the paper's line); the error is used in
  newton-equivalent ``A_slave (P_ref - P)`` so that gains of both loops share one unit.

PI law (gains in :class:`PIGains`, N of clutch command per N of error): ``s_k = s_{k-1} + e_k dt``,
``F_cmd,k = kp e_k + ki s_k``, i.e. ``C(z) = kp + ki dt z/(z - 1)``. The clutch can only pull
and has a rated current, so in :func:`simulate` the command is limited to
``[0, clutch_current_max_A]``; while limited the integrator holds (conditional integration)
and the result marks those samples.

Tuning rule (:func:`tune_pi`): integral time ``kp/ki`` equal to the clutch time constant
(the PI zero cancels the magnetic lag), then the largest ``kp`` for which the discrete loop
keeps a phase margin of at least 45° at every gain crossover and a gain margin of 6 dB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize
from scipy import signal as sps

from ..core.controllers import Controller  # noqa: F401  (re-exported: the task vocabulary's home)
from ..errors import InputError, SolverError
from .line_model import Input, LineModel, Signal, StateSpace

__all__ = [
    "Controller",
    "PIGains",
    "TunedPI",
    "LoopMargins",
    "Simulation",
    "ExperimentReference",
    "TUNING_PHASE_MARGIN_DEG",
    "TUNING_GAIN_MARGIN_DB",
    "open_loop_gain",
    "pressure_reference_gain",
    "loop_frequency_response",
    "loop_margins",
    "tune_pi",
    "closed_loop",
    "max_stable_gain",
    "continuous_max_stable_gain",
    "closed_loop_bandwidth",
    "simulate",
    "paper_experiment_reference",
    "rise_time_s",
]

TUNING_PHASE_MARGIN_DEG = 45.0  # [deg] tuning rule
TUNING_GAIN_MARGIN_DB = 6.0  # [dB] tuning rule


_MEASURED = {Controller.FORCE_PI: Signal.LOAD_CELL_FORCE, Controller.PRESSURE_PI: Signal.MASTER_FORCE}


@dataclass(frozen=True)
class PIGains:
    """PI gains in newton of clutch command per newton of force error.

    Attributes:
        kp: proportional gain [N/N], > 0.
        ki_per_s: integral gain [N/(N·s)], >= 0 (0: proportional only).

    """

    kp: float
    ki_per_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.kp) and self.kp > 0.0):
            raise InputError(f"PIGains.kp = {self.kp!r} must be a positive finite gain [N/N]")
        if not (math.isfinite(self.ki_per_s) and self.ki_per_s >= 0.0):
            raise InputError(f"PIGains.ki_per_s = {self.ki_per_s!r} must be a finite gain >= 0 [1/s]")

    def scaled(self, factor: float) -> PIGains:
        """Both gains times ``factor`` (a root-locus gain)."""
        return PIGains(self.kp * factor, self.ki_per_s * factor)


def _check_pi(controller: Controller) -> Signal:
    controller = Controller(controller)
    if controller is Controller.OPEN_LOOP:
        raise InputError("controller open_loop has no feedback loop; use force_pi or pressure_pi")
    return _MEASURED[controller]


def open_loop_gain(model: LineModel) -> float:
    """``G1`` [A/N]: clutch current per newton of force reference (static inverse of the line)."""
    return 1.0 / (model.dc_gain(Signal.LOAD_CELL_FORCE) * model.current_gain_N_per_A)


def pressure_reference_gain(model: LineModel) -> float:
    """``G2`` [Pa/N]: master pressure per newton of load-cell force at steady state."""
    return model.dc_gain(Signal.MASTER_PRESSURE) / model.dc_gain(Signal.LOAD_CELL_FORCE)


def _pi_response(gains: PIGains, z: np.ndarray, dt: float) -> np.ndarray:
    return gains.kp + gains.ki_per_s * dt * z / (z - 1.0)


def _plant_response(model: LineModel, signal: Signal, frequency_Hz: np.ndarray) -> np.ndarray:
    ss = model.discrete()
    c, _ = ss.output_row(signal)
    b = ss.B[:, Input.CLUTCH_FORCE_COMMAND]
    z = np.exp(2j * np.pi * np.asarray(frequency_Hz) * ss.dt_s)
    n = ss.A.shape[0]
    M = z[:, None, None] * np.eye(n)[None] - ss.A[None]
    x = np.linalg.solve(M, np.broadcast_to(b, (z.size, n))[..., None])[..., 0]
    return x @ c


def loop_frequency_response(
    model: LineModel, controller: Controller, gains: PIGains, frequency_Hz: np.ndarray
) -> np.ndarray:
    """Discrete loop gain ``L = C(z) P(z)`` at ``z = exp(j 2π f dt)`` (measured signal per command)."""
    measured = _check_pi(controller)
    f = np.asarray(frequency_Hz, dtype=float)
    z = np.exp(2j * np.pi * f * model.dt_s)
    return _pi_response(gains, z, model.dt_s) * _plant_response(model, measured, f)


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of one tuned loop (discrete, ZOH plant).

    Attributes:
        phase_margin_deg: smallest phase margin over all gain crossovers [deg].
        crossover_Hz: gain-crossover frequency with that margin [Hz].
        gain_margin_dB: ``20 log10`` of the factor on both PI gains at which the closed loop
            first becomes unstable (closed-loop eigenvalues leave the unit circle);
            ``None`` when no factor up to ``1e6`` destabilises it.
        gain_margin_reason: why the margin is ``None`` (empty otherwise).

    """

    phase_margin_deg: float
    crossover_Hz: float
    gain_margin_dB: float | None
    gain_margin_reason: str = ""


def _grid(model: LineModel) -> np.ndarray:
    nyquist = 0.5 / model.dt_s
    return np.logspace(-2.0, math.log10(nyquist * 0.999), 4000)


def _phase_margin(L: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    mag = np.abs(L)
    idx = np.nonzero(np.diff(np.sign(mag - 1.0)) != 0)[0]
    if idx.size == 0:
        return math.inf, math.nan
    best = (math.inf, math.nan)
    for i in idx:
        w = (1.0 - mag[i]) / (mag[i + 1] - mag[i])
        Lc = L[i] + w * (L[i + 1] - L[i])
        pm = math.degrees(np.angle(-Lc))  # angle measured from -1: PM in (-180, 180]
        pm = pm if pm > -180.0 else pm + 360.0
        if pm < best[0]:
            best = (pm, float(f[i] + w * (f[i + 1] - f[i])))
    return best


def loop_margins(model: LineModel, controller: Controller, gains: PIGains) -> LoopMargins:
    """Phase margin from the loop's frequency response, gain margin from closed-loop eigenvalues."""
    f = _grid(model)
    pm, fc = _phase_margin(loop_frequency_response(model, controller, gains, f), f)
    g = max_stable_gain(model, controller, gains)
    if math.isinf(g):
        return LoopMargins(pm, fc, None, "stable for every gain factor up to 1e6")
    return LoopMargins(pm, fc, 20.0 * math.log10(g))


@dataclass(frozen=True)
class TunedPI:
    """Result of :func:`tune_pi`.

    Attributes:
        controller: FORCE_PI or PRESSURE_PI.
        gains: the tuned gains.
        margins: their margins.
        rule: the tuning rule in words.

    """

    controller: Controller
    gains: PIGains
    margins: LoopMargins
    rule: str


def tune_pi(
    model: LineModel,
    controller: Controller,
    phase_margin_deg: float = TUNING_PHASE_MARGIN_DEG,
    gain_margin_dB: float = TUNING_GAIN_MARGIN_DB,
) -> TunedPI:
    """Largest PI gain with ``kp/ki = tau_clutch`` keeping both stability margins.

    Conditions: a phase margin of at least ``phase_margin_deg`` at every gain crossover of
    the discrete loop, and a closed loop that stays stable with both gains multiplied by
    ``10^(gain_margin_dB/20)`` (eigenvalues inside the unit circle). Gains are scanned
    upward on a log grid and the first violation is bisected, so the returned gain meets
    the conditions and every smaller gain on the grid does too.

    Raises:
        SolverError: no gain in [1e-4, 1e4] satisfies the margin.

    """
    _check_pi(controller)
    if not (0.0 < phase_margin_deg < 90.0):
        raise InputError(f"phase_margin_deg = {phase_margin_deg!r} must be in (0, 90) [deg]")
    if not (math.isfinite(gain_margin_dB) and gain_margin_dB >= 0.0):
        raise InputError(f"gain_margin_dB = {gain_margin_dB!r} must be finite and >= 0 [dB]")
    gain_margin_factor = 10.0 ** (gain_margin_dB / 20.0)
    tau = model.line.clutch_time_constant_s
    f = _grid(model)
    z = np.exp(2j * np.pi * f * model.dt_s)
    P = _plant_response(model, _MEASURED[Controller(controller)], f)
    unit = PIGains(1.0, 1.0 / tau)
    C1 = _pi_response(unit, z, model.dt_s)

    def ok(kp: float) -> bool:
        if _phase_margin(kp * C1 * P, f)[0] < phase_margin_deg:
            return False
        return _spectral_radius(model, controller, unit.scaled(kp * gain_margin_factor)) < 1.0

    grid = np.logspace(-4.0, 4.0, 81)
    if not ok(grid[0]):
        raise SolverError(
            f"no PI gain keeps a {phase_margin_deg:g} deg phase margin and a"
            f" {gain_margin_dB:g} dB gain margin for {controller}"
        )
    first_bad = next((i for i, k in enumerate(grid) if not ok(k)), None)
    if first_bad is None:
        kp = float(grid[-1])
    else:
        lo, hi = float(grid[first_bad - 1]), float(grid[first_bad])
        while hi - lo > 1e-9 * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        kp = lo
    gains = unit.scaled(kp)
    rule = (
        f"ki = kp/tau (tau = {tau * 1e3:g} ms, PI zero on the clutch lag); kp the largest with"
        f" phase margin >= {phase_margin_deg:g} deg and gain margin >= {gain_margin_dB:g} dB"
        f" (discrete loop, {model.line.controller_rate_Hz:g} Hz)"
    )
    return TunedPI(Controller(controller), gains, loop_margins(model, controller, gains), rule)


def closed_loop(model: LineModel, controller: Controller, gains: PIGains | None = None) -> StateSpace:
    """Discrete closed loop without current limits.

    State ``(plant states, integrator s_{k-1})`` (no integrator for OPEN_LOOP); inputs
    ``(F_ref [N], x_env [m], v_env [m/s])``; outputs: every :class:`Signal` of the plant
    (the clutch command ``F_cmd`` acts through the plant's states only).
    """
    controller = Controller(controller)
    ss = model.discrete()
    Ad, Bd, C, D = ss.A, ss.B, ss.C, ss.D
    dt = ss.dt_s
    n = Ad.shape[0]
    bu = Bd[:, Input.CLUTCH_FORCE_COMMAND]
    Bw = Bd[:, [Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]]
    Dw = D[:, [Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]]
    if controller is Controller.OPEN_LOOP:
        g1 = 1.0 / model.dc_gain(Signal.LOAD_CELL_FORCE)
        B = np.column_stack([bu * g1, Bw])
        return StateSpace(Ad, B, C, np.column_stack([np.zeros(C.shape[0]), Dw]), ss.states, ss.inputs, ss.outputs, dt)
    if gains is None:
        raise InputError(f"controller {controller} needs gains (PIGains or tune_pi(...).gains)")
    measured = _MEASURED[controller]
    cm, dm = ss.output_row(measured)
    dmw = dm[[Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]]
    r_gain = 1.0 if controller is Controller.FORCE_PI else model.slave_area_m2 * pressure_reference_gain(model)
    K = gains.kp + gains.ki_per_s * dt  # F_cmd = K e + ki s_{k-1}
    if gains.ki_per_s == 0.0:  # proportional only: no integrator state
        A = Ad - K * np.outer(bu, cm)
        B = np.column_stack([K * bu * r_gain, Bw - K * np.outer(bu, dmw)])
        return StateSpace(A, B, C, np.column_stack([np.zeros(C.shape[0]), Dw]), ss.states, ss.inputs, ss.outputs, dt)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Ad - K * np.outer(bu, cm)
    A[:n, n] = bu * gains.ki_per_s
    A[n, :n] = -dt * cm
    A[n, n] = 1.0
    B = np.zeros((n + 1, 3))
    B[:n, 0] = K * bu * r_gain
    B[:n, 1:] = Bw - K * np.outer(bu, dmw)
    B[n, 0] = dt * r_gain
    B[n, 1:] = -dt * dmw
    Cc = np.column_stack([C, np.zeros(C.shape[0])])
    Dc = np.column_stack([np.zeros(C.shape[0]), Dw])
    return StateSpace(A, B, Cc, Dc, (*ss.states, "s_prev"), ss.inputs, ss.outputs, dt)


def _spectral_radius(model: LineModel, controller: Controller, gains: PIGains) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop(model, controller, gains).A))))


def max_stable_gain(model: LineModel, controller: Controller, gains: PIGains, limit: float = 1e6) -> float:
    """Smallest factor ``g`` on ``gains`` at which the discrete closed loop becomes unstable.

    A root-locus scan of the closed-loop eigenvalues over ``g`` in ``(0, limit]`` (log grid,
    then bisection of the first crossing of the unit circle). ``inf`` if stable throughout.
    With ``gains = PIGains(1, 0)`` this is the largest stable proportional gain [N/N].
    """
    _check_pi(controller)
    grid = np.logspace(-4.0, math.log10(limit), 241)
    prev = grid[0]
    if _spectral_radius(model, controller, gains.scaled(prev)) >= 1.0:
        return float(prev)
    for g in grid[1:]:
        if _spectral_radius(model, controller, gains.scaled(g)) >= 1.0:
            return float(
                optimize.brentq(
                    lambda x: _spectral_radius(model, controller, gains.scaled(x)) - 1.0,
                    prev,
                    g,
                    xtol=1e-12,
                    rtol=1e-10,
                )
            )
        prev = g
    return math.inf


def continuous_max_stable_gain(model: LineModel, controller: Controller, limit: float = 1e6) -> float:
    """Largest stable proportional gain [N/N] of the continuous-time loop (no sampling).

    Root locus of ``A - g b c`` (the paper's Fig. 7): the smallest ``g`` in ``(0, limit]`` at
    which an eigenvalue reaches the imaginary axis; ``inf`` if none does.
    """
    measured = _check_pi(controller)
    ss = model.state_space()
    b = ss.B[:, Input.CLUTCH_FORCE_COMMAND]
    c, _ = ss.output_row(measured)

    def abscissa(g: float) -> float:
        return float(np.max(np.linalg.eigvals(ss.A - g * np.outer(b, c)).real))

    grid = np.logspace(-4.0, math.log10(limit), 241)
    if abscissa(grid[0]) >= 0.0:
        return float(grid[0])
    for lo, hi in zip(grid[:-1], grid[1:], strict=True):
        if abscissa(hi) >= 0.0:
            return float(optimize.brentq(abscissa, lo, hi, xtol=1e-12, rtol=1e-10))
    return math.inf


def closed_loop_bandwidth(model: LineModel, controller: Controller, gains: PIGains | None = None) -> float:
    """-3 dB frequency [Hz] of the load-cell force per force reference (discrete closed loop)."""
    cl = closed_loop(model, controller, gains)
    c, _ = cl.output_row(Signal.LOAD_CELL_FORCE)
    b = cl.B[:, 0]
    f = _grid(model)
    z = np.exp(2j * np.pi * f * cl.dt_s)
    n = cl.A.shape[0]
    x = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - cl.A[None], np.broadcast_to(b, (f.size, n))[..., None])
    H = x[..., 0] @ c
    h0 = float(np.real(c @ np.linalg.solve(np.eye(n) - cl.A, b)))
    below = np.nonzero(np.abs(H) / abs(h0) < 10 ** (-3.0 / 20.0))[0]
    return float(f[below[0]]) if below.size else math.inf


@dataclass(frozen=True)
class Simulation:
    """Time series of one closed-loop (or open-loop) run, sampled at the controller rate.

    All arrays are read-only, shape (N,). Sample ``k`` is at ``t_s[k] = k dt``; the command
    computed at sample ``k`` acts on ``[t_k, t_k+1)``.

    Attributes:
        controller: which controller ran.
        gains: PI gains used (``None`` for OPEN_LOOP).
        t_s: time [s].
        force_ref_N: reference force [N].
        load_cell_force_N: force read by the load cell [N].
        k2_force_N: force the output applies to the load, ``k2 (x2 - x3)`` [N].
        master_pressure_Pa: line pressure near the master cylinder [Pa].
        clutch_force_N: clutch force after the magnetic lag, reflected to the output [N].
        clutch_force_command_N: commanded clutch force (after the current limits) [N].
        clutch_current_A: commanded clutch current [A].
        output_displacement_m: output position ``x3`` [m].
        env_displacement_m: prescribed far end of the load [m].
        saturated: ``True`` where the current command was limited.

    """

    controller: Controller
    gains: PIGains | None
    t_s: np.ndarray = field(repr=False)
    force_ref_N: np.ndarray = field(repr=False)
    load_cell_force_N: np.ndarray = field(repr=False)
    k2_force_N: np.ndarray = field(repr=False)
    master_pressure_Pa: np.ndarray = field(repr=False)
    clutch_force_N: np.ndarray = field(repr=False)
    clutch_force_command_N: np.ndarray = field(repr=False)
    clutch_current_A: np.ndarray = field(repr=False)
    output_displacement_m: np.ndarray = field(repr=False)
    env_displacement_m: np.ndarray = field(repr=False)
    saturated: np.ndarray = field(repr=False)

    @property
    def force_error_N(self) -> np.ndarray:
        """``force_ref_N - load_cell_force_N`` [N]."""
        return self.force_ref_N - self.load_cell_force_N


def _series(name: str, value, n: int | None) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim != 1 or (n is not None and a.size != n):
        want = "a 1-D array" if n is None else f"a 1-D array of {n} samples (one per force_ref_N sample)"
        raise InputError(f"{name} must be {want}, got shape {a.shape}")
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be non-empty and finite")
    return a


def simulate(
    model: LineModel,
    controller: Controller,
    force_ref_N: np.ndarray,
    *,
    gains: PIGains | None = None,
    env_displacement_m: np.ndarray | None = None,
    env_velocity_m_s: np.ndarray | None = None,
    limit_current: bool = True,
) -> Simulation:
    """Simulate a force controller on a line and load, sample by sample at ``model.dt_s``.

    Args:
        model: the line and its load (``model.load=None``: blocked output, whose wall is then
            at ``x_env``). Sample time: ``model.dt_s`` (1/1.5 kHz by default).
        controller: OPEN_LOOP, FORCE_PI or PRESSURE_PI.
        force_ref_N: reference force at the load cell [N], one value per sample, shape (N,).
        gains: PI gains; ``None`` tunes them with :func:`tune_pi` on ``model``. Ignored for
            OPEN_LOOP.
        env_displacement_m: displacement of the environment side of the load (far end of
            the load spring and damper, or the wall of a blocked output) relative to the arm's
            base [m], shape (N,), e.g. the wearer's motion moving the wall relative to the
            arm's base; positive in the direction the line drives the output (the wall
            retreating: it unloads the load spring), negative for a wall approaching the arm
            (it loads the spring and raises the force). ``None``: 0.
        env_velocity_m_s: its velocity [m/s], shape (N,); ``None``: the central difference
            of ``env_displacement_m``.
        limit_current: limit the clutch current to ``[0, clutch_current_max_A]`` (an MR
            clutch only pulls), with conditional integration; ``False`` for the linear loop.

    The run starts at the static equilibrium for ``force_ref_N[0]`` and the first
    environment sample (integrator preset so the command holds it).

    Returns:
        :class:`Simulation` with the load-cell force, master pressure, clutch force and
        current, output displacement, each (N,).

    Raises:
        InputError: arrays of the wrong shape or not finite; a compliant load with
            ``k3_N_m = 0`` (no static equilibrium to start from).

    """
    controller = Controller(controller)
    r = _series("force_ref_N", force_ref_N, None)
    n_samples = r.size
    dt = model.dt_s
    xe = (
        np.zeros(n_samples)
        if env_displacement_m is None
        else _series("env_displacement_m", env_displacement_m, n_samples)
    )
    if env_velocity_m_s is None:
        ve = np.gradient(xe, dt) if n_samples > 1 else np.zeros(1)
    else:
        ve = _series("env_velocity_m_s", env_velocity_m_s, n_samples)
    if controller is not Controller.OPEN_LOOP and gains is None:
        gains = tune_pi(model, controller).gains
    if controller is Controller.OPEN_LOOP:
        gains = None

    cont = model.state_space()
    ss = model.discrete()
    Ad, Bd = ss.A, ss.B
    bu = Bd[:, Input.CLUTCH_FORCE_COMMAND]
    Bw = Bd[:, [Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]]
    lc_gain = model.dc_gain(Signal.LOAD_CELL_FORCE)
    g1 = 1.0 / lc_gain
    pressure_ref = model.slave_area_m2 * pressure_reference_gain(model)
    ki_ = model.current_gain_N_per_A
    u_max = model.hydraulics.clutch_current_max_A * ki_ if limit_current else math.inf
    u_min = 0.0 if limit_current else -math.inf

    # static equilibrium at the first sample
    u0 = np.array([r[0] * g1, xe[0], ve[0]])
    try:
        x = -np.linalg.solve(cont.A, cont.B @ u0)
    except np.linalg.LinAlgError:
        raise InputError("the load has k3_N_m = 0: no static equilibrium to start the simulation from") from None
    integ = 0.0
    if gains is not None and gains.ki_per_s > 0.0:
        integ = r[0] * g1 / gains.ki_per_s  # s_{-1}
    if controller is not Controller.OPEN_LOOP:
        cm, dm = ss.output_row(_MEASURED[controller])
        rg = 1.0 if controller is Controller.FORCE_PI else pressure_ref

    W = np.column_stack([xe, ve])  # environment inputs, (N, 2)
    drive = W @ Bw.T  # their effect on the next state, (N, n)
    if controller is not Controller.OPEN_LOOP:
        meas_ff = W @ dm[[Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]]
    X = np.empty((n_samples, x.size))
    cmd = np.empty(n_samples)
    sat = np.zeros(n_samples, dtype=bool)
    for k in range(n_samples):
        X[k] = x
        if controller is Controller.OPEN_LOOP:
            u = g1 * r[k]
        else:
            e = rg * r[k] - (cm @ x + meas_ff[k])
            s_new = integ + e * dt
            u = gains.kp * e + gains.ki_per_s * s_new
            pushing = (u > u_max and e > 0.0) or (u < u_min and e < 0.0)
            if pushing:  # conditional integration: hold the integrator while limited
                u = gains.kp * e + gains.ki_per_s * integ
            else:
                integ = s_new
        if u > u_max or u < u_min:
            sat[k] = True
            u = min(max(u, u_min), u_max)
        cmd[k] = u
        x = Ad @ x + bu * u + drive[k]
    Y = X @ ss.C.T + np.column_stack([cmd, xe, ve]) @ ss.D.T
    out = {sig: Y[:, i] for i, sig in enumerate(ss.outputs)}

    def ro(a: np.ndarray) -> np.ndarray:
        a = np.array(a, dtype=float)
        a.setflags(write=False)
        return a

    sat.setflags(write=False)
    return Simulation(
        controller=controller,
        gains=gains,
        t_s=ro(np.arange(n_samples) * dt),
        force_ref_N=ro(r),
        load_cell_force_N=ro(out[Signal.LOAD_CELL_FORCE]),
        k2_force_N=ro(out[Signal.K2_FORCE]),
        master_pressure_Pa=ro(out[Signal.MASTER_PRESSURE]),
        clutch_force_N=ro(out[Signal.CLUTCH_FORCE]),
        clutch_force_command_N=ro(cmd),
        clutch_current_A=ro(cmd / ki_),
        output_displacement_m=ro(out[Signal.OUTPUT_DISPLACEMENT]),
        env_displacement_m=ro(xe),
        saturated=sat,
    )


@dataclass(frozen=True)
class ExperimentReference:
    """The paper's tracking experiment (Section IV-C): step 50 -> 250 N, then a log chirp.

    Assumptions (durations and chirp start are not in the paper): step at 0.1 s, 0.9 s hold,
    then ``250 + 100 sin(phase)`` N sweeping logarithmically 0.1 -> 6 Hz over 5 s.
    """

    t_s: np.ndarray
    force_ref_N: np.ndarray
    step_time_s: float
    chirp_start_s: float
    low_N: float
    high_N: float


def paper_experiment_reference(
    dt_s: float,
    *,
    low_N: float = 50.0,
    high_N: float = 250.0,
    amplitude_N: float = 100.0,
    step_time_s: float = 0.1,
    hold_s: float = 0.9,
    chirp_duration_s: float = 5.0,
    f0_Hz: float = 0.1,
    f1_Hz: float = 6.0,
) -> ExperimentReference:
    """Build the reference force of the paper's experiment, sampled every ``dt_s`` [s]."""
    for name, v in (("dt_s", dt_s), ("hold_s", hold_s), ("chirp_duration_s", chirp_duration_s), ("f0_Hz", f0_Hz)):
        if not (math.isfinite(v) and v > 0.0):
            raise InputError(f"{name} = {v!r} must be positive and finite")
    if not f1_Hz > f0_Hz:
        raise InputError(f"f1_Hz = {f1_Hz!r} must exceed f0_Hz = {f0_Hz!r}")
    chirp_start = step_time_s + hold_s
    t = np.arange(0.0, chirp_start + chirp_duration_s, dt_s)
    F = np.where(t < step_time_s, low_N, high_N).astype(float)
    tc = t[t >= chirp_start] - chirp_start
    F[t >= chirp_start] = high_N + amplitude_N * sps.chirp(
        tc, f0_Hz, chirp_duration_s, f1_Hz, method="logarithmic", phi=-90.0
    )
    for a in (t, F):
        a.setflags(write=False)
    return ExperimentReference(t, F, step_time_s, chirp_start, low_N, high_N)


def rise_time_s(t_s: np.ndarray, y: np.ndarray, step_time_s: float, low: float, high: float) -> float:
    """10-90 % rise time [s] of ``y`` after a step from ``low`` to ``high`` at ``step_time_s``.

    Crossing times are interpolated linearly between samples. ``nan`` if 90 % is never reached.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    after = t >= step_time_s

    def crossing(level: float) -> float:
        idx = np.nonzero(after & (y >= level))[0]
        if idx.size == 0:
            return math.nan
        i = int(idx[0])
        if i == 0 or not after[i - 1]:
            return float(t[i])
        w = (level - y[i - 1]) / (y[i] - y[i - 1])
        return float(t[i - 1] + w * (t[i] - t[i - 1]))

    span = high - low
    return crossing(low + 0.9 * span) - crossing(low + 0.1 * span)
