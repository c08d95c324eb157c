"""Writing a plan's report folder: ``plan.json``, the plots and the 3-D scene."""

from __future__ import annotations

import json
from pathlib import Path

from ..pipeline import PlanResult
from .plots import plot_contact_force, plot_joint_torques, plot_wearer_load

__all__ = ["write_report", "limit_names"]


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
            from .actuation_plots import plot_allocation

            written["allocation"] = Path(
                plot_allocation(result.allocation, result.trajectory.t, out / "allocation.png")
            )
        if scene:
            from ..viz import export_html

            written["scene"] = Path(export_html(result, out / "scene.html"))
    if result.wearer_load is not None:
        written["wearer_load"] = plot_wearer_load(result.wearer_load, out / "wearer_load.png")
    if result.tracking is not None:
        from .tracking_plot import plot_force_tracking

        written["tracking"] = plot_force_tracking(result.tracking, out / "tracking.png")
    return written


def limit_names(result: PlanResult) -> list[str]:
    """Names of the violated limits, sorted."""
    return sorted({v.limit.value for v in result.verdict.violations})
