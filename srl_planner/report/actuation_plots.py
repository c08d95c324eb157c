"""Plots of the actuation layer: line Bode, loop Bode with margins, bench tracking, Pareto front, allocation.

Report-layer code, kept apart from the physics it draws: every function takes computed results and
writes one PNG, matplotlib is imported inside each function on the Agg backend (no display needed).
Every plot has a title, labelled axes with units, and a legend naming each line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputError
from .plots import pyplot

if TYPE_CHECKING:  # typing only: importing this module loads no physics
    from ..actuation.allocation import BatchAllocation
    from ..actuation.force_control import Controller, Simulation
    from ..actuation.line_model import LineModel
    from ..actuation.pi_tuning import ParetoPoint, TunedPI

__all__ = ["plot_line_bode", "plot_loop_bode", "plot_tracking", "plot_pareto", "plot_allocation"]


def _save(fig, path: str | Path, dpi: int = 90) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return Path(path)


def plot_line_bode(blocked: LineModel, compliant: LineModel, path: str | Path) -> Path:
    """Open-loop Bode of the master force, the force through k2 and the load-cell force, bandwidth marked.

    The line alone has no feedback, so no margins: those of the loops are in :func:`plot_loop_bode`.
    The bandwidth marked is the load-cell force's (``force_bandwidth``: -3 dB, or a resonance peak
    more than 3 dB high met first, as its label says).
    """
    from ..actuation.line_model import Signal
    from ..actuation.line_response import force_bandwidth

    plt = pyplot()
    f = np.logspace(-1, 2, 600)
    signals = (Signal.MASTER_FORCE, Signal.K2_FORCE, Signal.LOAD_CELL_FORCE)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for col, (name, m) in enumerate((("blocked", blocked), ("compliant", compliant))):
        for sig, style in zip(signals, ("-", "-", "--"), strict=True):
            H = m.frequency_response(f, sig) / m.dc_gain(sig)
            axes[0, col].semilogx(f, 20 * np.log10(np.abs(H)), style, label=sig.value)
            axes[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(H))), style, label=sig.value)
        bw = force_bandwidth(m)
        axes[0, col].axhline(-3.0, color="grey", lw=0.8, ls=":", label="-3 dB")
        why = "-3 dB" if bw.limited_by == "-3 dB" else f"resonance peak +{bw.peak_dB:.1f} dB"
        for ax in axes[:, col]:
            label = f"load-cell bandwidth {bw.bandwidth_Hz:.2f} Hz ({why})" if ax is axes[0, col] else None
            ax.axvline(bw.bandwidth_Hz, color="r", lw=0.8, ls="-.", label=label)
            ax.grid(True, which="both", lw=0.3)
        axes[0, col].set_title(f"{name} output: force per clutch force command")
        axes[0, col].set_ylabel("magnitude [dB]")
        axes[1, col].set_ylabel("phase [deg]")
        axes[1, col].set_xlabel("frequency [Hz]")
        axes[0, col].legend(fontsize=8)
    fig.suptitle("Actuation line, open loop (no controller, so no margins): force per clutch command", fontsize=11)
    return _save(fig, path)


def plot_loop_bode(model: LineModel, tuned: dict[Controller, TunedPI], path: str | Path) -> Path:
    """Bode of each tuned loop gain L = C P, its margins and the closed loop's bandwidth marked and named.

    Magnitude in dB and phase in degrees up to the Nyquist frequency of the controller. The gain margin
    is drawn at the phase crossover (from |L| up to 0 dB), the phase margin at the gain crossover (from
    -180 deg up to arg L), both from python-control (``TunedPI.margins``); the bandwidth is the -3 dB
    frequency of the closed loop (load-cell force per reference, :func:`closed_loop_bandwidth`).
    """
    from ..actuation.loop_analysis import closed_loop_bandwidth, loop_frequency_response

    plt = pyplot()
    nyquist_Hz = 0.5 / model.dt_s
    f = np.logspace(-1.0, np.log10(0.999 * nyquist_Hz), 800)
    fig, axes = plt.subplots(2, len(tuned), figsize=(6 * len(tuned), 7), sharex=True, squeeze=False)
    for col, (controller, t) in enumerate(tuned.items()):
        ax_m, ax_p = axes[0, col], axes[1, col]
        m, g = t.margins, t.gains
        L = loop_frequency_response(model, controller, g, f)
        mag_dB, phase_deg = 20.0 * np.log10(np.abs(L)), np.degrees(np.unwrap(np.angle(L)))
        ax_m.semilogx(f, mag_dB, color="C0", label="|L| = |C P|")
        ax_p.semilogx(f, phase_deg, color="C0", label="arg L")
        ax_m.axhline(0.0, color="k", lw=0.7, ls=":", label="0 dB")
        if m.phase_crossover_Hz is not None and m.gain_margin_dB is not None and m.phase_crossover_Hz > 0.0:
            at = float(np.interp(np.log(m.phase_crossover_Hz), np.log(f), mag_dB))
            label = f"gain margin {m.gain_margin_dB:.1f} dB at {m.phase_crossover_Hz:.2f} Hz"
            ax_m.plot([m.phase_crossover_Hz] * 2, [at, 0.0], color="C3", lw=2.5, label=label)
        if m.crossover_Hz is not None and m.phase_margin_deg is not None and m.crossover_Hz > 0.0:
            at = float(np.interp(np.log(m.crossover_Hz), np.log(f), phase_deg))
            reference = at - m.phase_margin_deg  # -180 deg, or the same angle one or more turns down
            ax_p.axhline(reference, color="k", lw=0.7, ls=":", label=f"{reference:.0f} deg")
            label = f"phase margin {m.phase_margin_deg:.1f} deg at {m.crossover_Hz:.2f} Hz"
            ax_p.plot([m.crossover_Hz] * 2, [reference, at], color="C2", lw=2.5, label=label)
        bandwidth_Hz = closed_loop_bandwidth(model, controller, g)
        if np.isfinite(bandwidth_Hz):
            for ax in (ax_m, ax_p):
                label = f"closed-loop bandwidth {bandwidth_Hz:.2f} Hz" if ax is ax_m else None
                ax.axvline(bandwidth_Hz, color="C1", lw=1.0, ls="-.", label=label)
        ax_m.set_ylim(max(float(mag_dB.min()), -80.0) - 5.0, float(mag_dB.max()) + 5.0)  # the ZOH null clipped
        ax_m.set_title(f"{controller.value}: kp {g.kp:.3g}, ki {g.ki_per_s:.3g}/s", fontsize=10)
        ax_m.set_ylabel("magnitude [dB]")
        ax_p.set_ylabel("phase [deg]")
        ax_p.set_xlabel(f"frequency [Hz] (up to Nyquist, {nyquist_Hz:.0f} Hz)")
        for ax in (ax_m, ax_p):
            ax.grid(True, which="both", lw=0.3)
            ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(
        f"Tuned loop gains L = C P (discrete, {1.0 / model.dt_s:.0f} Hz): margins and closed-loop bandwidth",
        fontsize=11,
    )
    return _save(fig, path)


def plot_tracking(sims: dict[Controller, Simulation], path: str | Path) -> Path:
    """Reference and load-cell force of each controller on the paper's step + chirp."""
    plt = pyplot()
    fig, axes = plt.subplots(len(sims), 1, figsize=(11, 8), sharex=True, squeeze=False)
    for ax, (c, s) in zip(axes[:, 0], sims.items(), strict=True):
        ax.plot(s.t_s, s.force_ref_N, color="k", lw=0.9, label="reference")
        ax.plot(s.t_s, s.load_cell_force_N, lw=0.9, label="load-cell force")
        ax.set_ylabel("force [N]")
        ax.set_title(f"{c.value}: step 50 -> 250 N, then a 100 N log chirp to 6 Hz", fontsize=9)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8, loc="lower left")
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, path)


def plot_pareto(
    fronts: dict[Controller, tuple[ParetoPoint, ...]],
    path: str | Path,
    open_loop_rise_s: float | None = None,
    min_gain_margin_dB: float = 6.0,
) -> Path:
    """Fastest 10-90 % rise time against the gain margin, per loop (the tuning's trade-off); labels: overshoot."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    plotted = 0
    for controller, front in fronts.items():
        rising = [p for p in front if math.isfinite(p.point.rise_time_s) and p.point.rise_time_s > 0.0]
        gm = [p.gain_margin_dB for p in rising]
        rise = [1e3 * p.point.rise_time_s for p in rising]
        ax.plot(gm, rise, "o-", ms=3, label=controller.value + ("" if rising else " (never rises to 90 %)"))
        plotted += len(rising)
        for p, x, y in zip(rising, gm, rise, strict=True):
            ax.annotate(f"{p.point.overshoot_pct:.0f} %", (x, y), fontsize=6, xytext=(2, 3), textcoords="offset points")
    ax.axvline(min_gain_margin_dB, color="grey", ls=":", label=f"tuning margin {min_gain_margin_dB:g} dB")
    if open_loop_rise_s is not None and math.isfinite(open_loop_rise_s) and open_loop_rise_s > 0.0:
        ax.axhline(1e3 * open_loop_rise_s, color="k", ls="--", lw=0.8, label="open loop")
        plotted += 1
    ax.set_xlabel("gain margin [dB]")
    ax.set_ylabel("rise time 10-90 % [ms]")
    if plotted:  # a log axis needs a positive value (a line that never rises has none)
        ax.set_yscale("log")
    title = "Pareto front: fastest rise at each gain margin\n(paper's step, compliant load; labels: overshoot)"
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_allocation(batch: BatchAllocation, t: np.ndarray | None, path: str | Path) -> str:
    """PNG of the four line pressures and clutch torques against their limits over time.

    Args:
        batch: the allocation.
        t: (N,) times [s] to plot against; ``None`` uses ``batch.t_s``.
        path: output file (PNG).

    Returns:
        ``path``.

    """
    from ..actuation.hydraulics import CYLINDERS

    time = batch.t_s if t is None else np.asarray(t, dtype=float)
    if time.shape != batch.t_s.shape:
        raise InputError(f"t: expected shape {batch.t_s.shape}, got {time.shape}")
    plt = pyplot()
    chain = batch.chain
    fig, (ax_p, ax_t) = plt.subplots(2, 1, sharex=True, figsize=(10, 6))
    for i, name in enumerate(CYLINDERS):
        ax_p.plot(time, batch.pressure_Pa[:, i] / 1e6, label=name)
        ax_t.plot(time, batch.clutch_torque_Nm[:, i], label=f"{name} clutch")
    rating_MPa, preload_MPa = chain.pressure_rating_Pa / 1e6, chain.preload_Pa / 1e6
    ax_p.axhline(rating_MPa, color="k", ls="--", label=f"pressure rating {rating_MPa:.3g} MPa")
    ax_p.axhline(preload_MPa, color="0.5", ls=":", label=f"preload {preload_MPa:.3g} MPa")
    clutch_Nm, motor_Nm = chain.clutch_torque_max_Nm, chain.motor_torque_max_Nm
    ax_t.axhline(clutch_Nm, color="k", ls="--", label=f"clutch capacity {clutch_Nm:.3g} N·m")
    ax_t.plot(time, batch.motor_torque_Nm / 4.0, color="0.3", ls="-.", label="motor torque / 4")
    ax_t.axhline(motor_Nm / 4.0, color="r", ls="--", label=f"motor capacity / 4 ({motor_Nm:.3g} N·m / 4)")
    ax_p.set_title("Allocation: line pressures and clutch torques against their capacities")
    ax_p.set_ylabel("line pressure [MPa]")
    ax_t.set_ylabel("torque [N·m]")
    ax_t.set_xlabel("time [s]")
    for ax in (ax_p, ax_t):  # beside the axes, where no legend can hide a curve or a capacity line
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        ax.grid(True, lw=0.3)
    _save(fig, path, dpi=100)
    return str(path)
