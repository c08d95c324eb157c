"""The NLP's functions compiled to machine code: C generated from :mod:`.oracle`, built once by the C compiler.

Two kinds of code, compiled apart. The per-knot derivatives of each stage key (sizes independent of
the horizon) are compiled once per machine with ``gcc -O1`` (:data:`STAGE_FLAGS`) and kept as object
files (:mod:`.stage_library`). A structure's own C is its horizon's assembly: the maps calling the
stages, the scatters and their constant index data (1.5 MB of C for the 730-interval panel hold),
compiled with ``gcc -O0`` (:data:`FLAGS`) into one library with the stages' objects linked in:
0.4 s, where the whole at ``-O1`` took 2.9 s; ``-O1`` on the assembly solved no faster (the 451-knot
panel: 85 and 87 ms). The solver then loads the shared library by name
(``nlpsol(name, plugin, "<file>.so")``), in milliseconds.

The compiler is ``$CC`` or ``gcc`` (or ``cc``) on the ``PATH``; :func:`compiler` is ``None`` when
there is none (or ``$SRL_NO_COMPILE`` is set), and the planner then uses CasADi's interpreted,
expanded functions (the policy: :mod:`.solve`). The compiler's identity and flags are part of
every cache key (:func:`signature`).
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from .oracle import ORACLE_NAMES

__all__ = ["STAGE_FLAGS", "FLAGS", "TIMEOUT_S", "compiler", "signature", "compile_functions", "run_compilers"]

STAGE_FLAGS = ("-O1", "-fPIC")  # the per-knot derivative code (:mod:`.stage_library`); -O2: slower, no faster solve
FLAGS = ("-O0", "-fPIC", "-shared")  # the horizon's assembly (maps, scatters, index data), its stages linked in
TIMEOUT_S = 300.0


@functools.cache
def _probe(name: str) -> tuple[str, str] | None:
    path = shutil.which(name)
    if path is None:
        return None
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    lines = out.stdout.splitlines()
    return path, lines[0].strip() if lines else name


def compiler() -> tuple[str, str] | None:
    """(path, version line) of the C compiler, or ``None`` (none found, or ``$SRL_NO_COMPILE`` set)."""
    if os.environ.get("SRL_NO_COMPILE"):
        return None
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and (found := _probe(name)) is not None:
            return found
    return None


def signature() -> str:
    """What compiled code depends on besides its source: the compiler's version and the flags."""
    found = compiler()
    return f"{found[1] if found else 'none'} {' '.join(STAGE_FLAGS)} / {' '.join(FLAGS)} casadi {ca.__version__}"


def compile_functions(functions: dict[str, ca.Function], target: Path, objects: tuple[bytes, ...] = ()) -> None:
    """Generate C for ``functions`` (:data:`.oracle.ORACLE_NAMES`) and compile it to ``target`` (atomically).

    ``objects``: the object code of the compiled stages the functions call (:mod:`.stage_library`),
    linked in.

    Raises:
        RuntimeError: no compiler, or the compiler failed (its first error line).
    """
    found = compiler()
    if found is None:
        raise RuntimeError("no C compiler")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as tmp:
        gen = ca.CodeGenerator("oracle.c", {"with_header": False})
        for name in ORACLE_NAMES:
            gen.add(functions[name])
        gen.generate(tmp + os.sep)
        so = Path(tmp) / "oracle.so"
        linked = [Path(tmp) / f"stage_{i}.o" for i in range(len(objects))]
        for path, code in zip(linked, objects, strict=True):
            path.write_bytes(code)
        run_compilers([[found[0], *FLAGS, str(Path(tmp) / "oracle.c"), *map(str, linked), "-o", str(so), "-lm"]])
        if not so.exists():
            raise RuntimeError("C compiler failed: no library written")
        os.replace(so, target)


def run_compilers(commands: list[list[str]]) -> None:
    """Run the compiler ``commands``, at most the available workers at a time.

    Raises:
        RuntimeError: a command could not start, timed out or failed (its first error line); the
            others still running are stopped.
    """
    from ..core.forked import available_workers

    width = max(1, available_workers())
    for start in range(0, len(commands), width):
        batch: list[subprocess.Popen] = []
        try:
            for cmd in commands[start : start + width]:
                batch.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
            for proc in batch:
                _, err = proc.communicate(timeout=TIMEOUT_S)
                if proc.returncode != 0:
                    first = next((line for line in err.splitlines() if "error" in line), err[:200])
                    raise RuntimeError(f"C compiler failed: {first}")
        except OSError as exc:
            raise RuntimeError(f"C compiler failed: {exc}") from None
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"C compiler ran over {TIMEOUT_S:g} s") from None
        finally:
            for proc in batch:
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
