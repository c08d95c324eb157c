"""Re-export of :mod:`srl_planner.design.stance` (its home); kept so existing imports work."""

from .design.stance import (  # noqa: F401
    DEFAULT_MOUNT,
    MOUNT_CANDIDATES,
    ContactGoal,
    MountCandidate,
    ObjectiveWeights,
    StanceBounds,
    StanceEvaluation,
    StanceRecommendation,
    default_stance,
    evaluate_stance,
    goal_from_task,
    optimise_stance,
    plan_stance,
    stance_bounds,
)

__all__ = [
    "MountCandidate",
    "MOUNT_CANDIDATES",
    "DEFAULT_MOUNT",
    "StanceBounds",
    "ObjectiveWeights",
    "ContactGoal",
    "StanceEvaluation",
    "StanceRecommendation",
    "goal_from_task",
    "evaluate_stance",
    "default_stance",
    "optimise_stance",
    "stance_bounds",
    "plan_stance",
]
