"""Re-export of :mod:`srl_planner.core.resources` (the home); kept so existing imports work."""

from .core.resources import *  # noqa: F403
from .core.resources import __all__  # noqa: F401
