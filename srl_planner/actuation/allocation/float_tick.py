"""The allocator's float fast path for closed-loop simulation at 1.5 kHz.

:class:`TickAllocator` runs the arithmetic of :meth:`Allocator.allocate` (the closed form, then the
exact active-set solution when the motor budget binds) on plain floats, without building an
:class:`Allocation` record each tick: the same constants (``Allocator.problem``), the same rate box.
"""

from __future__ import annotations

import numpy as np

from .closed_form import coupled_forces, joint_closed_form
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
        """Cylinder forces [N] (shoulder+, shoulder-, elbow+, elbow-) for the joint torques [N·m].

        :func:`~.closed_form.closed_form_tick` written out per joint (the same :func:`joint_closed_form` and
        :func:`rate_box`, without the per-tick lists): the float path runs 1.5 k times a simulated second.
        """
        f_min, f_max, s_min = self._f_min, self._f_max, self._s_min
        prev = self._prev
        if prev is None or not self._rate:
            la0 = lb0 = la1 = lb1 = f_min
            ha0 = hb0 = ha1 = hb1 = f_max
        else:
            alpha = self._alpha
            la0, ha0 = rate_box(prev[0], alpha, f_min, f_max)
            lb0, hb0 = rate_box(prev[1], alpha, f_min, f_max)
            la1, ha1 = rate_box(prev[2], alpha, f_min, f_max)
            lb1, hb1 = rate_box(prev[3], alpha, f_min, f_max)
        r0, r1 = self._radius
        fa0, fb0 = joint_closed_form(tau0 / r0, la0, lb0, ha0, hb0, s_min)
        fa1, fb1 = joint_closed_form(tau1 / r1, la1, lb1, ha1, hb1, s_min)
        force = [fa0, fb0, fa1, fb1]
        if fa0 + fb0 + fa1 + fb1 > self._budget:
            p = self._p
            lo, hi = [la0, lb0, la1, lb1], [ha0, hb0, ha1, hb1]
            force = coupled_forces(
                np.array([tau0, tau1]), p.radius, np.array(lo), np.array(hi), p.sum_min, self._budget
            ).tolist()
            self.coupled_ticks += 1
        self._prev = force
        return force
