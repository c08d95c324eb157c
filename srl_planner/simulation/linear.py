"""The coupled arm linearised in contact: loop gains, stability margins, gain limits.

At a configuration ``q_ref`` in contact, the plant of :mod:`~srl_planner.simulation.plant`
without its remainder (gravity stiffness, Coriolis terms and the mount's pseudo-force are
second order at rest) is ``z' = A z + E_F F_cmd``. The allocation is linearised at the planned
torques: at preload without co-contraction the closed form gives the driving cylinder of
each joint ``dF = d tau / r`` and its antagonist nothing (``allocation_gain``). Discretised
by zero-order hold at the controller period, with the PI of the controllers
``C(z) = kp + ki dt z / (z - 1)`` (``s_k = s_{k-1} + e_k dt``, as the simulation runs it):

* load-cell PI: SISO loop from the normal-force correction ``u`` [N] (through ``J^T n``, the
  allocation and the lines) to the load-cell force ``f_n = k_n J_f q + b_n J_f v`` [N];
* pressure PI: four loops from clutch commands to the master-side forces ``k1 (x1 - x2)``;
  each line's loop is broken at its input with the other three closed.

Margins by python-control (``stability_margins`` on the frequency response up to Nyquist);
the gain limit by the closed-loop eigenvalues (both PI gains times a common factor, first
factor that puts an eigenvalue on the unit circle), as on the bench
(:func:`~srl_planner.actuation.loop_analysis.max_stable_gain`).

**Tuning on the arm** (:func:`tune_arm_pi`): ``kp`` and ``ki`` both free, minimising the arm's
own objective on this linearisation: the contact-force error after a unit step of the
normal-force demand (``sum e_k^2 dt`` to infinity, by a discrete Lyapunov equation; the step enters the load-cell PI
as its reference, the pressure PI as the allocation's line references ``G J^T n``), plus for the
load-cell PI the squared sensitivity ``|1 / (1 + L)|^2`` at the sway frequency (the plan's
torques already carry the sway; what the loop can still do is shrink the open loop's residual
error by ``|S|``). Constraint: closed loop stable with both gains doubled (a 6 dB gain margin),
checked at the end by the full eigenvalue limit and python-control's margins. A coarse grid in
``log kp, log ki`` (with the bench gains, scaled into the feasible set if needed, as one
candidate), then Nelder-Mead from its best point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from ..actuation.force_control import PIGains
from .plant import CoupledArm

__all__ = ["LoopMargins", "ArmLoops", "ArmTuning", "allocation_gain", "tune_arm_pi"]


def allocation_gain(plant: CoupledArm, tau_Nm: np.ndarray) -> np.ndarray:
    """(4, 2) cylinder force change per joint torque change [N/(N·m)] at the planned torques.

    The driving cylinder of joint ``j`` (``+`` for ``tau_j >= 0``) takes ``1 / r_j``.
    """
    G = np.zeros((4, 2))
    for j in (0, 1):
        i = 2 * j if tau_Nm[j] >= 0.0 else 2 * j + 1
        G[i, j] = (1.0 if i % 2 == 0 else -1.0) / plant.radius[j]
    return G


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one loop (discrete, 1.5 kHz).

    Attributes:
        gain_margin_dB: python-control gain margin [dB] (inf if the phase never crosses -180°).
        phase_margin_deg: phase margin [deg].
        crossover_Hz: gain-crossover frequency [Hz].
        max_gain_factor: factor on both PI gains at which a closed-loop eigenvalue reaches the
            unit circle (inf: none up to 1e4).

    """

    gain_margin_dB: float
    phase_margin_deg: float
    crossover_Hz: float
    max_gain_factor: float

    @property
    def eigen_gain_margin_dB(self) -> float:
        """``20 log10(max_gain_factor)`` [dB]."""
        return 20.0 * math.log10(self.max_gain_factor) if math.isfinite(self.max_gain_factor) else math.inf

    def to_json(self) -> dict:
        """JSON-ready dict."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "gain_margin_dB": num(self.gain_margin_dB),
            "phase_margin_deg": num(self.phase_margin_deg),
            "crossover_Hz": num(self.crossover_Hz),
            "eigen_gain_margin_dB": num(self.eigen_gain_margin_dB),
        }


class ArmLoops:
    """Discrete linear loops of the arm at ``q_ref`` and the planned torques ``tau_Nm``."""

    def __init__(self, plant: CoupledArm, q_ref: np.ndarray, tau_Nm: np.ndarray):
        if plant.ideal:
            raise ValueError("the loop analysis needs the line dynamics (ideal_lines=False)")
        self.plant = plant
        q_ref = np.asarray(q_ref, dtype=float)
        A = plant.linear_matrix(q_ref, True)
        E = plant.input_matrix()[:, 0:4]
        n = plant.n
        aug = np.zeros((n + 4, n + 4))
        aug[:n, :n], aug[:n, n:] = A, E
        X = linalg.expm(aug * plant.dt_s)
        self.Ad, self.Bd = X[:n, :n], X[:n, n:]
        self.dt = plant.dt_s
        _, J = plant.kinematics(q_ref)
        c = plant.contact
        self.C_force = np.zeros(n)
        self.C_force[0:2] = c.k_N_m * J[0]
        self.C_force[2:4] = c.b_Ns_m * J[0]
        self.B_force = self.Bd @ allocation_gain(plant, tau_Nm) @ J[0]  # per newton of normal correction
        self.C_pressure = plant.P * plant.slave_area_m2  # (4, n): k1 (x1 - x2)
        self.allocation_direction = allocation_gain(plant, tau_Nm) @ J[0]  # (4,) line references per newton

    def digest(self) -> str:
        """SHA-256 of every matrix the margins and the tuning read (a key for stored tuning results)."""
        import hashlib

        h = hashlib.sha256(repr(float(self.dt)).encode())
        for a in (self.Ad, self.Bd, self.C_force, self.B_force, self.C_pressure, self.allocation_direction):
            a = np.ascontiguousarray(a, dtype=float)
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
        return h.hexdigest()

    # -- load-cell PI ------------------------------------------------------------
    def _closed_force(self, gains: PIGains) -> np.ndarray:
        """Closed-loop state matrix of the load-cell PI (state: plant, integrator s_{k-1})."""
        n = self.Ad.shape[0]
        K, ki, dt = gains.kp + gains.ki_per_s * self.dt, gains.ki_per_s, self.dt
        b, c = self.B_force, self.C_force
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = self.Ad - K * np.outer(b, c)
        M[:n, n] = ki * b
        M[n, :n] = -dt * c
        M[n, n] = 1.0
        return M

    def _closed_pressure(self, gains: PIGains) -> np.ndarray:
        n = self.Ad.shape[0]
        K, ki, dt = gains.kp + gains.ki_per_s * self.dt, gains.ki_per_s, self.dt
        Bd, C = self.Bd, self.C_pressure
        M = np.zeros((n + 4, n + 4))
        M[:n, :n] = self.Ad - K * Bd @ C
        M[:n, n:] = ki * Bd
        M[n:, :n] = -dt * C
        M[n:, n:] = np.eye(4)
        return M

    def _response(self, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(omega [rad/s], z, C (zI - Ad)^-1 B) on the frequency grid up to Nyquist."""
        omega = self._omega()
        z = np.exp(1j * omega * self.dt)
        n = self.Ad.shape[0]
        X = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - self.Ad[None], np.broadcast_to(B, (z.size, *B.shape)))
        return omega, z, C[None] @ X

    def force_margins(self, gains: PIGains, max_gain_factor: float | None = None) -> LoopMargins:
        """Margins of the load-cell PI loop (``max_gain_factor`` if already known, e.g. of scaled gains)."""
        import control

        omega, z, P = self._response(self.B_force[:, None], self.C_force[None, :])
        L = (gains.kp + gains.ki_per_s * self.dt * z / (z - 1.0)) * P[:, 0, 0]
        if max_gain_factor is None:
            max_gain_factor = self.max_gain_factor("force", gains)
        return self._margins(control.frd(L, omega), None, max_gain_factor)

    def pressure_margins(self, gains: PIGains, max_gain_factor: float | None = None) -> LoopMargins:
        """Worst margins over the four pressure loops, each broken at its line's input, the others closed.

        ``L_i = c (P_ii - P_io c (I + c P_oo)^-1 P_oi)`` on the frequency grid (``c`` the PI).
        """
        import control

        omega, z, P = self._response(self.Bd, self.C_pressure)  # P: (F, 4, 4)
        c = gains.kp + gains.ki_per_s * self.dt * z / (z - 1.0)
        factor = max_gain_factor
        if factor is None:
            factor = self.max_gain_factor("pressure", gains)
        worst: LoopMargins | None = None
        for i in range(4):
            o = [j for j in range(4) if j != i]
            Poo = P[:, o][:, :, o]
            inner = np.linalg.solve(np.eye(3)[None] + c[:, None, None] * Poo, P[:, o, i][..., None])[..., 0]
            L = c * (P[:, i, i] - c * np.einsum("fj,fj->f", P[:, i, o], inner))
            m = self._margins(control.frd(L, omega), None, factor)
            if worst is None or (m.gain_margin_dB, m.phase_margin_deg) < (worst.gain_margin_dB, worst.phase_margin_deg):
                worst = m
        return worst  # type: ignore[return-value]

    # -- responses for the tuning ----------------------------------------------------
    def _step_system(self, loop: str, gains: PIGains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M, g, c)``: closed loop ``x' = M x + g`` under a 1 N step of the normal-force demand, ``f = c x``.

        ``loop``: ``"force"`` (the step is the load-cell PI's reference) or ``"pressure"`` (the
        step enters as the allocation's line references ``G J^T n``, the lines' PIs follow them).
        """
        n, dt = self.Ad.shape[0], self.dt
        K = gains.kp + gains.ki_per_s * dt
        if loop == "force":
            M = self._closed_force(gains)
            g = np.zeros(n + 1)
            g[:n], g[n] = K * self.B_force, dt
        elif loop == "pressure":
            M = self._closed_pressure(gains)
            d = self.allocation_direction
            g = np.zeros(n + 4)
            g[:n], g[n:] = K * (self.Bd @ d), dt * d
        else:
            raise ValueError(f"loop must be 'force' or 'pressure', got {loop!r}")
        c = np.zeros(M.shape[0])
        c[:n] = self.C_force
        return M, g, c

    def step_error(self, loop: str, gains: PIGains, duration_s: float = 1.0) -> np.ndarray:
        """Contact-force error [N] after a 1 N step of the normal-force demand, tick by tick (simulated)."""
        M, g, c = self._step_system(loop, gains)
        x = np.zeros(M.shape[0])
        e = np.empty(int(round(duration_s / self.dt)))
        for k in range(e.size):
            e[k] = 1.0 - c @ x
            x = M @ x + g
        return e

    def step_ise(self, loop: str, gains: PIGains) -> float:
        """``sum e_k^2 dt`` [N²·s] of :meth:`step_error` over an infinite horizon (discrete Lyapunov equation).

        With the integral action the force settles at the step: ``x_k - x_inf = M^k (-x_inf)``,
        ``e_k = -c (x_k - x_inf)``, so the sum is ``dt x_inf^T W x_inf`` with ``W = M^T W M + c^T c``.
        ``inf`` if the closed loop is unstable.
        """
        M, g, c = self._step_system(loop, gains)
        if float(np.max(np.abs(np.linalg.eigvals(M)))) >= 1.0:
            return math.inf
        x_inf = np.linalg.solve(np.eye(M.shape[0]) - M, g)
        W = linalg.solve_discrete_lyapunov(M.T, np.outer(c, c))
        return float(x_inf @ W @ x_inf) * self.dt

    def force_sensitivity(self, gains: PIGains, frequency_Hz: float) -> float:
        """``|1 / (1 + L)|`` of the load-cell loop at ``frequency_Hz``."""
        z = np.exp(1j * 2.0 * math.pi * frequency_Hz * self.dt)
        n = self.Ad.shape[0]
        P = self.C_force @ np.linalg.solve(z * np.eye(n) - self.Ad, self.B_force.astype(complex))
        L = (gains.kp + gains.ki_per_s * self.dt * z / (z - 1.0)) * P
        return float(abs(1.0 / (1.0 + L)))

    def max_gain_factor(self, loop: str, gains: PIGains) -> float:
        """``LoopMargins.max_gain_factor`` of ``loop`` (``"force"`` or ``"pressure"``) alone, without the margins."""
        closed = self._closed_force if loop == "force" else self._closed_pressure
        return self._max_factor(lambda g: closed(gains.scaled(g)))

    def stable_at(self, loop: str, gains: PIGains) -> float:
        """Spectral radius minus one of the closed loop (< 0: stable)."""
        M = self._closed_force(gains) if loop == "force" else self._closed_pressure(gains)
        return float(np.max(np.abs(np.linalg.eigvals(M)))) - 1.0

    # -- helpers -----------------------------------------------------------------
    def _omega(self) -> np.ndarray:
        return np.logspace(-1.0, math.log10(math.pi / self.dt * 0.999), 600)

    def _margins(self, L, closed, factor: float | None = None) -> LoopMargins:
        import control

        frd = L if isinstance(L, control.FrequencyResponseData) else control.frd(L, self._omega())
        gm, pm, _, _, wgc, _ = control.stability_margins(frd)
        gm_db = 20.0 * math.log10(gm) if gm is not None and np.isfinite(gm) and gm > 0 else math.inf
        if factor is None:
            factor = self._max_factor(closed)
        return LoopMargins(
            gain_margin_dB=float(gm_db),
            phase_margin_deg=float(pm) if pm is not None and np.isfinite(pm) else math.inf,
            crossover_Hz=float(wgc) / (2.0 * math.pi) if wgc is not None and np.isfinite(wgc) else math.nan,
            max_gain_factor=float(factor),
        )

    @staticmethod
    def _max_factor(closed) -> float:
        from ..actuation.loop_analysis import first_crossing

        def radius(g: float) -> float:
            return float(np.max(np.abs(np.linalg.eigvals(closed(g))))) - 1.0

        # four points a decade, then bisection of the first crossing
        return first_crossing(radius, np.logspace(-2.0, 4.0, 25), xtol=1e-10)


@dataclass(frozen=True)
class ArmTuning:
    """Result of :func:`tune_arm_pi`.

    Attributes:
        gains: the tuned gains.
        start: the starting gains (the bench's, scaled into the 6 dB set if needed).
        cost: objective at the tuned gains; start_cost: at the start.
        evaluations: objective evaluations.

    """

    gains: PIGains
    start: PIGains
    cost: float
    start_cost: float
    evaluations: int


def tune_arm_pi(
    loops: ArmLoops,
    loop: str,
    start: PIGains,
    *,
    gain_margin_factor: float = 2.0,
    sway_Hz: float | None = None,
) -> ArmTuning:
    """``kp``, ``ki`` both free on the arm's linearisation (module docstring, **Tuning on the arm**).

    Args:
        loops: the arm's loops.
        loop: ``"force"`` (load-cell PI) or ``"pressure"`` (pressure PI per line).
        start: starting gains, stable at ``gain_margin_factor`` times themselves.
        gain_margin_factor: both gains times this factor must still give a stable closed loop
            (2: 6 dB).
        sway_Hz: the task's sway frequency [Hz] (load-cell loop: its sensitivity is added), or ``None``.

    """
    from scipy import optimize

    count = [0]

    def cost(g: PIGains) -> float:
        j = loops.step_ise(loop, g)
        if loop == "force" and sway_Hz is not None and sway_Hz > 0.0:
            j += loops.force_sensitivity(g, sway_Hz) ** 2
        return j

    def objective(x: np.ndarray) -> float:
        count[0] += 1
        g = PIGains(math.exp(x[0]), math.exp(x[1]))
        violation = loops.stable_at(loop, g.scaled(gain_margin_factor))
        if violation >= -1e-6:
            return 1e3 + 1e3 * violation
        return cost(g)

    # a coarse log grid (kp 1e-3..10, ki 0.1..1000 /s, 4 points a decade) finds the basin, Nelder-Mead refines it
    x0 = np.log([start.kp, max(start.ki_per_s, 1e-6)])
    candidates = [x0] + [np.log([kp, ki]) for kp in np.logspace(-3, 1, 17) for ki in np.logspace(-1, 3, 17)]
    values = [objective(x) for x in candidates]
    first = candidates[int(np.argmin(values))]
    simplex = [first, first + [0.3, 0.0], first + [0.0, 0.3]]
    options = {"xatol": 1e-3, "fatol": 1e-7, "maxiter": 300, "initial_simplex": simplex}
    best = optimize.minimize(objective, first, method="Nelder-Mead", options=options)
    x = best.x if best.fun <= min(values) else first
    gains = PIGains(math.exp(x[0]), math.exp(x[1]))
    return ArmTuning(gains=gains, start=start, cost=cost(gains), start_cost=cost(start), evaluations=count[0])
