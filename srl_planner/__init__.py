"""srl_planner: planning and force control of a wearable MR-hydrostatic supernumerary arm.

Start with :meth:`Arm.default` for the arm's kinematics and statics. ``Arm`` and
``IKSolution`` are loaded on first use, so importing the package (or loading a task
file) does not import Pinocchio.
"""

from .core.errors import InputError, JointRangeError, ParameterError, ReachError, SolverError, SrlError, TaskError
from .core.params import SrlParams, load_params

__version__ = "0.1.0"

__all__ = ["Arm", "IKSolution", "SrlParams", "load_params", "SrlError", "ParameterError", "TaskError"]
__all__ += ["InputError", "ReachError", "JointRangeError", "SolverError", "__version__"]

_LAZY = {"Arm": "srl_planner.model.arm", "IKSolution": "srl_planner.model.arm"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'srl_planner' has no attribute {name!r}")
