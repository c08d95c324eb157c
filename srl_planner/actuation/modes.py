"""The force-control modes of the paper's Fig. 8 (no numerical imports: a task file can name one cheaply)."""

from __future__ import annotations

import enum

__all__ = ["Controller"]


class Controller(enum.StrEnum):
    """The three force controllers of the paper's Fig. 8."""

    OPEN_LOOP = "open_loop"  # I = G1 F_ref
    FORCE_PI = "force_pi"  # PI on the load-cell force error
    PRESSURE_PI = "pressure_pi"  # PI on the master pressure error, P_ref = G2 F_ref
