"""Constants and checks of one allocation problem; the rate-limit box and the tick flags (one definition each)."""

from __future__ import annotations

import enum
import math

import numpy as np

from ...core.errors import ParameterError
from ...core.limits import Limit
from ...core.params import SrlParams
from ..hydraulics import HydraulicChain

__all__ = [
    "Method",
    "Backend",
    "AllocationProblem",
    "REACH_TOLERANCE_NM",
    "ACTIVE_TOL",
    "rate_limit_fraction",
    "rate_box",
]

REACH_TOLERANCE_NM = 1e-6
"""A joint whose achieved torque is within this of the demand [N·m] counts as reached."""

ACTIVE_TOL = 1e-5  # a constraint is active when its slack is below this fraction of F_max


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


def rate_box(previous, alpha, f_min: float, f_max: float):
    """Forces reachable one tick after ``previous`` [N] through the clutch lag: ``(lo, hi)``.

    ``lo = F_prev - alpha (F_prev - F_min)``, ``hi = F_prev + alpha (F_max - F_prev)`` with
    ``alpha = 1 - exp(-dt/tau_c)`` (:func:`rate_limit_fraction`); arrays broadcast (``alpha`` of
    shape (N, 1) against ``previous`` (N, 4) for a trajectory).
    """
    return previous - alpha * (previous - f_min), previous + alpha * (f_max - previous)


class AllocationProblem:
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
        return rate_box(previous, alpha, self.f_min, self.f_max)

    def driver_force_needed_N(self, net_N):
        """Force [N] the driving cylinder needs for a net force ``|d|`` [N]: ``max(F_min + |d|, (S + |d|)/2)``."""
        return np.maximum(self.f_min + net_N, 0.5 * (self.sum_min_value + net_N))

    def saturated(self, force: np.ndarray) -> np.ndarray:
        """Bool, shaped like ``force``: the cylinder sits at ``F_max`` (within :data:`ACTIVE_TOL`)."""
        return force >= self.f_max - ACTIVE_TOL * self.f_max

    def binding_codes(self, error: np.ndarray, tau_demand: np.ndarray, coupled) -> np.ndarray:
        """Per joint (shape of ``tau_demand``, (..., 2)) the value of the limit that blocks it, or ``""``.

        A joint that falls short (``|error| > REACH_TOLERANCE_NM``) is blocked by the static
        limit of its driving cylinder when the demand alone needs more than ``F_max`` from it,
        else by the motor when the budget couples the joints (``coupled``, broadcast over the
        joints), else (``""``) by the rate limit only.
        """
        static = self.driver_force_needed_N(np.abs(tau_demand) / self.radius) > self.f_max
        coupled = np.asarray(coupled, dtype=bool)[..., None]
        blocked = np.where(static, self.chain.force_limit.value, np.where(coupled, Limit.MOTOR_TORQUE.value, ""))
        return np.where(np.abs(error) <= REACH_TOLERANCE_NM, "", blocked)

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
        """
        tol = ACTIVE_TOL * self.f_max
        limit = self.chain.force_limit
        saturation = tuple(limit if s else None for s in self.saturated(force))
        rate = tuple(
            bool(
                (force[i] >= hi[i] - tol and hi[i] < self.f_max - tol)
                or (force[i] <= lo[i] + tol and lo[i] > self.f_min + tol)
            )
            for i in range(4)
        )
        motor = bool(force.sum() >= self.f_budget - tol)
        codes = self.binding_codes(tau - tau_demand, tau_demand, coupled)
        binding = tuple(Limit(code) if code else None for code in codes.tolist())
        return saturation, rate, motor, binding  # type: ignore[return-value]
