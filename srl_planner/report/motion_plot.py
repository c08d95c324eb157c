"""``joint_motion.png``: joint angles and velocities over time against their limits, with the phases shaded."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model import JOINT_NAMES
from .plots import phase_bands, pyplot

__all__ = ["plot_joint_motion"]


def plot_joint_motion(result, path: str | Path) -> Path:
    """Joint angles q [deg] and velocities v [rad/s] vs time, their limits dashed, the phases shaded and named (PNG).

    Args:
        result: a :class:`~srl_planner.pipeline.PlanResult` with a trajectory.
        path: the PNG to write.
    """
    plt = pyplot()
    traj = result.trajectory
    arm = result.wearer.arm
    fig, axes = plt.subplots(2, 2, figsize=(10, 5.5), sharex=True)
    for j, name in enumerate(JOINT_NAMES):
        ax_q, ax_v = axes[0, j], axes[1, j]
        ax_q.plot(traj.t, np.degrees(traj.q[:, j]), label=f"{name} angle")
        for bound, label in ((arm.lower[j], "joint range"), (arm.upper[j], None)):
            ax_q.axhline(np.degrees(bound), color="r", ls="--", lw=1, label=label)
        ax_q.set_ylabel("q [deg]")
        ax_v.plot(traj.t, traj.v[:, j], label=f"{name} velocity")
        for sign, label in ((1, "velocity limit"), (-1, None)):
            ax_v.axhline(sign * arm.velocity_limit[j], color="r", ls="--", lw=1, label=label)
        ax_v.set_ylabel("v [rad/s]")
        ax_v.set_xlabel("time [s]")
        for ax in (ax_q, ax_v):
            ax.legend(loc="lower right", fontsize=7)
            phase_bands(ax, traj)
    verdict = "feasible" if result.feasible else "infeasible: relaxed plan"
    fig.suptitle(f"{result.task.name}: joint angles and velocities vs limits ({verdict})")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
