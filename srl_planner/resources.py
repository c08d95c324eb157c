"""Re-export of :mod:`srl_planner.core.resources` (its home); kept so existing imports work."""

from .core.resources import (  # noqa: F401
    example_robot_data_dir,
    human_urdf_path,
    robots_dir,
    tasks_dir,
)

__all__ = ["robots_dir", "tasks_dir", "example_robot_data_dir", "human_urdf_path"]
