"""Allocation: two joint torques -> four MR-clutch cylinder forces, per tick and per trajectory.

Decision variables are the four cylinder forces ``F`` [N] (order and sign
convention of :mod:`~srl_planner.actuation.hydraulics`: shoulder+, shoulder-,
elbow+, elbow-; ``tau = B F``). Constraints of one tick:

* box ``lo_i <= F_i <= hi_i``: the preload ``F_min`` below, the tighter of the
  pressure rating and the clutch capacity ``F_max`` above, intersected with the
  rate limit (below);
* co-contraction ``F_a + F_b >= S`` per joint, ``S = 2 (F_min + p_cc A_slave)``:
  at zero demand both cylinders of a joint hold ``p_cc`` above preload (joint
  stiffness); the co-contraction fades as the demand grows, until the
  antagonist rests at preload;
* motor budget ``kappa * sum(F) <= T_motor`` (one motor drives the four clutches).

The problem is lexicographic: first the least torque error ``||B F - tau||``
(zero when the demand is reachable), then the least total clutch torque
``kappa * sum(F)`` (efficiency, heat). An unreachable demand is not an error:
the closest reachable allocation is returned with the per-joint error and the
limit that binds.

Rate limit (clutch lag): the clutch torque follows its command through a
first-order lag of time constant ``tau_c`` (10 ms, paper). Over one tick ``dt``
the command can be anything in ``[T_min, T_max]``, so from ``F_prev`` the
force reachable at the end of the tick is exactly::

    F_prev - (F_prev - F_min)(1 - exp(-dt/tau_c))  <=  F  <=  F_prev + (F_max - F_prev)(1 - exp(-dt/tau_c))

(the exact one-step reachable set of the lag; it never leaves ``[F_min, F_max]``
and its width is at most ``(F_max - F_min)(1 - exp(-dt/tau_c))``, 120 N a tick
at 1.5 kHz with the default parameters). A cylinder can only let go
exponentially, so when a joint's torque changes sign the cylinder that was
pulling decays over a few ``tau_c`` while the other one takes over: a short,
automatic co-contraction, and the demand is still met.

Solvers (:class:`Backend`):

* Exact (default). Without the motor budget the problem decouples per joint
  and has a closed form (:func:`closed_form_forces`): the net force
  ``d = clip(tau/r, d_lo, d_hi)`` and the least sum
  ``s = max(2 lo_a - d, 2 lo_b + d, S)``. When that solution fits the budget
  it is the optimum of the full problem (optimal for a relaxation and
  feasible). Otherwise the budget couples the joints (and the demand is
  unreachable: the least sum of a demand is unique) and
  :func:`coupled_forces` enumerates the active sets of the reduced
  two-variable problem in closed form.
* OSQP. The penalised QP (soft torque equality with weight ``W``, plus a
  strictly convex term on ``F`` that does not move the optimum because both
  cylinders of a joint gain from lower forces) is set up once; each tick
  updates only ``l``/``u`` and warm-starts; an exact step then solves the
  equality-constrained sub-problem on the active set OSQP found, so a
  reachable demand is met to round-off rather than to OSQP's tolerance. Each
  tick is checked against the exact solution (see :class:`Backend`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ParameterError, SolverError
from ..feasibility import Limit, LimitPeak, Violation
from ..params import SrlParams
from .hydraulics import CYLINDERS, HydraulicChain, check_finite

__all__ = [
    "Method",
    "Backend",
    "Allocation",
    "BatchAllocation",
    "Allocator",
    "allocate_batch",
    "closed_form_forces",
    "coupled_forces",
    "rate_limit_fraction",
    "plot_allocation",
    "REACH_TOLERANCE_NM",
]

REACH_TOLERANCE_NM = 1e-6
"""A joint whose achieved torque is within this of the demand [N·m] counts as reached."""

_TORQUE_WEIGHT = 1e4  # W of the soft torque equality [1/(N·m)²], objective in units of 4 F_max kappa
_FORCE_REGULARISER = 1.0  # strictly convex term on the scaled forces (does not move the optimum)
_OSQP_EPS = 1e-5  # OSQP tolerance: it only has to find the active set, the exact step does the rest
_ACTIVE_TOL = 1e-5  # a constraint is active when its slack is below this fraction of F_max
_OSQP_AGREEMENT_N = 1e-6  # an OSQP tick is accepted when within this of the exact forces [N]
_FEASIBLE_TOL = 1e-9  # refined solutions must satisfy every constraint to this fraction of F_max


class Method(enum.StrEnum):
    """How one tick was solved."""

    CLOSED_FORM = "closed_form"  # per-joint closed form, the motor budget not binding
    ACTIVE_SET = "active_set"  # exact active-set enumeration, the motor budget binding
    OSQP = "osqp"  # OSQP + exact step on its active set, confirmed by the exact solution


class Backend(enum.StrEnum):
    """Which solver allocates.

    ``EXACT``: the closed form, and the active-set enumeration when the motor
    budget couples the joints (exact, fast). ``OSQP``: every tick through
    OSQP (set up once, warm-started, only ``l``/``u`` updated, polished) and
    the exact step on OSQP's active set; each tick is checked against the
    exact solution and replaced by it when they differ by more than 1e-6 N
    (the tick's :class:`Method` then says which one was returned).
    """

    EXACT = "exact"
    OSQP = "osqp"


def rate_limit_fraction(dt_s, time_constant_s: float):
    """``1 - exp(-dt/tau_c)``: fraction of the way to its command a first-order lag covers in ``dt`` [s].

    A float for a float ``dt_s``, an array for an array.
    """
    if np.ndim(dt_s) == 0:
        return -math.expm1(-float(dt_s) / time_constant_s)
    return -np.expm1(-np.asarray(dt_s, dtype=float) / time_constant_s)


def closed_form_forces(
    tau_Nm: np.ndarray, radius_m: np.ndarray, lo_N: np.ndarray, hi_N: np.ndarray, sum_min_N: np.ndarray
) -> np.ndarray:
    """Exact allocation of the per-joint problem (no motor budget), vectorised over leading axes.

    Per joint ``j`` with cylinders ``a`` (+) and ``b`` (-): minimise
    ``|r (F_a - F_b) - tau|``, then ``F_a + F_b``, subject to
    ``lo <= F <= hi`` and ``F_a + F_b >= S``.

    Args:
        tau_Nm: (..., 2) joint torque demand [N·m].
        radius_m: (2,) joint pulley radius [m].
        lo_N: (..., 4) lower force bounds [N].
        hi_N: (..., 4) upper force bounds [N] (``lo_N <= hi_N``).
        sum_min_N: (2,) or (..., 2) least ``F_a + F_b`` per joint [N] (co-contraction).

    Returns:
        (..., 4) cylinder forces [N].

    """
    la, lb = lo_N[..., 0::2], lo_N[..., 1::2]
    ha, hb = hi_N[..., 0::2], hi_N[..., 1::2]
    d_lo = np.maximum(la - hb, sum_min_N - 2.0 * hb)
    d_hi = np.minimum(ha - lb, 2.0 * ha - sum_min_N)
    d = np.clip(tau_Nm / radius_m, d_lo, d_hi)
    s = np.maximum(np.maximum(2.0 * la - d, 2.0 * lb + d), sum_min_N)
    force = np.empty(np.broadcast_shapes(lo_N.shape, hi_N.shape))
    force[..., 0::2] = np.clip(0.5 * (s + d), la, ha)
    force[..., 1::2] = np.clip(0.5 * (s - d), lb, hb)
    return force


def _closed_form_tick(
    tau: tuple[float, float], radius: tuple[float, float], lo: list[float], hi: list[float], sum_min: float
) -> list[float]:
    """:func:`closed_form_forces` for one tick in plain floats (no per-call array overhead)."""
    force = [0.0, 0.0, 0.0, 0.0]
    for j in (0, 1):
        la, lb, ha, hb = lo[2 * j], lo[2 * j + 1], hi[2 * j], hi[2 * j + 1]
        d_lo = max(la - hb, sum_min - 2.0 * hb)
        d_hi = min(ha - lb, 2.0 * ha - sum_min)
        d = min(max(tau[j] / radius[j], d_lo), d_hi)
        s = max(2.0 * la - d, 2.0 * lb + d, sum_min)
        force[2 * j] = min(max(0.5 * (s + d), la), ha)
        force[2 * j + 1] = min(max(0.5 * (s - d), lb), hb)
    return force


def coupled_forces(
    tau_Nm: np.ndarray,
    radius_m: np.ndarray,
    lo_N: np.ndarray,
    hi_N: np.ndarray,
    sum_min_N: np.ndarray,
    budget_N: float,
) -> np.ndarray:
    """Exact allocation of one tick with the motor budget ``sum(F) <= budget_N`` (active-set enumeration).

    In the net forces ``d_j = F_a - F_b`` the problem is
    ``min sum_j (r_j d_j - tau_j)²`` subject to ``d_lo <= d <= d_hi`` and
    ``g_1(d_1) + g_2(d_2) <= budget``, with ``g_j(d) = max(2 lo_a - d, 2 lo_b + d, S_j)``
    the least sum of a joint's two forces (convex, piecewise linear, slopes -1/0/+1).
    The objective is strictly convex in ``d``, so the optimum is unique; at it
    each ``d_j`` is either the unconstrained clip, or at a kink or box end of
    ``g_j``, or inside one affine piece of ``g_j`` with the budget active. Every
    such candidate is computed in closed form; the best feasible one is the
    optimum. The forces follow with the least sum ``s_j = g_j(d_j)``.

    Args: as :func:`closed_form_forces` for one tick, plus ``budget_N`` [N].

    Returns:
        (4,) cylinder forces [N].

    """
    r = [float(radius_m[0]), float(radius_m[1])]
    lo = [float(v) for v in lo_N]
    hi = [float(v) for v in hi_N]
    S = [float(sum_min_N[0]), float(sum_min_N[1])]
    target = [float(tau_Nm[0]) / r[0], float(tau_Nm[1]) / r[1]]
    weight = [r[0] * r[0], r[1] * r[1]]
    box, pieces, options = [], [], []
    for j in range(2):
        la, lb, ha, hb = lo[2 * j], lo[2 * j + 1], hi[2 * j], hi[2 * j + 1]
        d_lo = max(la - hb, S[j] - 2.0 * hb)
        d_hi = min(ha - lb, 2.0 * ha - S[j])
        box.append((d_lo, d_hi))
        pieces.append(((-1.0, 2.0 * la), (1.0, 2.0 * lb), (0.0, S[j])))
        fixed = {d_lo, d_hi, min(max(target[j], d_lo), d_hi)}
        for kink in (la - lb, 2.0 * la - S[j], S[j] - 2.0 * lb):
            if d_lo <= kink <= d_hi:
                fixed.add(kink)
        options.append([("fixed", x) for x in fixed] + [("piece", pc) for pc in pieces[j]])

    def g(j: int, d: float) -> float:
        return max(alpha + beta * d for beta, alpha in pieces[j])

    scale = max(budget_N, 1.0)
    tol = 1e-9 * scale
    best: tuple[float, float, float, float] | None = None
    for option1 in options[0]:
        for option2 in options[1]:
            chosen = (option1, option2)
            d = [0.0, 0.0]
            free: list[int] = []
            rest = budget_N
            for j, (kind, value) in enumerate(chosen):
                if kind == "fixed":
                    d[j] = value  # type: ignore[assignment]
                    rest -= g(j, d[j])
                else:
                    free.append(j)
                    rest -= value[1]  # type: ignore[index]
            if free:
                betas = {j: chosen[j][1][0] for j in free}  # type: ignore[index]
                denom = sum(betas[j] ** 2 / weight[j] for j in free)
                if denom == 0.0:
                    continue  # flat pieces only: the budget cannot be what holds them (clip candidates cover it)
                nu = (rest - sum(betas[j] * target[j] for j in free)) / denom
                for j in free:
                    d[j] = target[j] + betas[j] / weight[j] * nu
                on_piece = all(abs(g(j, d[j]) - (chosen[j][1][1] + betas[j] * d[j])) <= tol for j in free)
                if not on_piece:
                    continue
            if any(not (box[j][0] - tol <= d[j] <= box[j][1] + tol) for j in range(2)):
                continue
            d = [min(max(d[j], box[j][0]), box[j][1]) for j in range(2)]
            total = g(0, d[0]) + g(1, d[1])
            if total > budget_N + tol:
                continue
            cost = (r[0] * d[0] - float(tau_Nm[0])) ** 2 + (r[1] * d[1] - float(tau_Nm[1])) ** 2
            if best is None or cost < best[0] * (1.0 - 1e-12) or (cost <= best[0] * (1.0 + 1e-12) and total < best[1]):
                best = (cost, total, d[0], d[1])
    if best is None:
        raise SolverError(
            f"no allocation fits the motor budget {budget_N:g} N (sum of forces) for tau = {list(tau_Nm)} N·m;"
            " the rate-limited bounds leave no feasible point"
        )
    force = np.empty(4)
    for j, d in enumerate(best[2:]):
        s = g(j, d)
        force[2 * j] = min(max(0.5 * (s + d), lo[2 * j]), hi[2 * j])
        force[2 * j + 1] = min(max(0.5 * (s - d), lo[2 * j + 1]), hi[2 * j + 1])
    return force


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


class _ChainQuantities:
    """What the static chain derives from the cylinder forces ``force_N`` (shape (4,) or (N, 4))."""

    force_N: np.ndarray
    chain: HydraulicChain

    @property
    def pressure_Pa(self) -> np.ndarray:
        """Line pressures [Pa], shaped like ``force_N``."""
        return self.chain.pressure_Pa(self.force_N)

    @property
    def master_force_N(self) -> np.ndarray:
        """Master cylinder forces [N], shaped like ``force_N``."""
        return self.chain.master_force_N(self.force_N)

    @property
    def clutch_torque_Nm(self) -> np.ndarray:
        """Clutch torques [N·m], shaped like ``force_N``."""
        return self.chain.clutch_torque_Nm(self.force_N)

    @property
    def current_A(self) -> np.ndarray:
        """Steady-state clutch currents [A] (linear map, see hydraulics), shaped like ``force_N``."""
        return self.chain.current_A(self.clutch_torque_Nm)


@dataclass(frozen=True)
class Allocation(_ChainQuantities):
    """One tick's allocation.

    Attributes:
        force_N: (4,) cylinder forces [N] (shoulder+, shoulder-, elbow+, elbow-).
        tau_demand_Nm: (2,) demanded joint torques [N·m].
        tau_Nm: (2,) achieved joint torques [N·m] (``B @ force_N``).
        saturation: per cylinder, the limit it sits at (``LINE_PRESSURE`` or
            ``CLUTCH_TORQUE`` at ``F_max``), else ``None``.
        rate_limited: per cylinder, whether it sits on a rate bound tighter than its static bound.
        motor_saturated: the motor budget is active.
        binding: per joint, for a demand not reached, the limit that blocks it:
            the driving cylinder's static limit (``LINE_PRESSURE`` or
            ``CLUTCH_TORQUE``) when the demand alone needs more than ``F_max``,
            else ``MOTOR_TORQUE`` when the budget couples the joints; ``None``
            when reached or when only the rate limit (clutch lag) blocks.
        method: how the tick was solved.
        iterations: OSQP iterations (0 without OSQP).
        chain: the hydraulic chain (for the derived quantities).

    """

    force_N: np.ndarray
    tau_demand_Nm: np.ndarray
    tau_Nm: np.ndarray
    saturation: tuple[Limit | None, Limit | None, Limit | None, Limit | None]
    rate_limited: tuple[bool, bool, bool, bool]
    motor_saturated: bool
    binding: tuple[Limit | None, Limit | None]
    method: Method
    iterations: int
    chain: HydraulicChain = field(repr=False)

    @property
    def error_Nm(self) -> np.ndarray:
        """(2,) achieved minus demanded joint torque [N·m]."""
        return self.tau_Nm - self.tau_demand_Nm

    @property
    def reached(self) -> tuple[bool, bool]:
        """Per joint, whether the demand is met within :data:`REACH_TOLERANCE_NM`."""
        err = np.abs(self.error_Nm)
        return (bool(err[0] <= REACH_TOLERANCE_NM), bool(err[1] <= REACH_TOLERANCE_NM))

    @property
    def motor_torque_Nm(self) -> float:
        """Sum of the four clutch torques [N·m] the motor must drive."""
        return float(self.clutch_torque_Nm.sum())


class _Problem:
    """Constants of one allocation problem and the checks on them."""

    def __init__(self, params: SrlParams, preload_Pa: float | None, cocontraction_Pa: float):
        self.chain = HydraulicChain.from_params(params, preload_Pa)
        chain = self.chain
        cc = float(cocontraction_Pa)
        if not math.isfinite(cc) or cc < 0.0:
            raise ParameterError(f"value {cc!r} Pa must be finite and >= 0", key="cocontraction_Pa")
        self.radius = np.asarray(chain.joint_pulley_radius_m, dtype=float)
        self.f_min = chain.force_min_N
        self.f_max = chain.force_max_N
        self.f_budget = chain.motor_force_budget_N
        per_cylinder = self.f_min + cc * chain.slave_area_m2
        if per_cylinder >= self.f_max:
            raise ParameterError(
                f"preload + co-contraction {per_cylinder / chain.slave_area_m2:g} Pa must stay below the"
                f" cylinder limit {self.f_max / chain.slave_area_m2:g} Pa",
                key="cocontraction_Pa",
            )
        if 4.0 * per_cylinder > self.f_budget:
            raise ParameterError(
                f"co-contraction needs {4.0 * per_cylinder * chain.kappa_m:g} N·m of motor torque at rest,"
                f" above motor_torque_max_Nm = {chain.motor_torque_max_Nm:g}",
                key="cocontraction_Pa",
            )
        self.sum_min = np.full(2, 2.0 * per_cylinder)
        self.sum_min_value = 2.0 * per_cylinder
        self.radius_tuple = (float(self.radius[0]), float(self.radius[1]))
        self.time_constant_s = params.line.clutch_time_constant_s

    def rate_box(self, previous: np.ndarray | None, alpha: float) -> tuple[np.ndarray, np.ndarray]:
        """Force bounds (lo, hi) [N], shape of ``previous`` (or (4,)), from the static and rate limits."""
        if previous is None:
            return np.full(4, self.f_min), np.full(4, self.f_max)
        lo = previous - alpha * (previous - self.f_min)
        hi = previous + alpha * (self.f_max - previous)
        return lo, hi

    def driver_force_needed_N(self, net_N):
        """Force [N] the driving cylinder needs for a net force ``|d|`` [N]: ``max(F_min + |d|, (S + |d|)/2)``."""
        return np.maximum(self.f_min + net_N, 0.5 * (self.sum_min_value + net_N))

    def flags(
        self,
        force: np.ndarray,
        tau: np.ndarray,
        tau_demand: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        coupled: bool,
    ) -> tuple[tuple, tuple, bool, tuple]:
        """Saturation, rate-limit and binding flags of one tick (see :class:`Allocation`).

        ``coupled``: the motor budget binds (the per-joint closed form breaks it).
        A joint that falls short is blocked by the static limit of its driving
        cylinder when the demand alone needs more than ``F_max`` from it, else
        by the motor when the budget couples the joints, else (``None``) by the
        rate limit only.
        """
        tol = _ACTIVE_TOL * self.f_max
        limit = self.chain.force_limit
        at_max = force >= self.f_max - tol
        saturation = tuple(limit if s else None for s in at_max)
        rate = tuple(
            bool(
                (force[i] >= hi[i] - tol and hi[i] < self.f_max - tol)
                or (force[i] <= lo[i] + tol and lo[i] > self.f_min + tol)
            )
            for i in range(4)
        )
        motor = bool(force.sum() >= self.f_budget - tol)
        binding: list[Limit | None] = []
        for j in range(2):
            err = tau[j] - tau_demand[j]
            if abs(err) <= REACH_TOLERANCE_NM:
                binding.append(None)
                continue
            if self.driver_force_needed_N(abs(float(tau_demand[j])) / self.radius_tuple[j]) > self.f_max:
                binding.append(limit)
            else:
                binding.append(Limit.MOTOR_TORQUE if coupled else None)
        return saturation, rate, motor, tuple(binding)  # type: ignore[return-value]


class _OsqpTick:
    """OSQP set up once for the tick problem; only the bounds change between ticks.

    Variables ``x = [F / F_max (4), e (2)]``, ``e = B F - tau`` [N·m]; objective
    ``W/2 |e|² + 1/4 sum(F/F_max) + eps/2 |F/F_max|²`` (total clutch torque in
    units of ``4 kappa F_max``); rows: torque (``=tau``), 4 bounds, motor
    budget (``<= 1``), 2 co-contraction sums.
    """

    def __init__(self, problem: _Problem):
        import osqp
        import scipy.sparse as sparse

        self.problem = problem
        fs = problem.f_max
        B = problem.chain.B
        P = sparse.diags([_FORCE_REGULARISER] * 4 + [_TORQUE_WEIGHT] * 2, format="csc")
        q = np.r_[np.full(4, 0.25), 0.0, 0.0]
        A = np.zeros((9, 6))
        A[0:2, 0:4] = B * fs
        A[0:2, 4:6] = -np.eye(2)
        A[2:6, 0:4] = np.eye(4)
        A[6, 0:4] = fs / problem.f_budget
        A[7, 0:2] = 1.0
        A[8, 2:4] = 1.0
        self._l = np.r_[0.0, 0.0, np.full(4, problem.f_min / fs), -np.inf, problem.sum_min / fs]
        self._u = np.r_[0.0, 0.0, np.ones(4), 1.0, np.inf, np.inf]
        self.solver = osqp.OSQP()
        self.solver.setup(
            P,
            q,
            sparse.csc_matrix(A),
            self._l.copy(),
            self._u.copy(),
            verbose=False,
            polishing=True,
            warm_starting=True,
            eps_abs=_OSQP_EPS,
            eps_rel=_OSQP_EPS,
            max_iter=500,
            polish_refine_iter=5,
        )
        # inequality form G F <= h of the same constraints, for the exact step
        self._G = np.vstack([-np.eye(4), np.eye(4), np.ones((1, 4)), -A[7:9, 0:4]])

    def solve(self, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, int]:
        """Solve one tick: forces [N] after the exact step, and OSQP's iterations.

        Raises:
            SolverError: OSQP returned no finite solution.

        """
        fs = self.problem.f_max
        self._l[0:2] = tau
        self._u[0:2] = tau
        self._l[2:6] = lo / fs
        self._u[2:6] = hi / fs
        self.solver.update(l=self._l, u=self._u)
        result = self.solver.solve(raise_error=False)
        if result.x is None or not np.all(np.isfinite(result.x)):
            raise SolverError(f"OSQP returned no solution for tau = {tau.tolist()} N·m (status {result.info.status})")
        force = np.asarray(result.x[:4]) * fs
        return self._exact_step(force, tau, lo, hi), int(result.info.iter)

    def _exact_step(self, force: np.ndarray, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``min |B F - tau|²`` with OSQP's active constraints as equalities, if that pins ``F`` and is feasible.

        Returns OSQP's forces unchanged when the active set does not determine
        ``F`` or the exact solution breaks a constraint or is worse.
        """
        p = self.problem
        B = p.chain.B
        h = np.r_[-lo, hi, p.f_budget, -p.sum_min]
        G = self._G
        scale = p.f_max
        rows: list[int] = []
        for i in np.flatnonzero(h - G @ force <= _ACTIVE_TOL * scale):
            if np.linalg.matrix_rank(G[rows + [int(i)]]) == len(rows) + 1:  # drop rows implied by others
                rows.append(int(i))
        Ga, ha = G[rows], h[rows]
        m = Ga.shape[0]
        kkt = np.zeros((4 + m, 4 + m))
        kkt[:4, :4] = 2.0 * B.T @ B
        kkt[:4, 4:] = Ga.T
        kkt[4:, :4] = Ga
        rhs = np.r_[2.0 * B.T @ tau, ha]
        solution, _, rank, _ = np.linalg.lstsq(kkt, rhs, rcond=None)
        if rank < kkt.shape[0]:  # the active set does not pin F (or has redundant rows)
            return force
        exact = solution[:4]
        feasible = np.all(G @ exact <= h + _FEASIBLE_TOL * scale)
        better = np.linalg.norm(B @ exact - tau) <= np.linalg.norm(B @ force - tau) + 1e-9
        return np.clip(exact, lo, hi) if feasible and better else force


class _TickSolver:
    """One tick's exact solution, and the OSQP backend checked against it."""

    def __init__(self, problem: _Problem, backend: Backend):
        self.problem = problem
        self.backend = Backend(backend)
        self._osqp = _OsqpTick(problem) if self.backend is Backend.OSQP else None

    def exact(self, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, Method]:
        p = self.problem
        force = _closed_form_tick(
            (float(tau[0]), float(tau[1])), p.radius_tuple, lo.tolist(), hi.tolist(), p.sum_min_value
        )
        if sum(force) <= p.f_budget:
            return np.array(force), Method.CLOSED_FORM
        return coupled_forces(tau, p.radius, lo, hi, p.sum_min, p.f_budget), Method.ACTIVE_SET

    def solve(self, tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, Method, int, bool]:
        """Solve one tick: forces [N], method, OSQP iterations, whether the budget couples the joints."""
        exact, method = self.exact(tau, lo, hi)
        coupled = method is Method.ACTIVE_SET
        if self._osqp is None:
            return exact, method, 0, coupled
        force, iterations = self._osqp.solve(tau, lo, hi)
        if np.max(np.abs(force - exact)) <= _OSQP_AGREEMENT_N:
            return force, Method.OSQP, iterations, coupled
        return exact, method, iterations, coupled


class Allocator:
    """Per-tick allocator: set up once, warm-started, remembers the previous tick for the rate limit.

    Args:
        params: the design.
        preload_Pa: minimum line pressure [Pa]; ``None`` uses ``hydraulics.min_pressure_Pa``.
        cocontraction_Pa: pressure above preload both cylinders of a joint hold at zero demand [Pa].
        dt_s: control period [s] (1/1500 s, paper).
        rate_limit: bound the force change per tick by the clutch lag (module docstring).
        backend: :class:`Backend` (exact by default; OSQP checked against it).

    The first tick after construction or :meth:`reset` has no rate limit
    unless :meth:`reset` is given the forces of a previous tick.

    Raises:
        ParameterError: a non-physical chain, preload or co-contraction.
        InputError: ``dt_s`` not finite and positive.

    """

    def __init__(
        self,
        params: SrlParams,
        *,
        preload_Pa: float | None = None,
        cocontraction_Pa: float = 0.0,
        dt_s: float = 1.0 / 1500.0,
        rate_limit: bool = True,
        backend: Backend = Backend.EXACT,
    ):
        dt = float(dt_s)
        if not math.isfinite(dt) or dt <= 0.0:
            raise InputError(f"dt_s = {dt_s!r} must be finite and > 0 [s]")
        self._problem = _Problem(params, preload_Pa, cocontraction_Pa)
        self.chain = self._problem.chain
        self.dt_s = dt
        self.rate_limit = bool(rate_limit)
        self.alpha = rate_limit_fraction(dt, self._problem.time_constant_s)
        self._solver = _TickSolver(self._problem, backend)
        self._previous: np.ndarray | None = None

    @property
    def backend(self) -> Backend:
        """The solver in use."""
        return self._solver.backend

    @property
    def max_force_step_N(self) -> float:
        """Widest force change one tick allows [N]: ``(F_max - F_min)(1 - exp(-dt/tau_c))``."""
        return (self._problem.f_max - self._problem.f_min) * self.alpha

    def reset(self, force_N: np.ndarray | None = None) -> None:
        """Forget the previous tick, or set it to ``force_N`` (4,) [N] (within the static limits).

        Raises:
            InputError: not (4,), not finite, or outside ``[F_min, F_max]``.

        """
        if force_N is None:
            self._previous = None
            return
        force = check_finite("force_N", force_N, (4,))
        p = self._problem
        if force.shape != (4,) or np.any(force < p.f_min) or np.any(force > p.f_max):
            raise InputError(f"force_N = {force.tolist()} must be (4,) within [{p.f_min:g}, {p.f_max:g}] N")
        self._previous = force

    @property
    def previous_force_N(self) -> np.ndarray | None:
        """Forces of the previous tick [N] (a copy), or ``None``."""
        return None if self._previous is None else self._previous.copy()

    def allocate(self, tau_Nm: np.ndarray) -> Allocation:
        """Allocate one tick's joint torque demand ``tau_Nm`` (2,) [N·m].

        Raises:
            InputError: ``tau_Nm`` not of shape (2,) or not finite.

        """
        tau = check_finite("tau_Nm", tau_Nm, (2,))
        if tau.shape != (2,):
            raise InputError(f"tau_Nm: expected shape (2,), got {tau.shape}")
        p = self._problem
        lo, hi = p.rate_box(self._previous if self.rate_limit else None, self.alpha)
        force, method, iterations, coupled = self._solver.solve(tau, lo, hi)
        self._previous = force
        achieved = p.chain.B @ force
        saturation, rate, motor, binding = p.flags(force, achieved, tau, lo, hi, coupled)
        return Allocation(
            force_N=_readonly(force),
            tau_demand_Nm=_readonly(tau),
            tau_Nm=_readonly(achieved),
            saturation=saturation,
            rate_limited=rate,
            motor_saturated=motor,
            binding=binding,
            method=method,
            iterations=iterations,
            chain=p.chain,
        )


@dataclass(frozen=True)
class BatchAllocation(_ChainQuantities):
    """Allocation of a whole trajectory.

    Attributes:
        t_s: (N,) times [s].
        force_N: (N, 4) cylinder forces [N].
        tau_demand_Nm: (N, 2) demanded joint torques [N·m].
        tau_Nm: (N, 2) achieved joint torques [N·m].
        needed_force_N: (N, 4) forces the demand needs with the upper limits,
            the motor budget and the rate limit removed [N] (what the violations report).
        method: (N,) ``Method`` of each tick.
        binding: (N, 2) per joint the blocking limit's value string, or ``""``.
        saturation: (N, 4) per cylinder the saturated limit's value string, or ``""``.
        chain: the hydraulic chain.

    """

    t_s: np.ndarray
    force_N: np.ndarray
    tau_demand_Nm: np.ndarray
    tau_Nm: np.ndarray
    needed_force_N: np.ndarray
    method: tuple[Method, ...]
    binding: np.ndarray
    saturation: np.ndarray
    chain: HydraulicChain = field(repr=False)

    @property
    def error_Nm(self) -> np.ndarray:
        """(N, 2) achieved minus demanded joint torque [N·m]."""
        return self.tau_Nm - self.tau_demand_Nm

    @property
    def motor_torque_Nm(self) -> np.ndarray:
        """(N,) motor torque [N·m]: sum of the four clutch torques."""
        return self.clutch_torque_Nm.sum(axis=1)

    @property
    def reached(self) -> np.ndarray:
        """(N, 2) bool: demand met within :data:`REACH_TOLERANCE_NM`."""
        return np.abs(self.error_Nm) <= REACH_TOLERANCE_NM

    def _needed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        chain = self.chain
        pressure = chain.pressure_Pa(self.needed_force_N)
        torque = chain.clutch_torque_Nm(self.needed_force_N)
        return pressure, torque, torque.sum(axis=1)

    def peaks(self) -> tuple[LimitPeak, ...]:
        """Worst line pressure and clutch torque (per cylinder) and motor torque, with time.

        Peaks are of what the demand needs (``needed_force_N``), so a negative
        margin is a violation; when every demand is reachable they equal the
        peaks of the allocation.
        """
        chain = self.chain
        pressure, torque, motor = self._needed()
        peaks: list[LimitPeak] = []
        for limit, needed, bound, suffix, unit in (
            (Limit.LINE_PRESSURE, pressure, chain.pressure_rating_Pa, "cylinder", "Pa"),
            (Limit.CLUTCH_TORQUE, torque, chain.clutch_torque_max_Nm, "clutch", "N·m"),
        ):
            for i, name in enumerate(CYLINDERS):
                k = int(np.argmax(needed[:, i]))
                peaks.append(LimitPeak(limit, f"{name} {suffix}", float(needed[k, i]), bound, float(self.t_s[k]), unit))
        k = int(np.argmax(motor))
        peaks.append(
            LimitPeak(
                Limit.MOTOR_TORQUE, "motor", float(motor[k]), chain.motor_torque_max_Nm, float(self.t_s[k]), "N·m"
            )
        )
        return tuple(peaks)

    def violations(self) -> tuple[Violation, ...]:
        """Every limit the demand needs beyond its bound, worst time per cylinder/motor."""
        return tuple(
            Violation(p.limit, p.where, p.peak, p.bound, p.time_s, p.unit) for p in self.peaks() if p.peak > p.bound
        )

    @property
    def rate_limited_error_Nm(self) -> float:
        """Largest torque error [N·m] at ticks where no static limit or the budget binds (the clutch lag)."""
        blocked = (self.binding == "") & ~self.reached
        return float(np.max(np.abs(self.error_Nm)[blocked])) if blocked.any() else 0.0


def allocate_batch(
    params: SrlParams,
    tau_Nm: np.ndarray,
    t_s: np.ndarray,
    *,
    preload_Pa: float | None = None,
    cocontraction_Pa: float = 0.0,
    rate_limit: bool = True,
    backend: Backend = Backend.EXACT,
) -> BatchAllocation:
    """Allocate a whole trajectory of joint torques ``tau_Nm`` (N, 2) [N·m] at times ``t_s`` (N,) [s].

    The closed form runs vectorised over all ticks; it is the answer wherever
    it fits the motor budget and, with ``rate_limit``, every rate bound
    (step ``t[k] - t[k-1]``, the first tick free). Otherwise the ticks are
    solved causally, one after the other from the previous tick's forces, as
    the :class:`Allocator` does (the budget and the rate limit couple them).
    ``backend=Backend.OSQP`` sends every tick through OSQP.

    Raises:
        InputError: shapes, non-finite values or non-increasing times.
        ParameterError: a non-physical chain, preload or co-contraction.

    """
    tau = check_finite("tau_Nm", tau_Nm, (2,))
    if tau.ndim != 2:
        raise InputError(f"tau_Nm: expected shape (N, 2), got {tau.shape}")
    t = check_finite("t_s", t_s, ())
    if t.shape != (tau.shape[0],):
        raise InputError(f"t_s: expected shape ({tau.shape[0]},), got {t.shape}")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0))
        raise InputError(f"t_s must increase strictly; t_s[{k + 1}] = {t[k + 1]:g} <= t_s[{k}] = {t[k]:g}")
    problem = _Problem(params, preload_Pa, cocontraction_Pa)
    n = tau.shape[0]
    lo, hi = np.full((n, 4), problem.f_min), np.full((n, 4), problem.f_max)
    force = closed_form_forces(tau, problem.radius, lo, hi, problem.sum_min)
    needed = closed_form_forces(tau, problem.radius, lo, np.full((n, 4), np.inf), problem.sum_min)
    alpha = rate_limit_fraction(np.diff(t), problem.time_constant_s)
    vector_ok = bool(np.all(force.sum(axis=1) <= problem.f_budget)) and backend is Backend.EXACT
    if vector_ok and rate_limit and n > 1:
        prev = force[:-1]
        lo_r = prev - alpha[:, None] * (prev - problem.f_min)
        hi_r = prev + alpha[:, None] * (problem.f_max - prev)
        vector_ok = bool(np.all(force[1:] >= lo_r) and np.all(force[1:] <= hi_r))
        if vector_ok:
            lo[1:], hi[1:] = lo_r, hi_r
    methods = [Method.CLOSED_FORM] * n
    coupled = np.zeros(n, dtype=bool)
    if not vector_ok and backend is Backend.EXACT:
        # causal loop in plain floats; the coupled ticks go to the active-set solver
        f_min, f_max, budget, s_min = problem.f_min, problem.f_max, problem.f_budget, problem.sum_min_value
        radius = problem.radius_tuple
        tau_list, alpha_list = tau.tolist(), alpha.tolist()
        lo_k, hi_k = [f_min] * 4, [f_max] * 4
        out = [[0.0] * 4 for _ in range(n)]
        for k in range(n):
            if rate_limit and k > 0:
                a, prev = alpha_list[k - 1], out[k - 1]
                lo_k = [x - a * (x - f_min) for x in prev]
                hi_k = [x + a * (f_max - x) for x in prev]
                lo[k], hi[k] = lo_k, hi_k
            f = _closed_form_tick(tau_list[k], radius, lo_k, hi_k, s_min)
            if sum(f) > budget:
                f = coupled_forces(tau[k], problem.radius, lo[k], hi[k], problem.sum_min, budget).tolist()
                methods[k], coupled[k] = Method.ACTIVE_SET, True
            out[k] = f
        force = np.array(out).reshape(n, 4)
    elif not vector_ok:
        solver = _TickSolver(problem, backend)
        previous: np.ndarray | None = None
        for k in range(n):
            if rate_limit and previous is not None:
                lo[k], hi[k] = problem.rate_box(previous, float(alpha[k - 1]))
            force[k], methods[k], _, coupled[k] = solver.solve(tau[k], lo[k], hi[k])
            previous = force[k]
    achieved = force @ problem.chain.B.T
    # the flags of Problem.flags, vectorised over the ticks
    limit = problem.chain.force_limit.value
    at_max = force >= problem.f_max - _ACTIVE_TOL * problem.f_max
    error = achieved - tau
    static = problem.driver_force_needed_N(np.abs(tau) / problem.radius) > problem.f_max
    blocked = np.where(static, limit, np.where(coupled[:, None], Limit.MOTOR_TORQUE.value, ""))
    binding = np.where(np.abs(error) <= REACH_TOLERANCE_NM, "", blocked).astype(object)
    saturation = np.where(at_max, limit, "").astype(object)
    for array in (binding, saturation):
        array.setflags(write=False)
    return BatchAllocation(
        t_s=_readonly(t),
        force_N=_readonly(force),
        tau_demand_Nm=_readonly(tau),
        tau_Nm=_readonly(achieved),
        needed_force_N=_readonly(needed),
        method=tuple(methods),
        binding=binding,
        saturation=saturation,
        chain=problem.chain,
    )


def plot_allocation(batch: BatchAllocation, t: np.ndarray | None, path: str) -> str:
    """PNG of the four line pressures and clutch torques against their limits over time.

    Args:
        batch: the allocation.
        t: (N,) times [s] to plot against; ``None`` uses ``batch.t_s``.
        path: output file (PNG).

    Returns:
        ``path``.

    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    time = batch.t_s if t is None else np.asarray(t, dtype=float)
    if time.shape != batch.t_s.shape:
        raise InputError(f"t: expected shape {batch.t_s.shape}, got {time.shape}")
    chain = batch.chain
    fig, (ax_p, ax_t) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for i, name in enumerate(CYLINDERS):
        ax_p.plot(time, batch.pressure_Pa[:, i] / 1e6, label=name)
        ax_t.plot(time, batch.clutch_torque_Nm[:, i], label=name)
    ax_p.axhline(chain.pressure_rating_Pa / 1e6, color="k", ls="--", label="rating")
    ax_p.axhline(chain.preload_Pa / 1e6, color="0.5", ls=":", label="preload")
    ax_t.axhline(chain.clutch_torque_max_Nm, color="k", ls="--", label="clutch capacity")
    ax_t.plot(time, batch.motor_torque_Nm / 4.0, color="0.3", ls="-.", label="motor torque / 4")
    ax_t.axhline(chain.motor_torque_max_Nm / 4.0, color="r", ls="--", label="motor budget / 4")
    ax_p.set_ylabel("line pressure [MPa]")
    ax_t.set_ylabel("clutch torque [N·m]")
    ax_t.set_xlabel("time [s]")
    ax_p.legend(fontsize=7, ncol=3)
    ax_t.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
