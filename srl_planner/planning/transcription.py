"""The NLP of one task structure: stage functions mapped over the horizon (CasADi, direct multiple shooting).

Math names: knots ``k = 0..N``; state ``x_k = (q_k, v_k, a_prev_k)``, controls
``u_k = (a_k, j_k)``: on each interval of length ``h`` the joint angles are a
cubic starting at the knot with acceleration ``a_k`` [rad/s²] and constant
jerk ``j_k`` [rad/s³]; ``a_prev`` is the acceleration the previous interval
ended with::

    q_{k+1} = q_k + h v_k + h²/2 a_k + h³/6 j_k,   v_{k+1} = v_k + h a_k + h²/2 j_k,
    a_prev_{k+1} = a_k + h j_k.

Four controls per interval let position and velocity be pinned at every
contact knot (cubic Hermite motion on the wall while the mount sways) without
over-determining the grid. The last knot has no controls (its acceleration is
``a_prev``).

Torques are the inverse dynamics at each knot,
``tau_k = rnea(q_k, v_k, a_k; gravity - a_mount(t_k)) + J(q_k)^T f_k``
(:class:`~srl_planner.model.symbolic.SymbolicArm`, the arm's design vector a
parameter), ``|tau| <= tau_max``; joint ranges and velocity limits are
variable bounds at the knots, and the velocity limit also holds inside every interval (its
middle Bernstein point, ``|v_k + h a_k / 2| <= v_max``). At a contact knot next to free motion the
end-effector's normal acceleration points away from the wall (it arrives at, and leaves, the wall
point at rest in the world). Contact knots keep the end-effector on its wall point in the
world (position and velocity; :mod:`.config` for the roles).

Links out of the wall, over the whole motion: every point of both links stays
on the wearer's side of the wall plane, ``forward + mount - wall <= 0``, at
every knot and at :data:`SUBKNOT_FRACTIONS` of every free interval (the cubic
above, the mount by its Taylor polynomial from the knot), so the free motion
cannot cross the wall between knots. A structure may carry the rows inside
a free interval only where it begins or ends at a contact knot (where the
end-effector arrives at the wall and they hold it back); the planner's primary
solve uses it and checks the left-out rows after the solve
(:func:`interval_wall_depth`; policy in :mod:`.solve`). The links are straight segments from
the shoulder (behind the wall) to the elbow and the end-effector, so those two
points bound every point of both. The end-effector is excepted at contact
knots (the contact point itself). Between two contact knots the posture is
pinned by the contact at both ends and moves only with the mount's sway, so
the knots' rows carry the elbow (the dense check confirms it in between);
margin 0 m (an assumption: the links' thickness is not modelled).
The planner's dense check (:mod:`.verify`) samples each interval more finely
with Pinocchio, and :mod:`.clearance` decides beforehand whether the contact
posture can be reached from rest through free space at all.
Objective: ``sum h (tau/tau_max)²`` plus ``w h (|j_k|² + |(a_k - a_prev_k)/h|²)``.

Each piece is one CasADi function of one knot (``stage`` per role: gap and path rows; ``torque``,
``cost`` and one ``path`` function per role) mapped over the knots
(``Function.map``), so building costs about the same for any horizon; the
constraint rows are interleaved stage by stage (gap first), the structure
fatrop's ``structure_detection`` reads.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.symbolic import SymbolicArm
from .config import CONTACT_ROLES, KnotValues, Role, TranscriptionConfig
from .layout import KNOT, SLACKS, STAGE, STATE_SIZE, global_layout, stage_layout, state_size

__all__ = [
    "Transcription", "build_transcription", "torque_map", "unpack", "variable_bounds", "SUBKNOT_FRACTIONS", "last_knot",
    "with_slacks", "without_slacks", "StageKey", "stage_keys", "interval_wall_depth", "INTERVAL_WALL_TOLERANCE_M",
]  # fmt: skip

_INF = np.inf
SUBKNOT_FRACTIONS = (0.25, 0.5, 0.75)  # where inside each free interval the links are kept out of the wall
# [m] how far past the wall a left-out interval row may be for the solution to stand (interval_wall_depth)
INTERVAL_WALL_TOLERANCE_M = 1e-9
# [rad] the relaxed problem widens a joint range by at most a quarter turn (assumption): beyond it a
# joint would swing the link round through the wearer (e.g. the shoulder backwards past the wall).
MAX_RANGE_SLACK_RAD = np.pi / 2


def _inside_interval(dt, q, v, a, jerk, m, md, mdd):
    """The joint angles and the mount ``dt`` [s] past a knot: the interval's cubic, the mount's Taylor polynomial.

    Symbolic (the rows inside a free interval, :func:`_stage`) or numeric (their check,
    :func:`interval_wall_depth`) alike.
    """
    return q + dt * v + dt**2 / 2 * a + dt**3 / 6 * jerk, m + dt * md + dt**2 / 2 * mdd


@dataclass(frozen=True)
class StageKey:
    """What a knot's rows depend on: its role, whether the intervals after and before it are free, last.

    ``walls_inside``: the interval after it carries the wall rows at :data:`SUBKNOT_FRACTIONS`
    (:meth:`.config.TranscriptionConfig.wall_rows_between_knots`).
    """

    role: Role
    free_after: bool = False
    free_before: bool = False
    last: bool = False
    walls_inside: bool = False


def stage_keys(config: TranscriptionConfig) -> list[StageKey]:
    """The :class:`StageKey` of every knot ``0..N`` (equal keys share one stage function)."""
    roles, free, n = config.roles(), config.free_intervals(), config.n_intervals
    inside = config.wall_rows_between_knots()
    return [
        StageKey(Role(roles[k]), k < n and bool(free[k]), k > 0 and bool(free[k - 1]), k == n, bool(inside[k]))
        for k in range(n)
    ] + [StageKey(Role(roles[n]), False, n > 0 and bool(free[n - 1]), True)]


def _stage(config: TranscriptionConfig, sym: SymbolicArm, key: StageKey):
    """One knot's constraint rows (the interval's gap first, then the path rows) and their constant bounds.

    ``stage(z, x_next, pk, pg) -> rows``; the last knot: ``stage(z, pk, pg)`` (no interval). ``z``:
    the knot's variables (:func:`.layout.stage_layout`; the relaxed problem's slacks in its state).
    ``key``: the knot's role and whether the interval after (before) it is free motion (the
    end-effector is not on the wall inside it).
    """
    role, last, free_interval = key.role, key.last, key.free_after
    G = global_layout(sym.design_size)
    relaxed = config.relaxed
    layout = stage_layout(relaxed)
    z = ca.SX.sym("z", layout.size)
    x_next = ca.SX.sym("x_next", state_size(relaxed))
    pk = ca.SX.sym("pk", KNOT.size)
    pg = ca.SX.sym("pg", G.size)
    Z, K, P = layout.split(z), KNOT.split(pk), G.split(pg)
    s = Z["slack"] if relaxed else ca.SX.zeros(SLACKS.size)
    S = SLACKS.split(s)
    q, v = Z["q"], Z["v"]
    rows, lb, ub = [], [], []

    def add(expr, lo, hi):
        n = expr.shape[0]
        rows.append(expr)
        lb.extend(np.broadcast_to(lo, n).tolist())
        ub.extend(np.broadcast_to(hi, n).tolist())

    def position(e):
        if relaxed:
            add(e - S["reach"], -_INF, 0.0)
            add(e + S["reach"], 0.0, _INF)
        else:
            add(e, 0.0, 0.0)

    if not last:
        h, a, j = K["h"], Z["a"], Z["jerk"]
        q_end = q + h * v + h**2 / 2 * a + h**3 / 6 * j
        v_end = v + h * a + h**2 / 2 * j
        # The relaxed problem's slacks are a constant state: the next knot's copy equals this one.
        add(x_next - ca.vertcat(q_end, v_end, a + h * j, *([s] if relaxed else [])), 0.0, 0.0)
    L = P["torque_bound"]
    tau = sym.inverse_dynamics_expr(q, v, Z["a"], K["f"], K["mdd"], P["design"])
    # The velocity inside the interval is the quadratic v + a dt + j dt²/2: its Bernstein control
    # points are v, v + a h / 2 and the next knot's v, and it lies in their hull, so bounding the
    # middle one (the knots are bounded already) bounds the whole interval (conservative by at most
    # |j| h² / 8, exact where the velocity is linear).
    speeds = [v] if last else [v, v + h / 2 * a]
    if relaxed:
        add((tau - S["torque"]) / L, -_INF, 1.0)
        add((tau + S["torque"]) / L, -1.0, _INF)
        add(q - P["q_upper"] - S["range"], -_INF, 0.0)
        add(q - P["q_lower"] + S["range"], 0.0, _INF)
        for speed in speeds:
            add(speed - P["v_max"] - S["velocity"], -_INF, 0.0)
            add(speed + P["v_max"] + S["velocity"], 0.0, _INF)
    else:
        add(tau / L, -1.0, 1.0)
        if not last:
            add(speeds[1] / P["v_max"], -1.0, 1.0)
    points = sym.joint_positions_expr(q, P["design"])

    def out_of_wall(point, mount):
        depth = point[0] + mount[0] - P["wall"]
        add(depth - S["wall"] if relaxed else depth, -_INF, 0.0)

    for point in points[:-1] if role in CONTACT_ROLES else points:  # the contact point itself is excepted
        out_of_wall(point, K["m"])
    if key.walls_inside:  # inside the interval: the cubic, the mount's Taylor polynomial
        for frac in SUBKNOT_FRACTIONS:
            dt = frac * h
            q_sub, m_sub = _inside_interval(dt, q, v, a, j, K["m"], K["md"], K["mdd"])
            for point in sym.joint_positions_expr(q_sub, P["design"]):
                out_of_wall(point, m_sub)
    ee = points[-1]
    p_world = ee + K["m"]
    v_world = ca.jacobian(ee, q) @ v + K["md"]
    if role is Role.INIT_REST:
        add(q - P["q_rest"], 0.0, 0.0)
        add(v, 0.0, 0.0)
        add(Z["a_prev"], 0.0, 0.0)
    elif role is Role.INIT_CONTACT:
        position(p_world - K["target"])
        add(v_world, 0.0, 0.0)
        add(Z["a_prev"], 0.0, 0.0)
    elif role is Role.FIXED:
        position(p_world - K["target"])
        add(v_world, 0.0, 0.0)
    elif role is Role.SLIDE:
        position(p_world[0] - K["target"][0])
        add(K["dir"] * v_world[1], 0.0, _INF)
        add(v_world[0], 0.0, 0.0)
    elif role is Role.REST_END:
        add(q - P["q_rest"], 0.0, 0.0)
        add(v, 0.0, 0.0)
    if role in CONTACT_ROLES and (key.free_before or (key.free_after and not last)):
        # Arriving at (leaving) the wall point at rest in the world, the end-effector's depth is
        # acc_n dt²/2 to leading order: its acceleration along the normal must point away from the wall,
        # a necessary condition the rows inside the free interval cannot see at small dt.
        jac = ca.jacobian(ee, q)
        for acc in ([Z["a_prev"]] if key.free_before else []) + ([Z["a"]] if key.free_after and not last else []):
            add((ca.jacobian(jac @ v, q) @ v + jac @ acc)[0] + K["mdd"][0], -_INF, 0.0)
    inputs = [z, pk, pg] if last else [z, x_next, pk, pg]
    flags = (
        ("_after" if free_interval else "") + ("_checked" if free_interval and not key.walls_inside else "")
        + ("_before" if key.free_before else "") + ("_last" if last else "")
    )  # fmt: skip
    name = f"stage_{role.name.lower()}{flags}"
    fn = ca.Function(name, inputs, [ca.vertcat(*rows)])
    return fn, np.array(lb), np.array(ub)


def _knot_functions(config: TranscriptionConfig, sym: SymbolicArm):
    """The per-knot torque and cost functions."""
    G = global_layout(sym.design_size)
    layout = stage_layout(config.relaxed)
    z = ca.SX.sym("z", layout.size)
    pk = ca.SX.sym("pk", KNOT.size)
    pg = ca.SX.sym("pg", G.size)
    Z, K, P = layout.split(z), KNOT.split(pk), G.split(pg)
    h, a, j = K["h"], Z["a"], Z["jerk"]
    tau = sym.inverse_dynamics_expr(Z["q"], Z["v"], a, K["f"], K["mdd"], P["design"])
    cost = h * ca.sumsqr(tau / P["torque_bound"]) + config.jerk_weight * h * (
        ca.sumsqr(j) + ca.sumsqr((a - Z["a_prev"]) / h)
    )
    return ca.Function("torque", [z, pk, pg], [tau]), ca.Function("cost", [z, pk, pg], [cost])


def slack_penalty(config: TranscriptionConfig, G, pg, S):
    """The relaxed objective's exact penalty on the slacks ``S``, each scaled by its limit (``pg``: globals)."""
    scale = ca.vertcat(G.split(pg)["torque_bound"], 1.0, 1.0, G.split(pg)["v_max"], 1e-3, 1e-3)
    return config.slack_weight * ca.sum1(S / scale)


def _runs(roles) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of equal keys (:class:`StageKey`) over the knots 0..N-1."""
    out, start = [], 0
    for k in range(1, len(roles) + 1):
        if k == len(roles) or roles[k] != roles[start]:
            out.append((start, k))
            start = k
    return out


@dataclass(frozen=True)
class Transcription:
    """The symbolic NLP of one structure, with its constant constraint bounds.

    Attributes:
        config: the structure.
        nlp: ``{"x", "p", "f", "g"}`` (MX).
        lbg, ubg: constraint bounds (constant: limits enter normalised or through the parameters).
        tau: ``tau(w, p) -> (N + 1, 2)`` planned torques [N·m] of a solution.
        build_time_s: time to build the expressions [s].
    """

    config: TranscriptionConfig
    nlp: dict
    lbg: np.ndarray
    ubg: np.ndarray
    tau: ca.Function
    build_time_s: float


def build_transcription(config: TranscriptionConfig, sym: SymbolicArm) -> Transcription:
    """The NLP of ``config``: per-knot functions mapped over the horizon, rows interleaved by stage."""
    t0 = time.perf_counter()
    if sym.structure_signature() != config.arm_structure or sym.design_size != config.design_size:
        raise ValueError("the symbolic arm does not match the transcription's arm structure")
    G = global_layout(sym.design_size)
    N = config.n_intervals
    nx = state_size(config.relaxed)
    w, p, Z, xN, Zall, pg, PK = _symbols(config, G)
    torque, cost = _knot_functions(config, sym)
    objective = ca.sum2(cost.map(N + 1)(Zall, PK, ca.repmat(pg, 1, N + 1)))
    if config.relaxed:
        objective += slack_penalty(config, G, pg, xN[STATE_SIZE:])
    keys = stage_keys(config)
    Xnext = ca.horzcat(Z[:nx, 1:], xN)
    g, lbg, ubg, stages = [], [], [], {}
    for a, b in _runs(keys[:N]):  # a run of stages maps one function; its rows come out stage by stage
        if keys[a] not in stages:
            stages[keys[a]] = _stage(config, sym, keys[a])
        fn, lb, ub = stages[keys[a]]
        n = b - a
        out = fn.map(n)(Z[:, a:b], Xnext[:, a:b], PK[:, a:b], ca.repmat(pg, 1, n))
        g.append(ca.vec(out))
        lbg.append(np.tile(lb, n))
        ubg.append(np.tile(ub, n))
    fn, lb, ub = _stage(config, sym, keys[N])
    g.append(fn(Zall[:, N], PK[:, N], pg))
    lbg.append(lb)
    ubg.append(ub)
    tau = _torque_map(torque, w, p, Zall, PK, pg, N)
    nlp = {"x": w, "p": p, "f": objective, "g": ca.vertcat(*g)}
    return Transcription(config, nlp, np.concatenate(lbg), np.concatenate(ubg), tau, time.perf_counter() - t0)


def torque_map(config: TranscriptionConfig, sym: SymbolicArm) -> ca.Function:
    """:attr:`Transcription.tau` of ``config`` alone (without building the NLP's rows)."""
    w, p, _, _, Zall, pg, PK = _symbols(config, global_layout(sym.design_size))
    return _torque_map(_knot_functions(config, sym)[0], w, p, Zall, PK, pg, config.n_intervals)


def _symbols(config: TranscriptionConfig, G):
    """The NLP's variables ``w`` and parameters ``p`` of ``config``, and their views by knot.

    ``(w, p, Z, xN, Zall, pg, PK)``: the stages' columns ``Z`` (N), the last state ``xN``, every
    knot's columns ``Zall`` (N + 1), the global parameters ``pg`` and the knots' ``PK`` (N + 1).
    """
    N = config.n_intervals
    nz, nx = stage_layout(config.relaxed).size, state_size(config.relaxed)
    w = ca.MX.sym("w", nz * N + nx)
    p = ca.MX.sym("p", G.size + KNOT.size * (N + 1))
    Z = ca.reshape(w[: nz * N], nz, N)
    xN = w[nz * N :]
    Zall = ca.horzcat(Z, last_knot(xN))
    return w, p, Z, xN, Zall, p[: G.size], ca.reshape(p[G.size :], KNOT.size, N + 1)


def _torque_map(torque: ca.Function, w, p, Zall, PK, pg, N: int) -> ca.Function:
    return ca.Function("tau", [w, p], [torque.map(N + 1)(Zall, PK, ca.repmat(pg, 1, N + 1)).T])


def last_knot(state):
    """The last knot's variables from its state: its acceleration is ``a_prev``, it has no jerk."""
    zeros = ca.DM.zeros(2) if isinstance(state, ca.MX) else ca.SX.zeros(2)
    return ca.vertcat(state, state[4:6], zeros)


def unpack(config: TranscriptionConfig, x: np.ndarray):
    """(q, v, a_prev, a, jerk, slacks) from a solution vector; each (N + 1, 2) but the (8,) slacks."""
    layout = stage_layout(config.relaxed)
    N = config.n_intervals
    z = np.asarray(x[: layout.size * N]).reshape(N, layout.size)
    last = np.asarray(x[layout.size * N :])  # the last knot's state; its acceleration is a_prev

    def field(name: str, last_value) -> np.ndarray:
        return np.vstack([z[:, layout.slice(name)], last_value])

    q, v, ap = (field(n, last[layout.slice(n)]) for n in ("q", "v", "a_prev"))
    a = field("a", last[4:6])
    jerk = field("jerk", np.zeros(2))
    slacks = last[STATE_SIZE:] if config.relaxed else np.zeros(0)
    return q, v, ap, a, jerk, slacks


def interval_wall_depth(
    config: TranscriptionConfig, sym: SymbolicArm, x: np.ndarray, knots: KnotValues, wall_forward_m: float
) -> tuple[float, int]:
    """The deepest link point past the wall at the interval rows ``config`` leaves out, at solution ``x``.

    The very rows of :func:`_stage` (the interval's cubic and the mount's Taylor polynomial at
    :data:`SUBKNOT_FRACTIONS`, the link points of ``sym`` at the planner's design) on the free
    intervals whose inside carries no rows
    (:meth:`~.config.TranscriptionConfig.wall_rows_between_knots`). A solution within
    :data:`INTERVAL_WALL_TOLERANCE_M` of those rows satisfies every row of the structure with rows
    in every interval: it is that structure's solution too (its feasible set is the smaller one).

    Returns:
        ``(depth [m], interval)``: positive past the wall; ``(-inf, -1)`` when no interval is left out.
    """
    checked = np.flatnonzero(config.free_intervals() & ~config.wall_rows_between_knots())
    if checked.size == 0:
        return -np.inf, -1
    q, v, _, a, jerk, _ = unpack(config, x)
    q, v, a, jerk = q[checked], v[checked], a[checked], jerk[checked]
    h = knots.h[checked, None]
    mount = tuple(values[checked, :1] for values in (knots.mount, knots.mount_velocity, knots.mount_acceleration))
    design = sym.design_vector()
    worst = np.full(checked.size, -np.inf)
    for frac in SUBKNOT_FRACTIONS:
        q_sub, m_sub = _inside_interval(frac * h, q, v, a, jerk, *mount)  # (M, 2), (M, 1) forward
        forward = np.asarray(sym.link_forward(q_sub.T, design))  # (points, M)
        worst = np.maximum(worst, np.max(forward, axis=0) + m_sub[:, 0] - wall_forward_m)
    i = int(np.argmax(worst))
    return float(worst[i]), int(checked[i])


def without_slacks(config: TranscriptionConfig, x: np.ndarray) -> np.ndarray:
    """The task's own variables of a relaxed solution ``x`` (the same vector when not relaxed)."""
    if not config.relaxed:
        return np.asarray(x)
    q, v, ap, a, jerk, _ = unpack(config, x)
    z = np.hstack([q, v, ap, a, jerk])[:-1]
    return np.concatenate([z.ravel(), np.hstack([q[-1], v[-1], ap[-1]])])


def with_slacks(config: TranscriptionConfig, x: np.ndarray, slacks: np.ndarray) -> np.ndarray:
    """The relaxed problem's vector from the task's variables ``x`` and the (8,) ``slacks`` at every knot."""
    N = config.n_intervals
    x = np.asarray(x, dtype=float)
    z = x[: STAGE.size * N].reshape(N, STAGE.size)
    slacks = np.broadcast_to(np.asarray(slacks, dtype=float), (N, SLACKS.size))
    rz = np.hstack([z[:, :STATE_SIZE], slacks, z[:, STATE_SIZE:]])
    return np.concatenate([rz.ravel(), x[STAGE.size * N :], slacks[0]])


def variable_bounds(config: TranscriptionConfig, lower, upper, v_max, reach_slack_allowed: bool = True):
    """(lbx, ubx): joint ranges and velocity limits on every knot.

    The relaxed problem bounds only its slacks (every knot's copy): non-negative, the range slack
    at most :data:`MAX_RANGE_SLACK_RAD`, the reach slack zero unless ``reach_slack_allowed``.
    """
    N = config.n_intervals
    if config.relaxed:
        s_hi = np.full(SLACKS.size, _INF)
        s_hi[SLACKS.slice("range")] = MAX_RANGE_SLACK_RAD
        if not reach_slack_allowed:
            s_hi[SLACKS.slice("reach")] = 0.0
        lo = with_slacks(config, np.full(STAGE.size * N + STATE_SIZE, -_INF), 0.0)
        hi = with_slacks(config, np.full(STAGE.size * N + STATE_SIZE, _INF), s_hi)
        return lo, hi
    stage_lo = np.concatenate([lower, -np.asarray(v_max), np.full(6, -_INF)])
    stage_hi = np.concatenate([upper, v_max, np.full(6, _INF)])
    return (
        np.concatenate([np.tile(stage_lo, N), stage_lo[:STATE_SIZE]]),
        np.concatenate([np.tile(stage_hi, N), stage_hi[:STATE_SIZE]]),
    )


# The per-knot pieces, shared with the per-knot derivatives of :mod:`.oracle` (one definition each, above).
stage_function = _stage
knot_functions = _knot_functions
role_runs = _runs
