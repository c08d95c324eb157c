"""Re-export of :mod:`srl_planner.model.statics` (the home); kept so existing imports work."""

from .model.statics import *  # noqa: F403
from .model.statics import __all__  # noqa: F401
