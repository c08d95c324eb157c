"""Re-export of :mod:`srl_planner.core.limits` (the home); kept so existing imports work."""

from .core.limits import *  # noqa: F403
from .core.limits import __all__  # noqa: F401
