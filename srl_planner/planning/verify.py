"""Independent check of a plan on its grid: Pinocchio torques, integrator, contacts, links, limit peaks.

Nothing here reuses the symbolic model: torques come from Pinocchio's RNEA
(:func:`srl_planner.model.dynamics.rnea_with_base_acceleration`), link points from Pinocchio's
forward kinematics, so a transcription error cannot verify itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.limits import Limit, LimitPeak, Violation, trajectory_limit_table
from ..model.arm import Arm
from ..model.dynamics import rnea_with_base_acceleration
from .config import KnotValues, TranscriptionConfig
from .trajectory import Trajectory

__all__ = [
    "Verification",
    "verify",
    "link_points",
    "wall_collision",
    "TORQUE_TOLERANCE_NM",
    "CONTACT_TOLERANCE_M",
    "FRICTION_FAILURE",
    "WALL_WHERE",
]

TORQUE_TOLERANCE_NM = 1e-8  # [N·m] planned torque vs Pinocchio RNEA
CONTACT_TOLERANCE_M = 1e-6  # [m] end-effector distance from its wall point; link depth past the wall
FRICTION_FAILURE = "contact friction"
WALL_WHERE = "upper and lower link at the elbow"  # the links' deepest point past the wall: the elbow


@dataclass(frozen=True)
class Verification:
    """Independent check of a plan on its time grid.

    Attributes:
        torque_error_Nm: max |planned tau - Pinocchio RNEA (contact force, mount acceleration)| [N·m].
        torque_tolerance_Nm: tolerance on ``torque_error_Nm``.
        contact_error_m: max distance of the end-effector from its wall point on contact knots [m].
        peaks: worst use of each limit (torque, range, velocity, friction, wall) along the plan.
        failures: readable reasons the check failed (empty when it passed).
    """

    torque_error_Nm: float
    torque_tolerance_Nm: float
    contact_error_m: float
    peaks: tuple[LimitPeak, ...]
    failures: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """Whether every check held."""
        return not self.failures


def link_points(arm: Arm, q: np.ndarray) -> np.ndarray:
    """(N, 2, 2) elbow and end-effector (forward, up) [m] in the mount frame (Pinocchio)."""
    model, data = arm.model, arm.model.createData()
    elbow = model.getJointId("elbow")
    out = np.empty((len(q), 2, 2))
    for k, qk in enumerate(np.asarray(q, dtype=float)):
        pin.framesForwardKinematics(model, data, qk)
        for i, p in enumerate((data.oMi[elbow].translation, data.oMf[arm.ee_frame_id].translation)):
            out[k, i] = (p[0], p[2])
    return out


def wall_collision(arm: Arm, traj: Trajectory, wall_forward_m: float, contact_mask: np.ndarray) -> Violation | None:
    """Deepest point of a link past the wall plane while the end-effector is on the wall, or ``None``.

    Checked on the contact knots (``contact_mask``), as the planner constrains them
    (:mod:`.transcription`). Links are straight segments ending at the contact point
    (excepted), so the elbow bounds every point of both. The violation's value is the
    elbow's depth [m] past the plane, its bound 0 m.
    """
    depth = link_points(arm, traj.q)[:, 0, 0] + traj.mount_offset[:, 0] - wall_forward_m
    depth = np.where(np.asarray(contact_mask).any(axis=1), depth, -np.inf)
    k = int(np.argmax(depth))
    if not depth[k] > CONTACT_TOLERANCE_M:
        return None
    return Violation(Limit.WALL_COLLISION, WALL_WHERE, float(depth[k]), 0.0, float(traj.t[k]), "m")


def verify(
    arm: Arm,
    config: TranscriptionConfig,
    knots: KnotValues,
    traj: Trajectory,
    jerk: np.ndarray,
    *,
    q_rest: np.ndarray,
    wall_forward_m: float,
    friction: float,
    panel: bool,
    torque_bound: np.ndarray,
    torque_limits: tuple[Limit, Limit],
) -> Verification:
    """Check ``traj`` against Pinocchio, its integrator and start, its contacts, the wall and the limits."""
    failures = []
    err = 0.0
    for k in range(len(traj)):
        tau_ref = rnea_with_base_acceleration(
            arm, traj.q[k], traj.v[k], traj.a[k], traj.force_on_env[k], traj.mount_acceleration[k]
        )
        err = max(err, float(np.max(np.abs(tau_ref - traj.tau[k]))))
    if not err <= TORQUE_TOLERANCE_NM:
        failures.append(
            f"planned torques differ from Pinocchio RNEA by {err:.3g} N·m (tolerance {TORQUE_TOLERANCE_NM:g})"
        )
    h = np.diff(traj.t)[:, None]
    q, v, a = traj.q, traj.v, traj.a
    gaps = [
        np.abs(q[1:] - q[:-1] - h * v[:-1] - h**2 / 2 * a[:-1] - h**3 / 6 * jerk[:-1]),
        np.abs(v[1:] - v[:-1] - h * a[:-1] - h**2 / 2 * jerk[:-1]),
        np.abs(v[0]),
    ]
    if not config.starts_in_contact:
        gaps.append(np.abs(q[0] - q_rest))
    gap = max(float(np.max(x)) for x in gaps)
    if not gap <= CONTACT_TOLERANCE_M:
        failures.append(
            f"the trajectory breaks its integrator or start at rest by {gap:.3g} (tolerance {CONTACT_TOLERANCE_M:g})"
        )
    if config.segments[-1].ends_at_rest:
        end = max(float(np.max(np.abs(q[-1] - q_rest))), float(np.max(np.abs(v[-1]))))
        if not end <= CONTACT_TOLERANCE_M:
            failures.append(f"the release does not end at rest at q_rest (off by {end:.3g})")
    mask = knots.contact_mask
    ee = link_points(arm, q)[:, 1] + traj.mount_offset
    cerr = float(np.max(np.abs(ee - knots.target)[mask])) if mask.any() else 0.0
    if not cerr <= CONTACT_TOLERANCE_M:
        failures.append(f"end-effector leaves its wall point by {cerr:.3g} m (tolerance {CONTACT_TOLERANCE_M:g})")
    peaks = trajectory_limit_table(
        arm, traj, torque_bound, torque_limits, friction if panel else None, config.sticking()
    )
    for pk in peaks:
        if pk.exceeded:
            what = f"{FRICTION_FAILURE}: tangential" if pk.limit is Limit.FRICTION else f"{pk.where} {pk.limit.value}"
            failures.append(f"{what} {pk.peak:.6g} {pk.unit} exceeds {pk.bound:.6g} at t = {pk.time_s:.3f} s")
    collision = wall_collision(arm, traj, wall_forward_m, mask)
    if collision is not None:
        failures.append(
            f"the {collision.where} is {collision.value:.3g} m past the wall at t = {collision.time_s:.3f} s"
        )
    return Verification(err, TORQUE_TOLERANCE_NM, cerr, tuple(peaks), tuple(failures))
