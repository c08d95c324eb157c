"""Solver policy: the one default solver, its options, the fallback order, one solve.

Policy (the one statement of it; :meth:`~.planner.Planner.solve` follows it):

0. Functions (:func:`use_compiled`): with the disk cache on and a C compiler present
   (:func:`.compiled.compiler`), every problem (primary and relaxed) runs on compiled functions
   (:mod:`.oracle`, :mod:`.compiled`): compiled once per structure, solver and compiler, then loaded
   from the cache in milliseconds. Otherwise (no compiler, or no disk cache to keep the compiled
   code in) CasADi's interpreted functions of the expanded graph: no compile cost, a slower solve.
   Both give the same iterates (``tests/test_planner_build.py``).
Before any of it, a task that a necessary condition proves infeasible gets its verdict with no
solve (:mod:`.screens`).

1. The primary solver (:data:`DEFAULT_SOLVER` unless the caller picks one; IPOPT for a task
   with a sliding stroke, where fatrop stalls) solves the task, warm-started from the last
   solution of the same structure when there is one; a failed warm start is retried once from
   the initial guess. fatrop solves first the task's structure with the links' wall rows inside
   the free intervals kept only next to contact (:meth:`~.config.TranscriptionConfig.primary`):
   that solution stands when the rows it left out hold at it
   (:func:`~.transcription.interval_wall_depth`, within
   :data:`~.transcription.INTERVAL_WALL_TOLERANCE_M`), for it then solves the task's structure
   too; otherwise the task's structure solves from it. IPOPT solves the task's structure itself
   (on the rows left out, a genuinely infeasible task took it 115 iterations and 21 s instead of
   73 and 1.3 s). Where fatrop ran and did not converge (it can stall where contacts pin the
   state, e.g. on fine grids), IPOPT solves the task from the same initial guess, and that
   structure goes to IPOPT from then on (with the disk cache, in later processes too: a marker
   beside the built solvers, :func:`.cache.mark_failed`). The primary solve stops at
   :data:`PRIMARY_IPOPT_MAX_ITERATIONS` (fatrop: :data:`FATROP_MAX_ITERATIONS`): an infeasible task
   otherwise spends its longest solve failing. Where holding the contact posture takes far more
   than the torque bound (:func:`.screens.static_overload`), step 3 comes at once.
2. A successful solve is verified (:mod:`.verify`); a verified plan is the answer.
3. Otherwise the relaxed problem (:mod:`.diagnostics`) is solved, from both elbow branches,
   with :data:`RELAXED_SOLVER` (fatrop: its slacks are a constant state, :mod:`.layout`, so the
   problem keeps its stage structure), and with IPOPT from the same start where fatrop fails
   (at once for a task with a sliding stroke, where fatrop stalls); its non-zero slacks are the
   violations.
4. When the relaxed solve needs no relaxation, its solution is the plan if it passes every
   check; otherwise, when the primary solver failed, IPOPT re-solves the task from the relaxed
   solution (verified like any other plan). A structure fatrop ran and failed on goes straight to
   IPOPT from then on.

IPOPT stops at a tolerance of 1e-8 (constraint violation 1e-9), fatrop's primary solve at
:data:`FATROP_TOL` (1e-10; its relaxed solve at 1e-8): either keeps the planned torques within
1e-8 N·m of Pinocchio's RNEA on every shipped task (1e-14 N·m measured). A warm-started re-solve
of a task lands within the tolerance of the first: every peak within 2.4e-7 (relative) with fatrop
(1.5e-7 and 2.4e-7 on the two panel holds; 9e-8 with the barrier started at 1e-5, for 20 % more
iterations; 3e-6 at a tolerance of 1e-8, which also left the contact knots' torques 5e-5 N·m off
the exact holding torque), within 1e-9 with IPOPT.
"""

from __future__ import annotations

import enum
import time
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..core import interrupt

__all__ = [
    "SolverName",
    "DEFAULT_SOLVER",
    "FATROP_MAX_ITERATIONS",
    "FATROP_TOL",
    "PRIMARY_IPOPT_MAX_ITERATIONS",
    "RELAXED_SOLVER",
    "RELAXED_FATROP_MAX_ITERATIONS",
    "solver_options",
    "use_compiled",
    "compiled_options",
    "SolveRun",
    "NlpCall",
    "call_solver",
    "run_solver",
]


class SolverName(enum.StrEnum):
    """NLP solver behind the planner."""

    IPOPT = "ipopt"
    FATROP = "fatrop"


DEFAULT_SOLVER = SolverName.FATROP  # for Planner and the pipeline alike (policy above)
# fatrop solves the shipped feasible tasks in 15-17 iterations, 4 times faster than IPOPT on the 730-interval
# panel hold (0.09 s against 0.38 s); where it fails, IPOPT takes over (step 1) and keeps that structure.
FATROP_TOL = 1e-10  # the primary solve: the 100-knot reach in 15 iterations, the hold in 4
FATROP_MAX_ITERATIONS = 60  # fatrop converges in 11-30 iterations where it works; beyond this, IPOPT takes over
PRIMARY_IPOPT_MAX_ITERATIONS = 150  # feasible shipped tasks converge in at most ~90; beyond, step 3 takes over
# The relaxed problem (step 3): fatrop's iterations cost a fraction of IPOPT's on its banded KKT system
# (the shipped infeasible tasks: 0.07-1.9 s against 0.07-3.8 s); IPOPT takes over where it fails.
RELAXED_SOLVER = SolverName.FATROP
RELAXED_FATROP_MAX_ITERATIONS = 200  # it converges in 40-120 iterations where it works


def use_compiled(disk_cache: bool) -> bool:
    """Step 0 of the policy: whether the planner's problems run on compiled functions."""
    from .compiled import compiler

    return bool(disk_cache) and compiler() is not None


def compiled_options(options: dict) -> dict:
    """``options`` for a solver loaded from a compiled library (nothing to expand)."""
    return {k: v for k, v in options.items() if k != "expand"}


def solver_options(
    name: SolverName, *, relaxed: bool, equality: np.ndarray, max_iterations: int, linear_solver: str, verbose: bool
) -> tuple[str, dict]:
    """(plugin, options) of ``nlpsol`` for ``name``."""
    if name is SolverName.FATROP:
        cap = RELAXED_FATROP_MAX_ITERATIONS if relaxed else FATROP_MAX_ITERATIONS
        return "fatrop", {
            "structure_detection": "auto",
            "equality": [bool(e) for e in equality],
            "expand": True,
            "print_time": False,
            "calc_lam_p": False,  # the parameters' multipliers are never used
            "fatrop.print_level": 10 if verbose else 0,
            "fatrop.tol": 1e-8 if relaxed else FATROP_TOL,
            # The barrier's start: the reach in 15 iterations (1e-5: 18; 1e-4: 22), the hold in 4 (4), the shipped
            # tasks' solves in 49 together (1e-5: 61), verdicts and peaks unchanged (the regression suite).
            "fatrop.mu_init": 1e-8,
            "fatrop.max_iter": min(max_iterations, cap),
        }
    return "ipopt", {
        "expand": True,
        "print_time": False,
        "calc_lam_p": False,
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-8,
        "ipopt.constr_viol_tol": 1e-9,
        "ipopt.linear_solver": linear_solver,
        "ipopt.max_iter": max_iterations if relaxed else min(max_iterations, PRIMARY_IPOPT_MAX_ITERATIONS),
    }


@dataclass(frozen=True)
class SolveRun:
    """One solver call: solution, success, status, iterations, wall and CPU time [s], objective."""

    x: np.ndarray
    success: bool
    status: str
    iterations: int
    wall_s: float
    cpu_s: float
    objective: float


# -- one call ------------------------------------------------------------------------------------------
# A keyword call of an nlpsol converts every numpy argument to a DM and every output back, element by element
# in SWIG's typemaps (about 0.4 ms on the 100-knot hold, an eighth of its solve). CasADi's FunctionBuffer
# (``Function.buffer``) instead points the call at the caller's float64 arrays: same evaluation, same
# iterates bit for bit (``tests/test_solve_call.py``), no copies. One buffer per solver, kept while the
# solver lives; it owns its own solver memory, so its statistics are read from it, not from the solver.
_NLP_INPUTS = ("x0", "p", "lbx", "ubx", "lbg", "ubg")  # set on every call (unset ones would be read as zero)
_NLP_OUTPUTS = ("x", "f")
_BUFFERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class NlpCall:
    """What one nlpsol call returns here: the solution, the objective and the solver's statistics."""

    x: np.ndarray
    objective: float
    stats: dict


class _SolverBuffer:
    """A solver's FunctionBuffer with its input and output positions (see the comment above)."""

    def __init__(self, solver: ca.Function):
        self.name = solver.name()
        self.buffer, self.evaluate = solver.buffer()
        self.inputs = tuple(solver.index_in(name) for name in _NLP_INPUTS)
        self.sizes = tuple(solver.nnz_in(i) for i in self.inputs)
        self.outputs = tuple(solver.index_out(name) for name in _NLP_OUTPUTS)
        self.n_x = solver.nnz_out(self.outputs[0])
        self.busy = False  # one solver memory: a call from inside a call takes the keyword call

    def call(self, values: tuple[np.ndarray, ...]) -> NlpCall:
        x, objective = np.empty(self.n_x), np.empty(1)
        for i, value in zip(self.inputs, values, strict=True):
            self.buffer.set_arg(i, memoryview(value))
        for i, value in zip(self.outputs, (x, objective), strict=True):
            self.buffer.set_res(i, memoryview(value))
        self.busy = True
        try:
            self.evaluate()  # raises RuntimeError as a keyword call does (e.g. lbx > ubx)
        except SystemError:
            # a Ctrl-C or SIGTERM whose handler raised inside the solver's signal check comes back
            # as "returned a result with an exception set": the signal's own exception instead
            interrupt.check()
            raise
        finally:
            self.busy = False
        if self.buffer.ret() != 0:  # an evaluation error the buffer reports by its flag alone
            raise RuntimeError(f"{self.name}: the solver's evaluation failed (return flag {self.buffer.ret()})")
        return NlpCall(x, float(objective[0]), dict(self.buffer.stats()))


def _solver_buffer(solver: ca.Function) -> _SolverBuffer:
    found = _BUFFERS.get(solver)
    if found is None:
        found = _BUFFERS[solver] = _SolverBuffer(solver)
    return found


def _vector(value) -> np.ndarray | None:
    """``value`` as a contiguous float64 vector (a view where it is one), ``None`` unless it is a real vector."""
    array = np.asarray(value)
    if array.ndim > 1 or not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        return None  # a matrix (CasADi reads it column by column, or rejects its shape), complex, objects
    return np.ascontiguousarray(array, dtype=float).ravel()


def call_solver(solver: ca.Function, **arguments) -> NlpCall:
    """Call an nlpsol on ``x0, p, lbx, ubx, lbg, ubg`` (absent: the solver's defaults).

    Through the solver's buffer when every argument is a real vector (or scalar) of exactly as many values
    as the solver takes (no copies; converted to contiguous float64 first) and the solver is not already
    running; otherwise (a scalar bound CasADi broadcasts, a matrix, a call from inside a call) through the
    keyword call, which reshapes or rejects as CasADi does.
    """
    unknown = set(arguments) - set(_NLP_INPUTS)
    if unknown:
        raise TypeError(f"call_solver: unknown argument(s) {sorted(unknown)}; allowed: {list(_NLP_INPUTS)}")
    buffered = _solver_buffer(solver)
    values = tuple(_vector(arguments[name]) if name in arguments else None for name in _NLP_INPUTS)
    if not buffered.busy and all(v is not None and v.size == n for v, n in zip(values, buffered.sizes, strict=True)):
        return buffered.call(values)
    sol = solver(**arguments)
    return NlpCall(np.array(sol["x"], dtype=float).ravel(), float(sol["f"]), dict(solver.stats()))


def run_solver(solver: ca.Function, plugin: str, x0, p, lbx, ubx, lbg, ubg) -> SolveRun:
    """Solve once from ``x0`` with parameters ``p`` (:func:`call_solver`)."""
    t0, c0 = time.perf_counter(), time.process_time()
    sol = call_solver(solver, x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    st = sol.stats
    status = str(st.get("return_status", "unknown"))
    if plugin == "fatrop":
        status = f"fatrop return code {status}"
    success = bool(st.get("success", False))
    if success and not (np.isfinite(sol.x).all() and np.isfinite(sol.objective)):
        success = False  # fatrop reports success on a NaN objective (e.g. a NaN parameter): never a plan
        status = f"{status}, non-finite solution"
    return SolveRun(
        sol.x,
        success,
        status,
        int(st.get("iter_count", -1)),
        wall,
        cpu,
        sol.objective,
    )
