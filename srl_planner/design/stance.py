"""Wearer-aware stance and mount optimisation (CasADi + IPOPT).

What the wearer and the arm can choose for a wall-contact task:

* the standing distance ``d`` [m] from the pelvis frame to the wall (continuous),
* the arm configuration ``q`` [rad] at contact (continuous),
* the elbow branch (discrete: both are enumerated, ``q2 >= 0`` elbow-down, ``q2 <= 0`` elbow-up),
* the mount place on the pelvis belt (discrete: :data:`MOUNT_CANDIDATES`, enumerated).

For each discrete choice one small NLP in ``(d, q1, q2)`` is solved::

    minimise   J = w_wearer * mean_j (tau_h,j / effort_j)^2 + w_arm * mean_i (tau_i / tau_max,i)^2
    subject to FK(q) = contact point in the arm plane    (reach: wall at d, contact height)
               lower <= q <= upper                       (joint ranges)
               |tau_i| <= tau_max,i                      (joint torques)
               d_min <= d <= d_max                       (stance bounds, :class:`StanceBounds`)
               branch sign on q2

with the static contact (the hold): ``tau = g(q) + J(q)^T f`` for the arm, and the
wearer's added joint torques ``tau_h = S W(q)`` over :data:`~srl_planner.wearer.load.REPORTED_JOINTS`,
``W(q)`` the static mount wrench (arm weight + wall reaction) and ``S`` the linear
map of :class:`~srl_planner.wearer.load.SupportModel` (computed once per mount).
The CasADi expressions are closed-form planar statics from ``arm.chain``; a test checks
them against Pinocchio. Every result is re-evaluated with the Pinocchio code
(:func:`evaluate_stance`), which is the number reported.

Each NLP is started from the inverse kinematics at a few standing distances
(including the task's own), and the best converged feasible solution is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import InputError, ReachError, SolverError
from ..core.params import SrlParams
from ..model.arm import Arm
from ..model.geometry import ArmPlane, arm_plane
from ..model.statics import planar_statics
from ..model.wearer import Wearer
from ..wearer.load import REPORTED_JOINTS, SupportModel, mount_wrench
from .mounts import (
    DEFAULT_MOUNT,
    DEFAULT_WEIGHTS,
    MOUNT_CANDIDATES,
    ContactGoal,
    MountCandidate,
    ObjectiveWeights,
    StanceBounds,
    goal_from_task,
    stance_bounds,
)

__all__ = [
    "MountCandidate",
    "MOUNT_CANDIDATES",
    "DEFAULT_MOUNT",
    "StanceBounds",
    "ObjectiveWeights",
    "ContactGoal",
    "StanceEvaluation",
    "StanceRecommendation",
    "goal_from_task",
    "evaluate_stance",
    "default_stance",
    "optimise_stance",
    "stance_bounds",
    "plan_stance",
]


@dataclass(frozen=True)
class StanceEvaluation:
    """A stance evaluated with the Pinocchio models.

    Attributes:
        mount: the mount place.
        branch: ``"elbow_down"`` or ``"elbow_up"``.
        wall_distance_m: pelvis frame to wall [m].
        q: arm angles at contact [rad].
        arm_torque_Nm: static joint torques [N·m] (shoulder, elbow).
        arm_torque_ratio: max_i |tau_i| / tau_max,i.
        wearer_torque_Nm: added torques of :data:`REPORTED_JOINTS` [N·m].
        wearer_fraction: their |value| / effort limit.
        objective: J (module docstring).
        feasible: reach, ranges and torque limits all met.
        problems: what is not met (empty when feasible).

    """

    mount: MountCandidate
    branch: str
    wall_distance_m: float
    q: np.ndarray
    arm_torque_Nm: np.ndarray
    arm_torque_ratio: float
    wearer_torque_Nm: np.ndarray
    wearer_fraction: np.ndarray
    objective: float
    feasible: bool
    problems: tuple[str, ...] = ()

    @property
    def worst_wearer_joint(self) -> str:
        """The reported joint with the largest fraction of its limit."""
        return REPORTED_JOINTS[int(np.argmax(self.wearer_fraction))]

    def to_json(self) -> dict:
        """JSON-ready summary."""
        return {
            "mount": self.mount.name,
            "branch": self.branch,
            "wall_distance_m": float(self.wall_distance_m),
            "q_deg": [math.degrees(x) for x in self.q],
            "arm_torque_Nm": [float(x) for x in self.arm_torque_Nm],
            "arm_torque_ratio": float(self.arm_torque_ratio),
            "wearer_worst_joint": self.worst_wearer_joint,
            "wearer_worst_fraction": float(np.max(self.wearer_fraction)),
            "wearer_rms_fraction": float(np.sqrt(np.mean(self.wearer_fraction**2))),
            "objective": float(self.objective),
            "feasible": bool(self.feasible),
            "problems": list(self.problems),
        }


@dataclass(frozen=True)
class StanceRecommendation:
    """The optimiser's answer and the task's own stance for comparison.

    Attributes:
        best: the recommended stance.
        default: the task's stance (its wall distance, the default mount, best in-range branch).
        candidates: the best stance of every (mount, branch) NLP that converged feasibly.
        solve_time_s: wall time of all NLPs [s].

    """

    best: StanceEvaluation
    default: StanceEvaluation | None
    candidates: tuple[StanceEvaluation, ...] = field(default_factory=tuple)
    solve_time_s: float = 0.0

    def to_json(self) -> dict:
        """``{"recommended", "default", "candidates", "solve_time_s"}``."""
        return {
            "recommended": self.best.to_json(),
            "default": None if self.default is None else self.default.to_json(),
            "candidates": [c.to_json() for c in self.candidates],
            "solve_time_s": float(self.solve_time_s),
        }


class _MountSetup:
    """Arm, wearer and support map for one mount place."""

    def __init__(self, params: SrlParams, mount: MountCandidate):
        self.mount = mount
        self.arm = Arm.from_params(params.with_overrides(mount.overrides()))
        self.wearer = Wearer(self.arm)
        self.support = SupportModel(self.wearer)
        self.index = self.support.index_of(REPORTED_JOINTS)
        self.S = np.array(self.support.S[self.index])
        self.effort = np.array(self.support.effort_limit_Nm[self.index])
        self.plane: ArmPlane = arm_plane(self.wearer)

    def contact_point(self, goal: ContactGoal, wall_distance_m: float) -> np.ndarray:
        """Contact point (forward, up) [m] from the shoulder axis."""
        return self.plane.point(wall_distance_m, goal.height_m)


def _objective_terms(setup: _MountSetup, weights: ObjectiveWeights, tau_arm, tau_h):
    """(J, arm term, wearer term) for numpy arrays or CasADi expressions."""
    lim = setup.arm.torque_limit
    arm_term = ((tau_arm[0] / lim[0]) ** 2 + (tau_arm[1] / lim[1]) ** 2) / 2.0
    n = len(REPORTED_JOINTS)
    wearer_term = sum((tau_h[j] / setup.effort[j]) ** 2 for j in range(n)) / n
    return weights.wearer * wearer_term + weights.arm * arm_term, arm_term, wearer_term


def _evaluate(setup: _MountSetup, goal: ContactGoal, weights: ObjectiveWeights, d: float, q) -> StanceEvaluation:
    arm = setup.arm
    q = np.asarray(q, dtype=float)
    problems = []
    if not arm.in_range(q):
        problems.append(f"joint_range: q = {np.degrees(q).round(2).tolist()} deg")
    q_eval = np.clip(q, arm.lower, arm.upper)
    reach_error = float(np.linalg.norm(arm.forward_kinematics(q_eval) - setup.contact_point(goal, d)))
    if reach_error > 1e-6:
        problems.append(f"reach: end-effector {reach_error * 1e3:.3g} mm from the contact point")
    tau = arm.static_torques(q_eval, goal.force_on_env)
    ratio = float(np.max(np.abs(tau) / arm.torque_limit))
    if ratio > 1.0 + 1e-9:
        problems.append(f"joint_torque: {ratio * 100:.1f} % of the limit")
    w = mount_wrench(arm, q_eval, force_on_env=goal.force_on_env)
    tau_h = setup.S @ w.vector
    J, _, _ = _objective_terms(setup, weights, tau, tau_h)
    return StanceEvaluation(
        mount=setup.mount,
        branch="elbow_down" if q[1] >= 0 else "elbow_up",
        wall_distance_m=float(d),
        q=q,
        arm_torque_Nm=tau,
        arm_torque_ratio=ratio,
        wearer_torque_Nm=tau_h,
        wearer_fraction=np.abs(tau_h) / setup.effort,
        objective=float(J),
        feasible=not problems,
        problems=tuple(problems),
    )


def evaluate_stance(
    goal: ContactGoal,
    wall_distance_m: float,
    q,
    *,
    mount: MountCandidate = DEFAULT_MOUNT,
    params: SrlParams | None = None,
    weights: ObjectiveWeights = DEFAULT_WEIGHTS,
) -> StanceEvaluation:
    """Evaluate one stance with the Pinocchio models (the reported numbers)."""
    setup = _MountSetup(params or SrlParams.default(), mount)
    return _evaluate(setup, goal, weights, wall_distance_m, q)


def _default(setup: _MountSetup, goal: ContactGoal, weights: ObjectiveWeights) -> StanceEvaluation | None:
    try:
        branches = setup.arm.inverse_kinematics(setup.contact_point(goal, goal.wall_distance_m))
    except ReachError:
        return None
    options = [_evaluate(setup, goal, weights, goal.wall_distance_m, s.q) for s in branches if s.within_range]
    feasible = [o for o in options if o.feasible]
    pool = feasible or options
    return min(pool, key=lambda o: o.objective) if pool else None


def default_stance(
    goal: ContactGoal, *, params: SrlParams | None = None, weights: ObjectiveWeights = DEFAULT_WEIGHTS
) -> StanceEvaluation | None:
    """Evaluate the task's own stance: its wall distance, the default mount, the better in-range branch.

    ``None`` when the contact point is out of reach or no branch is within the joint ranges.
    """
    return _default(_MountSetup(params or SrlParams.default(), DEFAULT_MOUNT), goal, weights)


def _symbolic_statics(arm: Arm, q, f):
    """Arm torques, the mount wrench on the wearer and the end-effector position (CasADi).

    The planar statics of :func:`~srl_planner.model.statics.planar_statics` on CasADi symbols.
    """
    import casadi as ca

    st = planar_statics(arm.chain, q[0], q[1], (float(f[0]), float(f[1])), cos=ca.cos, sin=ca.sin)
    wrench = ca.vertcat(*st.mount_force, 0.0, st.mount_moment_y, 0.0)
    return ca.vertcat(*st.tau), wrench, st.ee


def _solve_one(setup, goal, weights, bounds, branch_sign, starts):
    import casadi as ca

    arm = setup.arm
    x = ca.MX.sym("x", 3)  # d, q1, q2
    d, q = x[0], x[1:3]
    tau, wrench, (x_ee, z_ee) = _symbolic_statics(arm, q, goal.force_on_env)
    tau_h = ca.DM(setup.S) @ wrench
    J, _, _ = _objective_terms(setup, weights, tau, tau_h)
    g = ca.vertcat(
        x_ee - setup.plane.wall_forward_m(d),
        z_ee - setup.plane.up_m(goal.height_m),
        tau,
    )
    lim = arm.torque_limit
    lbg = [0.0, 0.0, -lim[0], -lim[1]]
    ubg = [0.0, 0.0, lim[0], lim[1]]
    lo_q2, hi_q2 = arm.lower[1], arm.upper[1]
    if branch_sign > 0:
        lo_q2 = max(lo_q2, 0.0)
    else:
        hi_q2 = min(hi_q2, 0.0)
    lbx = [bounds.min_wall_distance_m, arm.lower[0], lo_q2]
    ubx = [bounds.max_wall_distance_m, arm.upper[0], hi_q2]
    solver = ca.nlpsol(
        "stance",
        "ipopt",
        {"x": x, "f": J, "g": g},
        {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.tol": 1e-10},
    )
    results = []
    for x0 in starts:
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if not solver.stats()["success"]:
            continue
        xs = np.array(sol["x"]).ravel()
        ev = _evaluate(setup, goal, weights, xs[0], xs[1:])
        if ev.feasible:
            results.append(ev)
    return min(results, key=lambda e: e.objective) if results else None


def _starts(setup: _MountSetup, goal: ContactGoal, bounds: StanceBounds, branch_sign: float):
    distances = {goal.wall_distance_m, *np.linspace(bounds.min_wall_distance_m, bounds.max_wall_distance_m, 5)}
    starts = []
    for d in sorted(distances):
        if not bounds.min_wall_distance_m <= d <= bounds.max_wall_distance_m:
            continue
        try:
            down, up = setup.arm.inverse_kinematics(setup.contact_point(goal, d))
        except ReachError:
            continue
        s = down if branch_sign > 0 else up
        starts.append([d, *np.clip(s.q, setup.arm.lower, setup.arm.upper)])
    return starts


def optimise_stance(
    goal: ContactGoal,
    *,
    params: SrlParams | None = None,
    mounts: tuple[MountCandidate, ...] = MOUNT_CANDIDATES,
    bounds: StanceBounds | None = None,
    weights: ObjectiveWeights = DEFAULT_WEIGHTS,
) -> StanceRecommendation:
    """Best stance, arm configuration, elbow branch and mount for ``goal``.

    ``bounds`` defaults to :func:`stance_bounds` of the wearer.

    Raises:
        SolverError: no (mount, branch) choice gives a feasible stance within ``bounds``.

    """
    import time

    if not mounts:
        raise InputError("mounts must name at least one MountCandidate")
    params = params or SrlParams.default()
    t0 = time.perf_counter()
    if bounds is None:
        bounds = stance_bounds(Wearer(Arm.from_params(params)))
    candidates = []
    default = None
    for mount in mounts:
        setup = _MountSetup(params, mount)
        if mount == DEFAULT_MOUNT:
            default = _default(setup, goal, weights)
        for sign in (1.0, -1.0):
            starts = _starts(setup, goal, bounds, sign)
            if not starts:
                continue
            best = _solve_one(setup, goal, weights, bounds, sign, starts)
            if best is not None:
                candidates.append(best)
    elapsed = time.perf_counter() - t0
    if not candidates:
        raise SolverError(
            f"no feasible stance for contact at {goal.height_m} m with force {list(goal.force_on_env)} N within wall"
            f" distances [{bounds.min_wall_distance_m:.3f}, {bounds.max_wall_distance_m:.3f}] m on any mount"
            f" ({', '.join(m.name for m in mounts)})"
        )
    candidates.sort(key=lambda e: e.objective)
    return StanceRecommendation(best=candidates[0], default=default, candidates=tuple(candidates), solve_time_s=elapsed)


def plan_stance(task, stance: StanceEvaluation, *, params: SrlParams | None = None):
    """Plan ``task`` with the full pipeline at ``stance``'s wall distance and mount place.

    The planner picks its own contact posture (it starts from the elbow-down branch where
    that is in range), so the planned branch may differ from ``stance.branch``.

    Returns:
        the :class:`~srl_planner.pipeline.PlanResult`.

    """
    import dataclasses

    from ..pipeline import plan_task

    params = (params or SrlParams.default()).with_overrides(stance.mount.overrides())
    moved = dataclasses.replace(task, wearer=dataclasses.replace(task.wearer, wall_distance_m=stance.wall_distance_m))
    return plan_task(moved, params=params)
