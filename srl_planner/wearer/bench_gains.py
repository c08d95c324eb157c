"""The bench's PI gains, the start of the arm's tuning: tuned once per line, kept in memory and on disk.

They depend on the line's parameters only (:func:`~srl_planner.actuation.pi_tuning.tune_pi` on the
paper's one-DOF bench), so a pipeline can tune them while its planner works (in a forked child,
``srl_planner.pipeline``, or in a thread: :func:`prefetch_bench_gains`); one lock keeps it to one
tuning per loop in a process, and :func:`keep_json` keeps a child's tuning in its parent.
"""

from __future__ import annotations

import os
import threading

from ..actuation.force_control import Controller, PIGains
from ..actuation.line_model import LineModel
from ..core.params import SrlParams
from . import gain_cache

__all__ = [
    "LOOPS",
    "bench_gains",
    "known",
    "tuned_json",
    "keep_json",
    "prefetch_bench_gains",
    "gains_json",
    "gains_of",
]

LOOPS = (Controller.FORCE_PI, Controller.PRESSURE_PI)  # the bench's tuned loops
_LOCK = threading.RLock()  # one tuning of a bench loop at a time (a prefetch and its user)
_MEMORY: dict[tuple[LineModel, Controller], PIGains] = {}  # this process's, the _MEMORY_SIZE last used
_MEMORY_SIZE = 8


def _new_lock() -> None:
    """A forked child's own lock: another thread of the parent may have held the parent's at the fork."""
    global _LOCK
    _LOCK = threading.RLock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_new_lock)


def _key_parts(bench: LineModel, controller: Controller) -> tuple:
    return ("bench", repr(bench), controller.value)


def _decode(value: dict) -> PIGains:
    return gains_of(value["gains"])


def bench_gains(bench: LineModel, controller: Controller) -> PIGains:
    """The bench tuning of one loop (cached in memory and on disk: it depends on the line's parameters only)."""
    controller = Controller(controller)
    with _LOCK:
        found = _MEMORY.get((bench, controller))
        if found is None:

            def tune() -> dict:
                from ..actuation.pi_tuning import tune_pi  # scipy.optimize and python-control: only to tune

                return {"gains": gains_json(tune_pi(bench, controller).gains)}

            found = gain_cache.cached(_key_parts(bench, controller), tune, _decode)
        _remember(bench, controller, found)  # the last used
        return found


def _remember(bench: LineModel, controller: Controller, gains: PIGains) -> None:
    with _LOCK:
        _MEMORY.pop((bench, controller), None)
        _MEMORY[(bench, controller)] = gains
        while len(_MEMORY) > _MEMORY_SIZE:
            del _MEMORY[next(iter(_MEMORY))]


def known(bench: LineModel) -> bool:
    """Whether both loops of ``bench`` are tuned already: in this process's memory, or on disk (then kept in memory)."""
    with _LOCK:
        for controller in LOOPS:
            if (bench, controller) not in _MEMORY:
                found = gain_cache.stored(_key_parts(bench, controller), _decode)
                if found is None:
                    return False
                _remember(bench, controller, found)
    return True


def tuned_json(bench: LineModel) -> dict[str, list[float]]:
    """:func:`bench_gains` of both loops (tuned unless known), JSON-ready by loop name (for :func:`keep_json`)."""
    return {c.value: gains_json(bench_gains(bench, c)) for c in LOOPS}


def keep_json(bench: LineModel, value: dict | None) -> None:
    """Keep a :func:`tuned_json` value (e.g. a forked child's) as this process's bench gains of ``bench``."""
    for name, gains in (value or {}).items():
        _remember(bench, Controller(name), gains_of(gains))


def prefetch_bench_gains(params: SrlParams) -> threading.Thread:
    """Start :func:`tuned_json` of ``params``' line in a background thread; join it before forking.

    What the tracking of a new design needs first (about 2 s of tuning), done while the caller
    works: the C compiler's run for a new structure leaves the interpreter free. A failure is left
    for the tracking to meet again (and report) when it asks for the gains. Where forking is
    possible the pipeline prepares the tracking in a child process instead
    (:func:`srl_planner.core.forked.standby`): a Python thread beside the planner's CasADi calls
    slows both.
    """
    bench = LineModel.from_params(params)

    def tune() -> None:
        try:
            tuned_json(bench)
        except Exception:  # noqa: BLE001 - raised again where the gains are used
            pass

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
