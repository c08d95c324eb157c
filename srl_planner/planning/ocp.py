"""The planner's public names in one place (the implementation is split by stage).

* :mod:`.config`: the problem's structure (:class:`~.config.TranscriptionConfig`) and knot values.
* :mod:`.layout`: named layouts of parameters and variables.
* :mod:`.transcription`: the NLP, per-knot functions mapped over the horizon.
* :mod:`.guess`: the initial guess.
* :mod:`.solve`: the default solver, options, compiled or interpreted functions, the fallback policy.
* :mod:`.oracle`: the NLP's derivatives assembled from per-knot SX derivatives.
* :mod:`.compiled`: those functions as C, compiled once.
* :mod:`.builder`: a structure's solver, from memory, the disk cache, or built.
* :mod:`.cache`: built solvers in memory and on disk.
* :mod:`.verify`: the independent check of a plan.
* :mod:`.diagnostics`: the relaxed problem's violations.
* :mod:`.planner`: :class:`Planner`.
"""

from .planner import DEFAULT_Q_REST, Planner, PlanOutcome, PlanStats
from .solve import DEFAULT_SOLVER, SolverName
from .verify import TORQUE_TOLERANCE_NM, Verification

__all__ = [
    "Planner",
    "PlanOutcome",
    "PlanStats",
    "Verification",
    "SolverName",
    "DEFAULT_SOLVER",
    "DEFAULT_Q_REST",
    "TORQUE_TOLERANCE_NM",
]
