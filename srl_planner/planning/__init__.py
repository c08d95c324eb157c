"""Trajectory planning: CasADi dynamics, the optimal-control problem and its result.

* :mod:`.problem`: a task as the planner sees it (phases, wall, friction, panel, mount sway).
* :mod:`.dynamics`: symbolic kinematics and dynamics from the Pinocchio model.
* :mod:`.ocp`: :class:`Planner` (multiple-shooting OCP, IPOPT or fatrop), verification and
  infeasibility diagnostics (:class:`PlanOutcome`).
* :mod:`.trajectory`: the :class:`Trajectory` result.
"""

from .dynamics import SymbolicArm, rnea_with_base_acceleration
from .ocp import DEFAULT_Q_REST, TORQUE_TOLERANCE_NM, Planner, PlanOutcome, PlanStats, SolverName, Verification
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
    "Verification",
    "DEFAULT_Q_REST",
    "TORQUE_TOLERANCE_NM",
    "MountMotion",
    "Phase",
    "PhaseKind",
    "PlanningProblem",
]
