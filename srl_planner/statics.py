"""Re-export of :mod:`srl_planner.model.statics` (its home); kept so existing imports work."""

from .model.statics import (  # noqa: F401
    CapabilityMap,
    PlanarChain,
    PlanarStatics,
    capability_map,
    forward_kinematics_batch,
    gravity_torques_batch,
    inverse_kinematics_batch,
    jacobian_batch,
    max_force_batch,
    planar_statics,
    static_torques_batch,
)

__all__ = [
    "PlanarChain",
    "PlanarStatics",
    "planar_statics",
    "forward_kinematics_batch",
    "jacobian_batch",
    "gravity_torques_batch",
    "static_torques_batch",
    "max_force_batch",
    "inverse_kinematics_batch",
    "CapabilityMap",
    "capability_map",
]
