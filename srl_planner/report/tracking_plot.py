"""Figure of the force tracking: load-cell force vs reference per controller (matplotlib, imported lazily)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import pyplot

__all__ = ["plot_force_tracking", "PAPER_BAND_N"]

PAPER_BAND_N = 2.0  # [N] the paper's drilling band around the 23 N reference (Section IV-D, "roughly ±2 N")


def plot_force_tracking(report, path: str | Path) -> Path:
    """PNG of each controller's load-cell force against its reference, the paper's ±2 N band and the window."""
    plt = pyplot()
    path = Path(path)
    results = report.results
    fig, axes = plt.subplots(len(results), 1, figsize=(9, 2.6 * len(results)), sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], results, strict=True):
        run, ref = r.run, r.run.reference
        ax.fill_between(
            ref.t_s,
            ref.force_N - PAPER_BAND_N,
            ref.force_N + PAPER_BAND_N,
            color="0.85",
            lw=0,
            label=f"paper's ±{PAPER_BAND_N:g} N",
        )
        ax.plot(ref.t_s, ref.force_N, "k--", lw=1.0, label="reference")
        ax.plot(ref.t_s, run.force_N, lw=0.6, label="load cell")
        if np.any(ref.window):
            w = ref.t_s[ref.window]
            ax.axvline(w[0], color="0.4", lw=0.8, ls=":")
            ax.axvline(w[-1], color="0.4", lw=0.8, ls=":")
        lo, hi = run.band_N()
        lost = run.contact_lost_s
        ax.set_title(
            f"{r.name}: band {lo:+.2f} / {hi:+.2f} N, RMS {run.rms_N():.2f} N, min {run.min_force_N():.1f} N"
            + ("" if lost is None else f", contact lost at {lost:.3f} s")
            + ("" if run.stable else "  UNSTABLE"),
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
