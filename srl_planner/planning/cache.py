"""Built solvers kept in memory and on disk, keyed by the problem's structure.

A built solver depends only on its :class:`~.config.TranscriptionConfig` (task
structure and the arm's kinematic structure), the solver options and the code
that builds it: the arm's design values (link lengths, masses, inertias, limits)
and the task's numbers are parameters, so one built solver serves every design
and task of a structure, and a changed design can never reuse another design's
constants (it has none). The key is a SHA-256 of the configuration, the options,
the CasADi version and the source of the modules that build the problem.

On disk (on unless ``$SRL_CACHE`` is ``off``): one file per key in the cache folder
(:func:`cache_dir`: ``$SRL_CACHE``, else ``$XDG_CACHE_HOME/srl_planner``, else
``~/.cache/srl_planner``): a JSON header line ``{"format", "key", "sha256"}``
then the payload (the constraint bounds, the torque function's CasADi
serialisation, and either the solver's serialisation or, for a compiled solver
(:mod:`.compiled`), the name and SHA-256 of its shared library ``<key>.so``
beside it, the solver's options, and the solver's serialisation after its set-up, which
refers to the library by its path: loading it skips the set-up, 0.05 s instead of 0.9 s
for fatrop on the 730-interval panel hold, whose set-up grows with the square of the
horizon; where the library has moved, the solver is set up again from it). A file whose header, key or checksum does
not match, whose library's checksum does not match, or that fails to load, is
rebuilt and overwritten, never trusted. Files are written to a temporary name
and renamed, so concurrent processes never read half a file. Any failure to
read or write the folder falls back to building in memory.

The folder's rules (where it is, on or off, its size bound and which entries go first) are
:mod:`srl_planner.core.cache_folder`'s: after each write the folder is trimmed to
``$SRL_CACHE_MAX_MB``, least recently used entries first (a load marks its entry used).

Sizes and times (``benchmarks/bench_planner.py``): an expanded SX solver's
serialisation is 20-230 MB and loads no faster than it builds; a compiled
solver is a 0.3-1.3 MB library and its set-up solver's 1-6 MB serialisation, loaded in 0.01-0.06 s.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.cache_folder import (
    DEFAULT_MAX_MB,
    MAX_SIZE_ENV,
    OFF_VALUES,
    cache_dir,
    enabled_by_default,
    mark_used,
    max_size_bytes,
    trim,
)
from ..core.checked_file import read_payload, sha256_file, write_payload

__all__ = [
    "Built", "enabled_by_default", "cache_dir", "cache_key", "source_digest", "library_path", "load_built",
    "store_built", "MEMORY", "mark_failed", "has_failed", "OFF_VALUES", "MAX_SIZE_ENV", "DEFAULT_MAX_MB",
    "max_size_bytes", "trim", "mark_used",
]  # fmt: skip

FORMAT = "srl_planner-built-3"
_SOURCES = (
    "config.py", "layout.py", "transcription.py", "oracle.py", "compiled.py", "solve.py", "builder.py",
    "stage_library.py", "../model/symbolic.py",
)  # fmt: skip


@dataclass
class Built:
    """A solver ready to run on any task and design of its structure.

    Attributes:
        solver: the ``nlpsol`` function.
        plugin: ``"fatrop"`` or ``"ipopt"``.
        lbg, ubg: constraint bounds.
        tau: ``tau(w, p) -> (N + 1, 2)`` planned torques [N·m].
        build_time_s: time spent building, or loading from disk [s].
        from_disk: whether it was loaded from the disk cache.
        library: the compiled functions' shared library the solver runs on, ``None`` when interpreted.
        options: the solver's ``nlpsol`` options (needed to load a compiled solver again).
        last_x: the last successful solution (warm start of the next solve of this structure).
        restored: loaded from its serialisation, without setting the solver up again.
    """

    solver: ca.Function
    plugin: str
    lbg: np.ndarray
    ubg: np.ndarray
    tau: ca.Function
    build_time_s: float = 0.0
    from_disk: bool = False
    library: Path | None = None
    options: dict = field(default_factory=dict, repr=False)
    last_x: np.ndarray | None = field(default=None, repr=False)
    restored: bool = False


MEMORY: dict[str, Built] = {}  # this process's built solvers by key


def source_digest() -> str:
    """SHA-256 of the source of the modules that build a solver (part of every key built from it)."""
    here = Path(__file__).parent
    h = hashlib.sha256()
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    return h.hexdigest()


def cache_key(config, plugin: str, options: dict) -> str:
    """SHA-256 of everything a built solver depends on."""
    text = repr((FORMAT, ca.__version__, source_digest(), config, plugin, sorted(options.items())))
    return hashlib.sha256(text.encode()).hexdigest()


def _path(key: str) -> Path:
    return cache_dir() / f"{key}.casadi.json"


def library_path(key: str) -> Path:
    """Where the compiled library of ``key`` lives."""
    return cache_dir() / f"{key}.so"


def _solver(data: dict, name: str) -> tuple[ca.Function, Path | None, bool]:
    """(solver, its library or ``None``, whether it was restored from its serialisation)."""
    if "library" not in data:
        return ca.Function.deserialize(data["solver"]), None, True
    lib = cache_dir() / data["library"]
    if sha256_file(lib) != data["library_sha256"]:
        raise ValueError("library checksum mismatch")
    if data.get("library_path") == str(lib) and "solver" in data:  # the set-up solver on this very library
        try:
            solver = ca.Function.deserialize(data["solver"])
            if not solver.is_null():  # an empty serialisation gives a null function, no error
                return solver, lib, True
        except RuntimeError:
            pass  # set it up again from the library
    return ca.nlpsol(name, data["plugin"], str(lib), data["options"]), lib, False


def load_built(key: str) -> Built | None:
    """The built solver stored under ``key``, or ``None`` (missing, stale or corrupted: the file is removed)."""
    path = _path(key)
    try:
        payload = read_payload(path, FORMAT, key)
        if payload is None:
            return None
        data = json.loads(payload)
        solver, library, restored = _solver(data, str(data.get("name", "plan")))
        built = Built(
            solver=solver,
            plugin=str(data["plugin"]),
            lbg=np.array(data["lbg"], dtype=float),
            ubg=np.array(data["ubg"], dtype=float),
            tau=ca.Function.deserialize(data["tau"]),
            from_disk=True,
            library=library,
            options=dict(data.get("options", {})),
            restored=restored,
        )
        mark_used(path)
    except Exception:  # noqa: BLE001 - any defect of a cache file means: rebuild it
        for stale in (path, library_path(key)):
            try:
                stale.unlink()
            except OSError:
                pass
        return None
    return built


def store_built(key: str, built: Built) -> bool:
    """Write ``built`` under ``key`` (atomically); ``False`` when the folder is not writable."""
    try:
        data = {
            "name": built.solver.name(),
            "plugin": built.plugin,
            "lbg": built.lbg.tolist(),
            "ubg": built.ubg.tolist(),
            "tau": built.tau.serialize(),
        }
        if built.library is not None:
            data.update(library=built.library.name, library_sha256=sha256_file(built.library), options=built.options)
            data["library_path"] = str(built.library)  # the set-up solver loads its functions from this path
        data["solver"] = built.solver.serialize()
        write_payload(_path(key), FORMAT, key, json.dumps(data).encode())
    except (OSError, RuntimeError):
        return False
    trim(keep=key)
    return True


_FAILED = "srl_planner-failed-1"  # the format of a marker: this solver ran on this structure and did not converge


def mark_failed(key: str) -> bool:
    """Remember on disk that the solver of ``key`` ran and did not converge (policy step 1); ``False``: not written."""
    try:
        write_payload(cache_dir() / f"{key}.failed", _FAILED, key, b"{}")
    except OSError:
        return False
    return True


def has_failed(key: str) -> bool:
    """Whether :func:`mark_failed` was called for ``key`` (a damaged marker is removed and counts as absent)."""
    path = cache_dir() / f"{key}.failed"
    try:
        return read_payload(path, _FAILED, key) is not None
    except Exception:  # noqa: BLE001 - a defect of a marker means: no marker
        try:
            path.unlink()
        except OSError:
            pass
        return False
