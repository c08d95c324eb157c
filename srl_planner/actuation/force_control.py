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

Tuning (:mod:`~srl_planner.actuation.pi_tuning`, re-exported here): ``kp`` and ``ki`` both
free, chosen by an optimisation over the paper's step + chirp reference with the current limits
in the simulation, subject to a gain margin of at least 6 dB on the tuned loop. Margins come
from python-control (``control.stability_margins``) on the discrete loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.controllers import Controller
from ..core.errors import InputError
from .line_model import Input, LineModel, Signal, StateSpace, modal_run

MEASURED_SIGNAL = {Controller.FORCE_PI: Signal.LOAD_CELL_FORCE, Controller.PRESSURE_PI: Signal.MASTER_FORCE}
"""The signal each PI loop feeds back (the pressure loop in newton-equivalent ``P A_slave``)."""
_MEASURED = MEASURED_SIGNAL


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


def measured_signal(controller: Controller) -> Signal:
    """The signal a PI loop feeds back; ``InputError`` for the open loop (it has none)."""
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


def pi_system(gains: PIGains, dt_s: float):
    """The discrete PI as a python-control transfer function, ``C(z) = kp + ki dt z/(z - 1)``."""
    import control

    return control.tf([gains.kp + gains.ki_per_s * dt_s, -gains.kp], [1.0, -1.0], dt_s)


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


def _linear_run(model, controller, gains, r, W, x_plant, integ, rows) -> tuple[np.ndarray, np.ndarray, object]:
    """Outputs ``rows @ x`` (N, p), clutch commands (N,) and integrator ``s_{k-1}`` (N,) of the unlimited loop.

    ``rows`` act on the plant states; without an integrator, ``integ`` is returned as it came.

    By :func:`modal_run`, which forms only the rows asked for (and the measured signal and the integrator).
    """
    cl = closed_loop(model, controller, gains)
    n, m, p = x_plant.size, cl.A.shape[0], rows.shape[0]
    x0 = x_plant if m == n else np.r_[x_plant, integ]
    U = np.column_stack([r, W])
    if controller is Controller.OPEN_LOOP:
        R = np.zeros((p, m))
        R[:, :n] = rows
        return modal_run(cl.A, cl.B, U, x0, R), r / model.dc_gain(Signal.LOAD_CELL_FORCE), integ
    ss = model.discrete()
    cm, dm = ss.output_row(_MEASURED[controller])
    R = np.zeros((p + 2, m))
    R[:p, :n], R[p, :n] = rows, cm
    if m > n:
        R[p + 1, n] = 1.0  # the integrator s_{k-1}
    Y = modal_run(cl.A, cl.B, U, x0, R)
    rg = 1.0 if controller is Controller.FORCE_PI else model.slave_area_m2 * pressure_reference_gain(model)
    error = rg * r - (Y[:, p] + W @ dm[[Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]])
    s_prev = Y[:, p + 1] if m > n else 0.0
    return (
        Y[:, :p],
        (gains.kp + gains.ki_per_s * ss.dt_s) * error + gains.ki_per_s * s_prev,
        (s_prev if m > n else integ),
    )


def simulate_signals(
    model: LineModel,
    controller: Controller,
    force_ref_N: np.ndarray,
    *,
    gains: PIGains | None = None,
    env_displacement_m: np.ndarray | None = None,
    env_velocity_m_s: np.ndarray | None = None,
    limit_current: bool = True,
    signals: tuple[Signal, ...] | None = None,
) -> tuple[dict, np.ndarray, np.ndarray, PIGains | None]:
    """Simulate a force controller on a line and load, sample by sample at ``model.dt_s``.

    Returns ``(outputs, command, saturated, gains)``: the named outputs (``signals``, default
    every :class:`Signal`) [SI], the clutch force commands [N] and where the current was
    limited, each (N,), and the gains used. :func:`simulate` wraps them in a :class:`Simulation`;
    the tuner asks for the load-cell force alone (the linear run then forms only that row).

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
        signals: the outputs to form; ``None``: every :class:`Signal`.

    The run starts at the static equilibrium for ``force_ref_N[0]`` and the first
    environment sample (integrator preset so the command holds it).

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
        from .pi_tuning import tune_pi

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
    newton_per_A = model.current_gain_N_per_A
    u_max = model.hydraulics.clutch_current_max_A * newton_per_A if limit_current else math.inf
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
    wanted = tuple(ss.outputs) if signals is None else tuple(Signal(sig) for sig in signals)
    C_rows = np.array([ss.C[ss.outputs.index(sig)] for sig in wanted])
    D_rows = np.array([ss.D[ss.outputs.index(sig)] for sig in wanted])
    Y, cmd, _ = _linear_run(model, controller, gains, r, W, x, integ, C_rows)
    sat = np.zeros(n_samples, dtype=bool)
    outside = np.flatnonzero(~((cmd >= u_min) & (cmd <= u_max)))  # NaN (a diverging linear run) counts
    linear = outside.size == 0  # the limits never act: the loop is linear
    first = n_samples if linear else int(outside[0])  # up to here the limited loop is the linear one
    if not linear:  # from the first limited sample on, sample by sample with the limits
        if first > 0:
            X0, _, s_prev = _linear_run(
                model, controller, gains, r[: first + 1], W[: first + 1], x, integ, np.eye(x.size)
            )
            x = X0[first]
            integ = float(s_prev[first]) if isinstance(s_prev, np.ndarray) else integ
        drive = W @ Bw.T  # the environment's effect on the next state, (N, n)
        if controller is not Controller.OPEN_LOOP:
            meas_ff = W @ dm[[Input.ENV_DISPLACEMENT, Input.ENV_VELOCITY]]
        X = np.empty((n_samples, x.size))
    for k in range(first, n_samples):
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
    if not linear:
        Y[first:] = X[first:] @ C_rows.T
    Y = Y + np.column_stack([cmd, xe, ve]) @ D_rows.T
    return {sig: Y[:, i] for i, sig in enumerate(wanted)}, cmd, sat, gains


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
    """Simulate a force controller on a line and load (:func:`simulate_signals`, same arguments).

    Returns a :class:`Simulation`: load-cell force, master pressure, clutch force and current, output, each (N,).
    """
    controller = Controller(controller)
    options = {"gains": gains, "env_displacement_m": env_displacement_m, "env_velocity_m_s": env_velocity_m_s}
    out, cmd, sat, gains = simulate_signals(model, controller, force_ref_N, limit_current=limit_current, **options)
    r = np.asarray(force_ref_N, dtype=float)
    xe = np.zeros(r.size) if env_displacement_m is None else np.asarray(env_displacement_m, dtype=float)

    def ro(a: np.ndarray) -> np.ndarray:
        a = np.array(a, dtype=float)
        a.setflags(write=False)
        return a

    sat.setflags(write=False)
    return Simulation(
        controller=controller,
        gains=gains,
        t_s=ro(np.arange(r.size) * model.dt_s),
        force_ref_N=ro(r),
        load_cell_force_N=ro(out[Signal.LOAD_CELL_FORCE]),
        k2_force_N=ro(out[Signal.K2_FORCE]),
        master_pressure_Pa=ro(out[Signal.MASTER_PRESSURE]),
        clutch_force_N=ro(out[Signal.CLUTCH_FORCE]),
        clutch_force_command_N=ro(cmd),
        clutch_current_A=ro(cmd / model.current_gain_N_per_A),
        output_displacement_m=ro(out[Signal.OUTPUT_DISPLACEMENT]),
        env_displacement_m=ro(xe),
        saturated=sat,
    )
