"""Fill the MPC's QP (:mod:`~srl_planner.mpc.qp`) for one window of the linearised plan.

Cost (per knot ``k = 1..N``, the last one times ``terminal_factor``; weights from
:class:`~srl_planner.mpc.options.MpcWeights`)::

    w_f (F_n - F_n*)²                      normal force to its reference
    w_p (J_t dq + dm_t)²                   end effector on its contact point (along the wall, world)
    w_ft (F_t - F_t*)²  + w_v |dv|² + w_q |dq|²
    w_du |u_k - u_{k-1}|² + w_u |u_k - F*_k|²   smooth commands, near the plan's allocation
    w_s1 e_k + w_s2 e_k²                    outside the friction cone

with ``F_n - F_n* = Fx_n dx + Fd_n d`` (the contact force's linearisation), ``u_{-1}`` the
command sent last and ``F*_k`` the exact allocation of the torques the lines must deliver for
the plan (:attr:`~srl_planner.mpc.linearise.LinearisedPlan.line_torque`).
"""

from __future__ import annotations

import numpy as np

from ..actuation.allocation import closed_form_forces
from ..actuation.hydraulics import HydraulicChain
from ..model.arm import Arm
from .linearise import NX, LinearisedPlan, state_size
from .options import MpcOptions
from .qp import QpLayout, QpValues, SparseTemplate

__all__ = ["MpcProblem"]

_UPPER = np.triu_indices(NX)


class MpcProblem:
    """The QP of one plan and one set of options; :meth:`values` gives the instance of one window.

    Args:
        plan: the linearised plan (its grid spacing is the knot spacing).
        chain: the hydraulic chain (force limits, motor budget, ``B``).
        arm: joint torque, range and velocity limits.
        options: horizon, knots and weights.
    """

    def __init__(self, plan: LinearisedPlan, chain: HydraulicChain, arm: Arm, options: MpcOptions):
        self.plan, self.chain, self.options = plan, chain, options
        N = options.knots
        self.N = N
        self.S = state_size(plan.lines)
        self.layout = QpLayout(N, chain.force_max_N, self.S)
        self.B = chain.B
        self.torque_limit = np.asarray(arm.torque_limit, dtype=float)
        self.q_lo, self.q_hi = np.asarray(arm.lower, dtype=float), np.asarray(arm.upper, dtype=float)
        self.v_max = np.asarray(arm.velocity_limit, dtype=float)
        radius = np.asarray(chain.joint_pulley_radius_m)
        n = len(plan)
        low, high = np.full((n, 4), chain.force_min_N), np.full((n, 4), chain.force_max_N)
        self.force_ref = closed_form_forces(plan.line_torque, radius, low, high, np.zeros(2))
        self._build_templates()

    # -- structure ------------------------------------------------------------------------
    def _build_templates(self) -> None:
        L, N = self.layout, self.N
        fc, xc, sc = L.force_cols, L.state_cols, L.slack_cols
        A = SparseTemplate((L.n_row, L.n_var))
        rd = L.rows("dynamics")
        S = self.S
        arm = slice(0, NX)  # the arm's rows/columns of a state block
        dense, lag = slice(0, S - 4), slice(S - 4, S)  # the arm's and line's rows, the clutch forces'
        self._a_dyn_eye = A.add(rd, xc)
        # Ad: the arm's and line's rows see the whole state; a clutch force sees only itself (its lag)
        self._a_dyn_A = A.add(rd[1:, dense, None], xc[:-1, None, :])
        self._a_dyn_A_lag = A.add(rd[1:, lag], xc[:-1, lag])
        # Bu: the arm's and line's rows see every command (through the lag and the coupled inertia), a lag its own
        self._a_dyn_B = A.add(rd[:, dense, None], fc[:, None, :])
        self._a_dyn_B_lag = A.add(rd[:, lag], fc)
        A.add(L.rows("force"), fc)
        A.add(L.rows("motor")[:, :, None], fc[:, None, :])
        A.add(L.rows("torque")[:, :, None], fc[:, None, :])
        A.add(L.rows("state"), xc[:, arm])
        rc = L.rows("cone")
        self._a_cone = A.add(rc[:, :, None], xc[:, None, arm])
        A.add(rc, sc[:, None])
        A.add(L.rows("slack"), sc[:, None])
        A.freeze()
        self.A_template = A
        P = SparseTemplate((L.n_var, L.n_var))
        P.add(fc, fc)
        P.add(fc[:-1], fc[1:])
        P.add(xc[:, _UPPER[0]], xc[:, _UPPER[1]])
        P.add(sc, sc)
        P.freeze()
        self.P_template = P
        # constant parts of the values
        w = self.options.weights
        diag = np.full((N, 4), 2.0 * w.input_change_per_N2 + w.input_per_N2)
        diag[-1] = w.input_change_per_N2 + w.input_per_N2
        self._p_force = np.concatenate([diag.ravel(), np.full(4 * (N - 1), -w.input_change_per_N2)])
        self._p_slack = np.full(N, w.cone_slack_per_N2)
        ones = [np.ones(S * N)]
        dyn_placeholder = [
            np.zeros((S - 4) * S * (N - 1)),  # Ad, the arm's and line's rows
            np.zeros(4 * (N - 1)),  # Ad, the lags
            np.zeros((S - 4) * 4 * N),  # Bu, the arm's and line's rows
            np.zeros(4 * N),  # Bu, the lags
        ]
        const = [
            np.ones(4 * N),  # force box
            np.ones(4 * N),  # motor
            np.tile(self.B, (N, 1, 1)).ravel(),  # torque
            np.ones(NX * N),  # state
        ]
        self._a_values = ones + dyn_placeholder + const + [np.zeros(2 * NX * N), np.full(2 * N, -1.0), np.ones(N)]
        # columns scaled by the variables' units, the dynamics rows by their state's unit (every row O(1))
        self._row_scale = np.ones(L.n_row)
        self._row_scale[L.rows("dynamics")] = 1.0 / L.scale[L.state_cols]
        self._a_scale = L.scale[A.cols] * self._row_scale[A.rows]
        self._p_scale = L.scale[P.rows] * L.scale[P.cols]

    # -- one window -----------------------------------------------------------------------
    def window(self, start: int) -> np.ndarray:
        """Grid indices of knots ``0..N`` of a window starting at grid index ``start`` (clipped)."""
        return np.minimum(start + np.arange(self.N + 1), len(self.plan) - 1)

    def values(
        self,
        start: int,
        dx0: np.ndarray,
        actuator_state: np.ndarray,
        disturbance: np.ndarray,
        command_before_N: np.ndarray,
        friction: float,
    ) -> QpValues:
        """The scaled QP of the window at grid index ``start``.

        Args:
            start: grid index of knot 0 (now).
            dx0: (4,) measured arm state minus the plan's [rad, rad/s].
            actuator_state: (S - 4,) the lines' states now (their estimate): for compliant lines
                the lines' differential stretches [m] and velocities [m/s], then the clutch forces after the lag [N].
            disturbance: (N + 1, ND) predicted disturbance ``d`` at knots ``0..N`` (module
                :mod:`~srl_planner.mpc.linearise`).
            command_before_N: (4,) the clutch commands sent last [N] (``u_{-1}`` of the smoothing cost).
            friction: Coulomb coefficient of the cone.
        """
        p, L, N, w = self.plan, self.layout, self.N, self.options.weights
        idx = self.window(start)
        k0, k1 = idx[:-1], idx[1:]  # interval k runs from grid k0[k] to k1[k]
        d_now, d_next = disturbance[:-1], disturbance[1:]  # first-order hold over each interval
        S = self.S
        lag = np.arange(S - 4, S)
        # -- A values
        a_vals = list(self._a_values)
        a_vals[self._a_dyn_A] = (-p.Ad[k0[1:], : S - 4, :]).ravel()
        a_vals[self._a_dyn_A_lag] = (-p.Ad[k0[1:]][:, lag, lag]).ravel()
        a_vals[self._a_dyn_B] = (-p.Bu[k0, : S - 4, :]).ravel()
        a_vals[self._a_dyn_B_lag] = (-p.Bu[k0][:, lag, lag - (S - 4)]).ravel()
        Fx, Fd = p.force_x[k1], p.force_d[k1]  # (N, 2, 4), (N, 2, ND)
        cone_x = np.stack([Fx[:, 1] - friction * Fx[:, 0], -Fx[:, 1] - friction * Fx[:, 0]], axis=1)
        a_vals[self._a_cone] = cone_x.ravel()
        A = np.concatenate(a_vals) * self._a_scale
        # -- bounds
        lo, up = np.empty(L.n_row), np.empty(L.n_row)
        dyn = np.einsum("kij,kj->ki", p.Ed[k0], d_now) + np.einsum("kij,kj->ki", p.Ed1[k0], d_next - d_now) + p.c[k0]
        dyn[0] += p.Ad[k0[0]] @ np.r_[dx0, actuator_state]
        self._set(lo, up, "dynamics", dyn, dyn)
        c = self.chain
        self._set(lo, up, "force", c.force_min_N, c.force_max_N)
        self._set(lo, up, "motor", -np.inf, c.motor_force_budget_N)
        self._set(lo, up, "torque", -self.torque_limit, self.torque_limit)
        ref_x = np.hstack([p.q[k1], p.v[k1]])
        x_lo = np.hstack([np.broadcast_to(self.q_lo, (N, 2)), np.broadcast_to(-self.v_max, (N, 2))])
        x_hi = np.hstack([np.broadcast_to(self.q_hi, (N, 2)), np.broadcast_to(self.v_max, (N, 2))])
        self._set(lo, up, "state", x_lo - ref_x, x_hi - ref_x)
        fn, ft = p.force[k1, 0], p.force[k1, 1]
        dfn, dft = np.einsum("kj,kj->k", Fd[:, 0], d_next), np.einsum("kj,kj->k", Fd[:, 1], d_next)
        cone_hi = np.stack([friction * (fn + dfn) - (ft + dft), friction * (fn + dfn) + (ft + dft)], axis=1)
        self._set(lo, up, "cone", -np.inf, cone_hi)
        self._set(lo, up, "slack", 0.0, np.inf)
        # -- cost
        term = np.ones(N)
        term[-1] = w.terminal_factor
        Jt = np.zeros((N, NX))
        Jt[:, :2] = p.jacobian[k1, 1, :]
        Q = (
            w.force_per_N2 * np.einsum("ki,kj->kij", Fx[:, 0], Fx[:, 0])
            + w.tangential_force_per_N2 * np.einsum("ki,kj->kij", Fx[:, 1], Fx[:, 1])
            + w.tangential_position_per_m2 * np.einsum("ki,kj->kij", Jt, Jt)
        )
        Q[:, [0, 1], [0, 1]] += w.angle_per_rad2
        Q[:, [2, 3], [2, 3]] += w.velocity_per_rad_s2
        Q *= term[:, None, None]
        P = np.concatenate([self._p_force, Q[:, _UPPER[0], _UPPER[1]].ravel(), self._p_slack]) * self._p_scale
        q = np.zeros(L.n_var)
        q_force = -w.input_per_N2 * self.force_ref[k0]
        q_force[0] -= w.input_change_per_N2 * np.asarray(command_before_N, dtype=float)
        q[L.force_cols] = q_force
        q[L.state_cols[:, :NX]] = term[:, None] * (
            w.force_per_N2 * Fx[:, 0] * dfn[:, None]
            + w.tangential_force_per_N2 * Fx[:, 1] * dft[:, None]
            + w.tangential_position_per_m2 * Jt * d_next[:, 1:2]
        )
        q[L.slack_cols] = w.cone_slack_per_N
        q *= L.scale
        lo *= self._row_scale
        up *= self._row_scale
        return QpValues(P=self.P_template.matrix(P), q=q, A=self.A_template.matrix(A), l=lo, u=up)

    def _set(self, lo: np.ndarray, up: np.ndarray, group: str, low, high) -> None:
        rows = self.layout.rows(group)
        lo[rows] = low
        up[rows] = high

    def unscale(self, z_scaled: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A scaled solution's (commands (N, 4) [N], states (N, S), slacks (N,) [N]).

        The states: the arm's deviations, the lines' stretches and velocities (compliant lines), the clutch forces.
        """
        z = z_scaled * self.layout.scale
        L = self.layout
        return z[L.force_cols], z[L.state_cols], z[L.slack_cols]
