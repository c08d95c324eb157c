"""Ctrl-C and SIGTERM that no library can swallow: remembered, and raised again at the next checkpoint.

Python turns SIGINT into a ``KeyboardInterrupt`` wherever the main thread happens to be, and
a library can catch it there and carry on: CasADi's Python wrapper does while it builds
expressions (``__matmul__`` asks for ``shape`` inside a ``try``), and CPython prints and drops
an exception raised in an at-fork hook. A cold plan then ran to its end and exited 0: 2 of 30
SIGINTs sent 0.6-3.6 s into a cold ``srl-plan plan``, 7 of 30 sent 0.55-0.8 s into it (while the
knot roles' expressions are built). SIGTERM's default action ended the process at once: the C
compilers it had started (in their own sessions) ran on, and their ``.build-*`` folder stayed
in the cache.

:func:`handlers` (the CLI's ``main``, for the command's length) installs handlers that remember
the signal before they raise: ``KeyboardInterrupt`` for SIGINT, as Python's own handler does,
and :class:`Terminated` (a ``SystemExit``, status 143) for SIGTERM, so the command unwinds: its
``finally`` blocks stop the compilers and its forked children and remove its temporary folders.
:func:`check` raises the remembered signal again. The stage lines
(:class:`srl_planner.progress.Stages`), the compilers' wait
(:func:`srl_planner.planning.compiled.run_compilers`) and the CLI once the command returns call
it, so a swallowed signal stops the command at the next of them (exit 130 or 143). A command
that stops on Ctrl-C by design (``srl-plan view`` serving until then) calls :func:`handled`.
Without :func:`handlers` (a library user's own process) nothing changes: :func:`check` never
raises. A child forked by :mod:`srl_planner.core.forked` never runs these handlers
(:func:`ours` tells them apart; SIGTERM and SIGINT are held back across the fork until the
child has its own); the sweep's pool workers use :func:`stop_unwinds`. A signal that lands inside
a CasADi solve comes back as a ``SystemError`` (the planner's solver call raises the signal's
exception instead), and the CLI reports any error that follows a signal as that signal.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Terminated", "handlers", "stop_unwinds", "check", "handled", "requested", "ours"]

_REQUESTED: list[int | None] = [None]  # the signal that asked the command to stop


class Terminated(SystemExit):
    """SIGTERM, turned into an exception so that the command unwinds; exit status 143 (128 + 15)."""

    def __init__(self, *args) -> None:  # any arguments: however it is unpickled (tblib skips __init__)
        super().__init__(self.code)

    @property
    def code(self) -> int:
        """The exit status, 143, also for an instance made without ``__init__``."""
        return 128 + int(signal.SIGTERM)


def _raise(signum: int) -> None:
    if signum == signal.SIGTERM:
        raise Terminated
    raise KeyboardInterrupt


def _on_signal(signum, frame) -> None:
    _REQUESTED[0] = signum
    _raise(signum)


def ours(handler) -> bool:
    """Whether ``handler`` (a ``signal.getsignal`` result) is one this module installed."""
    return handler is _on_signal


@contextlib.contextmanager
def handlers():
    """SIGINT and SIGTERM remembered and raised (module docstring) inside the block; the old handlers after it.

    Main thread only (elsewhere nothing is installed); a signal ignored or handled otherwise at
    the start keeps its disposition. The remembered signal is cleared at the start.
    """
    _REQUESTED[0] = None
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for signum, default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
        if signal.getsignal(signum) is default:
            previous[signum] = signal.signal(signum, _on_signal)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def stop_unwinds() -> None:
    """In a worker process: SIGTERM raises :class:`Terminated` (its ``finally`` blocks run), SIGINT is ignored.

    For the sweep's pool workers: the parent decides on Ctrl-C and stops them with SIGTERM.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_signal)


def requested() -> int | None:
    """The signal (SIGINT or SIGTERM) that arrived since :func:`handlers` began, or ``None``."""
    return _REQUESTED[0]


def handled() -> None:
    """The caller caught the ``KeyboardInterrupt`` on purpose: forget it."""
    _REQUESTED[0] = None


def check() -> None:
    """Raise the SIGINT (``KeyboardInterrupt``) or SIGTERM (:class:`Terminated`) that arrived, perhaps swallowed."""
    if _REQUESTED[0] is not None:
        _raise(_REQUESTED[0])
