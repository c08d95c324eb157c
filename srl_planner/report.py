"""Reports of a plan: the readable summary, the JSON file and the plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .model import JOINT_NAMES
from .pipeline import PlanResult

__all__ = ["summary", "write_report", "plot_joint_torques", "plot_contact_force", "limit_names"]


def summary(result: PlanResult) -> str:
    """Readable multi-line summary: verdict, violations, and every limit's peak and margin."""
    lines = [
        f"Task {result.task.name}: {'FEASIBLE' if result.feasible else 'INFEASIBLE'}"
        f"  (planned in {result.solve_time_s:.2f} s)"
    ]
    if result.task.description:
        lines.append(f"  {result.task.description}")
    for v in result.verdict.violations:
        lines.append(f"  violation: {v.message()}")
    for note in result.verdict.notes:
        lines.append(f"  note: {note}")
    if result.peaks:
        lines.append("")
        lines.append(
            f"  {'limit':<15} {'where':<18} {'peak':>11} {'bound':>11} {'margin':>11} {'unit':<6} {'t [s]':>6}"
        )
        for p in result.peaks:
            lines.append(
                f"  {p.limit.value:<15} {p.where:<18} {p.peak:11.4g} {p.bound:11.4g} {p.margin:11.4g} {p.unit:<6}"
                f" {p.time_s:6.2f}"
            )
    load = result.extras.get("wearer_load")
    if load is not None:
        j = load.to_json()
        worst = j["joints"][j["worst_joint"]]
        force = j["mount_wrench_at_peak_force"]["force_N"]
        lines += [
            "",
            f"  wearer load: worst {j['worst_joint']} {worst['added_torque_Nm']:+.2f} N·m"
            f" ({100 * j['worst_fraction_of_limit']:.1f} % of its effort limit) at t = {worst['time_s']:.2f} s;"
            f" mount force ({force[0]:.1f}, {force[1]:.1f}, {force[2]:.1f}) N",
        ]
    tracking = result.extras.get("tracking")
    if tracking is not None:
        j = tracking.to_json()
        drill = "with drilling" if j["drilling"] else "no drilling"
        lines.append(f"  force tracking in contact ({drill}; task controller {j['selected']}):")
        for name, c in j["controllers"].items():
            lo, hi = c["band_N"]
            lines.append(
                f"    {name:<12} band {lo:+.2f} / {hi:+.2f} N, RMS {c['rms_error_N']:.2f} N"
                f"{'' if c['stable'] else ', UNSTABLE'}"
            )
    return "\n".join(lines)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _phase_bands(ax, traj) -> None:
    """Shade the phases alternately and label each at its start (labels staggered)."""
    labels = traj.phase.astype(str)
    bounds = [0] + [i for i in range(1, len(labels)) if labels[i] != labels[i - 1]] + [len(labels)]
    for n, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=False)):
        t0, t1 = traj.t[a], traj.t[min(b, len(labels) - 1)]
        ax.axvspan(t0, t1, alpha=0.05 if n % 2 else 0.12, color="grey", lw=0)
        ax.text(t0, 1.01 + 0.07 * (n % 2), labels[a], transform=ax.get_xaxis_transform(), fontsize=7, va="bottom")


def plot_joint_torques(result: PlanResult, path: str | Path) -> Path:
    """Joint torques against their limits over time (PNG)."""
    plt = _pyplot()
    traj = result.trajectory
    arm = result.wearer.arm
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for j, (ax, name) in enumerate(zip(axes, JOINT_NAMES, strict=False)):
        ax.plot(traj.t, traj.tau[:, j], label=f"{name} torque")
        for sign in (1, -1):
            ax.axhline(sign * arm.torque_limit[j], color="r", ls="--", lw=1)
        ax.set_ylabel("[N·m]")
        ax.legend(loc="lower right", fontsize=8)
        _phase_bands(ax, traj)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{result.task.name}: joint torques vs limits")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_contact_force(result: PlanResult, path: str | Path) -> Path:
    """Contact force (normal and tangential) over time (PNG)."""
    plt = _pyplot()
    traj = result.trajectory
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(traj.t, traj.force_on_env[:, 0], label="normal (into the wall)")
    ax.plot(traj.t, traj.force_on_env[:, 1], label="tangential (up)")
    mu = result.task.contact.friction
    ax.plot(traj.t, mu * np.maximum(traj.force_on_env[:, 0], 0.0), "r--", lw=1, label="friction cone  μ·F_n")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[N]")
    ax.legend(fontsize=8)
    _phase_bands(ax, traj)
    fig.suptitle(f"{result.task.name}: contact force")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(result: PlanResult, out_dir: str | Path, *, scene: bool = True) -> dict[str, Path]:
    """Write ``plan.json`` and the plots (and ``scene.html``) into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    path = out / "plan.json"
    path.write_text(json.dumps(result.to_json(), indent=2) + "\n")
    written["json"] = path
    if result.trajectory is not None:
        written["joint_torques"] = plot_joint_torques(result, out / "joint_torques.png")
        written["contact_force"] = plot_contact_force(result, out / "contact_force.png")
        if result.allocation is not None:
            from .actuation.allocation import plot_allocation

            written["allocation"] = Path(
                plot_allocation(result.allocation, result.trajectory.t, out / "allocation.png")
            )
        if scene:
            from .viz import export_html

            written["scene"] = Path(export_html(result, out / "scene.html"))
    for name, extra in result.extras.items():
        plot = getattr(extra, "plot", None)
        if callable(plot):
            written[name] = Path(plot(out / f"{name}.png"))
    return written


def limit_names(result: PlanResult) -> list[str]:
    """Names of the violated limits, sorted."""
    return sorted({v.limit.value for v in result.verdict.violations})
