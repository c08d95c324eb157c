"""Re-export of :mod:`srl_planner.core.limits` (its home); kept so existing imports work."""

from .core.limits import Capacity, Limit, LimitPeak, Verdict, Violation, violations_of  # noqa: F401

__all__ = ["Capacity", "Limit", "LimitPeak", "Verdict", "Violation", "violations_of"]
