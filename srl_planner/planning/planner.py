"""The planner: one task in, a verified plan or the smallest relaxation out (policy: :mod:`.solve`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.limits import Limit
from ..model.arm import Arm
from ..model.symbolic import SymbolicArm
from . import cache, diagnostics
from .builder import built_solver, solver_key
from .clearance import ContactPostures, contact_postures
from .config import KnotValues, Role, TranscriptionConfig, knot_values, segments_for
from .diagnostics import feasible_slacks, friction_violation, reach_slack_allowed, relaxation_violations
from .guess import initial_guess
from .layout import KNOT, global_layout
from .outcome import PlanOutcome, PlanStats
from .problem import PlanningProblem
from .screens import screen_verdict, static_overload
from .solve import (
    DEFAULT_SOLVER,
    RELAXED_SOLVER,
    SolverName,
    SolveRun,
    run_solver,
)  # fmt: skip
from .trajectory import Trajectory
from .transcription import (
    INTERVAL_WALL_TOLERANCE_M,
    interval_wall_depth,
    unpack,
    variable_bounds,
    with_slacks,
    without_slacks,
)  # fmt: skip
from .verify import FRICTION_FAILURE, TORQUE_TOLERANCE_NM, Verification, verify

__all__ = ["Planner", "PlanOutcome", "PlanStats", "DEFAULT_Q_REST", "TORQUE_TOLERANCE_NM"]

# [rad] rest posture (assumption): the upper link hanging 24° forward of vertical beside the thigh, the
# forearm folded up along it (-65.9°, +143.2°); the end-effector 0.282 m forward of the shoulder axis,
# 0.028 m above it, the elbow 0.184 m forward: behind the wall of every task whose wall stands more than
# 0.40 m ahead of the pelvis (the shoulder axis is 0.12 m ahead of it).
DEFAULT_Q_REST = (-1.15, 2.5)


@dataclass(frozen=True)
class _Task:
    """One problem on its built structure: parameters, bounds and knot values."""

    problem: PlanningProblem
    config: TranscriptionConfig
    knots: KnotValues
    q_rest: np.ndarray
    p: np.ndarray


class Planner:
    """Plans wall-force tasks for one arm; built solvers are shared by every planner of the same structure.

    Args:
        arm: the arm (its Pinocchio model gives the symbolic dynamics; its design values are parameters).
        knots_per_second: grid density [1/s]; each phase gets ``max(2, round(duration * knots_per_second))``.
        solver: ``"fatrop"`` or ``"ipopt"`` (default :data:`.solve.DEFAULT_SOLVER`; policy in :mod:`.solve`).
        use_actuator_limits: bound the torques by ``min(nominal, actuation capacity)``.
        warm_start: start each solve of a structure from its previous solution (any task or design).
        max_iterations: solver iteration cap.
        linear_solver: IPOPT linear solver (``"mumps"`` or ``"spral"``).
        verbose: print the solver's iteration log.
        disk_cache: keep built solvers in :func:`.cache.cache_dir` across processes; ``None`` (default):
            yes, unless ``$SRL_CACHE=off`` (:func:`.cache.enabled_by_default`). With it, and a C compiler,
            the solvers run on compiled functions, built once and loaded in milliseconds (policy: :mod:`.solve`).
        log: called with a stage name (``"building"``, ``"solving"``) as the planner enters it.
    """

    def __init__(
        self,
        arm: Arm,
        *,
        knots_per_second: float = 100.0,
        solver: str | SolverName = DEFAULT_SOLVER,
        use_actuator_limits: bool = True,
        warm_start: bool = True,
        max_iterations: int = 500,
        linear_solver: str = "mumps",
        verbose: bool = False,
        disk_cache: bool | None = None,
        log: Callable[[str], None] | None = None,
    ):
        if not isinstance(arm, Arm):
            raise InputError(f"arm must be an Arm, got {type(arm).__name__}")
        try:
            kps = float(knots_per_second)
        except (TypeError, ValueError):
            raise InputError(f"knots_per_second must be a number, got {knots_per_second!r}") from None
        if not (1.0 <= kps <= 1000.0):
            raise InputError(f"knots_per_second = {knots_per_second!r} is outside the allowed range [1, 1000] 1/s")
        try:
            self.solver_name = SolverName(solver)
        except ValueError:
            raise InputError(f"solver = {solver!r} is not one of: ipopt, fatrop") from None
        if int(max_iterations) < 1:
            raise InputError(f"max_iterations = {max_iterations!r} must be at least 1")
        if linear_solver not in ("mumps", "spral"):
            raise InputError(f"linear_solver = {linear_solver!r} is not one of: mumps, spral")
        self.arm = arm
        self.knots_per_second = kps
        self.use_actuator_limits = bool(use_actuator_limits)
        self.warm_start = bool(warm_start)
        self.max_iterations = int(max_iterations)
        self.linear_solver = linear_solver
        self.verbose = bool(verbose)
        self.disk_cache = cache.enabled_by_default() if disk_cache is None else bool(disk_cache)
        if self.disk_cache:
            cache.max_size_bytes()  # a bad $SRL_CACHE_MAX_MB is refused before any work
        self.log = log
        self.symbolic = SymbolicArm(arm)
        nominal = np.asarray(arm.torque_limit, dtype=float)
        self.torque_limit_names: tuple[Limit, Limit] = (Limit.JOINT_TORQUE, Limit.JOINT_TORQUE)
        bound = nominal.copy()
        if self.use_actuator_limits:
            from ..actuation.hydraulics import joint_torque_capacity, joint_torque_capacity_limits

            capacity = np.asarray(joint_torque_capacity(arm.params), dtype=float)
            names = joint_torque_capacity_limits(arm.params)
            bound = np.minimum(nominal, capacity)
            self.torque_limit_names = tuple(
                Limit(names[j]) if capacity[j] < nominal[j] else Limit.JOINT_TORQUE for j in range(2)
            )
        bound.setflags(write=False)
        self.torque_bound = bound  # [N·m]
        self._ipopt_structures: set[TranscriptionConfig] = set()  # structures fatrop failed on and IPOPT solved

    # -- structure --------------------------------------------------------------
    def config_for(self, problem: PlanningProblem, relaxed: bool = False) -> TranscriptionConfig:
        """The transcription's configuration of ``problem`` on this planner's grid and arm."""
        return TranscriptionConfig(
            segments=segments_for(problem, self.knots_per_second),
            has_panel=problem.panel_mass_kg > 0.0,
            starts_in_contact=problem.initial_force_N is not None,
            relaxed=relaxed,
            arm_structure=self.symbolic.structure_signature(),
            design_size=self.symbolic.design_size,
        )

    def structure_key(self, problem: PlanningProblem) -> TranscriptionConfig:
        """The structure ``problem``'s primary solve starts on (equal keys share one built solver)."""
        config = self.config_for(problem)
        return _first_structure(config, self._first_solver(config))

    @property
    def _probe(self) -> dict:
        """The planner options a built solver depends on (``solver_options`` keywords)."""
        return {"max_iterations": self.max_iterations, "linear_solver": self.linear_solver, "verbose": self.verbose}

    def _key(self, config: TranscriptionConfig, solver: SolverName) -> str:
        """The cache key of ``config``'s solver ``solver`` with this planner's options."""
        return solver_key(config, solver, self._probe, self.disk_cache)

    def _first_solver(self, config: TranscriptionConfig) -> SolverName:
        """The solver step 1 of the policy starts with on ``config`` (:mod:`.solve`)."""
        if _slides(config) or (self.solver_name is SolverName.FATROP and self._fatrop_failed(config)):
            return SolverName.IPOPT
        return self.solver_name

    def _fatrop_failed(self, config: TranscriptionConfig) -> bool:
        """Whether fatrop ran on ``config`` and did not converge, in this process or (disk cache) an earlier one."""
        if config in self._ipopt_structures:
            return True
        return self.disk_cache and cache.has_failed(self._key(config, SolverName.FATROP))

    def _remember_fatrop_failed(self, config: TranscriptionConfig) -> None:
        self._ipopt_structures.add(config)
        if self.disk_cache:
            cache.mark_failed(self._key(config, SolverName.FATROP))

    def _built(self, config: TranscriptionConfig, solver: SolverName) -> tuple[cache.Built, bool]:
        """The built solver of ``config`` (:func:`.builder.built_solver`); and whether it was in memory."""
        return built_solver(config, solver, self.symbolic, self._probe, self.disk_cache, self.log)

    def _task(self, problem: PlanningProblem, config: TranscriptionConfig, q_rest: np.ndarray) -> _Task:
        g = float(-self.arm.model.gravity.linear[2])
        kv = knot_values(config, problem, g)
        n = len(kv.t)
        pg = global_layout(self.symbolic.design_size).pack(
            design=self.symbolic.design_vector(),
            torque_bound=self.torque_bound,
            q_lower=self.arm.lower,
            q_upper=self.arm.upper,
            v_max=self.arm.velocity_limit,
            q_rest=q_rest,
            wall=problem.wall_forward_m,
        )
        pk = KNOT.pack_columns(
            n, h=kv.h, f=kv.force_on_env, m=kv.mount, md=kv.mount_velocity, mdd=kv.mount_acceleration,
            target=kv.target, dir=kv.direction,
        )  # fmt: skip
        return _Task(problem, config, kv, q_rest, np.concatenate([pg, pk.ravel(order="F")]))

    def _run(self, built: cache.Built, task: _Task, x0: np.ndarray) -> SolveRun:
        lbx, ubx = variable_bounds(
            task.config, self.arm.lower, self.arm.upper, self.arm.velocity_limit,
            reach_slack_allowed(self.arm, task.knots),
        )  # fmt: skip
        return run_solver(built.solver, built.plugin, x0, task.p, lbx, ubx, built.lbg, built.ubg)

    def _trajectory(self, built: cache.Built, task: _Task, x: np.ndarray) -> Trajectory:
        q, v, _, a, _, _ = unpack(task.config, x)
        kv = task.knots
        return Trajectory(
            t=kv.t, q=q, v=v, a=a, tau=np.array(built.tau(x, task.p)), force_on_env=kv.force_on_env,
            phase=task.config.labels(), mount_offset=kv.mount, mount_acceleration=kv.mount_acceleration,
        )  # fmt: skip

    def _verify(self, task: _Task, traj: Trajectory, x: np.ndarray) -> Verification:
        return verify(
            self.arm, task.config, task.knots, traj, unpack(task.config, x)[4], q_rest=task.q_rest,
            wall_forward_m=task.problem.wall_forward_m, friction=task.problem.friction,
            panel=task.problem.panel_mass_kg > 0.0, torque_bound=self.torque_bound,
            torque_limits=self.torque_limit_names,
        )  # fmt: skip

    # -- solve --------------------------------------------------------------------
    def solve(self, problem: PlanningProblem) -> PlanOutcome:
        """Plan ``problem``: verified, or diagnosed with the smallest relaxation (policy: :mod:`.solve`)."""
        if not isinstance(problem, PlanningProblem):
            raise InputError(f"problem must be a PlanningProblem, got {type(problem).__name__}")
        q_rest = np.array(problem.q_rest if problem.q_rest is not None else DEFAULT_Q_REST, dtype=float)
        if not self.arm.in_range(q_rest):
            raise InputError(
                f"q_rest = ({q_rest[0]:.4f}, {q_rest[1]:.4f}) rad is outside the joint ranges "
                f"[{self.arm.lower[0]:.4f}, {self.arm.upper[0]:.4f}] x "
                f"[{self.arm.lower[1]:.4f}, {self.arm.upper[1]:.4f}] rad"
            )
        config = self.config_for(problem)
        task = self._task(problem, config, q_rest)
        postures = contact_postures(self.arm, task.knots)  # read by every screen and the overload shortcut
        unreachable = self._unreachable(task, postures)
        if unreachable is not None:
            return unreachable
        primary = self._first_solver(config)
        guess = initial_guess(self.arm, config, problem, task.knots, q_rest)
        friction = None
        if problem.panel_mass_kg > 0.0:
            friction = friction_violation(task.knots.t, task.knots.force_on_env, config.sticking(), problem.friction)
        overload = static_overload(self.arm, task.knots, self.torque_bound, postures)
        if overload is not None:  # the primary solve could only fail: the relaxed diagnosis at once
            run = SolveRun(guess, False, "not_solved_static_overload", 0, 0.0, 0.0, float("nan"))
            stats = PlanStats(run.status, False, 0, 0.0, 0.0, 0.0, primary.value, False)
            return self._diagnose(task, guess, stats, friction, primary, run, (overload,))
        built, cached, build_s, runs = self._primary(task, primary, guess)
        run = runs[-1]
        iters, wall, cpu = sum(r.iterations for r in runs), sum(r.wall_s for r in runs), sum(r.cpu_s for r in runs)
        notes: tuple[str, ...] = ()
        if not run.success and primary is SolverName.FATROP and run.iterations > 0:
            # fatrop ran and did not converge: IPOPT from the same start (step 1 of the policy)
            notes = (f"fatrop did not converge ({run.status}); IPOPT solved the task from the same start",)
            failed = run
            built, cached, build_s, runs = self._primary(task, SolverName.IPOPT, guess, warm=False)
            run = runs[-1]
            iters += sum(r.iterations for r in runs)
            wall, cpu = wall + sum(r.wall_s for r in runs), cpu + sum(r.cpu_s for r in runs)
            primary = SolverName.IPOPT
            if run.success:
                self._remember_fatrop_failed(config)  # this structure goes straight to IPOPT from now on
            else:
                notes = (f"fatrop did not converge ({failed.status}), nor did IPOPT from the same start",)
        stats = PlanStats(run.status, run.success, iters, wall, cpu, build_s, primary.value, cached)
        if run.success:
            outcome = self._accept(built, task, run.x, stats, friction, notes)
            if outcome is not None:
                return outcome
        return self._diagnose(task, guess, stats, friction, primary, run, notes)

    def _primary(
        self, task: _Task, solver: SolverName, guess: np.ndarray, warm: bool = True
    ) -> tuple[cache.Built, bool, float, list[SolveRun]]:
        """Step 1's solve with ``solver``: its built solver, all in memory?, build time [s], runs.

        Returned: the built solver it ended on, whether every structure it used was in memory, their
        build (or load) time, and its runs.

        fatrop solves on the structure whose free intervals carry wall rows inside only next to a
        contact knot (:meth:`.config.TranscriptionConfig.primary`), a relaxation of the task's: its
        solution stands when the rows it leaves out hold there (:func:`.transcription.interval_wall_depth`),
        for it then solves the task's structure too; otherwise the task's structure solves from it.
        IPOPT, the fallback, solves the task's structure itself. A failed solve is returned as it is
        (the policy's fallbacks take over). ``warm``: start from the structure's last solution when
        there is one (else the guess).
        """
        config, start = task.config, None
        lean = _first_structure(config, solver)
        runs: list[SolveRun] = []
        in_memory, build_s = True, 0.0
        if lean != config:
            built, in_memory = self._built(lean, solver)
            build_s = built.build_time_s
            runs += self._first_solve(built, task, guess, warm=warm)
            if not runs[-1].success:
                return built, in_memory, build_s, runs
            x = runs[-1].x
            depth, _ = interval_wall_depth(lean, self.symbolic, x, task.knots, task.problem.wall_forward_m)
            if depth <= INTERVAL_WALL_TOLERANCE_M:
                return built, in_memory, build_s, runs
            built.last_x, start = x, x  # the next task of this structure starts from it too
        built, cached = self._built(config, solver)
        runs += self._first_solve(built, task, guess, start, warm=warm)
        return built, in_memory and cached, build_s + built.build_time_s, runs

    def _first_solve(
        self, built: cache.Built, task: _Task, guess: np.ndarray, start: np.ndarray | None = None, warm: bool = True
    ) -> list[SolveRun]:
        """One structure's solve: from ``start``, else its last solution (``warm``), else ``guess``.

        A start other than the guess that fails is retried once from the guess (a previous task's
        solution can be a poor start).
        """
        if start is None and warm and self.warm_start:
            start = built.last_x
        if self.log:
            self.log("solving")
        runs = [self._run(built, task, guess if start is None else start)]
        if start is not None and not runs[0].success:
            runs.append(self._run(built, task, guess))
        return runs

    def _unreachable(self, task: _Task, postures: ContactPostures) -> PlanOutcome | None:
        """The verdict of a task no motion can do (:mod:`.screens`), before anything is built."""
        found = screen_verdict(self.arm, task.config, task.knots, task.problem.wall_forward_m, task.q_rest, postures)
        if found is None:
            return None
        screen, violations, notes = found
        status = f"not_solved_proven_infeasible_by_the_{screen}_screen"
        stats = PlanStats(status, False, 0, 0.0, 0.0, 0.0, self.solver_name.value, False)
        return PlanOutcome(False, None, False, stats, violations, None, notes)

    def _accept(self, built, task: _Task, x, stats, friction, notes) -> PlanOutcome | None:
        """Outcome of a successful solve, or ``None`` when its verification fails on the motion."""
        built.last_x = x
        traj = self._trajectory(built, task, x)
        ver = self._verify(task, traj, x)
        if ver.passed:
            return PlanOutcome(True, traj, False, stats, (), ver, tuple(notes))
        motion_failures = [f for f in ver.failures if not f.startswith(FRICTION_FAILURE)]
        if not motion_failures and friction is not None:
            notes = (*notes, "the motion is feasible but the friction cone cannot carry the panel")
            return PlanOutcome(False, traj, False, stats, (friction,), ver, notes)
        return None

    def _diagnose(
        self, task: _Task, guess, stats: PlanStats, friction, primary: SolverName, run, notes: tuple[str, ...] = ()
    ) -> PlanOutcome:
        """Steps 3-4 of the policy: the relaxed solve, and IPOPT from it when no relaxation is needed."""
        notes = [*notes, *(["the solver succeeded but the verification failed"] if run.success else [])]
        rconfig = task.config.with_relaxed(True)
        rb, _ = self._built(rconfig, SolverName.IPOPT if _slides(task.config) else RELAXED_SOLVER)
        rtask = dataclasses.replace(task, config=rconfig)
        # The relaxation is non-convex in the elbow branch: start from both IK branches, keep the smaller.
        starts = [guess]
        for branch in ("elbow_down", "elbow_up"):
            alt = initial_guess(self.arm, task.config, task.problem, task.knots, task.q_rest, branch)
            if all(np.max(np.abs(alt - g)) > 1e-6 for g in starts):
                starts.append(alt)
        best = None
        relaxed_iterations, relaxed_wall, relaxed_cpu = 0, 0.0, 0.0  # every relaxed run, for the stats
        points = [self._relaxed_start(rb, rtask, start) for start in starts]
        f_start = [float(rb.solver.get_function("nlp_f")(x=x, p=rtask.p)["f"]) for x in points]
        for i in np.argsort(f_start, kind="stable"):
            if best is not None and best.success and f_start[i] > diagnostics.SKIP_START_FACTOR * best.objective:
                continue  # a start that needs far more relaxation than a solution already found
            runs = [self._run(rb, rtask, points[i])]
            if not runs[0].success and rb.plugin != "ipopt":  # IPOPT from the same start where fatrop fails
                runs.append(self._run(self._built(rconfig, SolverName.IPOPT)[0], rtask, points[i]))
            r = runs[-1]
            relaxed_iterations += sum(x.iterations for x in runs)
            relaxed_wall += sum(x.wall_s for x in runs)
            relaxed_cpu += sum(x.cpu_s for x in runs)
            if best is None or (r.success and (not best.success or r.objective < best.objective)):
                best = r
        stats = dataclasses.replace(stats, relaxed_status=best.status)
        if not best.success:
            notes.append(f"the relaxed solve also failed ({best.status}); no relaxation could be computed")
            return PlanOutcome(False, None, True, stats, (friction,) if friction else (), None, tuple(notes))
        traj = self._trajectory(rb, rtask, best.x)
        ver = self._verify(task, traj, without_slacks(rconfig, best.x))
        _, _, _, _, jerk, slack = unpack(rconfig, best.x)
        violations, widened = relaxation_violations(
            self.arm, traj, slack, self.torque_bound, self.torque_limit_names, task.knots,
            task.problem.wall_forward_m, jerk, rconfig.free_intervals(),
        )  # fmt: skip
        notes.extend(widened)
        if not violations and ver.passed:
            # No relaxation needed, and the relaxed solution itself passes every check (a primary solve
            # that stalled, or one whose plan grazed a limit between its constraint points): the plan.
            if primary is SolverName.FATROP and not run.success and run.iterations > 0:
                self._remember_fatrop_failed(task.config)  # fatrop ran and failed: straight to IPOPT from now on
            notes.append("the relaxed solve needed no relaxation of any limit and its solution passes every check")
            r_stats = dataclasses.replace(
                stats, status=best.status, success=True, iterations=stats.iterations + relaxed_iterations,
                solve_time_s=stats.solve_time_s + relaxed_wall, solve_cpu_s=stats.solve_cpu_s + relaxed_cpu,
                build_time_s=stats.build_time_s + rb.build_time_s, solver=f"{rb.plugin} (relaxed)",
            )  # fmt: skip
            return PlanOutcome(True, traj, False, r_stats, (), ver, tuple(notes))
        if not violations and not run.success:
            # No relaxation needed, yet the solver failed: fatrop can stall where contacts pin the state,
            # IPOPT can wander from a poor start. IPOPT re-solves from the relaxed solution.
            ib, i_cached = self._built(task.config, SolverName.IPOPT)
            ir = self._run(ib, task, without_slacks(rconfig, best.x))
            note = f"{primary.value} did not converge ({run.status}); IPOPT solved the task from the relaxed solution"
            i_stats = PlanStats(
                ir.status, ir.success, stats.iterations + ir.iterations, stats.solve_time_s + ir.wall_s,
                stats.solve_cpu_s + ir.cpu_s, ib.build_time_s, "ipopt", i_cached, best.status,
            )  # fmt: skip
            if ir.success:
                outcome = self._accept(ib, task, ir.x, i_stats, friction, (note,))
                if outcome is not None:
                    if primary is SolverName.FATROP:
                        self._remember_fatrop_failed(task.config)  # straight to IPOPT from now on
                    return outcome
        if friction is not None:
            violations.append(friction)
        if not violations:
            why = f" (its solution: {'; '.join(ver.failures)})" if ver.failures else ""
            notes.append(
                f"the solver failed on a task that needs no relaxation{why}; try more iterations or a finer grid"
            )
        return PlanOutcome(False, traj, True, stats, tuple(violations), ver, tuple(notes))

    def _relaxed_start(self, rb: cache.Built, rtask: _Task, start: np.ndarray) -> np.ndarray:
        """``start`` with the slacks that make its limit rows feasible for the relaxed problem.

        No slack relaxes the contact-transition rows (the end-effector's normal acceleration), which
        the guess may break; both solvers start from infeasible points.
        """
        x = with_slacks(rtask.config, start, 0.0)
        traj = self._trajectory(rb, rtask, x)
        slacks = feasible_slacks(
            self.arm, traj, unpack(rtask.config, x)[4], rtask.knots, rtask.config.free_intervals(),
            self.torque_bound, rtask.problem.wall_forward_m,
        )  # fmt: skip
        return with_slacks(rtask.config, start, slacks)


def _slides(config: TranscriptionConfig) -> bool:
    """Whether ``config`` has a sliding stroke, where fatrop stalls: IPOPT at once (policy steps 1 and 3)."""
    return Role.SLIDE in set(config.roles().tolist())


def _first_structure(config: TranscriptionConfig, solver: SolverName) -> TranscriptionConfig:
    """The structure ``solver`` first solves ``config``'s task on: fatrop the primary one, IPOPT the task's own."""
    return config.primary() if solver is SolverName.FATROP else config
