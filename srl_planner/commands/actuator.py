"""``srl-plan actuator``: the actuation line's bandwidth, the three force controllers, backdrivability.

Prints the model's numbers next to the paper's, writes Bode plots (blocked and compliant
output, the model's named signals) and the step + chirp tracking plot of the three
controllers as PNG files; ``--json`` prints one JSON object instead of the table.
Line and load parameters come from ``robots/srl_2dof.toml`` and can be overridden by
``--line FILE`` (format: :func:`srl_planner.actuation.line_file.load_line_file`).
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..actuation.bench_reference import paper_experiment_reference
from ..actuation.force_control import (
    Controller,
    PIGains,
    Simulation,
    open_loop_gain,
    pressure_reference_gain,
    simulate,
)
from ..actuation.line_file import load_line_file
from ..actuation.line_model import LineModel, LoadImpedance, Signal
from ..actuation.line_response import backdrivability, force_bandwidth
from ..actuation.loop_analysis import (
    closed_loop_bandwidth,
    continuous_max_stable_gain,
    load_mode,
    max_stable_gain,
    tight_loop_mode,
)
from ..actuation.pi_tuning import ParetoPoint, TunedPI, pareto_front, tuned_pi_at
from ..core.errors import InputError, ParameterError, SrlError
from ..core.forked import fork_map
from ..core.params import SrlParams
from ..report.plan_document import round_times
from ..wearer.bench_gains import bench_gains

__all__ = ["add_arguments", "run", "actuator_report", "PAPER"]

PAPER = {
    "bandwidth_Hz": {"blocked": 25.4, "compliant": 6.5},
    "rise_time_s": {"open_loop": 0.081, "force_pi": 0.056, "pressure_pi": 0.070},
    "backdrive_force_ratio": (0.02, 0.11),
}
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


@dataclass(frozen=True)
class ActuatorResults:
    """What ``srl-plan actuator`` computed besides the JSON numbers (for the plots)."""

    models: _Models
    simulations: dict[Controller, Simulation]
    tuned: dict[Controller, TunedPI]
    pareto: dict[Controller, tuple[ParetoPoint, ...]]
    bandwidth_Hz: float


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


def actuator_report(line_file: str | None = None) -> tuple[dict[str, Any], ActuatorResults]:
    """All numbers of ``srl-plan actuator`` as a JSON-ready dict, plus what the plots need.

    Bandwidth (``bandwidth_Hz``): the -3 dB frequency of the load-cell force per clutch command
    relative to its static gain, capped at a resonance peak more than 3 dB high met first
    (:class:`~srl_planner.actuation.line_response.Bandwidth`). The compliant load's load cell reads
    the force into the load's spring and damper; the force through k2 is reported apart.

    Raises:
        ParameterError: the line file is unreadable or refused, or its line and load give a model
            with no bandwidth or no stable loop to report (naming the file and why).
    """
    models = _models(line_file)
    if line_file is None:
        return _report(models)
    try:
        with warnings.catch_warnings():  # the tuner's simplex meets unstable gains (inf - inf): not the user's
            warnings.simplefilter("ignore", RuntimeWarning)
            return _report(models)
    except ParameterError as exc:
        if exc.file is not None:
            raise
        raise ParameterError(str(exc), file=str(line_file)) from None
    except (SrlError, ArithmeticError, ValueError) as exc:  # numpy's LinAlgError is a ValueError
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParameterError(f"its line and load give no model to report on ({why})", file=str(line_file)) from None


def _report(models: _Models) -> tuple[dict[str, Any], ActuatorResults]:
    cases = (("blocked", models.blocked), ("compliant", models.compliant))
    bw = {name: force_bandwidth(m) for name, m in cases}
    bw_master = {name: force_bandwidth(m, Signal.MASTER_FORCE) for name, m in cases}
    bw_k2 = {name: force_bandwidth(m, Signal.K2_FORCE) for name, m in cases}

    m = models.compliant

    def loop(c: Controller) -> tuple[TunedPI, tuple[ParetoPoint, ...]]:  # the gains tuned once per line, then stored
        return tuned_pi_at(m, c, bench_gains(m, c)), pareto_front(m, c, grid=9)

    loops = dict(zip(_PI, fork_map(loop, _PI), strict=True))  # the two loops side by side
    tuned = {c: loops[c][0] for c in _PI}
    pareto = {c: loops[c][1] for c in _PI}
    p_max = {c: max_stable_gain(m, c, PIGains(1.0, 0.0)) for c in _PI}
    p_max_cont = {c: continuous_max_stable_gain(m, c) for c in _PI}
    ref = paper_experiment_reference(m.dt_s)
    sims = {c: simulate(m, c, ref.force_ref_N, gains=tuned[c].gains if c in tuned else None) for c in Controller}
    step = {c.value: ref.step(s.load_cell_force_N) for c, s in sims.items()}
    rms = {c.value: ref.chirp_rms_error_N(s.load_cell_force_N) for c, s in sims.items()}
    settle = {}
    for c, s in sims.items():
        window = (s.t_s >= ref.step_time_s) & (s.t_s < ref.chirp_start_s)
        err = np.abs(s.force_error_N[window])
        settle[c.value] = {
            "first_100ms_max_N": float(err[: int(0.1 / m.dt_s)].max()),
            "last_100ms_max_N": float(err[-int(0.1 / m.dt_s) :].max()),
        }
    bd = backdrivability(m, models.max_output_force_N)

    def per_loop(get) -> dict[str, Any]:
        return {c.value: get(t) for c, t in tuned.items()}

    report: dict[str, Any] = {
        "bandwidth_Hz": {k: float(v.bandwidth_Hz) for k, v in bw.items()},
        "rise_time_s": {k: _finite(v.rise_time_s) for k, v in step.items()},
        "time_to_90pct_s": {k: _finite(v.time_to_90_s) for k, v in step.items()},
        "gain_margin_dB": per_loop(lambda t: t.margins.gain_margin_dB),
        "phase_margin_deg": per_loop(lambda t: t.margins.phase_margin_deg),
        "crossover_Hz": per_loop(lambda t: t.margins.crossover_Hz),
        "overshoot_pct": {k: float(v.overshoot_pct) for k, v in step.items()},
        "kp": per_loop(lambda t: t.gains.kp),
        "ki": per_loop(lambda t: t.gains.ki_per_s),
        "tracking_rms_N": rms,
        "load_mode": {
            name: {"frequency_Hz": mode.frequency_Hz, "damping_ratio": mode.damping_ratio}
            for name, mode in (
                ("open_loop", load_mode(m)),
                ("tight_pressure_loop", tight_loop_mode(m, Controller.PRESSURE_PI)),
            )
        },
        "backdrive_force_ratio": bd.ratio,
        "bandwidth_detail": {
            k: {
                "minus_3dB_Hz": _finite(v.minus_3dB_Hz),
                "resonance_Hz": v.resonance_Hz,
                "peak_dB": v.peak_dB,
                "limited_by": v.limited_by,
                "signal": Signal.LOAD_CELL_FORCE.value,
            }
            for k, v in bw.items()
        },
        "bandwidth_master_force_Hz": {k: float(v.bandwidth_Hz) for k, v in bw_master.items()},
        "bandwidth_k2_force_Hz": {k: float(v.bandwidth_Hz) for k, v in bw_k2.items()},
        "bandwidth_compliant_spring_damper_force_Hz": float(bw["compliant"].bandwidth_Hz),
        "max_stable_proportional_gain": {c.value: _finite(p_max[c]) for c in _PI},
        "max_stable_proportional_gain_continuous": {c.value: _finite(p_max_cont[c]) for c in _PI},
        "tuned_pi": {
            c.value: {
                "kp": t.gains.kp,
                "ki_per_s": t.gains.ki_per_s,
                "phase_margin_deg": t.margins.phase_margin_deg,
                "crossover_Hz": t.margins.crossover_Hz,
                "gain_margin_dB": t.margins.gain_margin_dB,
                "gain_margin_eigenvalues_dB": t.gain_margin_eig_dB,
                "phase_crossover_Hz": t.margins.phase_crossover_Hz,
                "closed_loop_bandwidth_Hz": _finite(closed_loop_bandwidth(m, c, t.gains)),
                "objective": t.point.objective,
                "step_rms_N": t.point.step_rms_N,
                "rule": t.rule,
            }
            for c, t in tuned.items()
        },
        "pareto_rise_time_vs_gain_margin": {
            c.value: [
                {
                    "gain_margin_dB": p.gain_margin_dB,
                    "rise_time_s": p.point.rise_time_s,
                    "overshoot_pct": p.point.overshoot_pct,
                    "kp": p.point.gains.kp,
                    "ki": p.point.gains.ki_per_s,
                }
                for p in front
            ]
            for c, front in pareto.items()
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
    results = ActuatorResults(models, sims, tuned, pareto, float(bw["compliant"].bandwidth_Hz))
    return report, results


def _table(report: dict[str, Any], plots: list[str]) -> str:
    P = PAPER
    bd = report["bandwidth_detail"]
    kmax = report["max_stable_proportional_gain"]
    kcont = report["max_stable_proportional_gain_continuous"]

    def ms(x: float | None) -> str:
        return "n/a" if x is None else f"{x * 1e3:.1f} ms"

    def _gain(x: float | None) -> str:
        return "unbounded (stable for every gain up to 1e6)" if x is None else f"{x:.3f} N/N"

    def db(x: float | None) -> str:
        return "unbounded" if x is None else f"{x:+.2f} dB"

    def num(x: float | None, spec: str, scale: float = 1.0) -> str:  # a figure the model could not give: n/a
        return "n/a" if x is None or not math.isfinite(x) else format(x * scale, spec)

    rows = [
        ("quantity", "model", "paper", "note"),
        (
            "bandwidth, blocked",
            f"{num(report['bandwidth_Hz']['blocked'], '.2f')} Hz",
            f"{P['bandwidth_Hz']['blocked']} Hz",
            f"load-cell force; limited by {bd['blocked']['limited_by']}"
            f" (-3 dB at {num(bd['blocked']['minus_3dB_Hz'], '.2f')} Hz)",
        ),
        (
            "bandwidth, compliant",
            f"{num(report['bandwidth_Hz']['compliant'], '.2f')} Hz",
            f"{P['bandwidth_Hz']['compliant']} Hz",
            f"load-cell force (into the load's spring + damper), {bd['compliant']['limited_by']};"
            f" force through k2: {num(report['bandwidth_k2_force_Hz']['compliant'], '.2f')} Hz",
        ),
        (
            "master-force bandwidth",
            f"{num(report['bandwidth_master_force_Hz']['blocked'], '.2f')} / "
            f"{num(report['bandwidth_master_force_Hz']['compliant'], '.2f')} Hz",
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
                f"step 50 -> 250 N, compliant load; overshoot {num(report['overshoot_pct'][c.value], '.1f')} %",
            )
        )
    for c in Controller:
        rows.append(
            (
                f"step command to 90 %, {c.value}",
                ms(report["time_to_90pct_s"][c.value]),
                ms(P["rise_time_s"][c.value]),
                "the rise time with the delay before the force moves (the paper does not define its rise time)",
            )
        )
    ol_mode, tight = report["load_mode"]["open_loop"], report["load_mode"]["tight_pressure_loop"]
    rows.append(
        (
            "load mode: open loop / tight pressure loop",
            f"{num(ol_mode['frequency_Hz'], '.2f')} Hz, zeta {num(ol_mode['damping_ratio'], '.2f')} / "
            f"{num(tight['frequency_Hz'], '.2f')} Hz, zeta {num(tight['damping_ratio'], '.2f')}",
            "-",
            "a pressure loop takes the clutch damping b1 out of the load's motion: faster only by ringing",
        )
    )
    for c in _PI:
        t = report["tuned_pi"][c.value]
        rows.append(
            (
                f"tuned PI, {c.value}",
                f"kp {num(t['kp'], '.3f')}, ki {num(t['ki_per_s'], '.1f')}/s",
                "tuned on the bench",
                f"GM {db(t['gain_margin_dB'])} (eigenvalues {db(t['gain_margin_eigenvalues_dB'])}),"
                f" PM {num(t['phase_margin_deg'], '.1f')} deg at {num(t['crossover_Hz'], '.2f')} Hz,"
                f" closed-loop -3 dB {num(t['closed_loop_bandwidth_Hz'], '.2f')} Hz",
            )
        )
        rows.append(
            (
                f"largest stable P gain, {c.value}",
                _gain(kmax[c.value]),
                "-",
                f"proportional only, 1.5 kHz; continuous: {_gain(kcont[c.value])}",
            )
        )
    for c in Controller:
        rows.append(
            (
                f"tracking RMS (chirp), {c.value}",
                f"{num(report['tracking_rms_N'][c.value], '.1f')} N",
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
            f"{num(b['peak_force_N'], '.1f')} N of {num(b['max_output_force_N'], '.0f')} N,"
            f" {2e3 * b['amplitude_m']:g} mm"
            f" stroke at {num(b['frequency_Hz'], 'g')} Hz, clutch off",
        )
    )
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["  ".join(r[i].ljust(widths[i]) for i in range(3)) + "  " + r[3] for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    lines += [
        "",
        "Notes:",
        "- Paper eqs. (1)/(2): A/(BD+1) is the master-side force (pressure x slave area) and A C/(BD+1) the force",
        "  through k2; the paper's labels H_F/H_P are swapped. The load cell sits between the output and the",
        "  load: it reads k3 x3 + b3 v3, the force through k2 minus m3 a3.",
        "- Bandwidth: -3 dB of the load-cell force per clutch command, capped at a resonance peak > 3 dB met first.",
        "- Tuning: kp and ki free, least RMS error on the step and on the chirp (each relative to the open loop),",
        "  gain margin >= 6 dB, current limits in the loop. Margins: python-control on the discrete loop.",
        "- Rise times: the paper does not define them; the model gives both 10-90 % and step command to 90 %",
        "  (on the Table-1 line the latter matches the bench's open loop and load-cell loop, README).",
        "  A pressure loop takes the clutch",
        "  damping b1 out of the fluid + load mode (load mode row): a pressure PI rises faster than the open",
        "  loop only with more overshoot (see the Pareto plot), so the tracking optimum is slower.",
        "",
        "Plots: " + ", ".join(plots),
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Compute the report, write the plots, print the table or the JSON object; exit code 0."""
    from ..report import actuation_plots
    from ..report.writing import draw_in_place

    out = Path(args.out)
    try:  # before the work: a bad folder fails at once
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"--out {str(out)!r}: is a file, or a parent is; give a folder") from None
    except OSError as exc:
        raise InputError(f"--out {str(out)!r}: cannot create the directory ({exc.strerror})") from None
    report, results = actuator_report(args.line)
    models = results.models
    figures = {
        "actuator_bode.png": lambda path: actuation_plots.plot_line_bode(models.blocked, models.compliant, path),
        "actuator_tracking.png": lambda path: actuation_plots.plot_tracking(results.simulations, path),
        "actuator_loops_bode.png": lambda path: actuation_plots.plot_loop_bode(models.compliant, results.tuned, path),
        "actuator_pareto.png": lambda path: actuation_plots.plot_pareto(
            results.pareto, path, results.tuned[Controller.FORCE_PI].open_loop.rise_time_s
        ),
    }
    # each plot appears whole, in place of a symlink (never through it); the folder's other files stay; two
    # drawn side by side with the other two
    plots = list(draw_in_place([(name, name, plot) for name, plot in figures.items()], out).values())
    report["plots"] = [str(p) for p in plots]
    report = round_times(report)  # times to 1 µs, as plan.json (samples are 1/1500 s apart)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print(_table(report, report["plots"]))
    return 0
