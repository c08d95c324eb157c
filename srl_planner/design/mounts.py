"""The stance optimiser's inputs: mount places on the belt, standing distances, the contact goal, the weights.

:data:`MOUNT_CANDIDATES` are the belt places the stance optimiser
(:mod:`srl_planner.design.stance`) enumerates; :func:`stance_bounds` the standing
distances from the wall at which the wearer can work there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..model.wearer import Wearer

__all__ = [
    "MountCandidate",
    "MOUNT_CANDIDATES",
    "DEFAULT_MOUNT",
    "StanceBounds",
    "stance_bounds",
    "ObjectiveWeights",
    "ContactGoal",
    "goal_from_task",
    "DEFAULT_WEIGHTS",
]


@dataclass(frozen=True)
class MountCandidate:
    """A place for the shoulder axis on the wearer's pelvis belt (pelvis frame, [m]).

    Attributes:
        name: identifier used in reports and on the command line.
        forward_m, right_m, up_m: shoulder axis relative to the human model's pelvis frame.
        note: where that is on the body.

    """

    name: str
    forward_m: float
    right_m: float
    up_m: float
    note: str

    def overrides(self) -> dict[str, float]:
        """Parameter overrides placing the mount here."""
        return {"mount.forward_m": self.forward_m, "mount.right_m": self.right_m, "mount.up_m": self.up_m}


# Candidate mount places (assumptions: belt positions on the example-robot-data human,
# whose pelvis frame is 1.056 m above the ground and whose toes reach 0.23 m forward).
#
# | name           | forward_m | right_m | up_m  | on the body                                 |
# |----------------|-----------|---------|-------|---------------------------------------------|
# | right_hip      | 0.12      | 0.20    | 0.00  | right hip, the paper's Fig. 2c (default)    |
# | left_hip       | 0.12      | -0.20   | 0.00  | left hip (mirror image, left-handed use)    |
# | front_right    | 0.18      | 0.10    | 0.00  | front of the belt, right of the buckle      |
# | front          | 0.20      | 0.00    | 0.00  | belt buckle, arm plane in the mid-sagittal  |
# | right_hip_high | 0.12      | 0.20    | 0.10  | right side, on a waist belt 0.10 m higher   |
MOUNT_CANDIDATES = (
    MountCandidate("right_hip", 0.12, 0.20, 0.00, "right hip, the paper's Fig. 2c (default)"),
    MountCandidate("left_hip", 0.12, -0.20, 0.00, "left hip (mirror image)"),
    MountCandidate("front_right", 0.18, 0.10, 0.00, "front of the belt, right of the buckle"),
    MountCandidate("front", 0.20, 0.00, 0.00, "belt buckle, arm in the mid-sagittal plane"),
    MountCandidate("right_hip_high", 0.12, 0.20, 0.10, "right side, waist belt 0.10 m higher"),
)
DEFAULT_MOUNT = MOUNT_CANDIDATES[0]

BODY_CLEARANCE_MARGIN_M = 0.05  # [m] assumption: gap kept between the toes and the wall
HAND_LENGTH_M = 0.08  # [m] assumption: wrist joint to the grip centre
TOOL_LENGTH_M = 0.25  # [m] assumption: grip to tool tip (a hand drill)
WEARER_SHOULDER_JOINT = "right_shoulder_Z"
WEARER_WRIST_JOINT = "right_wrist_Z"


@dataclass(frozen=True)
class StanceBounds:
    """Range of standing distances, pelvis frame to wall [m].

    Attributes:
        min_wall_distance_m: the body's front (toes) plus a margin.
        max_wall_distance_m: the wearer still reaches the wall at the contact height with a hand tool.

    """

    min_wall_distance_m: float
    max_wall_distance_m: float

    def __post_init__(self) -> None:
        lo, hi = self.min_wall_distance_m, self.max_wall_distance_m
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise InputError(f"stance bounds need 0 < min_wall_distance_m < max_wall_distance_m, got [{lo}, {hi}] m")


def stance_bounds(
    wearer: Wearer,
    *,
    margin_m: float = BODY_CLEARANCE_MARGIN_M,
    hand_length_m: float = HAND_LENGTH_M,
    tool_length_m: float = TOOL_LENGTH_M,
) -> StanceBounds:
    """Standing distances (pelvis frame to wall) [m] at which the wearer can work at the wall.

    Lower end: the front-most point of the human model's meshes (the toes, 0.23 m ahead of
    the pelvis frame) plus ``margin_m``. Upper end: the wearer stays within reach of the
    wall with their own hand and a tool: the human model's shoulder-to-wrist length plus
    ``hand_length_m`` plus ``tool_length_m``, held horizontally from the shoulder joint
    (0.90 m with the defaults).
    """
    import pinocchio as pin

    from ..model.wearer import read_stl_vertices

    human = wearer.human_model
    data = human.createData()
    q = np.array(wearer.q_standing[: human.nq])
    pin.forwardKinematics(human, data, q)
    front = -np.inf
    for geom in wearer.human_visual_model.geometryObjects:
        vertices = read_stl_vertices(geom.meshPath) * np.asarray(geom.meshScale)
        placement = data.oMi[geom.parentJoint] * geom.placement
        front = max(front, float((placement.rotation @ vertices.T)[0].max() + placement.translation[0]))
    pelvis_x = float(q[0])
    shoulder = np.array(data.oMi[human.getJointId(WEARER_SHOULDER_JOINT)].translation)
    wrist = np.array(data.oMi[human.getJointId(WEARER_WRIST_JOINT)].translation)
    reach = float(np.linalg.norm(shoulder - wrist)) + hand_length_m + tool_length_m
    far = float(shoulder[0]) - pelvis_x + reach
    return StanceBounds(min_wall_distance_m=front - pelvis_x + margin_m, max_wall_distance_m=far)


@dataclass(frozen=True)
class ObjectiveWeights:
    """Weights of the two dimensionless objective terms."""

    wearer: float = 1.0
    arm: float = 1.0

    def __post_init__(self) -> None:
        for name in ("wearer", "arm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"ObjectiveWeights.{name} must be finite and >= 0, got {value}")


DEFAULT_WEIGHTS = ObjectiveWeights()


@dataclass(frozen=True)
class ContactGoal:
    """What the task needs at the wall.

    Attributes:
        height_m: contact height above the ground [m].
        force_on_env: (forward, up) force the end-effector exerts on the wall/panel [N].
        wall_distance_m: the task's own standing distance [m] (the "default" stance).

    """

    height_m: float
    force_on_env: tuple[float, float]
    wall_distance_m: float

    def __post_init__(self) -> None:
        values = (self.height_m, *self.force_on_env, self.wall_distance_m)
        if len(self.force_on_env) != 2 or not all(math.isfinite(v) for v in values):
            raise InputError(f"ContactGoal needs finite height, 2 force components and a distance, got {values}")
        if self.height_m <= 0.0 or self.wall_distance_m <= 0.0:
            raise InputError(
                f"ContactGoal height_m = {self.height_m} and wall_distance_m = {self.wall_distance_m} must be > 0"
            )


def goal_from_task(task, arm=None) -> ContactGoal:
    """Read the contact goal of a :class:`~srl_planner.tasks.Task`.

    The normal force is the task's peak phase force; a panel's weight
    (``panel_mass_kg`` x the gravity of ``arm``'s model, default :meth:`Arm.default`) is
    carried upward by the end-effector through its contact friction (conservative: the
    wall's friction on the panel is not counted).
    """
    from ..model.arm import Arm
    from ..model.geometry import gravity_m_s2

    weight = task.contact.panel_mass_kg * gravity_m_s2(arm or Arm.default())
    return ContactGoal(
        height_m=task.contact.height_m,
        force_on_env=(task.peak_force_N, weight),
        wall_distance_m=task.wearer.wall_distance_m,
    )
