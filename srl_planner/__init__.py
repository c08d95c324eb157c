"""srl_planner: planning and force control of a wearable MR-hydrostatic supernumerary arm.

Start with :meth:`Arm.default` for the arm's kinematics and statics.
"""

from .errors import (
    InputError,
    JointRangeError,
    ParameterError,
    ReachError,
    SolverError,
    SrlError,
    TaskError,
)
from .model import Arm, IKSolution
from .params import SrlParams, load_params

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "IKSolution",
    "SrlParams",
    "load_params",
    "SrlError",
    "ParameterError",
    "TaskError",
    "InputError",
    "ReachError",
    "JointRangeError",
    "SolverError",
    "__version__",
]
