"""Initial guess of the planner: a smooth reach to the wall point's inverse-kinematics posture, IK along the wall."""

from __future__ import annotations

import numpy as np

from ..model.arm import Arm
from .config import Contact, KnotValues, TranscriptionConfig
from .problem import PhaseKind, PlanningProblem

__all__ = ["contact_posture", "initial_guess"]


def _smoothstep(s: float) -> float:
    return 3 * s * s - 2 * s * s * s


def contact_posture(arm: Arm, point: np.ndarray, near: np.ndarray | None, branch: str | None = None) -> np.ndarray:
    """IK posture for a wall point: ``branch`` if given, else the in-range one nearest ``near``.

    A point outside the workspace annulus is pulled just inside it (the guess of an unreachable task).
    """
    inner, outer = arm.reach_m
    r = float(np.hypot(*point))
    if r > outer * (1 - 1e-6) or r < inner + 1e-6:
        scale = (outer * (1 - 1e-3) if r > inner else inner + 1e-3) / max(r, 1e-9)
        point = point * scale
    candidates = arm.inverse_kinematics(point)
    if branch is not None:
        return next(c.q for c in candidates if c.branch == branch)
    inside = [c for c in candidates if c.within_range]
    pool = inside or list(candidates)
    best = min(pool, key=lambda c: float(np.linalg.norm(c.q - near))) if near is not None else pool[0]
    return np.clip(best.q, arm.lower, arm.upper)


def initial_guess(
    arm: Arm,
    config: TranscriptionConfig,
    problem: PlanningProblem,
    knots: KnotValues,
    q_rest: np.ndarray,
    branch: str | None = None,
) -> np.ndarray:
    """Decision vector (without slacks) of the guess; ``branch`` forces an elbow branch at the contact."""
    N = config.n_intervals
    seg_of, frac = config.knot_segments()
    y = problem.contact_up_m
    seg_targets = []
    for s in config.segments:
        start = y
        if s.kind is PhaseKind.STROKE:
            y = problem.phases[s.phase_index].to_up_m
        seg_targets.append((start, y))
    q_contact0 = contact_posture(arm, np.array([problem.wall_forward_m, problem.contact_up_m]), None, branch)
    q = np.zeros((N + 1, 2))
    q[0] = q_contact0 if config.starts_in_contact else q_rest
    prev = q_contact0
    postures: dict[tuple[float, float, float], np.ndarray] = {}  # (height, near) -> posture: a hold repeats one
    for k in range(1, N + 1):
        s = config.segments[seg_of[k]]
        fr = float(frac[k])
        start, end = seg_targets[seg_of[k]]
        if s.contact is Contact.FREE and not s.ends_at_rest:
            q[k] = q_rest + _smoothstep(fr) * (q_contact0 - q_rest)
        elif s.ends_at_rest:
            q[k] = prev + _smoothstep(fr) * (q_rest - prev)
            continue
        else:
            yk = start + (end - start) * (fr if s.contact is Contact.SLIDE else 1.0)
            key = (float(yk), float(prev[0]), float(prev[1]))
            if key not in postures:
                postures[key] = contact_posture(arm, np.array([problem.wall_forward_m, yk]), prev)
            q[k] = postures[key]
        prev = q[k] if s.contact is not Contact.FREE else q_contact0
    h = knots.h[:N]
    v = np.zeros_like(q)
    v[1:-1] = (q[2:] - q[:-2]) / (h[:-1, None] + h[1:, None])
    v[-1] = 0.0
    a = np.zeros_like(q)
    a[:-1] = (v[1:] - v[:-1]) / h[:, None]
    ap = np.vstack([np.zeros((1, 2)), a[:-1]])
    z = np.hstack([q, v, ap, a, np.zeros_like(a)])
    return np.concatenate([z[:-1].ravel(), z[-1, :6]])
