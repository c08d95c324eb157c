"""Per-tick allocation: :class:`Allocator` (set up once, remembers the previous tick) and :class:`Allocation`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...core.errors import InputError
from ...core.limits import Limit
from ...core.params import SrlParams
from ..hydraulics import HydraulicChain, check_finite
from .osqp_backend import TickSolver
from .problem import REACH_TOLERANCE_NM, AllocationProblem, Backend, Method, rate_limit_fraction

__all__ = ["Allocation", "Allocator", "ChainQuantities", "readonly"]


def readonly(array: np.ndarray) -> np.ndarray:
    """A read-only float copy of ``array``."""
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


class ChainQuantities:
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
class Allocation(ChainQuantities):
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
        self._problem = AllocationProblem(params, preload_Pa, cocontraction_Pa)
        self.chain = self._problem.chain
        self.dt_s = dt
        self.rate_limit = bool(rate_limit)
        self.alpha = rate_limit_fraction(dt, self._problem.time_constant_s)
        self._solver = TickSolver(self._problem, backend)
        self._previous: np.ndarray | None = None

    @property
    def problem(self) -> AllocationProblem:
        """The allocation's constants (chain, force box, co-contraction, motor budget)."""
        return self._problem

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
            force_N=readonly(force),
            tau_demand_Nm=readonly(tau),
            tau_Nm=readonly(achieved),
            saturation=saturation,
            rate_limited=rate,
            motor_saturated=motor,
            binding=binding,
            method=method,
            iterations=iterations,
            chain=p.chain,
        )
