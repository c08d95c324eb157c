"""Re-export of :mod:`srl_planner.core.errors` (its home); kept so existing imports work."""

from .core.errors import (  # noqa: F401
    InputError,
    JointRangeError,
    ParameterError,
    ReachError,
    SolverError,
    SrlError,
    TaskError,
    as_finite_vector,
    finite_in_range,
)

__all__ = [
    "SrlError",
    "ParameterError",
    "TaskError",
    "InputError",
    "ReachError",
    "JointRangeError",
    "SolverError",
    "as_finite_vector",
    "finite_in_range",
]
