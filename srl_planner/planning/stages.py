"""Stage lines on stderr for a command that runs over a second ("building", "solving", "allocating", ...).

One helper for every command: :class:`StageLog` is called with a stage name as the
work enters it. Nothing is printed during the first second (a quick command stays
silent); after that, the current stage is printed once the second has passed, and
every later stage as it starts.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

__all__ = ["StageLog", "QUIET_S"]

QUIET_S = 1.0  # [s] a command this quick prints no stages


class StageLog:
    """Callable stage printer: ``log("solving")``.

    Args:
        prog: prefix of each line (e.g. ``"srl-plan plan"``).
        stream: where lines go (default stderr).
        quiet_s: silence at the start [s].
    """

    def __init__(self, prog: str, stream: TextIO | None = None, quiet_s: float = QUIET_S):
        self.prog = prog
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self.current: str | None = None
        self._printed: str | None = None
        self._lock = threading.Lock()
        self._timer = threading.Timer(quiet_s, self._flush)
        self._timer.daemon = True
        self._timer.start()

    def _emit(self) -> None:
        if self.current is not None and self.current != self._printed:
            elapsed = time.perf_counter() - self.start
            print(f"{self.prog}: {self.current} ({elapsed:.1f} s)", file=self.stream, flush=True)
            self._printed = self.current

    def _flush(self) -> None:
        with self._lock:
            self._emit()

    def __call__(self, stage: str) -> None:
        """Enter ``stage`` (printed now when the quiet second is over)."""
        with self._lock:
            self.current = stage
            if not self._timer.is_alive():
                self._emit()

    def close(self) -> None:
        """Stop the timer (the command is done)."""
        self._timer.cancel()
