"""Receding-horizon force controller on OSQP, inside the 1.5 kHz loop.

:class:`MpcModel` is built once per plan (the linearised plan and the QP structure, shared
by every run); :class:`MpcController` is one run's controller: it implements the
``LineLoopController`` protocol of ``srl_planner.simulation.controllers`` (``name``,
``reset()``, ``joint_torque_demand(measurement)``, ``clutch_force_command_N``) and reads the
:class:`~srl_planner.simulation.controllers.Measurement`'s
``t_s``, ``q``, ``v``, ``force_N``, ``pressure_Pa``, ``mount_offset_m``,
``mount_velocity_m_s``, ``mount_acceleration_m_s2``.

Every tick it updates the estimate of the normal-force bias (measured load-cell force
minus the model's force at the measured state, low-passed) and the estimate of the lines'
states the QP starts from (:class:`~srl_planner.mpc.actuator.ActuatorObserver`): the four
clutch forces ``F_c`` after the lag and, for compliant lines, the lines' stretches and velocities.
The estimate is the lag model ``tau_c F_c' = F_cmd - F_c`` (and the line mass on ``k2``) run on
the controller's own commands and the measured joint velocity, exact over a tick of held
command, started from the measured pressures times the slave area at a run's first tick (the
plan starts with the lines in equilibrium, where the pressure is ``F_c``) and after any tick
whose command the controller did not send. The lag is deterministic and its commands known,
so the model run is exact for it; the pressure is not ``F_c`` once the arm moves
(``k1 (x1 - x2) = F_c - m1 v1' - b1 v1``: the line modes' ripple and the clutch side's
damping) and would inject those into the QP's start. At ``rate_Hz`` it re-solves:
the unplanned mount motion (measured minus planned) is extrapolated over the horizon,
the QP of the window is written into the OSQP workspace set up once (``update`` of
``q``, ``l``, ``u``, ``Px``, ``Ax``; same sparsity), warm-started from the previous
solution shifted by the knots elapsed; a run's first solve starts from the solution map of the
switch-on solve made at set-up, before the first tick (:mod:`~srl_planner.mpc.switch_on`).
Between solves the input of the current knot is held (the model's zero-order hold). A solve
that is not ``solved`` (infeasible, iteration cap, numerical trouble) falls back to the previous
solution's inputs, shifted; before any solution, to the planned allocation. A warm-started solve
that ends in a claim of infeasibility is retried once from the plan (after an impact on the wall
the shifted solution can be far from the new window's, and OSQP then reports a false
infeasibility); one that ran out of iterations is not: the retry would double the solve, to
twice ``max_iter`` (54 ms at 100 Hz on ``tasks/panel_hold_mpc_random.toml``, where it converged
in 3 of the 8 solves that ran out), past the period of the re-solves after it. The report counts
the solves that took longer than the period
(:attr:`~srl_planner.mpc.report.MpcReport.deadline_misses`): the simulation applies each solve at
once, where a controller on hardware would apply it that much later. While the load
cell reads no force (off the wall, where the model's wall would pull) the plan's torques are
applied through the allocation and the force-bias estimate is held; the MPC re-solves at the
first tick back in contact.

**The applied input is the QP's input.** The QP's decision variables are the four cylinder
forces, and its hard limits (preload and rating/clutch cap per cylinder, motor budget, joint
torque ``|B F|``, the clutch lag's rate) are written on them. In the coupled simulation the
controller therefore implements the line-loop variant of the protocol:
``clutch_force_command_N(measurement, reference_force_N)`` returns the QP's forces of the
current knot as the clutch commands, so the input the plant gets is the one the QP bounded.
Returning only the torque ``B F`` would hand the forces to the allocator, which re-distributes
them (its own co-contraction) and rate-limits them from its own previous output, so the QP's
limits would no longer be the applied input's. ``joint_torque_demand`` still returns ``B F``
(the simulation allocates it every tick, as for every controller, and logs it); a force vector
outside the box or the budget (OSQP's tolerance) is pulled inside, and if its torque still
exceeds a joint limit the command is the allocation of the clipped torque instead.
"""

from __future__ import annotations

import math
import time

import numpy as np
import osqp

from ..actuation.hydraulics import HydraulicChain
from ..core.params import SrlParams
from ..model.arm import Arm
from .actuator import ActuatorObserver, LineActuator
from .linearise import ND, LinearisedPlan, nonlinear_residual
from .options import ContactModel, MpcOptions
from .problem import MpcProblem
from .report import MpcReport, MpcSolve
from .switch_on import SwitchOnStart

__all__ = ["MpcModel", "MpcController"]

_RHO_START = 0.1  # OSQP's default initial step size rho, restored for a retry
_INFEASIBLE = frozenset(
    {
        osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
        osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE,
        osqp.SolverStatus.OSQP_DUAL_INFEASIBLE,
        osqp.SolverStatus.OSQP_DUAL_INFEASIBLE_INACCURATE,
    }
)  # the statuses a warm-started solve is retried from the plan on (module docstring)


class MpcModel:
    """The plan linearised on the MPC grid and the QP structure: built once, shared by runs.

    Args:
        arm: the arm (its limits are the QP's hard limits).
        trajectory: the planned :class:`~srl_planner.planning.trajectory.Trajectory`.
        options: horizon, knots, rate, weights (default ``MpcOptions()``).
        params: the design (default ``arm.params``): hydraulic chain and clutch lag.
        contact: the contact the MPC predicts with (default: ``ContactModel.from_params``).
        friction: the task's Coulomb coefficient (used when ``contact`` is not given).
        span_s: (start, end) [s] of the plan the controller will run over (default: all of it;
            the linearisation costs about a millisecond a knot).
        lines: the actuator the MPC predicts with (default: the Table 1 lines of ``params``
            with their ``k2`` mode, :meth:`LineActuator.from_params`; ``LineFidelity.RIGID`` or
            ``IDEAL`` for the rigid lines or lines that apply the command at once).
    """

    def __init__(
        self,
        arm: Arm,
        trajectory,
        options: MpcOptions | None = None,
        *,
        params: SrlParams | None = None,
        contact: ContactModel | None = None,
        friction: float = 0.5,
        span_s: tuple[float, float] | None = None,
        lines: LineActuator | None = None,
    ):
        params = params or arm.params
        options = MpcOptions() if options is None else options
        self.arm, self.options, self.params = arm, options, params
        self.contact = contact or ContactModel.from_params(params, friction)
        self.chain = HydraulicChain.from_params(params)
        self.lines = lines or LineActuator.from_params(params)
        self.plan = LinearisedPlan(
            arm, trajectory, self.contact, options.dt_s, tail_s=options.horizon_s, span_s=span_s, lines=self.lines
        )
        self.problem = MpcProblem(self.plan, self.chain, arm, options)
        p = self.plan
        # every reference quantity the ticks interpolate, side by side: (K, 16)
        self._reference = np.hstack(
            [p.q, p.v, p.force, p.mount_offset, p.mount_velocity, p.mount_acceleration, p.line_torque]
        )

    def reference(self, t_s: float) -> np.ndarray:
        """(16,) plan at ``t_s`` [s]: q, v, force, mount offset, velocity, acceleration, line torque (linear)."""
        p = self.plan
        x = (min(max(t_s, p.t[0]), p.t[-1]) - p.t[0]) / p.dt_s
        i = min(int(x), len(p) - 2)
        frac = x - i
        return self._reference[i] + frac * (self._reference[i + 1] - self._reference[i])


class MpcController:
    """One run's receding-horizon controller (module docstring). ``name = "mpc"``."""

    name = "mpc"

    def __init__(self, model: MpcModel):
        self.model = model
        self.options = model.options
        problem = model.problem
        self._dt = model.plan.dt_s
        self._period = 1.0 / self.options.rate_Hz
        self._area = model.chain.slave_area_m2
        self._observer = ActuatorObserver(model.lines)
        # the switch-on (module switch_on): the first window's QP with the plan as the measurement
        ref, v0 = problem.force_ref[0], model.plan.v[0]
        self._observer.start(ref, v0)  # the lines settled on the plan; reset() restarts the observer
        line0 = self._observer.line_states() if model.lines.compliant else np.zeros(0)
        no_disturbance = np.zeros((problem.N + 1, ND))
        first = problem.values(0, np.zeros(4), np.r_[line0, ref], no_disturbance, ref, model.contact.friction)
        self._solver = osqp.OSQP()
        self._solver.setup(
            first.P,
            first.q,
            first.A,
            first.l,
            first.u,
            verbose=False,
            rho=_RHO_START,
            warm_starting=True,
            polishing=False,
            eps_abs=self.options.eps_abs,
            eps_rel=self.options.eps_rel,
            max_iter=self.options.max_iter,
        )
        self._switch_on = SwitchOnStart(self._solver, first, self._plan_guess(0), problem.layout, 0)
        self.reset()

    def reset(self) -> None:
        """Forget the previous run: warm start, bias estimate, schedule and report."""
        self._bias_N = 0.0
        self._last_t: float | None = None
        self._next_solve_t = -np.inf
        self._solve_t = 0.0
        self._inputs: np.ndarray | None = None
        self._x: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._solves: list[MpcSolve] = []
        self._command: np.ndarray | None = None
        self._off_wall_ticks = 0
        self._started = False  # the actuator observer has a state
        self._sent: np.ndarray | None = None  # the command sent at the last tick [N]
        self._sent_t = 0.0
        self._sent_v = np.zeros(2)  # the joint velocity at the last tick [rad/s]

    def report(self) -> MpcReport:
        """The re-solves of this run so far."""
        rate = self.model.params.line.controller_rate_Hz
        return MpcReport(
            solves=tuple(self._solves),
            period_s=self._period,
            off_wall_s=self._off_wall_ticks / rate,
            setup_solve_s=self._switch_on.setup_time_s,
            setup_iterations=self._switch_on.iterations,
        )

    @property
    def force_bias_N(self) -> float:
        """Current estimate of measured minus modelled normal force [N]."""
        return self._bias_N

    @property
    def clutch_force_N(self) -> np.ndarray | None:
        """(4,) current estimate of the clutch forces after the lag [N] (``None`` before the first tick)."""
        return self._observer.clutch_N.copy() if self._started else None

    def _actuator_state(self, t: float, measurement) -> np.ndarray:
        """The lines' state now (module docstring): ``[D e1, D e2, D w1, D w2,] F_c`` as the QP's state orders it."""
        observer = self._observer
        v = np.asarray(measurement.v, dtype=float)
        if self._sent is None or not self._started:
            observer.start(np.asarray(measurement.pressure_Pa, dtype=float) * self._area, v)
            self._started = True
        else:
            observer.advance(max(t - self._sent_t, 0.0), self._sent, self._sent_v)
        self._sent = None
        if not observer.lines.compliant:
            return observer.clutch_N.copy()
        return np.concatenate((observer.line_states(), observer.clutch_N))

    # -- the tick ---------------------------------------------------------------------------
    def joint_torque_demand(self, measurement) -> np.ndarray:
        """(2,) joint torque demand [N·m] for this tick."""
        t = float(measurement.t_s)
        ref = self.model.reference(t)
        dx0 = np.concatenate(
            (np.asarray(measurement.q, dtype=float) - ref[0:2], np.asarray(measurement.v, dtype=float) - ref[2:4])
        )
        dm = np.asarray(measurement.mount_offset_m, dtype=float) - ref[6:8]
        dmd = np.asarray(measurement.mount_velocity_m_s, dtype=float) - ref[8:10]
        dma = np.asarray(measurement.mount_acceleration_m_s2, dtype=float) - ref[10:12]
        self._update_bias(t, float(measurement.force_N), ref, dx0, dm, dmd)
        previous = self._sent
        actuator = self._actuator_state(t, measurement)
        if not measurement.force_N > 0.0:
            # off the wall the model (the arm on a spring-damper wall) does not hold: the plan's
            # torques, allocated, bring the pad back; the MPC re-solves once the load cell reads force
            self._off_wall_ticks += 1
            self._command = None
            self._next_solve_t = -np.inf
            return ref[12:14].copy()
        if t >= self._next_solve_t - 1e-12:
            before = self._observer.clutch_N if previous is None else previous
            self._solve(t, dx0, actuator, dm, dmd, dma, before)
            self._next_solve_t = t + self._period
        k = min(int((t - self._solve_t) / self._dt + 1e-9), self.options.knots - 1)
        force = self._safe_forces(self._inputs[k])
        tau = self.model.chain.B @ force
        limit = self.model.arm.torque_limit
        self._command = force if np.all(np.abs(tau) <= limit) else None
        return np.clip(tau, -limit, limit)

    def clutch_force_command_N(self, measurement, reference_force_N: np.ndarray) -> np.ndarray:
        """(4,) clutch commands [N] of this tick: the QP's forces of the current knot (module docstring).

        Called by the simulation right after :meth:`joint_torque_demand` of the same tick with
        ``reference_force_N`` (4,) [N], the allocation of that torque: the command only when the
        QP's forces, pulled into the box and budget, would exceed a joint torque limit.
        """
        command = np.asarray(reference_force_N, dtype=float) if self._command is None else self._command
        self._sent, self._sent_t = np.array(command, dtype=float), float(measurement.t_s)
        self._sent_v = np.array(measurement.v, dtype=float)
        return command

    def _update_bias(self, t, force_N, ref, dx0, dm, dmd) -> None:
        """Low-pass the measured minus the model's exact normal force at the measured state.

        Held while the load cell reads no force: off the wall the model's force (a spring that
        would pull) says nothing about the contact, and integrating it would build a bias that
        makes the MPC believe it pushes hard while it is off the wall.
        """
        tc = self.options.force_bias_time_constant_s
        plan = self.model.plan
        j = plan.index(t)
        if tc <= 0.0 or not plan.in_contact[j] or force_N <= 0.0:
            self._last_t = t
            return
        d = np.zeros(ND)
        d[0:2], d[2:4] = dm, dmd
        _, force_residual = nonlinear_residual(plan, j, dx0, d, force_only=True)
        modelled = ref[4] + plan.force_x[j, 0] @ dx0 + plan.force_d[j, 0, :4] @ d[0:4] + force_residual[0]
        step = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
        gain = 1.0 if self._last_t is None else -np.expm1(-step / tc)
        self._bias_N += gain * ((force_N - modelled) - self._bias_N)
        self._last_t = t

    def _disturbance(self, dm, dmd, dma) -> np.ndarray:
        N = self.options.knots
        tau = self._dt * np.arange(N + 1)[:, None]
        d = np.zeros((N + 1, ND))
        memory = self.options.acceleration_memory_s
        if self.options.predict_acceleration and math.isinf(memory):
            d[:, 0:2] = dm + dmd * tau + 0.5 * dma * tau**2
            d[:, 2:4] = dmd + dma * tau
            d[:, 4:6] = dma
        elif self.options.predict_acceleration:  # the acceleration fades: dma exp(-tau / memory)
            fade = np.exp(-tau / memory)
            d[:, 0:2] = dm + dmd * tau + dma * memory**2 * (fade - 1.0 + tau / memory)
            d[:, 2:4] = dmd + dma * memory * (1.0 - fade)
            d[:, 4:6] = dma * fade
        else:
            d[:, 0:2] = dm + dmd * tau
            d[:, 2:4] = dmd
            d[0, 4:6] = dma
        d[:, 6] = self._bias_N
        return d

    def _with_residual(self, start: int, dx0: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Add the linearisation's residual at the measured state as constant channels (6: force, 7-8: acc)."""
        plan = self.model.plan
        acc_residual, force_residual = nonlinear_residual(plan, start, dx0, d[0])
        d[:, 6] += force_residual[0]
        # channel 6 also pushes on the arm; the exact residual already holds that push
        d[:, 7:9] = acc_residual - plan.E[start, 2:, 6] * force_residual[0]
        return d

    def _solve(self, t, dx0, actuator, dm, dmd, dma, command_before) -> None:
        model, problem = self.model, self.model.problem
        start = model.plan.index(t)
        steps = int(round((t - self._solve_t) / self._dt)) if self._inputs is not None else 0
        disturbance = self._with_residual(start, dx0, self._disturbance(dm, dmd, dma))
        values = problem.values(start, dx0, actuator, disturbance, command_before, model.contact.friction)
        solver = self._solver
        began, began_cpu = time.perf_counter(), time.thread_time()
        solver.update(q=values.q, l=values.l, u=values.u, Px=values.P.data, Ax=values.A.data)
        layout = problem.layout
        warm = self._x is not None
        if warm:
            solver.warm_start(x=layout.shift_variables(self._x, steps), y=layout.shift_rows(self._y, steps))
        else:  # first solve of a run: the switch-on's solution map at this window's data, else the plan
            predicted = self._switch_on.predict(values) if start == self._switch_on.start else None
            if predicted is None:  # from the plan, at the initial step size (not the switch-on's adapted one)
                solver.update_settings(rho=_RHO_START)
                predicted = self._plan_guess(start), np.zeros(layout.n_row)
            solver.warm_start(x=predicted[0], y=predicted[1])
        result = solver.solve(raise_error=False)
        iterations = int(result.info.iter)
        if warm and result.info.status_val in _INFEASIBLE:
            # a warm start far from the new window's solution (after an impact on the wall) can
            # make OSQP report a false infeasibility: one retry from the plan, without duals,
            # from the initial step size (not after the iteration cap: module docstring)
            solver.update_settings(rho=_RHO_START)
            solver.warm_start(x=self._plan_guess(start), y=np.zeros(layout.n_row))
            result = solver.solve(raise_error=False)
            iterations += int(result.info.iter)
        elapsed, elapsed_cpu = time.perf_counter() - began, time.thread_time() - began_cpu
        ok = self._solved(result)
        if ok:
            self._x, self._y = np.array(result.x), np.array(result.y)
            self._inputs = problem.unscale(self._x)[0]
        elif self._inputs is not None:
            source = np.minimum(np.arange(problem.N) + max(steps, 0), problem.N - 1)
            self._inputs = self._inputs[source]
        else:
            self._inputs = problem.force_ref[problem.window(start)[:-1]].copy()
        self._solve_t = t
        self._solves.append(
            MpcSolve(
                t_s=t,
                status=str(result.info.status),
                iterations=iterations,
                solve_time_s=elapsed,
                fallback=not ok,
                cpu_time_s=elapsed_cpu,
            )
        )

    def _plan_guess(self, start: int) -> np.ndarray:
        """Scaled start from the plan: its allocation, no deviation, the lags and lines settled on it."""
        model, problem = self.model, self.model.problem
        layout = problem.layout
        guess = np.zeros(layout.n_var)
        window = problem.window(start)
        guess[layout.force_cols] = problem.force_ref[window[:-1]]
        guess[layout.state_cols[:, -4:]] = problem.force_ref[window[1:]]
        if model.lines.compliant:  # every line in equilibrium at the plan's allocation
            settled = ActuatorObserver(model.lines)
            for k, force in zip(layout.state_cols, problem.force_ref[window[1:]], strict=True):
                settled.start(force, model.plan.v[window[0]])
                guess[k[4:-4]] = settled.line_states()
        return guess / layout.scale

    @staticmethod
    def _solved(result) -> bool:
        status = result.info.status_val
        return status == osqp.SolverStatus.OSQP_SOLVED and result.x is not None and bool(np.all(np.isfinite(result.x)))

    def _safe_forces(self, force_N: np.ndarray) -> np.ndarray:
        """``force_N`` pulled into the static box and the motor budget [N]."""
        chain = self.model.chain
        lo, hi = chain.force_min_N, chain.force_max_N
        force = np.clip(force_N, lo, hi)
        total = force.sum()
        if total > chain.motor_force_budget_N:
            force = lo + (force - lo) * (chain.motor_force_budget_N - 4.0 * lo) / (total - 4.0 * lo)
        return force
