"""Force tracking under the wearer's motion: the contact force the arm really delivers.

During the contact phases of a planned :class:`~srl_planner.planning.trajectory.Trajectory`
each joint's driving line is simulated with the Table 1 dynamics
(:class:`~srl_planner.actuation.line_model.LineModel`) and the chosen controller
(:func:`~srl_planner.actuation.force_control.simulate`) at 1.5 kHz.

**Reflection through the joint pulley.** Joint ``i`` turns by ``dq_i = dx3_i / r_i`` when its
slave cylinder moves by ``dx3_i`` (``r_i`` the joint pulley radius, 21.9 / 14.0 mm), and the
end-effector moves along the wall normal ``n`` by ``a_i dq_i`` with the lever
``a_i = (J(q)^T n)_i`` [m/rad]. So one metre of line output moves the contact by
``g_i = |a_i| / r_i`` metres, and the contact (wall and pad) impedance
``Z_c = m_c s² + b_c s + k_c`` along ``n`` is seen by the line as::

    k3_i = k_c g_i²,   b3_i = b_c g_i²,   m3_i = m_c g_i² + M_ii(q) / r_i²

(``M_ii`` the arm's joint-space inertia: the link moves with the output, on the line side
of the end-effector load cell, so the load cell reads the contact's spring, damper and pad
mass force: ``mass_before_load_cell_kg = M_ii / r_i²``). A line force
``F_i`` gives the contact force ``F_i / g_i``; a wall displacement ``d`` toward the wearer
along ``n`` (relative to the mount) is ``x_env,i = -d / g_i`` at the line output. The
antagonist of the pair that pulls the contact into the wall is simulated (``|a_i|``).

**One joint at a time.** Each joint's loop is simulated with the other joint held
still (its line taken as rigid), the classical decentralised analysis. That makes the
contact look stiffer than with both joints yielding, so the force deviations it predicts
are an upper estimate; the joint with the larger RMS error is reported.

**Contact impedance** (assumption): the paper's compliant test load ``[test_load]``
(m3 = 1.87 kg, k3 = 12 000 N/m, b3 = 20 N·s/m), which the paper takes to represent the
human and environment impedance (Section III-B).

**Disturbances.** The wearer's pelvis motion ``trajectory.mount_offset`` moves the mount;
its forward component moves the wall relative to the mount (the up component slides
along the wall and is not a normal-force disturbance). The links' pseudo-force from the
mount's acceleration is left out (1.6 kg x 0.1 m/s² = 0.16 N for the 1 cm, 0.5 Hz sway).
Optional drilling (:class:`DrillingVibration`): a sinusoidal wall-normal displacement
during ``hold`` phases, as a hammer drill shakes the panel.

The contact is bilateral in this linear model (a transient may pull on the wall).
The configuration of each contact segment is the one at its peak force (the arm hardly
moves while in contact); the plan's knots are interpolated linearly onto the 1.5 kHz grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .actuation.force_control import Controller, PIGains, simulate, tune_pi
from .actuation.line_model import LineModel, LoadImpedance
from .errors import InputError
from .model.arm import JOINT_NAMES, Arm
from .params import SrlParams

__all__ = [
    "DrillingVibration",
    "ContactImpedance",
    "JointLine",
    "TrackingResult",
    "TrackingReport",
    "CONTACT_PHASES",
    "joint_lines",
    "track_contact_force",
    "tracking_report",
    "hold_trajectory",
]

CONTACT_PHASES = ("press", "hold", "stroke")
WALL_NORMAL = np.array([1.0, 0.0])  # the arm pushes along +forward
STABILITY_GROWTH = 3.0  # RMS error of the last quarter over the second quarter that marks divergence
STABILITY_BAND_N = 1e3  # [N] a deviation this large is a diverging loop whatever its shape
LIMIT_CYCLE_SATURATION = 0.05  # share of saturated samples in the second half that marks a limit cycle
SETTLE_S = 1.0  # [s] start of each hold phase left out of the band (the press transient rings ~1 s)


@dataclass(frozen=True)
class DrillingVibration:
    """Wall-normal vibration of the panel while the wearer drills (assumption).

    Defaults: a hammer drill's blow rate is a few tens of hertz; 40 Hz and a 0.2 mm
    amplitude of the panel surface (a few tenths of a millimetre) are assumed.
    """

    amplitude_m: float = 2e-4
    frequency_Hz: float = 40.0

    def __post_init__(self) -> None:
        for name, value in (("amplitude_m", self.amplitude_m), ("frequency_Hz", self.frequency_Hz)):
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"drilling.{name} = {value!r} must be finite and >= 0")

    def displacement(self, t_s: np.ndarray) -> np.ndarray:
        """Wall-normal displacement [m] at ``t_s`` [s]."""
        return self.amplitude_m * np.sin(2.0 * math.pi * self.frequency_Hz * np.asarray(t_s))


@dataclass(frozen=True)
class ContactImpedance:
    """Impedance of the wall + pad along the wall normal [kg, N·s/m, N/m]."""

    m_kg: float
    b_Ns_m: float
    k_N_m: float

    @classmethod
    def from_params(cls, params: SrlParams) -> ContactImpedance:
        """Use the paper's compliant test load ``[test_load]``."""
        t = params.test_load
        return cls(m_kg=t.m3_kg, b_Ns_m=t.b3_Ns_m, k_N_m=t.k3_N_m)


@dataclass(frozen=True)
class JointLine:
    """One joint's line with the contact reflected onto its output.

    Attributes:
        joint: ``"shoulder"`` or ``"elbow"``.
        lever_m: ``|a_i|``, contact-normal motion per radian of the joint [m/rad].
        pulley_radius_m: joint pulley radius ``r_i`` [m].
        ratio: ``g_i = |a_i| / r_i``, contact motion per metre of line output.
        model: the line with the reflected load.

    """

    joint: str
    lever_m: float
    pulley_radius_m: float
    ratio: float
    model: LineModel


def joint_lines(
    arm: Arm, q, *, params: SrlParams | None = None, contact: ContactImpedance | None = None, min_lever_m: float = 1e-3
) -> tuple[JointLine, ...]:
    """Build the joint lines with the contact reflected at configuration ``q`` (module docstring).

    Joints whose lever on the wall normal is below ``min_lever_m`` [m/rad] cannot push
    on the wall and are left out.
    """
    params = params or arm.params
    contact = contact or ContactImpedance.from_params(params)
    q = arm.check_configuration(q)
    J = arm.jacobian(q)
    M = pin.crba(arm.model, arm.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    base = LineModel.from_params(params)
    out = []
    for i, name in enumerate(JOINT_NAMES):
        lever = abs(float(WALL_NORMAL @ J[:, i]))
        if lever < min_lever_m:
            continue
        r = params.joint_pulley_radius_m[i]
        g = lever / r
        link_mass = M[i, i] / r**2  # the link: on the line side of the end-effector load cell
        load = LoadImpedance(
            m3_kg=contact.m_kg * g * g + link_mass,
            b3_Ns_m=contact.b_Ns_m * g * g,
            k3_N_m=contact.k_N_m * g * g,
            mass_before_load_cell_kg=link_mass,
        )
        out.append(JointLine(joint=name, lever_m=lever, pulley_radius_m=r, ratio=g, model=base.with_load(load)))
    if not out:
        raise InputError(f"no joint can push along the wall normal at q = {np.degrees(q).round(2).tolist()} deg")
    return tuple(out)


@dataclass(frozen=True)
class TrackingResult:
    """Contact force delivered under one controller.

    Attributes:
        controller: the controller.
        joint: the joint line whose loop is reported (larger RMS error).
        gains: PI gains used (``None`` for open loop).
        t_s: (N,) time [s] on the 1.5 kHz grid of the contact samples.
        force_ref_N: (N,) normal force reference [N].
        force_N: (N,) normal force delivered (the load-cell force reflected to the contact) [N].
        in_hold: (N,) samples inside ``hold`` phases, :data:`SETTLE_S` after each hold starts:
            where the band is measured (all contact samples if there are none).
        band_N: (min, max) deviation ``force - reference`` over the measured samples [N].
        rms_error_N: RMS of that deviation [N].
        transient_band_N: (min, max) deviation over every contact sample, press included [N].
        stable: the simulated loop does not diverge (criterion in :func:`track_contact_force`).
        saturated_fraction: share of samples with the clutch current at a limit.

    """

    controller: Controller
    joint: str
    gains: PIGains | None
    t_s: np.ndarray
    force_ref_N: np.ndarray
    force_N: np.ndarray
    in_hold: np.ndarray
    band_N: tuple[float, float]
    rms_error_N: float
    transient_band_N: tuple[float, float]
    stable: bool
    saturated_fraction: float

    def to_json(self) -> dict:
        """Return ``{"controller", "joint", "band_N", "rms_error_N", "stable", ...}``."""
        return {
            "controller": self.controller.value,
            "joint": self.joint,
            "band_N": [float(self.band_N[0]), float(self.band_N[1])],
            "rms_error_N": float(self.rms_error_N),
            "transient_band_N": [float(self.transient_band_N[0]), float(self.transient_band_N[1])],
            "stable": bool(self.stable),
            "saturated_fraction": float(self.saturated_fraction),
            "gains": None if self.gains is None else {"kp": self.gains.kp, "ki_per_s": self.gains.ki_per_s},
        }


@dataclass(frozen=True)
class TrackingReport:
    """Tracking under each controller, plus the disturbances that were applied."""

    results: tuple[TrackingResult, ...]
    drilling: DrillingVibration | None
    selected: Controller | None = None

    def result(self, controller: Controller) -> TrackingResult:
        """Return the result of one controller."""
        for r in self.results:
            if r.controller is Controller(controller):
                return r
        raise InputError(
            f"controller {controller} was not simulated; have {[r.controller.value for r in self.results]}"
        )

    def to_json(self) -> dict:
        """JSON-ready dict for ``"tracking": {...}``."""
        return {
            "selected": None if self.selected is None else self.selected.value,
            "drilling": None
            if self.drilling is None
            else {"amplitude_m": self.drilling.amplitude_m, "frequency_Hz": self.drilling.frequency_Hz},
            "controllers": {r.controller.value: r.to_json() for r in self.results},
        }

    def plot(self, path: str | Path) -> Path:
        """Figure: delivered force vs reference for each controller."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        path = Path(path)
        fig, axes = plt.subplots(len(self.results), 1, figsize=(9, 2.6 * len(self.results)), sharex=True, squeeze=False)
        for ax, r in zip(axes[:, 0], self.results, strict=True):
            ax.plot(r.t_s, r.force_ref_N, "k--", lw=1.0, label="reference")
            ax.plot(r.t_s, r.force_N, lw=0.8, label=f"delivered ({r.joint} loop)")
            lo, hi = r.band_N
            ax.set_title(
                f"{r.controller.value}: band {lo:+.2f} / {hi:+.2f} N, RMS {r.rms_error_N:.2f} N"
                + ("" if r.stable else "  UNSTABLE"),
                fontsize=9,
            )
            ax.set_ylabel("normal force [N]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="lower right")
        axes[-1, 0].set_xlabel("time [s]")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


def _contact_grid(trajectory, dt: float):
    phase = np.asarray(trajectory.phase).astype(str)
    in_contact = np.isin(phase, CONTACT_PHASES)
    if not np.any(in_contact):
        raise InputError(f"the trajectory has no contact phase ({', '.join(CONTACT_PHASES)})")
    idx = np.nonzero(in_contact)[0]
    t0, t1 = float(trajectory.t[idx[0]]), float(trajectory.t[idx[-1]])
    t = np.arange(t0, t1 + 0.5 * dt, dt)
    knot = np.clip(np.searchsorted(trajectory.t, t, side="right") - 1, 0, len(trajectory) - 1)
    hold = phase[knot] == "hold"
    started = np.maximum.accumulate(np.where(hold & ~np.r_[False, hold[:-1]], t, -np.inf))
    settled = hold & (t >= started + SETTLE_S)
    force = np.interp(t, trajectory.t, trajectory.force_on_env @ WALL_NORMAL)
    wall = np.interp(t, trajectory.t, trajectory.mount_offset @ WALL_NORMAL)  # mount forward = wall toward us
    k_peak = idx[int(np.argmax(trajectory.force_on_env[idx] @ WALL_NORMAL))]
    return t, force, wall, hold, settled, np.array(trajectory.q[k_peak])


def _diverges(error: np.ndarray, saturated: np.ndarray) -> bool:
    if not np.all(np.isfinite(error)) or np.max(np.abs(error)) > STABILITY_BAND_N:
        return True
    n = error.size
    if n >= 8 and np.mean(saturated[n // 2 :]) > LIMIT_CYCLE_SATURATION:
        return True
    if n < 8:
        return False
    second = np.sqrt(np.mean(error[n // 4 : n // 2] ** 2))
    last = np.sqrt(np.mean(error[3 * n // 4 :] ** 2))
    return bool(last > STABILITY_GROWTH * max(second, 1e-6))


def track_contact_force(
    arm: Arm,
    trajectory,
    controller: Controller,
    *,
    params: SrlParams | None = None,
    contact: ContactImpedance | None = None,
    drilling: DrillingVibration | None = None,
    gains: dict[str, PIGains] | None = None,
    wearer_motion: bool = True,
    limit_current: bool = True,
) -> TrackingResult:
    """Simulate the contact force of the contact phases of ``trajectory`` under ``controller``.

    Args:
        arm: the arm (pulley radii and line parameters from ``params`` or ``arm.params``).
        trajectory: a planned :class:`Trajectory` with ``press``/``hold``/``stroke`` phases.
        controller: OPEN_LOOP, FORCE_PI or PRESSURE_PI.
        params: design parameters (default: ``arm.params``).
        contact: the wall + pad impedance (default: ``[test_load]``).
        drilling: vibration added during ``hold`` phases, or ``None``.
        gains: PI gains per joint name; default: :func:`tune_pi` on each reflected line.
        wearer_motion: apply ``trajectory.mount_offset`` as a disturbance.
        limit_current: clutch current limited to ``[0, I_max]`` (hardware); ``False``: linear loop.

    Divergence criterion: a non-finite or > 1 kN deviation, the RMS error of the last
    quarter of the run more than 3 times that of the second quarter, or the clutch current
    at a limit in more than 5 % of the second half (a diverging loop caught in a limit cycle).

    """
    params = params or arm.params
    controller = Controller(controller)
    lines = joint_lines(arm, _contact_grid(trajectory, 1.0)[-1], params=params, contact=contact)
    dt = lines[0].model.dt_s
    t, force_ref, wall, hold, settled, _ = _contact_grid(trajectory, dt)
    disturbance = wall if wearer_motion else np.zeros_like(wall)
    if drilling is not None:
        disturbance = disturbance + np.where(hold, drilling.displacement(t), 0.0)
    best = None
    for line in lines:
        g = line.ratio
        pi = None
        if controller is not Controller.OPEN_LOOP:
            pi = (gains or {}).get(line.joint) or tune_pi(line.model, controller).gains
        sim = simulate(
            line.model,
            controller,
            force_ref * g,
            gains=pi,
            env_displacement_m=-disturbance / g,
            limit_current=limit_current,
        )
        delivered = np.asarray(sim.load_cell_force_N) / g
        error = delivered - force_ref
        measured = settled if np.any(settled) else np.ones_like(settled)
        e = error[measured]
        result = TrackingResult(
            controller=controller,
            joint=line.joint,
            gains=pi,
            t_s=t - t[0],
            force_ref_N=force_ref,
            force_N=delivered,
            in_hold=measured,
            band_N=(float(np.min(e)), float(np.max(e))),
            rms_error_N=float(np.sqrt(np.mean(e**2))),
            transient_band_N=(float(np.min(error)), float(np.max(error))),
            stable=not _diverges(error, np.asarray(sim.saturated)),
            saturated_fraction=float(np.mean(sim.saturated)),
        )
        worse = (
            best is None
            or (not result.stable and best.stable)
            or (result.stable == best.stable and result.rms_error_N > best.rms_error_N)
        )
        if worse:
            best = result
    return best


def tracking_report(
    arm: Arm,
    trajectory,
    *,
    params: SrlParams | None = None,
    drilling: DrillingVibration | None = None,
    controllers: tuple[Controller, ...] = tuple(Controller),
    selected: Controller | None = None,
) -> TrackingReport:
    """:func:`track_contact_force` under each controller."""
    results = tuple(track_contact_force(arm, trajectory, c, params=params, drilling=drilling) for c in controllers)
    return TrackingReport(
        results=results, drilling=drilling, selected=None if selected is None else Controller(selected)
    )


def hold_trajectory(
    arm: Arm,
    q,
    *,
    force_N: float,
    press_s: float = 0.3,
    hold_s: float = 2.0,
    sway_amplitude_m: float = 0.0,
    sway_frequency_Hz: float = 0.5,
    knot_dt_s: float = 0.01,
):
    """Build a contact-only trajectory at a fixed configuration: press (force ramp) then hold.

    For tracking studies without a plan: static torques at ``q``, the mount swaying
    forward as ``sway_amplitude_m sin(2π f t)``.
    """
    from .planning.trajectory import Trajectory

    q = arm.check_configuration(q)
    if not (math.isfinite(force_N) and force_N >= 0.0):
        raise InputError(f"force_N = {force_N!r} must be finite and >= 0")
    t = np.arange(0.0, press_s + hold_s + 0.5 * knot_dt_s, knot_dt_s)
    ramp = np.clip(t / press_s, 0.0, 1.0) if press_s > 0 else np.ones_like(t)
    force = np.outer(force_N * ramp, WALL_NORMAL)
    w = 2.0 * math.pi * sway_frequency_Hz
    offset = np.outer(sway_amplitude_m * np.sin(w * t), WALL_NORMAL)
    acc = np.outer(-sway_amplitude_m * w * w * np.sin(w * t), WALL_NORMAL)
    tau = np.array([arm.static_torques(q, f) for f in force])
    n = t.size
    phase = np.where(t < press_s, "press", "hold").astype(object)
    return Trajectory(
        t=t,
        q=np.tile(q, (n, 1)),
        v=np.zeros((n, 2)),
        a=np.zeros((n, 2)),
        tau=tau,
        force_on_env=force,
        phase=phase,
        mount_offset=offset,
        mount_acceleration=acc,
    )
