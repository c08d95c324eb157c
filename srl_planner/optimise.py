"""Re-export of :mod:`srl_planner.design.stance` (the home); kept so existing imports work."""

from .design.stance import *  # noqa: F403
from .design.stance import __all__  # noqa: F401
