"""Compiled per-knot stage functions, kept in the cache folder and shared by every horizon.

A structure's derivative code is that of its stage keys (:func:`.oracle.local_stage`: value, cost
gradient, Jacobian, Hessian and parameter gradient of one knot role, a handful of keys per
structure, their code independent of the horizon); the rest is the horizon's assembly (the maps,
the scatters and their index data). Each stage key is compiled once per machine, with ``gcc -Og``,
into an object file ``<hash>.o`` and a shared library ``<hash>.so`` (the assembly calls its
functions as CasADi externals while it is built), beside ``<hash>.stage.json``: the stage's output
structure and bounds and the two files' checksums, under a checksummed header
(:mod:`srl_planner.core.checked_file`). Every structure of those stage keys, whatever its horizon
(another phase duration, another grid), then compiles only its assembly, which holds no derivative
code and compiles several times faster (:mod:`.compiled`); its library links the objects in, so it
stands alone.

The hash covers what a stage's code depends on: the arm's structure and design size, the plain or
relaxed problem, the cost weights, the stage key, IPOPT's upper-triangle Hessian, the compiler and
flags, the CasADi version and the source of the modules that build it. A stage whose header, files
or checksums do not match is compiled again, never linked. Missing stages compile side by side, at
most :func:`~srl_planner.core.forked.available_workers` compilers at a time
(:func:`.compiled.run_compilers`); processes sharing the folder take turns at its stages
(:func:`compiled_stages`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.cache_folder import cache_dir, mark_used
from ..core.checked_file import read_payload, sha256_file, write_payload
from . import compiled
from .cache import source_digest
from .config import TranscriptionConfig
from .oracle import LOCAL_KINDS, LocalStage, local_stage
from .transcription import StageKey, stage_keys

__all__ = ["FORMAT", "CompiledStage", "stage_hash", "compiled_stages"]

FORMAT = "srl_planner-stage-1"


@dataclass(frozen=True)
class CompiledStage:
    """One stage key's compiled functions: its :class:`~.oracle.LocalStage` of externals and its object code.

    ``object_code`` is the checked object file's bytes, read once: the structure's library links a
    copy of them, so another process removing the file (its trim) cannot break that link.
    """

    local: LocalStage
    object_code: bytes = field(repr=False)
    compiled_now: bool


def stage_hash(config: TranscriptionConfig, key: StageKey, triu: bool) -> str:
    """SHA-256 of everything the compiled functions of ``key`` in ``config`` depend on."""
    text = repr(
        (
            FORMAT, ca.__version__, source_digest(), compiled.signature(), config.arm_structure,
            config.design_size, config.relaxed, config.jerk_weight, config.slack_weight, key, triu,
        )
    )  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()


def _files(h: str) -> tuple[Path, Path, Path]:
    folder = cache_dir()
    return folder / f"{h}.stage.json", folder / f"{h}.o", folder / f"{h}.so"


def _externals(names: dict[str, str], library: Path) -> dict[str, ca.Function]:
    return {kind: ca.external(names[kind], str(library)) for kind in LOCAL_KINDS}


def _load(h: str) -> CompiledStage | None:
    """The stored stage ``h``, or ``None`` (missing, stale or damaged: its files are removed)."""
    meta, obj, lib = _files(h)
    try:
        payload = read_payload(meta, FORMAT, h)
        if payload is None:
            return None
        data = json.loads(payload)
        code = obj.read_bytes()
        if hashlib.sha256(code).hexdigest() != data["object_sha256"] or sha256_file(lib) != data["library_sha256"]:
            raise ValueError("checksum mismatch")
        local = LocalStage(
            _externals(data["names"], lib),
            tuple(np.array(v, dtype=np.int64) for v in data["jac"]),
            tuple(np.array(v, dtype=np.int64) for v in data["hess"]),
            np.array(data["lb"], dtype=float),
            np.array(data["ub"], dtype=float),
        )
    except Exception:  # noqa: BLE001 - any defect of a stored stage means: compile it again
        for stale in (meta, obj, lib):
            try:
                stale.unlink()
            except OSError:
                pass
        return None
    mark_used(meta)
    return CompiledStage(local, code, compiled_now=False)


def _compile(todo: dict[StageKey, str], config: TranscriptionConfig, sym, triu: bool) -> dict[StageKey, CompiledStage]:
    """Generate and compile the stages ``todo`` (key -> hash) side by side; store each."""
    found = compiled.compiler()
    if found is None:
        raise RuntimeError("no C compiler")
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[StageKey, CompiledStage] = {}
    with tempfile.TemporaryDirectory(dir=folder, prefix=".build-") as tmp:

        def built(h: str, suffix: str) -> Path:
            return Path(tmp) / f"stage_{h[:16]}{suffix}"

        locals_ = {}

        def sources():  # each stage's C written as a compiler frees up: the next is written while they run
            for key, h in todo.items():
                locals_[key] = local = local_stage(config, sym, key, triu, prefix=f"s{h[:16]}_")
                gen = ca.CodeGenerator(built(h, ".c").name, {"with_header": False})
                for kind in LOCAL_KINDS:
                    gen.add(local.functions[kind])
                gen.generate(tmp + os.sep)
                yield [found[0], *compiled.STAGE_FLAGS, "-c", str(built(h, ".c")), "-o", str(built(h, ".o"))]

        compiled.run_compilers(sources())
        compiled.run_compilers(
            [[found[0], "-shared", str(built(h, ".o")), "-o", str(built(h, ".so")), "-lm"] for h in todo.values()]
        )
        for key, h in todo.items():
            # Read and loaded from the build folder, then moved into place: a trim of the stored
            # files (another process's) cannot take them from this build.
            meta, obj, lib = _files(h)
            code = built(h, ".o").read_bytes()
            local = locals_[key]
            names = {kind: local.functions[kind].name() for kind in LOCAL_KINDS}
            external = LocalStage(_externals(names, built(h, ".so")), local.jac, local.hess, local.lb, local.ub)
            data = {
                "names": names,
                "jac": [v.tolist() for v in local.jac],
                "hess": [v.tolist() for v in local.hess],
                "lb": local.lb.tolist(),
                "ub": local.ub.tolist(),
                "object_sha256": hashlib.sha256(code).hexdigest(),
                "library_sha256": sha256_file(built(h, ".so")),
            }
            os.replace(built(h, ".o"), obj)
            os.replace(built(h, ".so"), lib)
            write_payload(meta, FORMAT, h, json.dumps(data).encode())
            out[key] = CompiledStage(external, code, compiled_now=True)
    return out


def compiled_stages(config: TranscriptionConfig, sym, triu: bool) -> dict[StageKey, CompiledStage]:
    """Every stage key of ``config`` compiled: loaded from the cache folder, or compiled now (and stored).

    Processes sharing the folder take turns (a lock file, ``.stages.lock``, :func:`_turn`): a
    stage another process is compiling is loaded once it is stored, not compiled twice. Another
    process's trim (:func:`~srl_planner.core.cache_folder.trim`, which takes no turn) may remove
    stored stage files at any time; a build never needs them again once loaded or compiled.

    Raises:
        RuntimeError: no compiler, or the compiler failed.
        OSError: the cache folder cannot be written.
    """
    keys = list(dict.fromkeys(stage_keys(config)))
    hashes = {key: stage_hash(config, key, triu) for key in keys}
    out: dict[StageKey, CompiledStage] = {}
    with _turn(cache_dir()):
        todo: dict[StageKey, str] = {}
        for key, h in hashes.items():
            stored = _load(h)
            if stored is None:
                todo[key] = h
            else:
                out[key] = stored
        if todo:
            out.update(_compile(todo, config, sym, triu))
    return {key: out[key] for key in keys}


_TURN_DEPTH = [0]  # this process's nesting of _turn: the lock is taken once
_TURN_GUARD = threading.RLock()
TURN_WAIT_S = compiled.TIMEOUT_S  # [s] longest wait for another process's turn; then go on without it


@contextlib.contextmanager
def _turn(folder: Path):
    """The calling process's turn at the folder's stages: an exclusive ``flock`` of ``.stages.lock``.

    Re-entrant within a process. A turn another process holds longer than :data:`TURN_WAIT_S`
    (a stopped process) is not waited for further: every stage file is written under a temporary
    name and renamed, so going on without the turn can only compile a stage twice. None where
    ``fcntl`` is missing (not POSIX).
    """
    with _TURN_GUARD:
        if _TURN_DEPTH[0]:
            _TURN_DEPTH[0] += 1
            try:
                yield
            finally:
                _TURN_DEPTH[0] -= 1
            return
        try:
            import fcntl
        except ImportError:
            fcntl = None
        fd = None
        if fcntl is not None:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(folder / ".stages.lock", os.O_RDONLY | os.O_CREAT, 0o666)  # flock needs no write access
            deadline = time.monotonic() + TURN_WAIT_S
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        break
                    time.sleep(0.05)
        _TURN_DEPTH[0] = 1
        try:
            yield
        finally:
            _TURN_DEPTH[0] = 0
            if fd is not None:
                os.close(fd)  # releases the lock
