"""Trajectory planning: the optimal-control problem, its solver policy, verification and result.

* :mod:`.problem`: a task as the planner sees it (phases, wall, friction, panel, mount sway).
* :mod:`.planner`: :class:`Planner` (see :mod:`.ocp` for the stage modules).
* :mod:`.trajectory`: the :class:`Trajectory` result.

The symbolic dynamics live in :mod:`srl_planner.model.symbolic`.
"""

from ..model.dynamics import rnea_with_base_acceleration
from ..model.symbolic import SymbolicArm
from .ocp import (
    DEFAULT_Q_REST,
    DEFAULT_SOLVER,
    TORQUE_TOLERANCE_NM,
    Planner,
    PlanOutcome,
    PlanStats,
    SolverName,
    Verification,
)
from .problem import MountMotion, Phase, PhaseKind, PlanningProblem
from .trajectory import Trajectory

__all__ = [
    "Trajectory",
    "SymbolicArm",
    "rnea_with_base_acceleration",
    "Planner",
    "PlanOutcome",
    "PlanStats",
    "SolverName",
    "DEFAULT_SOLVER",
    "Verification",
    "DEFAULT_Q_REST",
    "TORQUE_TOLERANCE_NM",
    "MountMotion",
    "Phase",
    "PhaseKind",
    "PlanningProblem",
]
