"""The readable summary of a plan: verdict, violations, the limit table, the wearer's load, tracking."""

from __future__ import annotations

import numpy as np

from ..core.inputs import printable
from ..pipeline import PlanResult

__all__ = ["summary"]


def summary(result: PlanResult) -> str:
    """Readable multi-line summary: verdict, violations, and every limit's peak and margin."""
    lines = [
        f"Task {result.task.name}: {'FEASIBLE' if result.feasible else 'INFEASIBLE'}"
        f"  (planned in {result.solve_time_s:.2f} s)"
    ]
    if result.task.description:
        lines.append(f"  {printable(result.task.description)}")  # a file's text: never a terminal escape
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
    load = result.wearer_load
    if load is not None:
        worst = int(np.argmax(load.peak_fraction))
        k = int(np.argmax(np.linalg.norm(load.mount_force_N, axis=1)))
        force = load.mount_force_N[k]
        lines += [
            "",
            f"  wearer load: worst {load.joint_names[worst]} {load.peak_torque_Nm[worst]:+.2f} N·m"
            f" ({100 * load.peak_fraction[worst]:.1f} % of its effort limit) at t = {load.peak_time_s[worst]:.2f} s;"
            f" mount force ({force[0]:.1f}, {force[1]:.1f}, {force[2]:.1f}) N",
        ]
    tracking = result.tracking
    if tracking is not None:
        holds = bool(np.any(tracking.results[0].run.reference.hold))
        drill = "no drilling" if tracking.drilling is None else ("with drilling" if holds else "no hold to drill in")
        selected = None if tracking.selected is None else tracking.selected.value
        lines.append(f"  force tracking in contact ({drill}; task controller {selected}):")
        for r in tracking.results:
            if r.run.diverged:
                finite = np.flatnonzero(np.isfinite(r.run.force_N))
                stop = r.run.reference.t_s[finite[-1] if finite.size else 0]
                lines.append(f"    {r.name:<12} DIVERGED at t = {stop:.3f} s (the simulation stopped)")
                continue
            lo, hi = r.run.band_N()
            lost = r.run.contact_lost_s
            lines.append(
                f"    {r.name:<12} band {lo:+.2f} / {hi:+.2f} N, RMS {r.run.rms_N():.2f} N"
                f"{'' if lost is None else f', contact lost at t = {lost:.3f} s'}"
                f"{'' if r.run.stable else ', UNSTABLE'}"
            )
    return "\n".join(lines)
