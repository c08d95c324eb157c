"""Exact allocation in closed form: per joint without the motor budget, active sets with it.

One definition of the per-joint solution serves a single tick (plain floats, fast) and a whole
trajectory (numpy arrays): :func:`joint_closed_form` takes the ``max``/``min`` to use.
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SolverError

__all__ = ["closed_form_forces", "closed_form_tick", "coupled_forces", "joint_closed_form", "net_force_box"]


def net_force_box(la, lb, ha, hb, sum_min, maximum=max, minimum=min):
    """Range ``[d_lo, d_hi]`` of the net force ``d = F_a - F_b`` [N] of one joint.

    From ``lo <= F <= hi`` and ``F_a + F_b >= S``; floats with ``max``/``min``, arrays with
    ``np.maximum``/``np.minimum``.
    """
    return maximum(la - hb, sum_min - 2.0 * hb), minimum(ha - lb, 2.0 * ha - sum_min)


def joint_closed_form(target, la, lb, ha, hb, sum_min, maximum=max, minimum=min):
    """Forces ``(F_a, F_b)`` [N] of one joint: least ``|d - target|``, then the least sum.

    ``d = clip(target, d_lo, d_hi)`` (``target = tau/r``), ``s = max(2 lo_a - d, 2 lo_b + d, S)``,
    ``F_a = (s + d)/2``, ``F_b = (s - d)/2``, each clipped to its box against round-off.
    """
    d_lo, d_hi = net_force_box(la, lb, ha, hb, sum_min, maximum, minimum)
    d = minimum(maximum(target, d_lo), d_hi)
    s = maximum(maximum(2.0 * la - d, 2.0 * lb + d), sum_min)
    return minimum(maximum(0.5 * (s + d), la), ha), minimum(maximum(0.5 * (s - d), lb), hb)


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
    force = np.empty(np.broadcast_shapes(lo_N.shape, hi_N.shape))
    force[..., 0::2], force[..., 1::2] = joint_closed_form(
        tau_Nm / radius_m, la, lb, ha, hb, sum_min_N, np.maximum, np.minimum
    )
    return force


def closed_form_tick(
    tau: tuple[float, float], radius: tuple[float, float], lo: list[float], hi: list[float], sum_min: float
) -> list[float]:
    """:func:`closed_form_forces` for one tick in plain floats (no per-call array overhead)."""
    force = [0.0, 0.0, 0.0, 0.0]
    for j in (0, 1):
        force[2 * j], force[2 * j + 1] = joint_closed_form(
            tau[j] / radius[j], lo[2 * j], lo[2 * j + 1], hi[2 * j], hi[2 * j + 1], sum_min
        )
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
        d_lo, d_hi = net_force_box(la, lb, ha, hb, S[j])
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
    tol = 1e-9 * scale  # pieces and box: a candidate computed on a kink or an end is on it within rounding
    budget_tol = 1e-12 * scale  # the budget itself is a hard limit: only rounding may pass it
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
            if total > budget_N + budget_tol:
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
