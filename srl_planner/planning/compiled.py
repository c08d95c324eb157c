"""The NLP's functions compiled to machine code: C generated from :mod:`.oracle`, built once by the C compiler.

Two kinds of code, compiled apart. The per-knot derivatives of each stage key (sizes independent of
the horizon) are compiled once per machine with ``gcc -Og`` (:data:`STAGE_FLAGS`) and kept as object
files (:mod:`.stage_library`). The stages' flags (the panel hold's seven stage keys, compiled one
after the other: user CPU; then solve medians of 11, rounds in turn in one process): ``-O1`` 2.8 s,
``-Og`` 1.9 s, ``-O0`` 1.4 s of CPU; the 100-knot reach 12.6, 12.6 and 22.1 ms, the 100-knot hold
3.9, 3.9 and 7.2 ms, the 730-interval panel hold 77 and 76 ms at ``-O1`` and ``-Og`` (ranges 69-92
and 71-86 ms over ten rounds). A structure's own C is its horizon's assembly: the maps calling the
stages, the scatters and their constant index data, compiled with ``gcc -Og`` (:data:`FLAGS`) in two
files side by side and linked into one library with the stages' objects (stages and assembly in one
``-O1`` file took 2.9 s). The index data is most of that C (177 000 integers of 1.25 MB for the
730-interval panel hold) and parsing it most of the compile: on Linux it goes into the library as
bytes instead (:func:`_index_data_apart`). The assembly's flags, runs in turn on one busy machine
(the fastest of 15 solves, the median over the runs): the 100-knot reach 12.2 ms at ``-Og``, 12.3 at
``-O1``, 13.8 at ``-O0``; the 100-knot hold 3.17, 3.18 and 3.77 ms; the 451-knot panel 40-43, 37-53
and 53-87 ms. The 730-interval panel hold's assembly compiles in 0.27-0.28 s at ``-Og`` (two files
and the link), 0.37-0.53 s at ``-O1`` and 0.23-0.31 s at ``-O0`` (one file), once per structure.
The solver then loads the shared library by name
(``nlpsol(name, plugin, "<file>.so")``), in milliseconds.

The compiler is ``$CC`` or ``gcc`` (or ``cc``) on the ``PATH``; :func:`compiler` is ``None`` when
there is none (or ``$SRL_NO_COMPILE`` is set), and the planner then uses CasADi's interpreted,
expanded functions (the policy: :mod:`.solve`). The compiler's identity and flags are part of
every cache key (:func:`signature`).
"""

from __future__ import annotations

import functools
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import typing
from pathlib import Path

import casadi as ca
import numpy as np

from .oracle import ORACLE_NAMES

__all__ = [
    "STAGE_FLAGS", "FLAGS", "LINK_FLAGS", "TIMEOUT_S", "CompilerTimeout",
    "compiler", "signature", "compile_functions", "run_compilers",
]  # fmt: skip

STAGE_FLAGS = ("-Og", "-fPIC")  # the per-knot derivative code (:mod:`.stage_library`): solves as fast as -O1
FLAGS = ("-Og", "-fPIC")  # the horizon's assembly (maps, scatters, index data)
LINK_FLAGS = ("-shared",)  # its files, their index data and the stages' objects into one library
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
    flags = f"{' '.join(STAGE_FLAGS)} / {' '.join(FLAGS)} / {' '.join(LINK_FLAGS)}"
    return f"{found[1] if found else 'none'} {flags} casadi {ca.__version__}"


# The assembly in two C files compiled side by side, then linked: their -O1 compiles took 0.92 and 0.98 s
# of CPU (the 730-interval panel hold, the index data in the C), so the wall time is about half the whole's.
_FIRST_FILE = ("nlp_jac_g", "nlp", "nlp_f", "nlp_g")  # the second: every other name (nlp_hess_l, nlp_grad_f, nlp_grad)


def _files_of(names: typing.Iterable[str]) -> list[tuple[str, ...]]:
    """``names`` in the assembly's C files (:data:`_FIRST_FILE`, then the rest); no empty file."""
    first = tuple(n for n in names if n in _FIRST_FILE)
    rest = tuple(n for n in names if n not in _FIRST_FILE)
    return [part for part in (first, rest) if part]


def compile_functions(functions: dict[str, ca.Function], target: Path, objects: tuple[bytes, ...] = ()) -> None:
    """Generate C for ``functions`` (:data:`.oracle.ORACLE_NAMES`) and compile it to ``target`` (atomically).

    ``objects``: the object code of the compiled stages the functions call (:mod:`.stage_library`),
    linked in. The C is split in files (:func:`_files_of`), each with its own symbol prefix, compiled
    side by side (:func:`run_compilers`) and linked into one library.

    Raises:
        RuntimeError: no compiler, or the compiler failed (its first error line).
    """
    found = compiler()
    if found is None:
        raise RuntimeError("no C compiler")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as tmp:
        sources = []
        for i, names in enumerate(_files_of(ORACLE_NAMES)):
            stem = f"oracle_{i}"
            options = {"with_header": False, "verbose": False, "prefix": f"{stem}_"}  # no comment per operation
            gen = ca.CodeGenerator(f"{stem}.c", options)
            for name in names:
                gen.add(functions[name])
            gen.generate(tmp + os.sep)
            sources.append(Path(tmp) / f"{stem}.c")
        so = Path(tmp) / "oracle.so"
        linked = [Path(tmp) / f"stage_{i}.o" for i in range(len(objects))]
        for path, code in zip(linked, objects, strict=True):
            path.write_bytes(code)
        data = [_index_data_apart(source) if _DATA_APART[0] else None for source in sources]

        def build(data_files: list[Path]) -> None:
            run_compilers([[found[0], *FLAGS, "-c", str(c), "-o", str(c.with_suffix(".o"))] for c in sources])
            units = [c.with_suffix(".o") for c in sources] + data_files + linked
            run_compilers([[found[0], *LINK_FLAGS, *map(str, units), "-o", str(so), "-lm"]])

        apart = [d for d in data if d is not None]
        try:
            build(apart)
        except CompilerTimeout:
            raise  # the plain C would take as long again
        except RuntimeError:
            if not apart:
                raise
            for source, d in zip(sources, data, strict=True):
                if d is not None:
                    source.write_text(source.with_suffix(".orig").read_text())
            build([])  # raises when the plain C fails too: not the index data's failure
            _DATA_APART[0] = False  # an assembler without GNU directives: the plain C from now on
        if not so.exists():
            raise RuntimeError("C compiler failed: no library written")
        os.replace(so, target)


_DATA_APART = [sys.platform.startswith("linux")]  # ELF targets with the GNU assembler's .incbin
_ARRAY = re.compile(r"static const casadi_int (casadi_s\d+)\[(\d+)\] = \s*\{([^}]*)\};")
_LARGE = 256  # entries: smaller arrays stay in the C


def _index_data_apart(source: Path) -> Path | None:
    """Move the large constant index arrays of the generated C into a binary file; the assembler file that holds it.

    The assembly's index data (sparsity patterns, scatter indices: 177 000 integers for the 730-interval
    panel hold) is most of its C, and parsing it most of the compile. Each array of at least
    :data:`_LARGE` entries, spelled as plain decimal values as many as its size (any other spelling
    stays in the C), becomes an ``extern`` declaration in the C, and its values (``casadi_int``, the
    native 64-bit integer of the generated code) are included byte for byte by ``.incbin`` in a
    small assembler file compiled with it: the same values, none of the parsing. ``None`` when the C
    has no large array. The original C is kept beside it (``.orig``) for the plain fallback.
    """
    text = source.read_text()
    if "#define casadi_int long long int" not in text:  # another integer type: the values stay in the C
        return None
    blob = bytearray()
    symbols: list[tuple[str, int, int]] = []

    def apart(match: re.Match) -> str:
        name, size = match.group(1), int(match.group(2))
        if size < _LARGE:
            return match.group(0)
        try:
            values = np.array([int(v) for v in match.group(3).split(",")], dtype=np.int64)
        except (ValueError, OverflowError):  # another spelling (a trailing comma, a suffix): left in the C
            return match.group(0)
        if values.size != size:
            return match.group(0)
        symbol = f"srl_data_{source.stem}_{name}"  # one name per C file: the files link into one library
        symbols.append((symbol, len(blob), values.nbytes))
        blob.extend(values.tobytes())
        return (
            f'extern const casadi_int {symbol}[{size}] __attribute__((visibility("hidden")));\n'
            f"#undef {name}\n#define {name} {symbol}"
        )

    rewritten = _ARRAY.sub(apart, text)
    if not symbols:
        return None
    binary = source.with_suffix(".bin")
    binary.write_bytes(bytes(blob))
    quoted = str(binary).replace("\\", "\\\\").replace('"', '\\"')  # the assembler's string escapes
    lines = ["\t.section .rodata", "\t.balign 8"]
    for symbol, offset, size in symbols:
        lines += [
            f"\t.globl {symbol}", f"\t.hidden {symbol}", f"\t.type {symbol}, %object", f"\t.size {symbol}, {size}",
            f"{symbol}:", f'\t.incbin "{quoted}", {offset}, {size}',
        ]  # fmt: skip
    lines.append('\t.section .note.GNU-stack,"",%progbits')
    assembly = source.with_name(f"{source.stem}_index_data.s")
    assembly.write_text("\n".join(lines) + "\n")
    source.with_suffix(".orig").write_text(text)
    source.write_text(rewritten)
    return assembly


class CompilerTimeout(RuntimeError):
    """A compiler command ran over :data:`TIMEOUT_S`."""


def run_compilers(commands: typing.Iterable[list[str]]) -> None:
    """Run the compiler ``commands``, at most the available workers at a time (the next starts as one ends).

    ``commands`` may be a generator that writes each command's source before it yields it: the
    next source is then written while the compilers run.

    Raises:
        CompilerTimeout: a command ran over :data:`TIMEOUT_S`.
        RuntimeError: a command could not start or failed (its first error line).

    On any exception (Ctrl-C and, in the CLI, SIGTERM included, also one a library swallowed while a
    source was written: :func:`srl_planner.core.interrupt.check`) the commands still running are
    stopped with the programs they started.
    """
    from ..core import interrupt
    from ..core.forked import available_workers

    width = max(1, available_workers())
    waiting = iter(commands)
    command = next(waiting, None)
    running: list[tuple[subprocess.Popen, float, typing.IO]] = []  # stderr to a file: never a full pipe
    try:
        while command is not None or running:
            while command is not None and len(running) < width:
                err = tempfile.TemporaryFile(mode="w+")
                try:
                    proc = subprocess.Popen(
                        command, stdout=subprocess.DEVNULL, stderr=err, text=True, start_new_session=_GROUPS
                    )
                except BaseException:
                    err.close()
                    raise
                running.append((proc, time.monotonic() + TIMEOUT_S, err))
                command = next(waiting, None)
            interrupt.check()  # a Ctrl-C or SIGTERM swallowed while a source was written
            done = next((r for r in running if r[0].poll() is not None), None)
            if done is None:
                if any(time.monotonic() > deadline for _, deadline, _ in running):
                    raise CompilerTimeout(f"C compiler ran over {TIMEOUT_S:g} s")
                time.sleep(0.005)
                continue
            running.remove(done)
            proc, _, err = done
            with err:
                err.seek(0)
                text = err.read()
            if proc.returncode != 0:
                first = next((line for line in text.splitlines() if "error" in line), text[:200])
                raise RuntimeError(f"C compiler failed: {first}")
    except OSError as exc:
        raise RuntimeError(f"C compiler failed: {exc}") from None
    finally:
        for proc, _, err in running:
            if proc.poll() is None:
                _kill(proc)
            proc.wait()
            err.close()


_GROUPS = hasattr(os, "killpg")  # POSIX: each command in its own process group, stopped with its children


def _kill(proc: subprocess.Popen) -> None:
    """Stop a running command and the programs it started (the compiler driver's ``cc1``, ``as``, ``ld``)."""
    if _GROUPS:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # not yet waited for: its id is still its group's
            return
        except OSError:
            pass
    proc.kill()
