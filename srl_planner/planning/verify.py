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
    "DENSE_SAMPLES",
    "link_depths",
]

TORQUE_TOLERANCE_NM = 1e-8  # [N·m] planned torque vs Pinocchio RNEA
CONTACT_TOLERANCE_M = 1e-6  # [m] end-effector distance from its wall point; link depth past the wall
FRICTION_FAILURE = "contact friction"
DENSE_SAMPLES = 8  # samples per interval of the wall check (the planner constrains the knots, and 3 inside free ones)
# The links' points that bound their depth past the wall: the elbow (both links), the end-effector (lower link).
WALL_WHERE = ("upper and lower link at the elbow", "lower link at the end-effector")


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


def _hermite(t: np.ndarray, t0: np.ndarray, h: np.ndarray, p0, v0, p1, v1) -> np.ndarray:
    """Cubic Hermite interpolation of positions ``p`` with velocities ``v`` at ``t0 + s h``."""
    s = ((t - t0) / h)[:, None]
    h = h[:, None]
    return (
        (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * h * v0
        + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * h * v1
    )  # fmt: skip


def link_depths(
    arm: Arm, traj: Trajectory, jerk: np.ndarray, knots: KnotValues, free_interval: np.ndarray,
    wall_forward_m: float, samples: int = DENSE_SAMPLES,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Depth past the wall plane of the elbow and the end-effector along the whole motion.

    Each interval is sampled at ``samples`` evenly spaced times (its start knot included; then
    the last knot): the joint angles by the interval's cubic (``q, v, a`` at the knot and the
    interval's ``jerk``), the links' points by Pinocchio (:func:`link_points`), the mount by
    cubic Hermite interpolation of its knot positions and velocities.

    Returns:
        ``(t, depth)``: (M,) sample times [s] and (M, 2) depths [m] of (elbow, end-effector),
        positive past the wall; the end-effector's depth is ``-inf`` where it is the contact
        point (a contact knot, or inside an interval between two contact knots).
    """
    q, v, a, t = traj.q, traj.v, traj.a, traj.t
    n = len(t) - 1
    s = np.arange(samples) / samples
    h = np.diff(t)
    k = np.repeat(np.arange(n), samples)
    dt = np.tile(s, n) * h[k]
    qs = q[k] + dt[:, None] * v[k] + dt[:, None] ** 2 / 2 * a[k] + dt[:, None] ** 3 / 6 * jerk[k]
    ts = t[k] + dt
    pm, vm = knots.mount, knots.mount_velocity
    m = _hermite(ts, t[k], h[k], pm[k], vm[k], pm[k + 1], vm[k + 1])
    qs, ts = np.vstack([qs, q[-1:]]), np.append(ts, t[-1])
    m = np.vstack([m, knots.mount[-1:]])
    depth = link_points(arm, qs)[:, :, 0] + m[:, :1] - wall_forward_m
    contact = knots.contact_mask.any(axis=1)
    at_knot = np.append(dt == 0.0, True)
    on_wall = np.where(at_knot, contact[np.append(k, n)], ~np.asarray(free_interval, dtype=bool)[np.append(k, n - 1)])
    depth[on_wall, 1] = -np.inf
    return ts, depth


def wall_collision(
    arm: Arm, traj: Trajectory, jerk: np.ndarray, knots: KnotValues, free_interval: np.ndarray,
    wall_forward_m: float,
) -> Violation | None:  # fmt: skip
    """Deepest point of a link past the wall plane along the whole motion, or ``None``.

    Sampled densely (:func:`link_depths`, finer than the planner's constraint points). The
    links are straight segments from the shoulder (behind the wall) to the elbow and the
    end-effector, so those two points bound every point of both; the contact point itself is
    excepted. The violation names the point (:data:`WALL_WHERE`), its depth [m] past the plane
    (bound 0 m) and the time.
    """
    ts, depth = link_depths(arm, traj, jerk, knots, free_interval, wall_forward_m)
    i, which = np.unravel_index(int(np.argmax(depth)), depth.shape)
    if not depth[i, which] > CONTACT_TOLERANCE_M:
        return None
    return Violation(Limit.WALL_COLLISION, WALL_WHERE[which], float(depth[i, which]), 0.0, float(ts[i]), "m")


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
    """Check ``traj`` against Pinocchio, its integrator and start, its contacts, the wall and the limits.

    The wall: every point of both links on the wearer's side along the whole motion, sampled
    :data:`DENSE_SAMPLES` times per interval (:func:`wall_collision`).
    """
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
    ]
    if not config.starts_in_contact:  # at rest; a start on the wall point moves with the mount's sway
        gaps += [np.abs(v[0]), np.abs(q[0] - q_rest)]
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
    collision = wall_collision(arm, traj, jerk, knots, config.free_intervals(), wall_forward_m)
    if collision is not None:
        failures.append(
            f"the {collision.where} is {collision.value:.3g} m past the wall at t = {collision.time_s:.3f} s"
        )
    return Verification(err, TORQUE_TOLERANCE_NM, cerr, tuple(peaks), tuple(failures))
