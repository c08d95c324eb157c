"""The bench's PI gains, the start of the arm's tuning: tuned once per line, kept in memory and on disk.

They depend on the line's parameters only (:func:`~srl_planner.actuation.pi_tuning.tune_pi` on the
paper's one-DOF bench), so a pipeline can tune them while its planner works
(:func:`prefetch_bench_gains`); one lock keeps it to one tuning per loop.
"""

from __future__ import annotations

import functools
import threading

from ..actuation.force_control import Controller, PIGains
from ..actuation.line_model import LineModel
from ..core.params import SrlParams
from . import gain_cache

__all__ = ["bench_gains", "prefetch_bench_gains", "gains_json", "gains_of"]

_LOCK = threading.Lock()  # one tuning of a bench loop at a time (a prefetch and its user)


def bench_gains(bench: LineModel, controller: Controller) -> PIGains:
    """The bench tuning of one loop (cached in memory and on disk: it depends on the line's parameters only)."""
    with _LOCK:
        return _cached(bench, Controller(controller))


@functools.lru_cache(maxsize=8)
def _cached(bench: LineModel, controller: Controller) -> PIGains:
    def tune() -> dict:
        from ..actuation.pi_tuning import tune_pi  # scipy.optimize and python-control: only to tune (0.25 s)

        return {"gains": gains_json(tune_pi(bench, controller).gains)}

    return gain_cache.cached(("bench", repr(bench), controller.value), tune, lambda value: gains_of(value["gains"]))


def prefetch_bench_gains(params: SrlParams) -> threading.Thread:
    """Start the bench tuning of both PI loops of ``params`` in a background thread; join it before forking.

    What the tracking of a new design needs first (about 2 s of tuning), done while the caller
    works: the C compiler's run for a new structure leaves the interpreter free. A failure in
    the thread is left for the tracking to meet again (and report) when it asks for the gains.
    """
    bench = LineModel.from_params(params)

    def tune() -> None:
        for controller in (Controller.FORCE_PI, Controller.PRESSURE_PI):
            try:
                bench_gains(bench, controller)
            except Exception:  # noqa: BLE001 - raised again where the gains are used
                return

    thread = threading.Thread(target=tune, name="srl-bench-gains", daemon=True)
    thread.start()
    return thread


def gains_json(gains: PIGains) -> list[float]:
    """``[kp, ki_per_s]`` of ``gains``, JSON-ready."""
    return [float(gains.kp), float(gains.ki_per_s)]


def gains_of(value) -> PIGains:
    """The :class:`PIGains` of a :func:`gains_json` value."""
    kp, ki = value
    return PIGains(float(kp), float(ki))
