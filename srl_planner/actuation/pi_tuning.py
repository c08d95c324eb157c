"""PI gains of the two feedback loops, tuned on the paper's bench experiment.

Both gains are free. The optimisation runs the paper's reference (step 50 -> 250 N, then a 100 N
logarithmic chirp to 6 Hz; :func:`~srl_planner.actuation.bench_reference.paper_experiment_reference`)
through the discrete closed loop with the clutch current limits and minimises

    J(kp, ki) = e_step / e_step,OL + e_chirp / e_chirp,OL

the RMS force error [N] of the load cell over the step window and over the chirp, each relative
to the open loop's (the paper judges its controllers on both halves of the experiment), subject to
a gain margin of at least ``TUNING_GAIN_MARGIN_DB`` (6 dB) on the tuned loop: the closed loop
must stay stable with both gains doubled (closed-loop eigenvalues inside the unit circle).

Method: a log grid over ``(kp, ki)``, the best feasible point refined by Nelder-Mead in
``(log kp, log ki)`` with infeasible points rejected. Each evaluation is
:func:`~srl_planner.actuation.force_control.simulate` with the current limits (linear by modes
when the command stays inside ``[0, I_max]``, sample by sample with conditional integration
otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..core.errors import InputError, SolverError
from .bench_reference import ExperimentReference, paper_experiment_reference
from .force_control import (
    Controller,
    PIGains,
    measured_signal,
    simulate,
    simulate_signals,
)
from .line_model import LineModel, Signal
from .loop_analysis import LoopMargins, loop_margins, max_stable_gain, spectral_radius

__all__ = [
    "TUNING_GAIN_MARGIN_DB",
    "TuningPoint",
    "TunedPI",
    "ParetoPoint",
    "evaluate_gains",
    "tune_pi",
    "tuned_pi_at",
    "pareto_front",
]

TUNING_GAIN_MARGIN_DB = 6.0  # [dB] least gain margin of a tuned loop
_KP_RANGE = (1e-2, 1e1)  # [N/N] search box of kp
_KI_RANGE = (1e-1, 1e3)  # [1/s] search box of ki
_GRID = 9  # points per axis of the initial grid


@dataclass(frozen=True)
class TuningPoint:
    """One pair of gains run through the paper's experiment.

    Attributes:
        gains: the gains.
        rise_time_s: 10-90 % rise time of the load-cell force on the step [s].
        overshoot_pct: its overshoot [% of the step].
        step_rms_N: RMS load-cell force error over the step window [N].
        chirp_rms_N: RMS load-cell force error over the chirp [N].
        objective: ``J`` of the module docstring (2 for the open loop).
        saturated: the current limits were reached.

    """

    gains: PIGains
    rise_time_s: float
    overshoot_pct: float
    step_rms_N: float
    chirp_rms_N: float
    objective: float
    saturated: bool


@dataclass(frozen=True)
class TunedPI:
    """Result of :func:`tune_pi`.

    Attributes:
        controller: FORCE_PI or PRESSURE_PI.
        gains: the tuned gains.
        margins: their margins (python-control, discrete loop).
        gain_margin_eig_dB: the gain margin from the closed-loop eigenvalues (root-locus scan) [dB].
        point: the tuned gains' figures on the paper's experiment.
        open_loop: the open loop's figures on the same experiment.
        rule: the tuning rule in words.

    """

    controller: Controller
    gains: PIGains
    margins: LoopMargins
    gain_margin_eig_dB: float | None
    point: TuningPoint
    open_loop: TuningPoint
    rule: str


class _Experiment:
    """The reference, the open loop's errors, and a fast evaluator of one loop's gains."""

    def __init__(self, model: LineModel, controller: Controller, reference: ExperimentReference | None):
        self.model = model
        self.controller = Controller(controller)
        self.reference = paper_experiment_reference(model.dt_s) if reference is None else reference
        ref = self.reference
        self.step_window = (ref.t_s >= ref.step_time_s) & (ref.t_s < ref.chirp_start_s)
        self.chirp_window = ref.t_s >= ref.chirp_start_s
        self.newton_per_A = model.current_gain_N_per_A
        self.u_max = model.hydraulics.clutch_current_max_A * self.newton_per_A
        ol = simulate(model, Controller.OPEN_LOOP, ref.force_ref_N)
        self.ol_step, self.ol_chirp = self._errors(ol.load_cell_force_N)
        self.open_loop = self._point(None, ol.load_cell_force_N, bool(ol.saturated.any()))

    def _errors(self, force_N: np.ndarray) -> tuple[float, float]:
        e = self.reference.force_ref_N - force_N
        return float(np.sqrt(np.mean(e[self.step_window] ** 2))), float(np.sqrt(np.mean(e[self.chirp_window] ** 2)))

    def _point(self, gains: PIGains | None, force_N: np.ndarray, saturated: bool) -> TuningPoint:
        step = self.reference.step(force_N)
        e_step, e_chirp = self._errors(force_N)
        objective = e_step / self.ol_step + e_chirp / self.ol_chirp if hasattr(self, "ol_step") else 2.0
        return TuningPoint(gains, step.rise_time_s, step.overshoot_pct, e_step, e_chirp, objective, saturated)

    def evaluate(self, gains: PIGains) -> TuningPoint:
        """Run ``gains`` through the experiment with the current limits (:func:`simulate`)."""
        out, _, saturated, _ = simulate_signals(
            self.model, self.controller, self.reference.force_ref_N, gains=gains, signals=(Signal.LOAD_CELL_FORCE,)
        )
        return self._point(gains, out[Signal.LOAD_CELL_FORCE], bool(saturated.any()))

    def feasible(self, gains: PIGains, gain_margin_dB: float) -> bool:
        """Stable, and still stable with both gains times ``10^(GM/20)``."""
        factor = 10.0 ** (gain_margin_dB / 20.0)
        model, c = self.model, self.controller
        return spectral_radius(model, c, gains) < 1.0 and spectral_radius(model, c, gains.scaled(factor)) < 1.0


def evaluate_gains(
    model: LineModel, controller: Controller, gains: PIGains, reference: ExperimentReference | None = None
) -> TuningPoint:
    """Figures of ``gains`` on the paper's experiment (fast path of the tuner; equals :func:`simulate`)."""
    measured_signal(controller)
    return _Experiment(model, controller, reference).evaluate(gains)


def _optimise(experiment: _Experiment, gain_margin_dB: float) -> TuningPoint:
    kps = np.geomspace(*_KP_RANGE, _GRID)
    kis = np.geomspace(*_KI_RANGE, _GRID)
    best: TuningPoint | None = None
    for kp in kps:
        for ki in kis:
            gains = PIGains(float(kp), float(ki))
            if not experiment.feasible(gains, gain_margin_dB):
                continue
            point = experiment.evaluate(gains)
            if best is None or point.objective < best.objective:
                best = point
    if best is None:
        raise SolverError(
            f"no PI gains in kp {_KP_RANGE}, ki {_KI_RANGE} keep a {gain_margin_dB:g} dB gain margin"
            f" for {experiment.controller}"
        )
    cache: dict[tuple[float, float], TuningPoint] = {}

    def cost(log_gains: np.ndarray) -> float:
        kp, ki = (float(v) for v in np.exp(log_gains))
        if not (_KP_RANGE[0] <= kp <= _KP_RANGE[1] and _KI_RANGE[0] <= ki <= _KI_RANGE[1]):
            return math.inf
        gains = PIGains(kp, ki)
        if not experiment.feasible(gains, gain_margin_dB):
            return math.inf
        point = experiment.evaluate(gains)
        cache[(kp, ki)] = point
        return point.objective

    start = np.log([best.gains.kp, best.gains.ki_per_s])
    simplex = [start, start + [0.15, 0.0], start + [0.0, 0.3]]
    options = {"xatol": 5e-3, "fatol": 1e-4, "maxfev": 80, "initial_simplex": simplex}
    optimize.minimize(cost, start, method="Nelder-Mead", options=options)
    return min([best, *cache.values()], key=lambda p: p.objective)


def tune_pi(
    model: LineModel,
    controller: Controller,
    gain_margin_dB: float = TUNING_GAIN_MARGIN_DB,
    reference: ExperimentReference | None = None,
) -> TunedPI:
    """Tune ``kp`` and ``ki`` of one loop on the paper's experiment (module docstring).

    Args:
        model: the line and its load (the bench: :meth:`LineModel.from_params`).
        controller: FORCE_PI or PRESSURE_PI.
        gain_margin_dB: least gain margin of the tuned loop [dB], >= 0.
        reference: the experiment; ``None``: the paper's at ``model.dt_s``.

    Raises:
        InputError: open loop, or a negative / non-finite margin.
        SolverError: no gains in the search box keep the margin.

    """
    experiment = _experiment(model, controller, gain_margin_dB, reference)
    return _tuned(experiment, _optimise(experiment, gain_margin_dB), gain_margin_dB)


def tuned_pi_at(
    model: LineModel,
    controller: Controller,
    gains: PIGains,
    gain_margin_dB: float = TUNING_GAIN_MARGIN_DB,
    reference: ExperimentReference | None = None,
) -> TunedPI:
    """What :func:`tune_pi` reports, for the gains it found (stored, e.g. :mod:`srl_planner.wearer.bench_gains`).

    Equal to ``tune_pi(model, controller, gain_margin_dB, reference)`` when ``gains`` are its gains: the same
    figures without the search (one run of the experiment instead of about a hundred).
    """
    experiment = _experiment(model, controller, gain_margin_dB, reference)
    return _tuned(experiment, experiment.evaluate(gains), gain_margin_dB)


def _experiment(
    model: LineModel, controller: Controller, gain_margin_dB: float, reference: ExperimentReference | None
) -> _Experiment:
    measured_signal(controller)
    if not (math.isfinite(gain_margin_dB) and gain_margin_dB >= 0.0):
        raise InputError(f"gain_margin_dB = {gain_margin_dB!r} must be finite and >= 0 [dB]")
    return _Experiment(model, controller, reference)


def _tuned(experiment: _Experiment, point: TuningPoint, gain_margin_dB: float) -> TunedPI:
    """The tuned loop's report: its margins, its largest stable gain and its figures on the experiment."""
    model, controller, gains = experiment.model, experiment.controller, point.gains
    g_max = max_stable_gain(model, controller, gains)
    rule = (
        f"kp, ki free: least RMS error on the step + chirp reference (each relative to the open loop's),"
        f" gain margin >= {gain_margin_dB:g} dB, current limits in the loop"
        f" ({model.line.controller_rate_Hz:g} Hz discrete loop)"
    )
    return TunedPI(
        Controller(controller),
        gains,
        loop_margins(model, controller, gains),
        None if math.isinf(g_max) else 20.0 * math.log10(g_max),
        point,
        experiment.open_loop,
        rule,
    )


@dataclass(frozen=True)
class ParetoPoint:
    """One gain pair on the rise-time / gain-margin trade-off.

    Attributes:
        gain_margin_dB: the loop's gain margin (closed-loop eigenvalues, both gains scaled) [dB].
        point: its figures on the paper's experiment.

    """

    gain_margin_dB: float
    point: TuningPoint


def pareto_front(
    model: LineModel,
    controller: Controller,
    reference: ExperimentReference | None = None,
    grid: int = _GRID,
    max_gain_margin_dB: float = 20.0,
) -> tuple[ParetoPoint, ...]:
    """Non-dominated gains of a ``grid`` x ``grid`` log grid: no other point has a larger margin and a faster rise.

    Points with a gain margin in ``(0, max_gain_margin_dB]`` that reach 90 % of the step;
    sorted by increasing margin (and so increasing rise time).
    """
    measured_signal(controller)
    experiment = _Experiment(model, controller, reference)
    top = 10.0 ** (max_gain_margin_dB / 20.0)
    candidates = []
    for kp in np.geomspace(*_KP_RANGE, grid):
        for ki in np.geomspace(*_KI_RANGE, grid):
            gains = PIGains(float(kp), float(ki))
            factor = _margin_factor(experiment, gains, top)
            if factor is None:
                continue
            point = experiment.evaluate(gains)
            if math.isfinite(point.rise_time_s):
                candidates.append(ParetoPoint(20.0 * math.log10(factor), point))
    candidates.sort(key=lambda c: (c.point.rise_time_s, -c.gain_margin_dB))
    front: list[ParetoPoint] = []
    for c in candidates:  # fastest first: keep a point only if it beats every faster point's margin
        if not front or c.gain_margin_dB > front[-1].gain_margin_dB:
            front.append(c)
    return tuple(front)


def _margin_factor(experiment: _Experiment, gains: PIGains, top: float) -> float | None:
    """Gain factor at which the stable loop turns unstable, searched in (1, top]; ``None`` outside."""
    model, c = experiment.model, experiment.controller

    def excess(factor: float) -> float:
        return spectral_radius(model, c, gains.scaled(factor)) - 1.0

    if excess(1.0) >= 0.0 or excess(top) < 0.0:
        return None
    return float(optimize.brentq(excess, 1.0, top, xtol=1e-6))
