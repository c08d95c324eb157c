"""Where everything in the scene is: one pose of the wearer, the arm, the contact and the force arrow.

Every placement comes from Pinocchio's forward kinematics of ``wearer.model`` at
``wearer.configuration(q_arm, pelvis_offset_m)``; :func:`scene_pose` feeds the static
scene and every animation frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.errors import InputError
from ..model.wearer import Wearer
from .style import SceneStyle, torque_ratio_rgb

__all__ = ["ARM_JOINTS", "ScenePose", "SceneKinematics", "scene_pose", "torque_ratio", "translation_matrix"]

ARM_JOINTS = ("shoulder", "elbow")
_Y = np.array([0.0, 1.0, 0.0])


def torque_ratio(arm, tau_Nm) -> np.ndarray:
    """|tau| / torque limit per joint (unsaturated), for one (2,) or many (N, 2) torque rows [N·m]."""
    return np.abs(np.asarray(tau_Nm, dtype=float)) / arm.torque_limit


def _vec2(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be 2 finite numbers, got {value!r}")
    return arr


def translation_matrix(p) -> np.ndarray:
    """4x4 homogeneous transform translating by ``p`` (3,) [m]."""
    T = np.eye(4)
    T[:3, 3] = p
    return T


@dataclass(frozen=True)
class ScenePose:
    """Where everything is at one instant (4x4 homogeneous matrices in the world, [m]).

    Attributes:
        wearer: rigid motion of the human's base from standing (applied to ``srl/wearer``).
        joints: world placement of each arm joint frame, by joint name.
        ee_world_m: end-effector position in the world [m].
        force_world_N: force on the environment in the world (x, y, z) [N].
        torque_ratio: |tau| / limit per joint (unsaturated).
        link_rgb: colour of each link (r, g, b) in [0, 1].
        force_visible: whether the contact and the arrow are drawn.
        arrow_base: placement of the arrow's tail (its +y axis along the force).
        arrow_shaft_m: shaft length [m].
        arrow_head_m: cone length [m]; shaft + cone = |force| * ``force_scale_m_per_N``.

    """

    wearer: np.ndarray
    joints: dict[str, np.ndarray]
    ee_world_m: np.ndarray
    force_world_N: np.ndarray
    torque_ratio: np.ndarray
    link_rgb: tuple[tuple[float, float, float], ...]
    force_visible: bool
    arrow_base: np.ndarray
    arrow_shaft_m: float
    arrow_head_m: float


class SceneKinematics:
    """Forward kinematics of ``wearer.model`` for the scene (one data buffer)."""

    def __init__(self, wearer: Wearer):
        self.wearer = wearer
        self.model = wearer.model
        self.data = wearer.model.createData()
        self.joint_ids = {n: self.model.getJointId(n) for n in ARM_JOINTS}
        pin.framesForwardKinematics(self.model, self.data, wearer.q_standing)
        self.base_standing = pin.SE3(self.data.oMi[1])
        self.mount_standing = pin.SE3(self.data.oMf[wearer.mount_frame_id])

    def pose(self, q_arm, pelvis_offset_m, force_on_env_N, tau_Nm, style: SceneStyle) -> ScenePose:
        """The :class:`ScenePose` of one state (arguments as in :func:`scene_pose`)."""
        arm = self.wearer.arm
        q_arm = _vec2(q_arm, "q_arm [rad]")
        offset = _vec2(pelvis_offset_m, "pelvis_offset_m (forward, up) [m]")
        force = _vec2(force_on_env_N, "force_on_env_N (forward, up) [N]")
        tau = arm.static_torques(q_arm, force) if tau_Nm is None else _vec2(tau_Nm, "tau_Nm [N·m]")
        pin.framesForwardKinematics(self.model, self.data, self.wearer.configuration(q_arm, offset))
        wearer = (self.data.oMi[1] * self.base_standing.inverse()).homogeneous
        joints = {n: self.data.oMi[j].homogeneous.copy() for n, j in self.joint_ids.items()}
        ee = self.data.oMf[self.wearer.ee_frame_id].translation.copy()
        mount_rotation = self.data.oMf[self.wearer.mount_frame_id].rotation
        force_world = mount_rotation @ np.array([force[0], 0.0, force[1]])
        ratio = torque_ratio(arm, tau)
        magnitude = float(np.linalg.norm(force_world))
        visible = magnitude > style.force_shown_above_N
        # hidden arrows keep a nominal shape (a zero length would make a singular transform)
        length = magnitude * style.force_scale_m_per_N if visible else 2.0 * style.arrow_head_m
        head = min(style.arrow_head_m, 0.5 * length)  # short arrows get a shorter cone
        shaft = length - head
        if visible:
            direction = force_world / magnitude
            rotation = pin.Quaternion.FromTwoVectors(_Y, direction).toRotationMatrix()
        else:
            direction, rotation = np.array([1.0, 0.0, 0.0]), np.eye(3)
        base = translation_matrix(ee - direction * length)
        base[:3, :3] = rotation
        return ScenePose(
            wearer=wearer.copy(),
            joints=joints,
            ee_world_m=ee,
            force_world_N=force_world,
            torque_ratio=ratio,
            link_rgb=tuple(torque_ratio_rgb(r) for r in ratio),
            force_visible=bool(visible),
            arrow_base=base,
            arrow_shaft_m=float(shaft),
            arrow_head_m=float(head),
        )


def scene_pose(
    wearer: Wearer,
    q_arm=(0.0, 0.0),
    pelvis_offset_m=(0.0, 0.0),
    force_on_env_N=(0.0, 0.0),
    tau_Nm=None,
    style: SceneStyle | None = None,
) -> ScenePose:
    """Compute the scene's placements for one state.

    Args:
        wearer: the wearer carrying the arm.
        q_arm: joint angles (q1, q2) [rad].
        pelvis_offset_m: pelvis (= mount) displacement (forward, up) [m] from standing.
        force_on_env_N: force the end-effector exerts on the environment (forward, up) [N].
        tau_Nm: joint torques [N·m]; ``None`` takes the static torques ``g(q) + J^T f``.
        style: sizes and scales (the arrow length depends on ``force_scale_m_per_N``).

    """
    return SceneKinematics(wearer).pose(q_arm, pelvis_offset_m, force_on_env_N, tau_Nm, style or SceneStyle())
