"""Wall-force statics: vectorised kinematics, joint torques and force capability.

Closed-form planar expressions for many configurations at once, with every
coefficient read from the Pinocchio model (:class:`~srl_planner.model.arm.PlanarChain`);
the tests check them against Pinocchio's own algorithms. Math names inside
functions: ``q`` (N, 2) [rad], ``J`` Jacobian [m/rad], ``g`` gravity torques [N·m],
``tau`` joint torques [N·m], ``d`` unit force direction (forward, up).

Force capability along ``d`` at ``q``: the largest ``lam >= 0`` with
``-tau_max <= g(q) + J(q)^T d lam <= tau_max`` for both joints, a 1-D linear
programme solved exactly joint by joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .model.arm import Arm

__all__ = [
    "forward_kinematics_batch",
    "jacobian_batch",
    "gravity_torques_batch",
    "static_torques_batch",
    "max_force_batch",
    "inverse_kinematics_batch",
    "CapabilityMap",
    "capability_map",
]


def _configurations(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise InputError(f"configurations must have shape (N, 2) [rad], got {q.shape}")
    return q


def forward_kinematics_batch(arm: Arm, q) -> np.ndarray:
    """End-effector (forward, up) [m] for configurations ``q`` (N, 2) [rad] -> (N, 2)."""
    q = _configurations(q)
    c = arm.chain
    q12 = q[:, 0] + q[:, 1]
    return np.stack([c.l1 * np.cos(q[:, 0]) + c.l2 * np.cos(q12), c.l1 * np.sin(q[:, 0]) + c.l2 * np.sin(q12)], axis=1)


def jacobian_batch(arm: Arm, q) -> np.ndarray:
    """Planar Jacobians (N, 2, 2) [m/rad]; rows (forward, up), columns (q1, q2)."""
    q = _configurations(q)
    c = arm.chain
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s12, c12 = np.sin(q[:, 0] + q[:, 1]), np.cos(q[:, 0] + q[:, 1])
    J = np.empty((q.shape[0], 2, 2))
    J[:, 0, 0] = -c.l1 * s1 - c.l2 * s12
    J[:, 0, 1] = -c.l2 * s12
    J[:, 1, 0] = c.l1 * c1 + c.l2 * c12
    J[:, 1, 1] = c.l2 * c12
    return J


def gravity_torques_batch(arm: Arm, q) -> np.ndarray:
    """Gravity torques (N, 2) [N·m]: the gradient of the links' potential energy."""
    q = _configurations(q)
    c = arm.chain
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    g2 = c.g * c.m2 * c.c2 * c12
    g1 = c.g * (c.m1 * c.c1 + c.m2 * c.l1) * c1 + g2
    return np.stack([g1, g2], axis=1)


def static_torques_batch(arm: Arm, q, force_on_env) -> np.ndarray:
    """``tau = g(q) + J(q)^T force_on_env`` (N, 2) [N·m]; ``force_on_env`` (2,) or (N, 2) [N]."""
    q = _configurations(q)
    f = np.broadcast_to(np.asarray(force_on_env, dtype=float), q.shape)
    return gravity_torques_batch(arm, q) + np.einsum("nij,ni->nj", jacobian_batch(arm, q), f)


def max_force_batch(arm: Arm, q, direction) -> np.ndarray:
    """Largest push [N] along ``direction`` (2,) or (N, 2) at each configuration -> (N,).

    ``nan`` where gravity alone exceeds a torque limit and no non-negative force
    restores it (the posture cannot be held). ``inf`` never occurs for a
    direction with a non-zero joint-torque image.
    """
    q = _configurations(q)
    d = np.broadcast_to(np.asarray(direction, dtype=float), q.shape)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    if np.any(norm == 0.0) or not np.all(np.isfinite(d)):
        raise InputError("direction must be finite and non-zero")
    d = d / norm
    g = gravity_torques_batch(arm, q)
    a = np.einsum("nij,ni->nj", jacobian_batch(arm, q), d)  # torque per newton [N·m/N]
    tau_max = np.asarray(arm.torque_limit)
    with np.errstate(divide="ignore", invalid="ignore"):
        hi_pos = (tau_max - g) / a  # bound when a > 0
        lo_pos = (-tau_max - g) / a
        hi = np.where(a > 0, hi_pos, np.where(a < 0, lo_pos, np.inf))
        lo = np.where(a > 0, lo_pos, np.where(a < 0, hi_pos, -np.inf))
    # a == 0: the joint sees no torque from the force; feasible iff gravity is within the limit.
    blocked = (a == 0) & (np.abs(g) > tau_max)
    lam_hi = np.min(hi, axis=1)
    lam_lo = np.maximum(np.max(lo, axis=1), 0.0)
    feasible = (lam_hi >= lam_lo) & ~np.any(blocked, axis=1)
    return np.where(feasible, lam_hi, np.nan)


def inverse_kinematics_batch(arm: Arm, points) -> tuple[np.ndarray, np.ndarray]:
    """Both IK branches for points (N, 2) [m]: ``(q_elbow_down, q_elbow_up)``, each (N, 2) [rad].

    Rows of unreachable points are ``nan``.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError(f"points must have shape (N, 2) [m], got {p.shape}")
    c = arm.chain
    r2 = np.sum(p * p, axis=1)
    cos_q2 = (r2 - c.l1**2 - c.l2**2) / (2 * c.l1 * c.l2)
    reachable = np.abs(cos_q2) <= 1.0 + 1e-12
    q2 = np.arccos(np.clip(cos_q2, -1.0, 1.0))
    out = []
    for sign in (1.0, -1.0):
        q2s = sign * q2
        q1 = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(c.l2 * np.sin(q2s), c.l1 + c.l2 * np.cos(q2s))
        q1 = np.remainder(q1 + np.pi, 2 * np.pi) - np.pi
        q = np.stack([q1, q2s], axis=1)
        q[~reachable] = np.nan
        out.append(q)
    return out[0], out[1]


@dataclass(frozen=True)
class CapabilityMap:
    """Force capability over a grid of wall points.

    Attributes:
        forward_m: (nx,) forward coordinates of the grid [m] from the shoulder axis.
        up_m: (ny,) up coordinates [m].
        force_N: (ny, nx) largest push along ``direction`` [N]; ``nan`` where no
            in-range branch reaches the point or the posture cannot be held.
        branch: (ny, nx) 0 elbow-down, 1 elbow-up, -1 none: the branch giving ``force_N``.
        direction: unit direction (forward, up) of the push.
    """

    forward_m: np.ndarray
    up_m: np.ndarray
    force_N: np.ndarray
    branch: np.ndarray
    direction: np.ndarray


def capability_map(arm: Arm, forward_m, up_m, direction=(1.0, 0.0)) -> CapabilityMap:
    """Largest push along ``direction`` at every grid point, best of the in-range branches.

    Args:
        arm: the arm.
        forward_m: 1-D grid of forward coordinates [m] (from the shoulder axis).
        up_m: 1-D grid of up coordinates [m].
        direction: push direction (forward, up); default the wall normal (1, 0).
    """
    fx = np.asarray(forward_m, dtype=float).ravel()
    fz = np.asarray(up_m, dtype=float).ravel()
    d = np.asarray(direction, dtype=float)
    X, Z = np.meshgrid(fx, fz)
    points = np.stack([X.ravel(), Z.ravel()], axis=1)
    forces = []
    for q in inverse_kinematics_batch(arm, points):
        valid = np.all(np.isfinite(q), axis=1)
        valid &= np.all(q >= np.asarray(arm.lower) - 1e-9, axis=1) & np.all(q <= np.asarray(arm.upper) + 1e-9, axis=1)
        f = np.full(points.shape[0], np.nan)
        if np.any(valid):
            f[valid] = max_force_batch(arm, q[valid], d)
        forces.append(f)
    filled = np.where(np.isnan(np.stack(forces, axis=1)), -np.inf, np.stack(forces, axis=1))
    best = np.argmax(filled, axis=1)
    force = filled[np.arange(filled.shape[0]), best]
    none = ~np.isfinite(force)
    force[none] = np.nan
    best[none] = -1
    shape = X.shape
    return CapabilityMap(
        forward_m=fx, up_m=fz, force_N=force.reshape(shape), branch=best.reshape(shape), direction=d / np.linalg.norm(d)
    )
