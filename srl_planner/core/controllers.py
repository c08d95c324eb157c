"""The force controllers a task may select (the paper's Fig. 8).

Implemented in :mod:`srl_planner.actuation.force_control`.
"""

from __future__ import annotations

import enum

__all__ = ["Controller", "ExtraController"]


class Controller(enum.StrEnum):
    """The three force controllers of the paper's Fig. 8."""

    OPEN_LOOP = "open_loop"
    FORCE_PI = "force_pi"
    PRESSURE_PI = "pressure_pi"


class ExtraController(enum.StrEnum):
    """Task controllers beyond the line's force controllers (:class:`Controller`)."""

    MPC = "mpc"  # receding-horizon MPC on OSQP (srl_planner.mpc)
