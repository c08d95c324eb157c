"""The paper's tracking experiment on the one-DOF bench (Section IV-C) and its step figures.

The reference: a step 50 -> 250 N, then a 100 N logarithmic chirp up to 6 Hz. The figures:
10-90 % rise time and overshoot of the step (python-control's ``step_info``), RMS error of the chirp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError

__all__ = ["ExperimentReference", "StepMetrics", "paper_experiment_reference", "step_metrics", "rise_time_s"]


@dataclass(frozen=True)
class ExperimentReference:
    """The paper's tracking experiment (Section IV-C): step 50 -> 250 N, then a log chirp.

    Assumptions (durations and chirp start are not in the paper): step at 0.1 s, 0.9 s hold,
    then ``250 + 100 sin(phase)`` N sweeping logarithmically 0.1 -> 6 Hz over 5 s.
    """

    t_s: np.ndarray
    force_ref_N: np.ndarray
    step_time_s: float
    chirp_start_s: float
    low_N: float
    high_N: float

    def chirp_rms_error_N(self, force_N: np.ndarray) -> float:
        """RMS of ``force_ref_N - force_N`` over the chirp [N]."""
        chirp = self.t_s >= self.chirp_start_s
        return float(np.sqrt(np.mean((self.force_ref_N[chirp] - np.asarray(force_N)[chirp]) ** 2)))

    def step(self, force_N: np.ndarray) -> StepMetrics:
        """Rise time and overshoot of ``force_N`` on the step (until the chirp starts)."""
        return step_metrics(self.t_s, force_N, self.step_time_s, self.low_N, self.high_N, self.chirp_start_s)


def paper_experiment_reference(
    dt_s: float,
    *,
    low_N: float = 50.0,
    high_N: float = 250.0,
    amplitude_N: float = 100.0,
    step_time_s: float = 0.1,
    hold_s: float = 0.9,
    chirp_duration_s: float = 5.0,
    f0_Hz: float = 0.1,
    f1_Hz: float = 6.0,
) -> ExperimentReference:
    """Build the reference force of the paper's experiment, sampled every ``dt_s`` [s]."""
    for name, v in (("dt_s", dt_s), ("hold_s", hold_s), ("chirp_duration_s", chirp_duration_s), ("f0_Hz", f0_Hz)):
        if not (math.isfinite(v) and v > 0.0):
            raise InputError(f"{name} = {v!r} must be positive and finite")
    if not f1_Hz > f0_Hz:
        raise InputError(f"f1_Hz = {f1_Hz!r} must exceed f0_Hz = {f0_Hz!r}")
    chirp_start = step_time_s + hold_s
    t = np.arange(0.0, chirp_start + chirp_duration_s, dt_s)
    F = np.where(t < step_time_s, low_N, high_N).astype(float)
    tc = t[t >= chirp_start] - chirp_start
    from scipy import signal as sps

    F[t >= chirp_start] = high_N + amplitude_N * sps.chirp(
        tc, f0_Hz, chirp_duration_s, f1_Hz, method="logarithmic", phi=-90.0
    )
    for a in (t, F):
        a.setflags(write=False)
    return ExperimentReference(t, F, step_time_s, chirp_start, low_N, high_N)


@dataclass(frozen=True)
class StepMetrics:
    """Response of a force to a reference step (``control.step_info`` on the step window).

    Attributes:
        rise_time_s: 10-90 % rise time [s] (sample resolution, ``dt``); ``nan`` if 90 % is never reached.
        overshoot_pct: peak above the final level, in % of the step height.
        peak_N: largest force in the window [N].
        time_to_90_s: time from the step command to the first sample at 90 % of the step [s]
            (``nan`` if never): the rise time including the delay before the force starts to move.
            The paper does not define its rise time; read this way the model matches its open
            loop and its load-cell loop (README, "Where the model departs from the bench").

    """

    rise_time_s: float
    overshoot_pct: float
    peak_N: float
    time_to_90_s: float = math.nan


def step_metrics(
    t_s: np.ndarray, y: np.ndarray, step_time_s: float, low: float, high: float, end_s: float | None = None
) -> StepMetrics:
    """Rise time and overshoot of ``y`` after a step ``low -> high`` at ``step_time_s`` (until ``end_s``).

    The window is shifted to start at 0 (``y - low``, final value ``high - low``) and handed to
    python-control's ``step_info``.
    """
    import control

    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    window = (t >= step_time_s) & (t < (math.inf if end_s is None else end_s))
    if np.count_nonzero(window) < 2:
        raise InputError(f"step window from {step_time_s!r} s to {end_s!r} s holds fewer than two samples")
    span = high - low
    shifted = y[window] - low
    reached = shifted >= 0.9 * span
    if not np.any(reached):
        return StepMetrics(math.nan, 0.0, float(y[window].max()))
    info = control.step_info(shifted, timepts=t[window] - step_time_s, final_output=span)
    to_90 = float(t[window][int(np.argmax(reached))] - step_time_s)
    return StepMetrics(float(info["RiseTime"]), float(info["Overshoot"]), float(y[window].max()), to_90)


def rise_time_s(t_s: np.ndarray, y: np.ndarray, step_time_s: float, low: float, high: float) -> float:
    """10-90 % rise time [s] of ``y`` after a step ``low -> high`` at ``step_time_s`` (:func:`step_metrics`)."""
    return step_metrics(t_s, y, step_time_s, low, high).rise_time_s
