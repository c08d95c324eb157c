"""Optimal-control planner for wall-force tasks (CasADi, direct multiple shooting).

Transcription (math names): knots ``k = 0..N`` on the phase grid; state
``x_k = (q_k, v_k, a_prev_k)`` and control ``u_k = (a_k, j_k)``: on each interval
of length ``h`` the joint angles are a cubic starting at the knot with
acceleration ``a_k`` [rad/s²] and constant jerk ``j_k`` [rad/s³]; ``a_prev`` is
the acceleration the previous interval ended with::

    q_{k+1} = q_k + h v_k + h²/2 a_k + h³/6 j_k,   v_{k+1} = v_k + h a_k + h²/2 j_k,
    a_prev_{k+1} = a_k + h j_k.

Four controls per interval let position and velocity be pinned at every
contact knot (cubic Hermite motion on the wall while the mount sways) without
over-determining the grid.

Joint torques are the inverse dynamics at each knot,
``tau_k = rnea(q_k, v_k, a_k; gravity - a_mount(t_k)) + J(q_k)^T f_k``
(:mod:`.dynamics`), with ``f_k`` the force the end-effector exerts on the
environment, prescribed by the phase: normal force ``F_n`` along +forward,
tangential ``W`` (carried panel weight) while sticking, ``mu F_n`` along the
sliding direction while stroking.

Constraints: start at rest at ``q_rest``; contact knots keep the end-effector
on the wall plane in the world (relative to the swaying mount), in position
and velocity; the reach and each stroke end at rest in the world; a release
ends at rest at ``q_rest``; the last knot has no controls (its acceleration
is the one the last interval ends with);
``|tau| <= tau_max`` (nominal, or the actuation chain's capacity where tighter),
joint ranges and velocity limits. Objective: ``sum h (tau/tau_max)²`` plus a
small jerk term ``w h (|j_k|² + |(a_k - a_prev_k)/h|²)`` (jerk inside intervals
and acceleration jumps at knots).

Solvers are built once per task structure (phase kinds, knot counts, panel or
not) and cached; targets, forces, friction, durations and mount sway are
parameters. The friction cone of the sticking phases involves only prescribed
forces in this model (see :mod:`.problem`), so it is checked directly on the
grid rather than inside the NLP.

Solvers: fatrop (structure-exploiting interior point, the default: 1.5-3x
faster than IPOPT here, ``benchmarks/bench_planner.py``) or IPOPT (MUMPS). The
relaxed diagnostic problem (:mod:`.diagnostics`) always uses IPOPT, started
from both elbow branches with slacks that make the start feasible. A failed
warm-started solve is retried from the initial guess. fatrop can stall where
contacts pin the state (sliding strokes); when the solver fails on a task the
relaxed solve shows to need no relaxation, IPOPT re-solves it from the relaxed
solution (and a structure fatrop failed on uses IPOPT from then on). Every
plan is verified independently (:class:`Verification`) before it is reported
feasible.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..core.limits import Limit, LimitPeak, Violation, trajectory_limit_table
from ..errors import InputError
from ..model.arm import Arm
from .diagnostics import SLACK_SIZE, friction_violation, relaxation_violations, slack_scales
from .dynamics import SymbolicArm, rnea_with_base_acceleration
from .problem import Phase, PhaseKind, PlanningProblem
from .trajectory import Trajectory

__all__ = [
    "Planner",
    "PlanOutcome",
    "PlanStats",
    "Verification",
    "SolverName",
    "DEFAULT_Q_REST",
    "TORQUE_TOLERANCE_NM",
]

DEFAULT_Q_REST = (-1.0, 1.7)  # [rad] arm folded down in front of the hip
TORQUE_TOLERANCE_NM = 1e-8  # [N·m] planned torque vs Pinocchio RNEA
CONTACT_TOLERANCE_M = 1e-6  # [m] end-effector distance from its wall point
LIMIT_RELATIVE_TOLERANCE = 1e-6  # relative slack on limit checks (solver tolerance)
_FRICTION_FAILURE = "contact friction"
FATROP_MAX_ITERATIONS = 60  # fatrop converges in 11-20 iterations where it works; beyond this, IPOPT takes over
_NZ = 10  # variables per knot: q, v, a_prev, a, jerk (the last knot: q, v, a_prev)
JERK_WEIGHT = 1e-6  # [s^5/rad²] small weight of the squared acceleration rate (jerk) in the objective
SLACK_WEIGHT = 1e3  # exact-penalty weight of the normalised slacks


class SolverName(enum.StrEnum):
    """NLP solver behind the planner."""

    IPOPT = "ipopt"
    FATROP = "fatrop"


class _Contact(enum.Enum):
    FREE = 0
    STICK = 1
    SLIDE = 2


class _Ramp(enum.Enum):
    NONE = 0
    UP = 1
    CONST = 2
    DOWN = 3


@dataclass(frozen=True)
class _Segment:
    phase_index: int
    kind: PhaseKind
    n: int
    contact: _Contact
    ramp: _Ramp
    ends_at_rest: bool = False  # release return: ends at q_rest, v = 0


@dataclass(frozen=True)
class PlanStats:
    """Solver statistics of one plan.

    Attributes:
        status: the solver's return status (e.g. ``"Solve_Succeeded"``).
        success: whether the solver reports success.
        iterations: solver iterations.
        solve_time_s: wall time of the solve [s].
        solve_cpu_s: CPU time of this process during the solve [s] (steadier than wall time on a busy machine).
        build_time_s: wall time to build this structure's solver [s] (paid once per structure).
        solver: solver name.
        cached: whether the solver came from the planner's cache.
        relaxed_status: status of the relaxed (slack) re-solve, ``None`` when not run.

    """

    status: str
    success: bool
    iterations: int
    solve_time_s: float
    solve_cpu_s: float
    build_time_s: float
    solver: str
    cached: bool
    relaxed_status: str | None = None


@dataclass(frozen=True)
class Verification:
    """Independent check of a plan on its time grid.

    Attributes:
        torque_error_Nm: max |planned tau - Pinocchio RNEA (contact force, mount acceleration)| [N·m].
        torque_tolerance_Nm: tolerance on ``torque_error_Nm``.
        contact_error_m: max distance of the end-effector from its wall point on contact knots [m].
        peaks: worst use of each limit (torque, range, velocity, friction) along the plan.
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


@dataclass(frozen=True)
class PlanOutcome:
    """Result of :meth:`Planner.solve`.

    Attributes:
        feasible: the solver succeeded and the verification passed. Never true for a failed solve.
        trajectory: the plan; when infeasible, the relaxed solve's trajectory (``relaxed`` true) or ``None``.
        relaxed: whether ``trajectory`` comes from the relaxed (slack) solve.
        stats: solver statistics.
        violations: the smallest relaxation that makes the task feasible, one per limit and joint.
        verification: checks of ``trajectory`` (``None`` without a trajectory).
        notes: further explanations.

    """

    feasible: bool
    trajectory: Trajectory | None
    relaxed: bool
    stats: PlanStats
    violations: tuple[Violation, ...] = ()
    verification: Verification | None = None
    notes: tuple[str, ...] = field(default=())


def _smoothstep(s: float) -> float:
    return 3 * s * s - 2 * s * s * s


class _Transcription:
    """The NLP of one task structure (symbolic; shared by the plain and relaxed variants)."""

    def __init__(self, planner: Planner, segments: tuple[_Segment, ...], n_phases: int, has_panel: bool):
        self.segments = segments
        self.n_phases = n_phases
        self.has_panel = has_panel
        self.N = sum(s.n for s in segments)
        # knot attributes (static)
        seg_of = [0]
        frac = [0.0]
        for i, s in enumerate(segments):
            for j in range(1, s.n + 1):
                seg_of.append(i)
                frac.append(j / s.n)
        self.seg_of = np.array(seg_of)
        self.frac = np.array(frac)
        self.planner = planner

    # parameter layout: q_rest(2) wall y0 mu Wp Af Au omega h[phase] F[phase] y_to[phase]
    def param_size(self) -> int:
        return 9 + 3 * self.n_phases

    def param_vector(self, problem: PlanningProblem, q_rest: np.ndarray) -> np.ndarray:
        mm = problem.mount_motion
        h = []
        for phase in problem.phases:
            n = self.planner._intervals(phase)
            h.append(phase.duration_s / n)
        F = [p.force_N if p.kind is not PhaseKind.RELEASE else 0.0 for p in problem.phases]
        y_to = [p.to_up_m if p.to_up_m is not None else 0.0 for p in problem.phases]
        g = float(-self.planner.arm.model.gravity.linear[2])
        return np.array(
            [
                *q_rest,
                problem.wall_forward_m,
                problem.contact_up_m,
                problem.friction,
                problem.panel_mass_kg * g,
                mm.forward_amplitude_m,
                mm.up_amplitude_m,
                mm.omega_rad_s,
                *h,
                *F,
                *y_to,
            ],
            dtype=float,
        )

    def knot_expressions(self, P):
        """Symbolic per-knot times, mount motion, forces and contact targets from the parameters."""
        nph = self.n_phases
        q_rest, wall, y0, mu, Wp = P[0:2], P[2], P[3], P[4], P[5]
        amp, omega = P[6:8], P[8]
        h_ph, F_ph, yto_ph = P[9 : 9 + nph], P[9 + nph : 9 + 2 * nph], P[9 + 2 * nph : 9 + 3 * nph]
        t = [ca.SX(0.0)]
        h_int = []
        for s in self.segments:
            for _ in range(s.n):
                h_int.append(h_ph[s.phase_index])
                t.append(t[-1] + h_ph[s.phase_index])
        knots = []
        y_cur = y0
        F_cur = ca.SX(0.0)
        seg_y, seg_F, seg_dir = [], [], []
        for s in self.segments:
            seg_y.append(y_cur)
            if s.kind is PhaseKind.PRESS:
                F_cur = F_ph[s.phase_index]
            seg_F.append(F_cur)
            if s.kind is PhaseKind.STROKE:
                seg_dir.append(ca.sign(yto_ph[s.phase_index] - y_cur))
                y_cur = yto_ph[s.phase_index]
            else:
                seg_dir.append(ca.SX(0.0))
        for k in range(self.N + 1):
            si = self.seg_of[k]
            s = self.segments[si]
            fr = float(self.frac[k])
            m = amp * ca.sin(omega * t[k])
            md = amp * omega * ca.cos(omega * t[k])
            mdd = -amp * omega**2 * ca.sin(omega * t[k])
            factor = 0.0
            if k == 0 or s.contact is _Contact.FREE:
                contact = _Contact.FREE
            else:
                contact = s.contact
                factor = {_Ramp.UP: _smoothstep(fr), _Ramp.CONST: 1.0, _Ramp.DOWN: 1.0 - _smoothstep(fr)}[s.ramp]
            Fn = seg_F[si] * factor
            if contact is _Contact.STICK:
                ft = Wp * factor
            elif contact is _Contact.SLIDE:
                ft = mu * Fn * seg_dir[si]
            else:
                ft = ca.SX(0.0)
            reach_end = s.kind is PhaseKind.REACH and k > 0 and fr == 1.0
            target_y = seg_y[si]
            if contact is _Contact.SLIDE:
                target_y = seg_y[si + 1] if si + 1 < len(seg_y) else y_cur
            knots.append(
                dict(
                    t=t[k],
                    h=h_int[min(k, self.N - 1)],
                    m=m,
                    md=md,
                    mdd=mdd,
                    f=ca.vertcat(Fn, ft),
                    contact=contact,
                    reach_end=reach_end,
                    slide_end=contact is _Contact.SLIDE and fr == 1.0,
                    rest_end=s.ends_at_rest and fr == 1.0 and k > 0,
                    wall=wall,
                    y=seg_y[si],
                    y_slide_to=target_y,
                    dir=seg_dir[si],
                    label=s.kind.value,
                    factor=factor,
                )
            )
        return knots, q_rest, h_int

    def build(self, relaxed: bool, solver: SolverName, options: dict):
        planner = self.planner
        sym = planner.symbolic
        L = planner.torque_bound
        N = self.N
        P = ca.SX.sym("p", self.param_size())
        knots, q_rest, h_int = self.knot_expressions(P)
        w_parts, lbw, ubw = [], [], []
        g_parts, lbg, ubg, eq = [], [], [], []

        def add_g(expr, lo, hi):
            n = expr.shape[0]
            g_parts.append(expr)
            lbg.extend(np.broadcast_to(lo, n).tolist())
            ubg.extend(np.broadcast_to(hi, n).tolist())
            eq.extend((np.broadcast_to(lo, n) == np.broadcast_to(hi, n)).tolist())

        inf = np.inf
        s_tau = s_rng = s_vel = s_reach = None
        if relaxed:
            S = ca.SX.sym("slack", SLACK_SIZE)
            s_tau, s_rng, s_vel, s_reach = S[0:2], S[2:4], S[4:6], S[6]
            w_parts.append(S)
            lbw += [0.0] * SLACK_SIZE
            ubw += [inf] * SLACK_SIZE
        Q = [ca.SX.sym(f"q{k}", 2) for k in range(N + 1)]
        V = [ca.SX.sym(f"v{k}", 2) for k in range(N + 1)]
        AP = [ca.SX.sym(f"ap{k}", 2) for k in range(N + 1)]
        # The last knot has no interval to drive: its acceleration is the one the last interval ends with.
        A = [ca.SX.sym(f"a{k}", 2) for k in range(N)] + [AP[N]]
        Jk = [ca.SX.sym(f"j{k}", 2) for k in range(N)]
        lo_q, hi_q = np.asarray(planner.arm.lower), np.asarray(planner.arm.upper)
        vmax = np.asarray(planner.arm.velocity_limit)
        obj = 0
        tau_all = []
        for k in range(N + 1):
            kn = knots[k]
            w_parts += [Q[k], V[k], AP[k]] + ([A[k], Jk[k]] if k < N else [])
            n_free = 6 if k < N else 2
            if relaxed:
                lbw += [-inf] * (4 + n_free)
                ubw += [inf] * (4 + n_free)
            else:
                lbw += [*lo_q, *(-vmax), *([-inf] * n_free)]
                ubw += [*hi_q, *vmax, *([inf] * n_free)]
            tau = sym.inverse_dynamics(Q[k], V[k], A[k], kn["f"], kn["mdd"])
            tau_all.append(tau)
            h = kn["h"]
            if k < N:  # gap-closing constraints first in each stage (the stage structure fatrop detects)
                add_g(Q[k + 1] - (Q[k] + h * V[k] + h**2 / 2 * A[k] + h**3 / 6 * Jk[k]), 0.0, 0.0)
                add_g(V[k + 1] - (V[k] + h * A[k] + h**2 / 2 * Jk[k]), 0.0, 0.0)
                add_g(AP[k + 1] - (A[k] + h * Jk[k]), 0.0, 0.0)
            # path constraints of stage k
            if relaxed:
                add_g(tau - s_tau, -inf, L)
                add_g(tau + s_tau, -L, inf)
                add_g(Q[k] - s_rng, -inf, hi_q)
                add_g(Q[k] + s_rng, lo_q, inf)
                add_g(V[k] - s_vel, -inf, vmax)
                add_g(V[k] + s_vel, -vmax, inf)
            else:
                add_g(tau, -L, L)
            if k == 0:
                add_g(Q[0] - q_rest, 0.0, 0.0)
                add_g(V[0], 0.0, 0.0)
                add_g(AP[0], 0.0, 0.0)
            p_world = sym.ee_position(Q[k]) + kn["m"]
            v_world = sym.ee_jacobian(Q[k]) @ V[k] + kn["md"]
            contact = kn["contact"]
            if contact is _Contact.STICK or kn["reach_end"]:
                e = p_world - ca.vertcat(kn["wall"], kn["y"])
                self._add_position(add_g, e, s_reach)
            elif contact is _Contact.SLIDE:
                if kn["slide_end"]:
                    self._add_position(add_g, p_world - ca.vertcat(kn["wall"], kn["y_slide_to"]), s_reach)
                else:
                    self._add_position(add_g, p_world[0] - kn["wall"], s_reach)
                    add_g(kn["dir"] * v_world[1], 0.0, inf)
            if contact is _Contact.STICK or kn["reach_end"] or kn["slide_end"]:
                add_g(v_world, 0.0, 0.0)
            elif contact is _Contact.SLIDE:
                add_g(v_world[0], 0.0, 0.0)
            if kn["rest_end"]:
                add_g(Q[k] - q_rest, 0.0, 0.0)
                add_g(V[k], 0.0, 0.0)
            obj += h * ca.sumsqr(tau / L)
            if k < N:
                obj += JERK_WEIGHT * h * (ca.sumsqr(Jk[k]) + ca.sumsqr((A[k] - AP[k]) / h))
        if relaxed:
            scale = slack_scales(L, vmax)
            obj += SLACK_WEIGHT * ca.sum1(S / ca.DM(scale))
        w = ca.vertcat(*w_parts)
        g = ca.vertcat(*g_parts)
        nlp = {"x": w, "p": P, "f": obj, "g": g}
        if solver is SolverName.FATROP and not relaxed:
            opts = {
                "structure_detection": "auto",
                "equality": eq,
                "expand": True,
                "print_time": False,
                "fatrop.print_level": 0,
                "fatrop.tol": 1e-8,
                "fatrop.mu_init": 1e-2,
                "fatrop.max_iter": min(planner.max_iterations, FATROP_MAX_ITERATIONS),
                **options,
            }
            nlp_solver = ca.nlpsol("plan", "fatrop", nlp, opts)
        else:
            opts = {
                "print_time": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.tol": 1e-8,
                "ipopt.constr_viol_tol": 1e-9,
                "ipopt.linear_solver": planner.linear_solver,
                "ipopt.max_iter": planner.max_iterations,
                **options,
            }
            nlp_solver = ca.nlpsol("plan_relaxed" if relaxed else "plan", "ipopt", nlp, opts)
        tau_fn = ca.Function("tau", [w, P], [ca.horzcat(*tau_all).T])
        return _Built(
            solver=nlp_solver,
            lbw=np.array(lbw),
            ubw=np.array(ubw),
            lbg=np.array(lbg),
            ubg=np.array(ubg),
            tau=tau_fn,
            offset=SLACK_SIZE if relaxed else 0,
            relaxed=relaxed,
            solver_name=SolverName.FATROP if (solver is SolverName.FATROP and not relaxed) else SolverName.IPOPT,
        )

    @staticmethod
    def _add_position(add_g, e, s_reach):
        if s_reach is None:
            add_g(e, 0.0, 0.0)
        else:
            add_g(e - s_reach, -np.inf, 0.0)
            add_g(e + s_reach, 0.0, np.inf)


@dataclass
class _Built:
    solver: ca.Function
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    tau: ca.Function
    offset: int
    relaxed: bool
    solver_name: SolverName
    build_time_s: float = 0.0
    last_x: np.ndarray | None = None


def _unpack(tr: _Transcription, built: _Built, x: np.ndarray):
    """(q, v, a_prev, a, jerk) per knot, each (N + 1, 2), from a solution vector."""
    n = tr.N * _NZ
    z = x[built.offset : built.offset + n].reshape(tr.N, _NZ)
    last = x[built.offset + n :]  # q, v, a_prev of the last knot; its acceleration is a_prev
    q = np.vstack([z[:, 0:2], last[0:2]])
    v = np.vstack([z[:, 2:4], last[2:4]])
    ap = np.vstack([z[:, 4:6], last[4:6]])
    a = np.vstack([z[:, 6:8], last[4:6]])
    jerk = np.vstack([z[:, 8:10], np.zeros(2)])
    return q, v, ap, a, jerk


class Planner:
    """Plans wall-force tasks for one arm; caches a solver per task structure.

    Args:
        arm: the arm (its Pinocchio model gives the symbolic dynamics).
        knots_per_second: grid density [1/s]; each phase gets ``max(2, round(duration * knots_per_second))``
            intervals.
        solver: ``"fatrop"`` (default: 2-3x faster here, see ``benchmarks/bench_planner.py``) or
            ``"ipopt"``; the relaxed diagnostic solve always uses IPOPT.
        use_actuator_limits: bound the torques by ``min(nominal, actuation capacity)``
            (:func:`srl_planner.actuation.hydraulics.joint_torque_capacity`).
        warm_start: start each solve of a cached structure from its previous solution.
            When fatrop fails on a structure that IPOPT then solves, that structure uses IPOPT from then on.
        max_iterations: solver iteration cap.
        linear_solver: IPOPT linear solver (``"mumps"`` or ``"spral"`` in the CasADi wheel).

    """

    def __init__(
        self,
        arm: Arm,
        *,
        knots_per_second: float = 100.0,
        solver: str | SolverName = SolverName.FATROP,
        use_actuator_limits: bool = True,
        warm_start: bool = True,
        max_iterations: int = 500,
        linear_solver: str = "mumps",
    ):
        if not isinstance(arm, Arm):
            raise InputError(f"arm must be an Arm, got {type(arm).__name__}")
        try:
            kps = float(knots_per_second)
        except (TypeError, ValueError):
            raise InputError(f"knots_per_second must be a number, got {knots_per_second!r}") from None
        if not (1.0 <= kps <= 1000.0):
            raise InputError(f"knots_per_second = {knots_per_second!r} is outside the allowed range [1, 1000] 1/s")
        try:
            self.solver_name = SolverName(solver)
        except ValueError:
            raise InputError(f"solver = {solver!r} is not one of: ipopt, fatrop") from None
        if int(max_iterations) < 1:
            raise InputError(f"max_iterations = {max_iterations!r} must be at least 1")
        if linear_solver not in ("mumps", "spral"):
            raise InputError(f"linear_solver = {linear_solver!r} is not one of: mumps, spral")
        self.arm = arm
        self.knots_per_second = kps
        self.use_actuator_limits = bool(use_actuator_limits)
        self.warm_start = bool(warm_start)
        self.max_iterations = int(max_iterations)
        self.linear_solver = linear_solver
        self.symbolic = SymbolicArm(arm)
        nominal = np.asarray(arm.torque_limit, dtype=float)
        self.torque_limit_names = (Limit.JOINT_TORQUE, Limit.JOINT_TORQUE)
        bound = nominal.copy()
        if self.use_actuator_limits:
            from ..actuation.hydraulics import joint_torque_capacity, joint_torque_capacity_limits

            capacity = np.asarray(joint_torque_capacity(arm.params), dtype=float)
            names = joint_torque_capacity_limits(arm.params)
            bound = np.minimum(nominal, capacity)
            self.torque_limit_names = tuple(
                Limit(names[j]) if capacity[j] < nominal[j] else Limit.JOINT_TORQUE for j in range(2)
            )
        bound.setflags(write=False)
        self.torque_bound = bound  # [N·m]
        self._cache: dict[tuple, tuple[_Transcription, dict[tuple[bool, SolverName], _Built]]] = {}
        self._ipopt_structures: set[tuple] = set()  # structures fatrop failed on and IPOPT solved

    # -- structure ------------------------------------------------------------
    def _intervals(self, phase: Phase) -> int:
        return max(2, int(round(phase.duration_s * self.knots_per_second)))

    def _segments(self, problem: PlanningProblem) -> tuple[_Segment, ...]:
        segs = []
        for i, phase in enumerate(problem.phases):
            n = self._intervals(phase)
            kind = phase.kind
            if kind is PhaseKind.REACH:
                segs.append(_Segment(i, kind, n, _Contact.FREE, _Ramp.NONE))
            elif kind is PhaseKind.PRESS:
                segs.append(_Segment(i, kind, n, _Contact.STICK, _Ramp.UP))
            elif kind is PhaseKind.HOLD:
                segs.append(_Segment(i, kind, n, _Contact.STICK, _Ramp.CONST))
            elif kind is PhaseKind.STROKE:
                segs.append(_Segment(i, kind, n, _Contact.SLIDE, _Ramp.CONST))
            else:
                n1 = n // 2
                segs.append(_Segment(i, kind, n1, _Contact.STICK, _Ramp.DOWN))
                segs.append(_Segment(i, kind, n - n1, _Contact.FREE, _Ramp.NONE, ends_at_rest=True))
        return tuple(segs)

    def structure_key(self, problem: PlanningProblem) -> tuple:
        """Cache key: phase kinds, knot counts, and whether a panel is carried."""
        return (tuple((s.kind.value, s.n) for s in self._segments(problem)), problem.panel_mass_kg > 0.0)

    def _get(
        self, problem: PlanningProblem, relaxed: bool, solver: SolverName | None = None
    ) -> tuple[_Transcription, _Built, bool]:
        key = self.structure_key(problem)
        if key not in self._cache:
            tr = _Transcription(self, self._segments(problem), len(problem.phases), problem.panel_mass_kg > 0.0)
            self._cache[key] = (tr, {})
        tr, built = self._cache[key]
        solver = SolverName.IPOPT if relaxed else (solver or self.solver_name)
        cached = (relaxed, solver) in built
        if not cached:
            t0 = time.perf_counter()
            b = tr.build(relaxed, solver, {})
            b.build_time_s = time.perf_counter() - t0
            built[(relaxed, solver)] = b
        return tr, built[(relaxed, solver)], cached

    # -- initial guess --------------------------------------------------------
    def _contact_posture(self, point: np.ndarray, near: np.ndarray | None, branch: str | None = None) -> np.ndarray:
        """IK posture for a wall point: ``branch`` if given, else the in-range one nearest ``near``."""
        inner, outer = self.arm.reach_m
        r = float(np.hypot(*point))
        if r > outer * (1 - 1e-6) or r < inner + 1e-6:
            scale = (outer * (1 - 1e-3) if r > inner else inner + 1e-3) / max(r, 1e-9)
            point = point * scale
        candidates = self.arm.inverse_kinematics(point)
        if branch is not None:
            return next(c.q for c in candidates if c.branch == branch)
        inside = [c for c in candidates if c.within_range]
        pool = inside or list(candidates)
        if near is not None:
            best = min(pool, key=lambda c: float(np.linalg.norm(c.q - near)))
        else:
            best = pool[0]
        return np.clip(best.q, self.arm.lower, self.arm.upper)

    def _initial_guess(
        self, tr: _Transcription, problem: PlanningProblem, q_rest: np.ndarray, branch: str | None = None
    ) -> np.ndarray:
        """Smooth reach to the IK posture of the wall point (``branch`` or the in-range one), IK along the wall."""
        N = tr.N
        y = problem.contact_up_m
        seg_targets = []
        for s in tr.segments:
            start = y
            if s.kind is PhaseKind.STROKE:
                y = problem.phases[s.phase_index].to_up_m
            seg_targets.append((start, y))
        q_contact0 = self._contact_posture(np.array([problem.wall_forward_m, problem.contact_up_m]), None, branch)
        q = np.zeros((N + 1, 2))
        q[0] = q_rest
        prev = q_contact0
        for k in range(1, N + 1):
            s = tr.segments[tr.seg_of[k]]
            fr = float(tr.frac[k])
            start, end = seg_targets[tr.seg_of[k]]
            if s.contact is _Contact.FREE and not s.ends_at_rest:
                q[k] = q_rest + _smoothstep(fr) * (q_contact0 - q_rest)
            elif s.ends_at_rest:
                q[k] = prev + _smoothstep(fr) * (q_rest - prev)
                continue
            else:
                yk = start + (end - start) * (fr if s.contact is _Contact.SLIDE else 1.0)
                q[k] = self._contact_posture(np.array([problem.wall_forward_m, yk]), prev)
            prev = q[k] if s.contact is not _Contact.FREE else q_contact0
        h = np.array(
            [
                problem.phases[tr.segments[tr.seg_of[k]].phase_index].duration_s
                / self._intervals(problem.phases[tr.segments[tr.seg_of[k]].phase_index])
                for k in range(1, N + 1)
            ]
        )
        v = np.zeros_like(q)
        v[1:-1] = (q[2:] - q[:-2]) / (h[:-1, None] + h[1:, None])
        v[-1] = 0.0
        a = np.zeros_like(q)
        a[:-1] = (v[1:] - v[:-1]) / h[:, None]
        ap = np.vstack([np.zeros((1, 2)), a[:-1]])
        z = np.hstack([q, v, ap, a, np.zeros_like(a)])
        return np.concatenate([z[:-1].ravel(), z[-1, :6]])

    # -- solve ----------------------------------------------------------------
    def solve(self, problem: PlanningProblem) -> PlanOutcome:
        """Plan ``problem``; verified, or diagnosed with the smallest relaxation when infeasible.

        The chosen solver runs first. When it fails, the relaxed (slack) problem is solved with
        IPOPT: non-zero slacks are the violations. When fatrop failed on a task the relaxed solve
        shows to need no relaxation, IPOPT re-solves the task from the relaxed solution.
        """
        if not isinstance(problem, PlanningProblem):
            raise InputError(f"problem must be a PlanningProblem, got {type(problem).__name__}")
        q_rest = np.array(problem.q_rest if problem.q_rest is not None else DEFAULT_Q_REST, dtype=float)
        if not self.arm.in_range(q_rest):
            raise InputError(
                f"q_rest = ({q_rest[0]:.4f}, {q_rest[1]:.4f}) rad is outside the joint ranges "
                f"[{self.arm.lower[0]:.4f}, {self.arm.upper[0]:.4f}] x "
                f"[{self.arm.lower[1]:.4f}, {self.arm.upper[1]:.4f}] rad"
            )
        key = self.structure_key(problem)
        primary = SolverName.IPOPT if key in self._ipopt_structures else self.solver_name
        tr, built, cached = self._get(problem, relaxed=False, solver=primary)
        p = tr.param_vector(problem, q_rest)
        guess = self._initial_guess(tr, problem, q_rest)
        friction_violation = self._friction_violation(tr, problem, p)
        warm = self.warm_start and built.last_x is not None
        x, success, status, iters, (solve_time, solve_cpu), _ = self._run(built, built.last_x if warm else guess, p)
        if warm and not success:  # a previous task's solution can be a poor start: retry from the guess
            x, success, status, it2, (t2, c2), _ = self._run(built, guess, p)
            iters, solve_time, solve_cpu = iters + it2, solve_time + t2, solve_cpu + c2
        stats = PlanStats(status, success, iters, solve_time, solve_cpu, built.build_time_s, primary.value, cached)
        if success:
            outcome = self._accept(tr, built, x, p, problem, stats, friction_violation, ())
            if outcome is not None:
                return outcome
        # diagnose: the relaxed solve
        notes = ["the solver succeeded but the verification failed"] if success else []
        _, rb, _ = self._get(problem, relaxed=True)
        # The relaxation is non-convex in the elbow branch: start from both IK branches, keep the smaller.
        starts = [guess]
        for branch in ("elbow_down", "elbow_up"):
            alt = self._initial_guess(tr, problem, q_rest, branch)
            if all(np.max(np.abs(alt - g)) > 1e-6 for g in starts):
                starts.append(alt)
        best = None
        for start in starts:
            run = self._run(rb, self._relaxed_start(tr, rb, start, p), p)
            if best is None or (run[1] and (not best[1] or run[5] < best[5])):
                best = run
        xr, r_success, r_status, _, _, _ = best
        stats = dataclasses.replace(stats, relaxed_status=r_status)
        if not r_success:
            notes.append(f"the relaxed solve also failed ({r_status}); no relaxation could be computed")
            violations = (friction_violation,) if friction_violation is not None else ()
            return PlanOutcome(False, None, True, stats, violations, None, tuple(notes))
        traj = self._trajectory(tr, rb, xr, p)
        ver = self._verify(tr, traj, problem, p, _unpack(tr, rb, xr)[4])
        violations = self._violations(tr, traj, xr[:SLACK_SIZE], p)
        if not violations and not success:
            # The task needs no relaxation, yet the solver failed: fatrop can stall where contacts pin the
            # state (rank-deficient stage constraints), IPOPT can wander from a poor start. IPOPT re-solves
            # the task from the relaxed solution; the result is verified like any other.
            _, ib, i_cached = self._get(problem, relaxed=False, solver=SolverName.IPOPT)
            xi, i_success, i_status, i_iters, (i_time, i_cpu), _ = self._run(ib, xr[SLACK_SIZE:], p)
            note = f"{primary.value} did not converge ({status}); IPOPT solved the task from the relaxed solution"
            i_stats = PlanStats(
                i_status,
                i_success,
                iters + i_iters,
                solve_time + i_time,
                solve_cpu + i_cpu,
                ib.build_time_s,
                "ipopt",
                i_cached,
                r_status,
            )
            if i_success:
                outcome = self._accept(tr, ib, xi, p, problem, i_stats, friction_violation, (note,))
                if outcome is not None:
                    if primary is SolverName.FATROP:
                        self._ipopt_structures.add(key)  # this structure goes straight to IPOPT from now on
                    return outcome
        if friction_violation is not None:
            violations.append(friction_violation)
        if not violations:
            notes.append("the solver failed on a task that needs no relaxation; try more iterations or another grid")
        return PlanOutcome(False, traj, True, stats, tuple(violations), ver, tuple(notes))

    def _accept(self, tr, built, x, p, problem, stats, friction_violation, notes) -> PlanOutcome | None:
        """Outcome of a successful solve, or ``None`` when its verification fails on the motion."""
        built.last_x = x
        traj = self._trajectory(tr, built, x, p)
        ver = self._verify(tr, traj, problem, p, _unpack(tr, built, x)[4])
        if ver.passed:
            return PlanOutcome(True, traj, False, stats, (), ver, tuple(notes))
        motion_failures = [f for f in ver.failures if not f.startswith(_FRICTION_FAILURE)]
        if not motion_failures and friction_violation is not None:
            notes = (*notes, "the motion is feasible but the friction cone cannot carry the panel")
            return PlanOutcome(False, traj, False, stats, (friction_violation,), ver, notes)
        return None

    def _relaxed_start(self, tr: _Transcription, rb: _Built, start: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``start`` with the slacks that make it feasible for the relaxed problem (an interior start)."""
        x = np.concatenate([np.zeros(SLACK_SIZE), start])
        q, v, _, _, _ = _unpack(tr, rb, x)
        tau = np.array(rb.tau(x, p))
        arm = self.arm
        need = np.concatenate(
            [
                np.max(np.abs(tau), axis=0) - self.torque_bound,
                np.max(np.maximum(q - arm.upper, arm.lower - q), axis=0),
                np.max(np.abs(v), axis=0) - arm.velocity_limit,
            ]
        )
        mask, targets = self._contact_targets(tr, p)
        t, _, m, _, _ = self._knot_values(tr, p)
        ee = np.array([np.array(self.symbolic.ee_position(qk)).ravel() for qk in q]) + m
        reach = float(np.max(np.abs(ee - targets)[mask])) if mask.any() else 0.0
        x[:SLACK_SIZE] = np.maximum(np.append(need, reach), 0.0) * 1.01 + 1e-6
        return x

    def _run(self, built: _Built, x0: np.ndarray, p: np.ndarray):
        """One solve: (solution, success, status, iterations, (wall time, CPU time) [s], objective)."""
        t0, c0 = time.perf_counter(), time.process_time()
        sol = built.solver(x0=x0, p=p, lbx=built.lbw, ubx=built.ubw, lbg=built.lbg, ubg=built.ubg)
        solve_time, solve_cpu = time.perf_counter() - t0, time.process_time() - c0
        st = built.solver.stats()
        status = str(st.get("return_status", "unknown"))
        if built.solver_name is SolverName.FATROP:
            status = f"fatrop return code {status}"
        x = np.array(sol["x"]).ravel()
        f = float(sol["f"])
        return x, bool(st.get("success", False)), status, int(st.get("iter_count", -1)), (solve_time, solve_cpu), f

    # -- results ----------------------------------------------------------------
    def _trajectory(self, tr: _Transcription, built: _Built, x: np.ndarray, p: np.ndarray) -> Trajectory:
        q, v, _, a, _ = _unpack(tr, built, x)
        tau = np.array(built.tau(x, p))
        t, f, m, mdd, labels = self._knot_values(tr, p)
        return Trajectory(
            t=t, q=q, v=v, a=a, tau=tau, force_on_env=f, phase=labels, mount_offset=m, mount_acceleration=mdd
        )

    def _knot_values(self, tr: _Transcription, p: np.ndarray):
        P = ca.SX.sym("p", tr.param_size())
        knots, _, _ = tr.knot_expressions(P)
        fn = ca.Function(
            "kv",
            [P],
            [
                ca.vertcat(*[k["t"] for k in knots]),
                ca.horzcat(*[k["f"] for k in knots]).T,
                ca.horzcat(*[k["m"] for k in knots]).T,
                ca.horzcat(*[k["mdd"] for k in knots]).T,
                ca.horzcat(*[ca.vertcat(k["wall"], k["y"]) for k in knots]).T,
            ],
        )
        t, f, m, mdd, _ = (np.array(r) for r in fn(p))
        labels = np.array([k["label"] for k in knots], dtype=object)
        return t.ravel(), f, m, mdd, labels

    def _contact_targets(self, tr: _Transcription, p: np.ndarray):
        """Per knot: (mask of position rows checked, target (forward, up) in the world)."""
        P = ca.SX.sym("p", tr.param_size())
        knots, _, _ = tr.knot_expressions(P)
        fn = ca.Function(
            "ct",
            [P],
            [ca.horzcat(*[ca.vertcat(k["wall"], k["y_slide_to"] if k["slide_end"] else k["y"]) for k in knots]).T],
        )
        targets = np.array(fn(p))
        mask = np.zeros((tr.N + 1, 2), dtype=bool)
        for i, k in enumerate(knots):
            if k["contact"] is _Contact.STICK or k["reach_end"] or k["slide_end"]:
                mask[i] = True
            elif k["contact"] is _Contact.SLIDE:
                mask[i, 0] = True
        return mask, targets

    def _friction_violation(self, tr: _Transcription, problem: PlanningProblem, p: np.ndarray) -> Violation | None:
        """Sticking knots: carried panel weight against the pad's friction cone ``mu F_n``."""
        if problem.panel_mass_kg <= 0.0:
            return None
        t, f, _, _, _ = self._knot_values(tr, p)
        return friction_violation(t, f, self._sticking(tr), problem.friction)

    @staticmethod
    def _sticking(tr: _Transcription) -> np.ndarray:
        return np.array([k > 0 and tr.segments[tr.seg_of[k]].contact is _Contact.STICK for k in range(tr.N + 1)])

    def _verify(
        self, tr: _Transcription, traj: Trajectory, problem: PlanningProblem, p: np.ndarray, jerk: np.ndarray
    ) -> Verification:
        arm = self.arm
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
        # The trajectory obeys the transcription's integrator and starts at rest at q_rest.
        h = np.diff(traj.t)[:, None]
        gap = max(
            float(
                np.max(
                    np.abs(traj.q[1:] - traj.q[:-1] - h * traj.v[:-1] - h**2 / 2 * traj.a[:-1] - h**3 / 6 * jerk[:-1])
                )
            ),
            float(np.max(np.abs(traj.v[1:] - traj.v[:-1] - h * traj.a[:-1] - h**2 / 2 * jerk[:-1]))),
            float(np.max(np.abs(traj.q[0] - p[0:2]))),
            float(np.max(np.abs(traj.v[0]))),
        )
        if not gap <= CONTACT_TOLERANCE_M:
            failures.append(
                f"the trajectory breaks its integrator or start at rest by {gap:.3g} (tolerance "
                f"{CONTACT_TOLERANCE_M:g})"
            )
        ends_at_rest = tr.segments[-1].ends_at_rest
        if ends_at_rest:
            end = max(float(np.max(np.abs(traj.q[-1] - p[0:2]))), float(np.max(np.abs(traj.v[-1]))))
            if not end <= CONTACT_TOLERANCE_M:
                failures.append(f"the release does not end at rest at q_rest (off by {end:.3g})")
        mask, targets = self._contact_targets(tr, p)
        ee = np.array([np.array(self.symbolic.ee_position(qk)).ravel() for qk in traj.q]) + traj.mount_offset
        cerr = float(np.max(np.abs(ee - targets)[mask])) if mask.any() else 0.0
        if not cerr <= CONTACT_TOLERANCE_M:
            failures.append(f"end-effector leaves its wall point by {cerr:.3g} m (tolerance {CONTACT_TOLERANCE_M:g})")
        friction = problem.friction if problem.panel_mass_kg > 0.0 else None
        peaks = trajectory_limit_table(
            arm, traj, self.torque_bound, self.torque_limit_names, friction, self._sticking(tr)
        )
        for pk in peaks:
            if pk.exceeded:
                what = (
                    f"{_FRICTION_FAILURE}: tangential" if pk.limit is Limit.FRICTION else f"{pk.where} {pk.limit.value}"
                )
                failures.append(f"{what} {pk.peak:.6g} {pk.unit} exceeds {pk.bound:.6g} at t = {pk.time_s:.3f} s")
        return Verification(err, TORQUE_TOLERANCE_NM, cerr, tuple(peaks), tuple(failures))

    def _violations(self, tr, traj: Trajectory, slack: np.ndarray, p) -> list[Violation]:
        mask, targets = self._contact_targets(tr, p)
        return relaxation_violations(self.arm, traj, slack, self.torque_bound, self.torque_limit_names, mask, targets)
