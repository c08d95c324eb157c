"""Re-export of :mod:`srl_planner.wearer.load` (the home); kept so existing imports work."""

from .wearer.load import *  # noqa: F403
from .wearer.load import __all__  # noqa: F401
