"""Re-export of :mod:`srl_planner.core.errors` (the home); kept so existing imports work."""

from .core.errors import *  # noqa: F403
from .core.errors import __all__  # noqa: F401
