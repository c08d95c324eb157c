"""Re-export of :mod:`srl_planner.wearer.load` (its home); kept so existing imports work."""

from .wearer.load import (  # noqa: F401
    FOOT_FRAMES,
    REPORTED_JOINTS,
    MountWrench,
    SupportModel,
    WearerLoad,
    mount_wrench,
    trajectory_wearer_load,
    wearer_joint_torques,
    wearer_load,
)

__all__ = [
    "MountWrench",
    "WearerLoad",
    "SupportModel",
    "REPORTED_JOINTS",
    "FOOT_FRAMES",
    "mount_wrench",
    "wearer_joint_torques",
    "wearer_load",
    "trajectory_wearer_load",
]
