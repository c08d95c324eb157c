"""Ctrl-C that no library can swallow: remembered, and raised again at the next checkpoint.

Python turns SIGINT into a ``KeyboardInterrupt`` wherever the main thread happens to be, and
a library can catch it there and carry on: CasADi's Python wrapper does while it builds
expressions (``__matmul__`` asks for ``shape`` inside a ``try``), and CPython prints and drops
an exception raised in an at-fork hook. A cold plan then ran to its end and exited 0 (2 in 30
SIGINTs sent 0.6-3.6 s into a cold ``srl-plan plan``).

:func:`install` (the CLI's ``main``) replaces the SIGINT handler by one that remembers the
interrupt before it raises, as Python's own does; :func:`check` raises it again. The stage
lines (:class:`srl_planner.progress.Stages`), the compilers' wait
(:func:`srl_planner.planning.compiled.run_compilers`) and the CLI once the command returns call
it, so a swallowed Ctrl-C stops the command at the next of them with exit 130. A command that
stops on Ctrl-C by design (``srl-plan view`` serving until then) calls :func:`handled`. Without
:func:`install` (a library user's own process) nothing changes: :func:`check` never raises.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["install", "check", "handled", "requested"]

_REQUESTED = [False]


def _on_sigint(signum, frame) -> None:
    _REQUESTED[0] = True
    raise KeyboardInterrupt


def install() -> None:
    """Remember every SIGINT of this process from now (main thread only; a SIGINT ignored at start stays ignored)."""
    _REQUESTED[0] = False
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)


def requested() -> bool:
    """Whether a SIGINT arrived since :func:`install`."""
    return _REQUESTED[0]


def handled() -> None:
    """The caller caught the ``KeyboardInterrupt`` on purpose: forget it."""
    _REQUESTED[0] = False


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT arrived (and was perhaps swallowed) since :func:`install`."""
    if _REQUESTED[0]:
        raise KeyboardInterrupt
