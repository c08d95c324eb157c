"""What a command tells the user while it works: stage lines and progress bars on stderr.

* :class:`Stages` prints one line when a stage starts (``srl-plan plan: planning
  panel_hold_drilling (7.3 s, 730 intervals)…``) and, for stages that took more than
  a second, the time they took; ``--quiet`` silences it. Stdout stays the result only.
* :func:`progress_bar` is a tqdm bar with ETA that starts at 0/N; it is drawn only
  when stderr is a terminal and ``--quiet`` is not given.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from .core import interrupt

__all__ = ["Stages", "progress_bar", "stderr_is_tty"]

SLOW_STAGE_S = 1.0  # [s] a stage that took longer is reported with its time


def stderr_is_tty(stream: TextIO | None = None) -> bool:
    """Whether ``stream`` (default stderr) is a terminal."""
    stream = stream or sys.stderr
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class Stages:
    """Stage lines of one command on stderr.

    Args:
        command: the sub-command (``"plan"``), shown as ``srl-plan plan: ...``.
        quiet: print nothing.
        stream: where the lines go (default: stderr at the time of each line).
    """

    def __init__(self, command: str, *, quiet: bool = False, stream: TextIO | None = None):
        self.command = command
        self.quiet = bool(quiet)
        self.stream = stream
        self._name: str | None = None
        self._start = 0.0

    def _print(self, text: str) -> None:
        if not self.quiet:
            print(f"srl-plan {self.command}: {text}", file=self.stream or sys.stderr, flush=True)

    def start(self, text: str) -> None:
        """End the current stage and start ``text`` (printed at once, with an ellipsis).

        A Ctrl-C or SIGTERM that arrived and was swallowed (:mod:`srl_planner.core.interrupt`) is raised here.
        """
        interrupt.check()
        self.done()
        self._name, self._start = text, time.perf_counter()
        self._print(f"{text}…")

    def done(self) -> None:
        """End the current stage; its time is printed when it took more than a second."""
        if self._name is None:
            return
        elapsed = time.perf_counter() - self._start
        if elapsed > SLOW_STAGE_S:
            self._print(f"{self._name.split(' (')[0]}: {elapsed:.1f} s")
        self._name = None

    def note(self, text: str) -> None:
        """A line that is not a stage (e.g. waiting for a lock)."""
        self._print(text)


def progress_bar(total: int, *, desc: str, unit: str, quiet: bool = False, stream: TextIO | None = None):
    """A tqdm bar from 0/``total`` with ETA on stderr; disabled unless stderr is a terminal and not ``quiet``."""
    from tqdm import tqdm

    stream = stream or sys.stderr
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=stream,
        disable=quiet or not stderr_is_tty(stream),
        dynamic_ncols=True,
        leave=True,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}] {postfix}",
    )
