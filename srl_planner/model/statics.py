"""Wall-force statics of the planar chain: one closed form for numpy and CasADi.

:func:`planar_statics` writes the chain's kinematics, Jacobian, gravity torques,
joint torques under a wall force and the static mount wrench once, with only
elementwise operations, so the same lines run on numpy arrays (many configurations
at once: the ``*_batch`` functions below) and on CasADi expressions (the stance
optimiser, :mod:`srl_planner.design.stance`). Every coefficient is read from the
Pinocchio model (:class:`PlanarChain`); the tests check the result against
Pinocchio's own algorithms.

Math names: ``q`` (N, 2) [rad], ``J`` Jacobian [m/rad], ``g`` gravity torques [N·m],
``tau`` joint torques [N·m], ``f`` the force the end-effector exerts on the wall
(forward, up) [N], ``d`` unit force direction (forward, up).

Force capability along ``d`` at ``q``: the largest ``lam >= 0`` with
``-tau_max <= g(q) + J(q)^T d lam <= tau_max`` for both joints, a 1-D linear
programme solved exactly joint by joint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import InputError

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


@dataclass(frozen=True)
class PlanarChain:
    """Closed-form description of the planar chain, read from the Pinocchio model.

    Every number comes from the loaded model (joint placements, frame placement,
    body inertias, gravity), none is typed twice.

    Attributes:
        l1: shoulder-to-elbow distance [m].
        l2: elbow-to-end-effector distance [m].
        m1, m2: link masses [kg].
        c1, c2: centre-of-mass distance from the link's own joint, along the link [m].
        g: gravity magnitude [m/s²] (acting along -up).
        m0: mass of the part fixed at the mount [kg].
        c0: forward offset of that part's centre of mass from the shoulder axis [m].
    """

    l1: float
    l2: float
    m1: float
    m2: float
    c1: float
    c2: float
    g: float
    m0: float = 0.0
    c0: float = 0.0


@dataclass(frozen=True)
class PlanarStatics:
    """The statics of one configuration (or a batch, elementwise).

    Entries are numbers, numpy arrays or CasADi expressions alike.

    Attributes:
        ee: (forward, up) end-effector position [m].
        J: ((dx/dq1, dx/dq2), (dz/dq1, dz/dq2)) [m/rad].
        gravity: (g1, g2) gravity torques [N·m].
        tau: (tau1, tau2) = gravity + J^T f [N·m].
        mount_force: (x, y, z) force on the wearer at the mount [N]: the arm's weight and -f.
        mount_moment_y: moment on the wearer about the shoulder axis, y component [N·m]
            (x and z are zero for the planar arm standing still).
    """

    ee: tuple[Any, Any]
    J: tuple[tuple[Any, Any], tuple[Any, Any]]
    gravity: tuple[Any, Any]
    tau: tuple[Any, Any]
    mount_force: tuple[Any, Any, Any]
    mount_moment_y: Any


def _planar_position(chain: PlanarChain, q1, q2, cos: Callable, sin: Callable) -> tuple[tuple, tuple]:
    """End-effector ``(x, z)`` [m] and ``(cos q1, sin q1, cos q12, sin q12)`` (as :func:`planar_statics`)."""
    c1, s1 = cos(q1), sin(q1)
    c12, s12 = cos(q1 + q2), sin(q1 + q2)
    return (chain.l1 * c1 + chain.l2 * c12, chain.l1 * s1 + chain.l2 * s12), (c1, s1, c12, s12)


def planar_statics(chain: PlanarChain, q1, q2, f=(0.0, 0.0), *, cos: Callable = np.cos, sin: Callable = np.sin):
    """:class:`PlanarStatics` at angles ``q1``, ``q2`` [rad] pushing ``f`` (forward, up) [N].

    ``cos``/``sin`` are the namespace's (``np.cos`` or ``casadi.cos``); everything else
    is elementwise arithmetic, valid for scalars, numpy arrays and CasADi expressions.
    """
    c = chain
    (x, z), (c1, s1, c12, s12) = _planar_position(chain, q1, q2, cos, sin)
    J = ((-z, -c.l2 * s12), (x, c.l2 * c12))
    g2 = c.g * c.m2 * c.c2 * c12
    g1 = c.g * (c.m1 * c.c1 + c.m2 * c.l1) * c1 + g2
    fx, fz = f[0], f[1]
    tau = (g1 + J[0][0] * fx + J[1][0] * fz, g2 + J[0][1] * fx + J[1][1] * fz)
    # Force on the wearer: the whole arm's weight (down) and the wall's reaction -f.
    m_total = c.m0 + c.m1 + c.m2
    force = (-fx, 0.0, -m_total * c.g - fz)
    # (r x F)_y = r_z F_x - r_x F_z: the weights m_i (0, 0, -g) at forward x_i give g m_i x_i;
    # the reaction -f at the end-effector gives -(z fx - x fz).
    x1, x2 = c.c1 * c1, c.l1 * c1 + c.c2 * c12
    moment_y = c.g * (c.m1 * x1 + c.m2 * x2 + c.m0 * c.c0) - (z * fx - x * fz)
    return PlanarStatics(ee=(x, z), J=J, gravity=(g1, g2), tau=tau, mount_force=force, mount_moment_y=moment_y)


def _configurations(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise InputError(f"configurations must have shape (N, 2) [rad], got {q.shape}")
    return q


def _statics(arm, q, f=(0.0, 0.0)) -> PlanarStatics:
    q = _configurations(q)
    return planar_statics(arm.chain, q[:, 0], q[:, 1], f)


def forward_kinematics_batch(arm, q) -> np.ndarray:
    """End-effector (forward, up) [m] for configurations ``q`` (N, 2) [rad] -> (N, 2)."""
    q = _configurations(q)
    return np.stack(_planar_position(arm.chain, q[:, 0], q[:, 1], np.cos, np.sin)[0], axis=1)


def jacobian_batch(arm, q) -> np.ndarray:
    """Planar Jacobians (N, 2, 2) [m/rad]; rows (forward, up), columns (q1, q2)."""
    J = _statics(arm, q).J
    return np.stack([np.stack(J[0], axis=1), np.stack(J[1], axis=1)], axis=1)


def gravity_torques_batch(arm, q) -> np.ndarray:
    """Gravity torques (N, 2) [N·m]: the gradient of the links' potential energy."""
    return np.stack(_statics(arm, q).gravity, axis=1)


def static_torques_batch(arm, q, force_on_env) -> np.ndarray:
    """``tau = g(q) + J(q)^T force_on_env`` (N, 2) [N·m]; ``force_on_env`` (2,) or (N, 2) [N]."""
    q = _configurations(q)
    f = np.broadcast_to(np.asarray(force_on_env, dtype=float), q.shape)
    return np.stack(_statics(arm, q, (f[:, 0], f[:, 1])).tau, axis=1)


def max_force_batch(arm, q, direction) -> np.ndarray:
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


def inverse_kinematics_batch(arm, points) -> tuple[np.ndarray, np.ndarray]:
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


def capability_map(arm, forward_m, up_m, direction=(1.0, 0.0)) -> CapabilityMap:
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
