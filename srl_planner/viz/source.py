"""What a scene draws: a trajectory, the wearer and the wall's place, from a plan or a bare trajectory."""

from __future__ import annotations

from dataclasses import dataclass, field

import pinocchio as pin

from ..core.errors import InputError
from ..model.wearer import PELVIS_FRAME, Wearer
from ..planning.trajectory import Trajectory

__all__ = ["resolve_source", "pelvis_forward_world_m"]


def pelvis_forward_world_m(wearer: Wearer) -> float:
    """Forward (world x) position [m] of the pelvis frame when standing."""
    data = wearer.model.createData()
    pin.framesForwardKinematics(wearer.model, data, wearer.q_standing)
    return float(data.oMf[wearer.model.getFrameId(PELVIS_FRAME)].translation[0])


@dataclass(frozen=True)
class _Source:
    trajectory: Trajectory
    wearer: Wearer
    wall_forward_world_m: float | None = field(default=None)


def resolve_source(source, wearer: Wearer | None = None, wall_forward_world_m: float | None = None) -> _Source:
    """Trajectory, wearer and wall x [m] from a ``Trajectory`` or a result with ``.trajectory``.

    A result's ``.wearer`` is used when ``wearer`` is not given, and its task's
    wall distance from the pelvis frame (``.task.wall_distance_m`` or
    ``.task.wearer.wall_distance_m``) when ``wall_forward_world_m`` is not.
    """
    if isinstance(source, Trajectory):
        trajectory = source
    elif isinstance(getattr(source, "trajectory", None), Trajectory):
        trajectory = source.trajectory
    elif hasattr(source, "trajectory") and source.trajectory is None:
        raise InputError(f"the {type(source).__name__} has no trajectory to draw (trajectory is None)")
    else:
        raise InputError(
            f"cannot draw a {type(source).__name__}: give a Trajectory or a result with a .trajectory (a PlanResult)"
        )
    if wearer is None:
        wearer = getattr(source, "wearer", None)
    if not isinstance(wearer, Wearer):
        raise InputError("no wearer to draw: pass wearer=Wearer(arm) along with a bare Trajectory")
    if wall_forward_world_m is None:
        task = getattr(source, "task", None)
        distance = getattr(task, "wall_distance_m", None)
        if distance is None:  # a srl_planner.tasks.Task keeps it in its wearer section
            distance = getattr(getattr(task, "wearer", None), "wall_distance_m", None)
        if distance is not None:
            wall_forward_world_m = pelvis_forward_world_m(wearer) + float(distance)
    if len(trajectory) < 1:
        raise InputError("the trajectory has no knots to draw")
    return _Source(trajectory, wearer, wall_forward_world_m)
