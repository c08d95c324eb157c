"""Report plots: joint torques, contact force, the wearer's load and a sweep's coverage (PNG).

:func:`pyplot` sets the file-only Agg backend once for all of them.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputError
from ..core.params import SrlParams
from ..core.phases import phase_spans
from ..model.arm import JOINT_NAMES

if TYPE_CHECKING:
    from ..design.sweep import DesignRow
    from ..pipeline import PlanResult
    from ..wearer.load import WearerLoad

__all__ = [
    "pyplot",
    "save",
    "phase_bands",
    "plot_joint_torques",
    "plot_contact_force",
    "plot_wearer_load",
    "plot_coverage",
]


def pyplot():
    """``matplotlib.pyplot`` on the file-only Agg backend (set here, once, for every report plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: str | Path, title: str | None = None, **title_options) -> Path:
    """Title, lay out and write ``fig`` to ``path`` (PNG, 110 dpi), then close it."""
    if title is not None:
        fig.suptitle(title, **title_options)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path


def phase_bands(ax, traj) -> None:
    """Shade the phases alternately and label each at its start (labels staggered)."""
    for n, span in enumerate(phase_spans(traj.t, traj.phase)):
        ax.axvspan(span.start_s, span.end_s, alpha=0.05 if n % 2 else 0.12, color="grey", lw=0)
        y = 1.01 + 0.07 * (n % 2)
        ax.text(span.start_s, y, span.kind, transform=ax.get_xaxis_transform(), fontsize=7, va="bottom")


def plot_joint_torques(result: PlanResult, path: str | Path) -> Path:
    """Joint torques against their limits over time (PNG)."""
    plt = pyplot()
    traj = result.trajectory
    arm = result.wearer.arm
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for j, (ax, name) in enumerate(zip(axes, JOINT_NAMES, strict=False)):
        ax.plot(traj.t, traj.tau[:, j], label=f"{name} torque")
        for sign in (1, -1):
            ax.axhline(sign * arm.torque_limit[j], color="r", ls="--", lw=1)
        ax.set_ylabel("[N·m]")
        ax.legend(loc="lower right", fontsize=8)
        phase_bands(ax, traj)
    axes[-1].set_xlabel("time [s]")
    return save(fig, path, f"{result.task.name}: joint torques vs limits")


def plot_contact_force(result: PlanResult, path: str | Path) -> Path:
    """Contact force (normal and tangential) over time (PNG)."""
    plt = pyplot()
    traj = result.trajectory
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(traj.t, traj.force_on_env[:, 0], label="normal (into the wall)")
    ax.plot(traj.t, traj.force_on_env[:, 1], label="tangential (up)")
    mu = result.task.contact.friction
    ax.plot(traj.t, mu * np.maximum(traj.force_on_env[:, 0], 0.0), "r--", lw=1, label="friction cone  μ·F_n")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[N]")
    ax.legend(fontsize=8)
    phase_bands(ax, traj)
    return save(fig, path, f"{result.task.name}: contact force")


def plot_wearer_load(load: WearerLoad, path: str | Path) -> Path:
    """Per-joint peak fraction of the effort limit, and the fractions over time if there are several instants."""
    plt = pyplot()
    path = Path(path)
    many = load.t.shape[0] > 1
    fig, axes = plt.subplots(1, 2 if many else 1, figsize=(12 if many else 7, 4.5), squeeze=False)
    ax = axes[0, 0]
    y = np.arange(len(load.joint_names))
    ax.barh(y, 100 * load.peak_fraction, color="tab:orange")
    ax.set_yticks(y, load.joint_names, fontsize=8)
    ax.set_xlabel("peak added torque [% of effort limit]")
    ax.set_title("Wearer's added joint load")
    for i, tau in enumerate(load.peak_torque_Nm):
        ax.text(100 * load.peak_fraction[i], i, f" {tau:+.1f} N·m", va="center", fontsize=7)
    if many:
        ax = axes[0, 1]
        order = np.argsort(load.peak_fraction)[::-1][:6]
        for i in order:
            ax.plot(load.t, 100 * load.fraction_of_limit[:, i], label=load.joint_names[i])
        ax.set_xlabel("time [s]")
        ax.set_ylabel("|added torque| [% of limit]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return save(fig, path)


def plot_coverage(rows: list[DesignRow], path: str | Path) -> Path:
    """Feasible-task coverage vs each varied parameter (default design marked)."""
    plt = pyplot()
    path = Path(path)
    base = next((r for r in rows if not r.overrides), None)
    keys = sorted({k for r in rows for k in r.overrides})
    if not keys:
        raise InputError("plot_coverage needs rows that vary at least one parameter")
    defaults = SrlParams.default()
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.2), squeeze=False, sharey=True)
    for ax, key in zip(axes[0], keys, strict=True):
        section, name = key.split(".")
        default_value = getattr(getattr(defaults, section), name)
        pts = [(r.overrides[key], r.n_feasible) for r in rows if set(r.overrides) == {key}]
        if base is not None:
            pts.append((default_value, base.n_feasible))
        pts.sort()
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-")
        if base is not None:
            ax.plot([default_value], [base.n_feasible], "r*", ms=12, label="default")
        ax.set_xlabel(key, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("feasible tasks")
    n = len(rows[0].tasks) if rows else 0
    axes[0, 0].set_ylim(-0.5, n + 0.5)
    return save(fig, path, f"Feasible-task coverage ({rows[0].evaluator.value} evaluator, {n} tasks)", fontsize=10)
