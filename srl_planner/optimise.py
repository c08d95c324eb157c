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
wearer's added joint torques ``tau_h = S W(q)`` over :data:`~srl_planner.wearer_load.REPORTED_JOINTS`,
``W(q)`` the static mount wrench (arm weight + wall reaction) and ``S`` the linear
map of :class:`~srl_planner.wearer_load.SupportModel` (computed once per mount).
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

from .errors import InputError, ReachError, SolverError
from .model.arm import Arm
from .model.wearer import Wearer
from .params import SrlParams
from .wearer_load import REPORTED_JOINTS, SupportModel, mount_wrench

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

GRAVITY_M_S2 = 9.81  # [m/s²] used for a panel's weight (the arm model's own g is read from the model)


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

    from .model.wearer import read_stl_vertices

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


def goal_from_task(task) -> ContactGoal:
    """Read the contact goal of a :class:`~srl_planner.tasks.Task`.

    The normal force is the task's peak phase force; a panel's weight
    (``panel_mass_kg`` x 9.81 m/s²) is carried upward by the end-effector through its
    contact friction (conservative: the wall's friction on the panel is not counted).
    """
    weight = task.contact.panel_mass_kg * GRAVITY_M_S2
    return ContactGoal(
        height_m=task.contact.height_m,
        force_on_env=(task.peak_force_N, weight),
        wall_distance_m=task.wearer.wall_distance_m,
    )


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
        self.mount_height_m = self.wearer.mount_height_m

    def contact_point(self, goal: ContactGoal, wall_distance_m: float) -> np.ndarray:
        """Contact point (forward, up) [m] from the shoulder axis."""
        return np.array([wall_distance_m - self.mount.forward_m, goal.height_m - self.mount_height_m])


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
    weights: ObjectiveWeights = ObjectiveWeights(),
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
    goal: ContactGoal, *, params: SrlParams | None = None, weights: ObjectiveWeights = ObjectiveWeights()
) -> StanceEvaluation | None:
    """Evaluate the task's own stance: its wall distance, the default mount, the better in-range branch.

    ``None`` when the contact point is out of reach or no branch is within the joint ranges.
    """
    return _default(_MountSetup(params or SrlParams.default(), DEFAULT_MOUNT), goal, weights)


def _symbolic_statics(arm: Arm, q, f):
    """Closed-form planar statics (CasADi): arm torques and the mount wrench on the wearer."""
    import casadi as ca

    c = arm.chain
    m0 = float(arm.model.inertias[0].mass)
    lever0 = np.asarray(arm.model.inertias[0].lever)
    c1, s1 = ca.cos(q[0]), ca.sin(q[0])
    c12, s12 = ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1])
    x_ee, z_ee = c.l1 * c1 + c.l2 * c12, c.l1 * s1 + c.l2 * s12
    J = ca.vertcat(ca.horzcat(-z_ee, -c.l2 * s12), ca.horzcat(x_ee, c.l2 * c12))
    gravity = ca.vertcat(
        (c.m1 * c.c1 + c.m2 * c.l1) * c.g * c1 + c.m2 * c.c2 * c.g * c12,
        c.m2 * c.c2 * c.g * c12,
    )
    tau = gravity + J.T @ ca.DM(f)
    fx, fz = float(f[0]), float(f[1])
    m_total = c.m1 + c.m2 + m0
    # Force on the wearer: weight of the whole arm (down) and the wall's reaction -f.
    force = ca.vertcat(-fx, 0.0, -m_total * c.g - fz)
    # Moment about the shoulder axis, y component (the arm is planar), (r x F)_y = r_z F_x - r_x F_z:
    # the weights m_i (0, 0, -g) at x_i give g m_i x_i; the wall's reaction -f at the end-effector.
    x1, x2 = c.c1 * c1, c.l1 * c1 + c.c2 * c12
    moment_y = c.g * (c.m1 * x1 + c.m2 * x2 + m0 * float(lever0[0])) - (z_ee * fx - x_ee * fz)
    moment = ca.vertcat(0.0, moment_y, 0.0)
    return tau, ca.vertcat(force, moment), (x_ee, z_ee)


def _solve_one(setup, goal, weights, bounds, branch_sign, starts):
    import casadi as ca

    arm = setup.arm
    x = ca.MX.sym("x", 3)  # d, q1, q2
    d, q = x[0], x[1:3]
    tau, wrench, (x_ee, z_ee) = _symbolic_statics(arm, q, goal.force_on_env)
    tau_h = ca.DM(setup.S) @ wrench
    J, _, _ = _objective_terms(setup, weights, tau, tau_h)
    g = ca.vertcat(
        x_ee - (d - setup.mount.forward_m),
        z_ee - (goal.height_m - setup.mount_height_m),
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
    weights: ObjectiveWeights = ObjectiveWeights(),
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
            f" distances [{bounds.min_wall_distance_m}, {bounds.max_wall_distance_m}] m on any mount"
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

    from .pipeline import plan_task

    params = (params or SrlParams.default()).with_overrides(stance.mount.overrides())
    moved = dataclasses.replace(task, wearer=dataclasses.replace(task.wearer, wall_distance_m=stance.wall_distance_m))
    return plan_task(moved, params=params)
