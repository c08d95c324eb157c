"""A structure's built solver: from this process's memory, else the disk cache, else built.

Built on compiled functions where :func:`.solve.use_compiled` says so (:mod:`.oracle`,
:mod:`.compiled`), else on CasADi's interpreted functions of the expanded graph
(:mod:`.transcription`); kept in :data:`.cache.MEMORY` and, with the disk cache, on disk
(:mod:`.cache`), under :func:`solver_key`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca

from . import cache, compiled
from .config import TranscriptionConfig
from .oracle import build_oracle
from .solve import SolverName, compiled_options, solver_options, use_compiled
from .stage_library import compiled_stages
from .transcription import build_transcription, torque_map

__all__ = ["solver_key", "built_solver"]


def solver_key(config: TranscriptionConfig, solver: SolverName, options: dict, disk_cache: bool) -> str:
    """The cache key of ``config``'s ``solver`` with the planner's ``options`` (``solver_options`` keywords)."""
    functions = compiled.signature() if use_compiled(disk_cache) else "sx"
    return cache.cache_key(config, solver.value, {**options, "functions": functions})


def built_solver(
    config: TranscriptionConfig, solver: SolverName, symbolic, options: dict, disk_cache: bool,
    log: Callable[[str], None] | None = None,
) -> tuple[cache.Built, bool]:  # fmt: skip
    """The built ``solver`` of ``config`` (memory, then disk, then built); and whether it was in memory.

    ``symbolic`` is the planner's :class:`~srl_planner.model.symbolic.SymbolicArm`; ``log`` hears
    ``"building"`` when it is not in memory.
    """
    key = solver_key(config, solver, options, disk_cache)
    if key in cache.MEMORY:
        return cache.MEMORY[key], True
    if log:
        log("building")
    t0 = time.perf_counter()
    built = cache.load_built(key) if disk_cache else None
    compiling = built is None and use_compiled(disk_cache)
    if compiling:
        built = _compile(config, solver, symbolic, options, key)
    if built is None:
        tr = build_transcription(config, symbolic)
        plugin, opts = solver_options(solver, relaxed=config.relaxed, equality=tr.lbg == tr.ubg, **options)
        nlpsol = ca.nlpsol("plan_relaxed" if config.relaxed else "plan", plugin, tr.nlp, opts)
        built = cache.Built(nlpsol, plugin, tr.lbg, tr.ubg, tr.tau)
    # Stored: a solver built, or set up again from its library (a moved folder); never the interpreted
    # stand-in for a compile that failed (the key names compiled functions; the next process compiles).
    if disk_cache and not (built.from_disk and built.restored) and not (compiling and built.library is None):
        cache.store_built(key, built)
    built.build_time_s = time.perf_counter() - t0
    cache.MEMORY[key] = built
    return built, False


def _compile(config: TranscriptionConfig, solver: SolverName, symbolic, options: dict, key: str) -> cache.Built | None:
    """The solver on compiled functions (:mod:`.compiled`), or ``None`` when compiling fails.

    The stages' derivative code comes compiled from :mod:`.stage_library` (compiled there once per
    stage key); only the horizon's assembly is compiled here, with the stages linked in.
    """
    library = cache.library_path(key)
    try:
        stages = compiled_stages(config, symbolic, triu=solver is SolverName.IPOPT)
        fns, lbg, ubg = build_oracle(config, symbolic, solver.value, stages=lambda k: stages[k].local)
        plugin, opts = solver_options(solver, relaxed=config.relaxed, equality=lbg == ubg, **options)
        opts = compiled_options(opts)
        compiled.compile_functions(fns, library, tuple(s.object_code for s in stages.values()))
        nlpsol = ca.nlpsol("plan_relaxed" if config.relaxed else "plan", plugin, str(library), opts)
    except (OSError, RuntimeError):
        return None
    return cache.Built(nlpsol, plugin, lbg, ubg, torque_map(config, symbolic), library=library, options=opts)
