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

from .batch import BatchAllocation, allocate_batch
from .closed_form import closed_form_forces, coupled_forces
from .float_tick import TickAllocator
from .osqp_backend import OsqpTick
from .problem import REACH_TOLERANCE_NM, AllocationProblem, Backend, Method, rate_limit_fraction
from .tick import Allocation, Allocator

__all__ = [
    "Method",
    "Backend",
    "Allocation",
    "BatchAllocation",
    "Allocator",
    "TickAllocator",
    "AllocationProblem",
    "OsqpTick",
    "allocate_batch",
    "closed_form_forces",
    "coupled_forces",
    "rate_limit_fraction",
    "REACH_TOLERANCE_NM",
]
