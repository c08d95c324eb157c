"""Allocation of a whole trajectory: vectorised closed form, causal per-tick fallback."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...core.errors import InputError
from ...core.limits import Limit, LimitPeak, Violation
from ...core.params import SrlParams
from ..hydraulics import CYLINDERS, HydraulicChain, check_finite
from .closed_form import closed_form_forces, closed_form_tick, coupled_forces
from .osqp_backend import TickSolver
from .problem import REACH_TOLERANCE_NM, AllocationProblem, Backend, Method, rate_box, rate_limit_fraction
from .tick import ChainQuantities, readonly

__all__ = ["BatchAllocation", "allocate_batch"]


@dataclass(frozen=True)
class BatchAllocation(ChainQuantities):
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
        # What the demand needs, or what the lines carry where more (a line the clutch lag cannot drop fast
        # enough holds more than the demand needs): the peaks are never below the allocation's own.
        # The motor carries the sum over the lines at one tick: the larger of the two sums, never a sum of each
        # line's larger value (after a torque reversal the old line is still high while the new one is low).
        chain = self.chain
        force = np.maximum(self.needed_force_N, self.force_N)
        pressure = chain.pressure_Pa(force)
        torque = chain.clutch_torque_Nm(force)
        motor = np.maximum(chain.clutch_torque_Nm(self.needed_force_N).sum(axis=1), self.motor_torque_Nm)
        return pressure, torque, motor

    def peaks(self) -> tuple[LimitPeak, ...]:
        """Worst line pressure and clutch torque (per cylinder) and motor torque, with time.

        Peaks are of what the demand needs (``needed_force_N``), or of what a line
        carries where that is more (the clutch lag's rate limit keeps a line's force
        up), so a negative margin is a violation (the allocation itself never breaks
        a limit) and no peak is below what the allocation writes.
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
    problem = AllocationProblem(params, preload_Pa, cocontraction_Pa)
    n = tau.shape[0]
    lo, hi = np.full((n, 4), problem.f_min), np.full((n, 4), problem.f_max)
    force = closed_form_forces(tau, problem.radius, lo, hi, problem.sum_min)
    needed = closed_form_forces(tau, problem.radius, lo, np.full((n, 4), np.inf), problem.sum_min)
    alpha = rate_limit_fraction(np.diff(t), problem.time_constant_s)
    vector_ok = bool(np.all(force.sum(axis=1) <= problem.f_budget)) and backend is Backend.EXACT
    if vector_ok and rate_limit and n > 1:
        lo_r, hi_r = rate_box(force[:-1], alpha[:, None], problem.f_min, problem.f_max)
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
                box = [rate_box(x, alpha_list[k - 1], f_min, f_max) for x in out[k - 1]]
                lo_k, hi_k = [b[0] for b in box], [b[1] for b in box]
                lo[k], hi[k] = lo_k, hi_k
            f = closed_form_tick(tau_list[k], radius, lo_k, hi_k, s_min)
            if sum(f) > budget:
                f = coupled_forces(tau[k], problem.radius, lo[k], hi[k], problem.sum_min, budget).tolist()
                methods[k], coupled[k] = Method.ACTIVE_SET, True
            out[k] = f
        force = np.array(out).reshape(n, 4)
    elif not vector_ok:
        solver = TickSolver(problem, backend)
        previous: np.ndarray | None = None
        for k in range(n):
            if rate_limit and previous is not None:
                lo[k], hi[k] = problem.rate_box(previous, float(alpha[k - 1]))
            force[k], methods[k], _, coupled[k] = solver.solve(tau[k], lo[k], hi[k])
            previous = force[k]
    achieved = force @ problem.chain.B.T
    # the tick flags of AllocationProblem, over all ticks at once
    binding = problem.binding_codes(achieved - tau, tau, coupled).astype(object)
    saturation = np.where(problem.saturated(force), problem.chain.force_limit.value, "").astype(object)
    for array in (binding, saturation):
        array.setflags(write=False)
    return BatchAllocation(
        t_s=readonly(t),
        force_N=readonly(force),
        tau_demand_Nm=readonly(tau),
        tau_Nm=readonly(achieved),
        needed_force_N=readonly(needed),
        method=tuple(methods),
        binding=binding,
        saturation=saturation,
        chain=problem.chain,
    )
