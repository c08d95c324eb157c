"""``srl-plan actuator``: the actuation line's bandwidth, the three force controllers, backdrivability.

Prints the model's numbers next to the paper's, writes Bode plots (blocked and compliant
output, the model's named signals) and the step + chirp tracking plot of the three
controllers as PNG files; ``--json`` prints one JSON object instead of the table.
Line and load parameters come from ``robots/srl_2dof.toml`` and can be overridden by
``--line FILE`` (format: :func:`srl_planner.actuation.line_model.load_line_file`).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..actuation.force_control import (
    Controller,
    PIGains,
    Simulation,
    closed_loop_bandwidth,
    continuous_max_stable_gain,
    max_stable_gain,
    open_loop_gain,
    paper_experiment_reference,
    pressure_reference_gain,
    rise_time_s,
    simulate,
    tune_pi,
)
from ..actuation.line_model import (
    LineModel,
    LoadImpedance,
    Signal,
    backdrivability,
    force_bandwidth,
    load_line_file,
)
from ..errors import InputError
from ..params import SrlParams

__all__ = ["add_arguments", "run", "actuator_report", "PAPER"]

PAPER = {
    "bandwidth_Hz": {"blocked": 25.4, "compliant": 6.5},
    "rise_time_s": {"open_loop": 0.081, "force_pi": 0.056, "pressure_pi": 0.070},
    "backdrive_force_ratio": (0.02, 0.11),
}
_PLOT_SIGNALS = (Signal.MASTER_FORCE, Signal.K2_FORCE, Signal.LOAD_CELL_FORCE)
_PI = (Controller.FORCE_PI, Controller.PRESSURE_PI)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``--line``, ``--out`` and ``--json``."""
    parser.add_argument("--line", metavar="FILE", help="TOML file overriding [line] and/or [test_load]")
    parser.add_argument("--out", metavar="DIR", default="actuator_out", help="directory for the PNG plots")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


@dataclass(frozen=True)
class _Models:
    blocked: LineModel
    compliant: LineModel
    max_output_force_N: float


def _models(line_file: str | None) -> _Models:
    params = SrlParams.default()
    if line_file is None:
        line, load = params.line, LoadImpedance.from_params(params.test_load)
    else:
        line, load = load_line_file(line_file, params)
    compliant = LineModel(line, params.hydraulics, load)
    max_force = max(params.working_pressure_Pa) * params.hydraulics.slave_area_m2
    return _Models(compliant.with_load(None), compliant, max_force)


def _finite(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def actuator_report(line_file: str | None = None) -> tuple[dict[str, Any], dict[str, Simulation], _Models]:
    """All numbers of ``srl-plan actuator`` as a JSON-ready dict, plus the simulations and models."""
    models = _models(line_file)
    bw = {name: force_bandwidth(m) for name, m in (("blocked", models.blocked), ("compliant", models.compliant))}
    bw_master = {
        name: force_bandwidth(m, Signal.MASTER_FORCE)
        for name, m in (("blocked", models.blocked), ("compliant", models.compliant))
    }
    spring_load = models.compliant.load
    spring_only = models.compliant.with_load(
        LoadImpedance(spring_load.m3_kg, spring_load.b3_Ns_m, spring_load.k3_N_m, spring_load.m3_kg)
    )
    bw_spring = force_bandwidth(spring_only)

    m = models.compliant
    tuned = {c: tune_pi(m, c) for c in _PI}
    p_max = {c: max_stable_gain(m, c, PIGains(1.0, 0.0)) for c in _PI}
    p_max_cont = {c: continuous_max_stable_gain(m, c) for c in _PI}
    ref = paper_experiment_reference(m.dt_s)
    sims = {c: simulate(m, c, ref.force_ref_N, gains=tuned[c].gains if c in tuned else None) for c in Controller}
    chirp = ref.t_s >= ref.chirp_start_s
    rise = {
        c.value: rise_time_s(s.t_s, s.load_cell_force_N, ref.step_time_s, ref.low_N, ref.high_N)
        for c, s in sims.items()
    }
    rms = {c.value: float(np.sqrt(np.mean(s.force_error_N[chirp] ** 2))) for c, s in sims.items()}
    settle = {}
    for c, s in sims.items():
        window = (s.t_s >= ref.step_time_s) & (s.t_s < ref.chirp_start_s)
        err = np.abs(s.force_error_N[window])
        settle[c.value] = {
            "first_100ms_max_N": float(err[: int(0.1 / m.dt_s)].max()),
            "last_100ms_max_N": float(err[-int(0.1 / m.dt_s) :].max()),
        }
    bd = backdrivability(m, models.max_output_force_N)

    report: dict[str, Any] = {
        "bandwidth_Hz": {k: float(v.bandwidth_Hz) for k, v in bw.items()},
        "rise_time_s": {k: _finite(v) for k, v in rise.items()},
        "gain_margin_dB": {c.value: (None if math.isinf(p_max[c]) else 20.0 * math.log10(p_max[c])) for c in _PI},
        "tracking_rms_N": rms,
        "backdrive_force_ratio": bd.ratio,
        "bandwidth_detail": {
            k: {
                "minus_3dB_Hz": _finite(v.minus_3dB_Hz),
                "resonance_Hz": v.resonance_Hz,
                "peak_dB": v.peak_dB,
                "limited_by": v.limited_by,
            }
            for k, v in bw.items()
        },
        "bandwidth_master_force_Hz": {k: float(v.bandwidth_Hz) for k, v in bw_master.items()},
        "bandwidth_compliant_spring_damper_force_Hz": float(bw_spring.bandwidth_Hz),
        "max_stable_proportional_gain": {c.value: _finite(p_max[c]) for c in _PI},
        "max_stable_proportional_gain_continuous": {c.value: _finite(p_max_cont[c]) for c in _PI},
        "tuned_pi": {
            c.value: {
                "kp": t.gains.kp,
                "ki_per_s": t.gains.ki_per_s,
                "phase_margin_deg": _finite(t.margins.phase_margin_deg),
                "crossover_Hz": _finite(t.margins.crossover_Hz),
                "gain_margin_dB": t.margins.gain_margin_dB,
                "closed_loop_bandwidth_Hz": _finite(closed_loop_bandwidth(m, c, t.gains)),
                "rule": t.rule,
            }
            for c, t in tuned.items()
        },
        "open_loop_bandwidth_Hz": _finite(closed_loop_bandwidth(m, Controller.OPEN_LOOP)),
        "step_error_N": settle,
        "saturated_samples": {c.value: int(s.saturated.sum()) for c, s in sims.items()},
        "G1_A_per_N": open_loop_gain(m),
        "G2_Pa_per_N": pressure_reference_gain(m),
        "backdrive": {
            "peak_force_N": bd.peak_force_N,
            "rigid_estimate_N": bd.rigid_estimate_N,
            "max_output_force_N": bd.max_output_force_N,
            "amplitude_m": bd.motion.amplitude_m,
            "frequency_Hz": bd.motion.frequency_Hz,
        },
        "paper": {
            "bandwidth_Hz": PAPER["bandwidth_Hz"],
            "rise_time_s": PAPER["rise_time_s"],
            "backdrive_force_ratio": list(PAPER["backdrive_force_ratio"]),
        },
    }
    return report, sims, models


def _table(report: dict[str, Any], plots: list[str]) -> str:
    P = PAPER
    bd = report["bandwidth_detail"]
    gm = report["gain_margin_dB"]
    kmax = report["max_stable_proportional_gain"]
    kcont = report["max_stable_proportional_gain_continuous"]

    def ms(x: float | None) -> str:
        return "n/a" if x is None else f"{x * 1e3:.1f} ms"

    def _gain(x: float | None) -> str:
        return "unbounded (stable for every gain up to 1e6)" if x is None else f"{x:.3f} N/N"

    def db(x: float | None) -> str:
        return "unbounded" if x is None else f"{x:+.2f} dB"

    rows = [
        ("quantity", "model", "paper", "note"),
        (
            "bandwidth, blocked",
            f"{report['bandwidth_Hz']['blocked']:.2f} Hz",
            f"{P['bandwidth_Hz']['blocked']} Hz",
            f"load-cell force; limited by {bd['blocked']['limited_by']}"
            f" (-3 dB at {bd['blocked']['minus_3dB_Hz']:.2f} Hz)",
        ),
        (
            "bandwidth, compliant",
            f"{report['bandwidth_Hz']['compliant']:.2f} Hz",
            f"{P['bandwidth_Hz']['compliant']} Hz",
            f"load-cell force, {bd['compliant']['limited_by']}; spring+damper force only:"
            f" {report['bandwidth_compliant_spring_damper_force_Hz']:.2f} Hz",
        ),
        (
            "master-force bandwidth",
            f"{report['bandwidth_master_force_Hz']['blocked']:.2f} / "
            f"{report['bandwidth_master_force_Hz']['compliant']:.2f} Hz",
            "-",
            "blocked / compliant; paper eq. (1)",
        ),
    ]
    for c in Controller:
        rows.append(
            (
                f"rise time 10-90 %, {c.value}",
                ms(report["rise_time_s"][c.value]),
                ms(P["rise_time_s"][c.value]),
                "step 50 -> 250 N, compliant load",
            )
        )
    for c in _PI:
        t = report["tuned_pi"][c.value]
        rows.append(
            (
                f"gain margin at kp = 1, {c.value}",
                db(gm[c.value]),
                "-",
                f"largest stable P gain: {_gain(kmax[c.value])} at 1.5 kHz, {_gain(kcont[c.value])} continuous",
            )
        )
        rows.append(
            (
                f"tuned PI, {c.value}",
                f"kp {t['kp']:.3f}, ki {t['ki_per_s']:.1f}/s",
                "tuned on the bench",
                f"PM {t['phase_margin_deg']:.1f} deg at {t['crossover_Hz']:.2f} Hz, GM {db(t['gain_margin_dB'])},"
                f" closed-loop -3 dB {t['closed_loop_bandwidth_Hz']:.2f} Hz",
            )
        )
    for c in Controller:
        rows.append(
            (
                f"tracking RMS (chirp), {c.value}",
                f"{report['tracking_rms_N'][c.value]:.1f} N",
                "-",
                "100 N log chirp 0.1 -> 6 Hz",
            )
        )
    b = report["backdrive"]
    lo, hi = P["backdrive_force_ratio"]
    rows.append(
        (
            "backdrive force ratio",
            f"{100 * report['backdrive_force_ratio']:.1f} %",
            f"{100 * lo:g}-{100 * hi:g} %",
            f"{b['peak_force_N']:.1f} N of {b['max_output_force_N']:.0f} N, {2e3 * b['amplitude_m']:g} mm"
            f" stroke at {b['frequency_Hz']:g} Hz, clutch off",
        )
    )
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["  ".join(r[i].ljust(widths[i]) for i in range(3)) + "  " + r[3] for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    lines += [
        "",
        "Notes:",
        "- Paper eqs. (1)/(2): A/(BD+1) is the master-side force (pressure x slave area) and A C/(BD+1) the force",
        "  on the load; the paper's labels H_F/H_P are swapped.",
        "- Bandwidth: -3 dB of the load-cell force per clutch command, capped at a resonance peak > 3 dB met first.",
        "- Tuning: ki = kp/tau, the largest kp with PM >= 45 deg and GM >= 6 dB (discrete loop).",
        "- Gain margin at kp = 1: 20 log10 of the largest stable proportional gain (closed-loop eigenvalues);",
        "  null in JSON when unbounded.",
        "- Rise times: the linear model's open loop is an exact static inverse (no clutch hysteresis); the",
        "  non-collocated force loop is gain-limited below kp = 1, so its PI is no faster than the open loop;",
        "  the collocated pressure loop accepts more gain and is the fastest. The paper's hand-tuned force",
        "  loop ran closer to instability (its Fig. 12b oscillations), which ranks it first on the bench.",
        "- Tracking: the chirp ends at 6 Hz, above the compliant line's open-loop bandwidth; the margin-tuned PI",
        "  loops (closed-loop -3 dB near 5-6 Hz) amplify the top of the sweep, so in this linear model the exact",
        "  open loop has the lowest RMS. On the bench the open loop also carries the clutch's nonlinearity.",
        "",
        "Plots: " + ", ".join(plots),
    ]
    return "\n".join(lines)


def _plot_bode(models: _Models, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.logspace(-1, 2, 600)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for col, (name, m) in enumerate((("blocked", models.blocked), ("compliant", models.compliant))):
        for sig, style in zip(_PLOT_SIGNALS, ("-", "-", "--"), strict=True):
            H = m.frequency_response(f, sig) / m.dc_gain(sig)
            axes[0, col].semilogx(f, 20 * np.log10(np.abs(H)), style, label=sig.value)
            axes[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(H))), style, label=sig.value)
        axes[0, col].axhline(-3.0, color="grey", lw=0.8, ls=":")
        axes[0, col].set_title(f"{name} output: force per clutch force command")
        axes[0, col].set_ylabel("magnitude [dB]")
        axes[1, col].set_ylabel("phase [deg]")
        axes[1, col].set_xlabel("frequency [Hz]")
        axes[0, col].legend(fontsize=8)
        for ax in axes[:, col]:
            ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_tracking(sims: dict[Controller, Simulation], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(sims), 1, figsize=(11, 8), sharex=True)
    for ax, (c, s) in zip(axes, sims.items(), strict=True):
        ax.plot(s.t_s, s.force_ref_N, color="k", lw=0.9, label="reference")
        ax.plot(s.t_s, s.load_cell_force_N, lw=0.9, label="load-cell force")
        ax.set_ylabel("force [N]")
        ax.set_title(c.value, fontsize=9)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8, loc="lower left")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    """Compute the report, write the plots, print the table or the JSON object; exit code 0."""
    report, sims, models = actuator_report(args.line)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {str(out)!r}: cannot create the directory ({exc.strerror})") from None
    bode, tracking = out / "actuator_bode.png", out / "actuator_tracking.png"
    _plot_bode(models, bode)
    _plot_tracking(sims, tracking)
    plots = [str(bode), str(tracking)]
    report["plots"] = plots
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print(_table(report, plots))
    return 0
