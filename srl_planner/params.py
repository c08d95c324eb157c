"""Re-export of :mod:`srl_planner.core.params` (the home); kept so existing imports work."""

from .core.params import *  # noqa: F403
from .core.params import __all__  # noqa: F401
