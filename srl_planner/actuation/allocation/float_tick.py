"""The allocator's float fast path for closed-loop simulation at 1.5 kHz.

:class:`TickAllocator` runs the arithmetic of :meth:`Allocator.allocate` (the closed form, then the
exact active-set solution when the motor budget binds) on plain floats, without building an
:class:`Allocation` record each tick: the same constants (``Allocator.problem``), the same rate box.
"""

from __future__ import annotations

import numpy as np

from .closed_form import closed_form_tick, coupled_forces
from .problem import rate_box
from .tick import Allocator

__all__ = ["TickAllocator"]


class TickAllocator:
    """``Allocator.allocate`` on floats, remembering the previous tick for the rate limit (module docstring)."""

    def __init__(self, allocator: Allocator):
        p = allocator.problem  # the allocator's own constants: same chain, preload, co-contraction, budget
        self.allocator = allocator
        self._p = p
        self._radius = p.radius_tuple
        self._f_min, self._f_max, self._budget, self._s_min = p.f_min, p.f_max, p.f_budget, p.sum_min_value
        self._alpha = allocator.alpha
        self._rate = allocator.rate_limit
        self._prev: list[float] | None = None
        self.coupled_ticks = 0

    def reset(self, force_N=None) -> None:
        """Forget the previous tick, or set it (4,) [N]."""
        self._prev = None if force_N is None else [float(x) for x in force_N]

    def allocate(self, tau0: float, tau1: float) -> list[float]:
        """Cylinder forces [N] (shoulder+, shoulder-, elbow+, elbow-) for the joint torques [N·m]."""
        f_min, f_max = self._f_min, self._f_max
        if self._prev is None or not self._rate:
            lo, hi = [f_min] * 4, [f_max] * 4
        else:
            lo, hi = zip(*(rate_box(x, self._alpha, f_min, f_max) for x in self._prev), strict=True)
        force = closed_form_tick((tau0, tau1), self._radius, lo, hi, self._s_min)
        if sum(force) > self._budget:
            p = self._p
            force = coupled_forces(
                np.array([tau0, tau1]), p.radius, np.array(lo), np.array(hi), p.sum_min, self._budget
            ).tolist()
            self.coupled_ticks += 1
        self._prev = force
        return force
