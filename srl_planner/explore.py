"""Re-export of :mod:`srl_planner.design.sweep`, :mod:`srl_planner.design.pool` and the coverage plot (their homes).

Kept so existing imports work.
"""

from .design import pool, sweep
from .design.pool import *  # noqa: F403
from .design.sweep import *  # noqa: F403
from .report.plots import plot_coverage

__all__ = [*sweep.__all__, *pool.__all__, "plot_coverage"]
