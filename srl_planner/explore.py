"""Re-export of :mod:`srl_planner.design.sweep` and :mod:`srl_planner.design.pool` (their home).

Kept so existing imports work.
"""

from .design.pool import (  # noqa: F401
    run_sweep,
)
from .design.sweep import (  # noqa: F401
    DESIGN_VARIABLES,
    DesignRow,
    DesignVariable,
    Evaluator,
    default_sweep,
    evaluate_design,
    format_table,
    grid_sweep,
)
from .report.plots import plot_coverage  # noqa: F401

__all__ = [
    "plot_coverage",
    "Evaluator",
    "DesignVariable",
    "DESIGN_VARIABLES",
    "DesignRow",
    "evaluate_design",
    "default_sweep",
    "grid_sweep",
    "format_table",
    "run_sweep",
]
