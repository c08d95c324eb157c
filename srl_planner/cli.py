"""The ``srl-plan`` command.

Each sub-command lives in its own module under :mod:`srl_planner.commands`,
which defines ``add_arguments(parser)`` and ``run(args) -> int``; modules are
imported only when their command runs, so ``srl-plan --help`` stays fast.

Exit codes: 0 success / feasible, 1 infeasible or a mismatch, 2 invalid input
(one line on stderr, never a traceback: control characters in a message, e.g. a
newline in a file name or a key, are escaped so that it stays one line), 130
interrupted (Ctrl-C), 143 terminated (SIGTERM; the command unwinds first:
:mod:`srl_planner.core.interrupt`).
"""

from __future__ import annotations

import argparse
import codecs
import contextlib
import importlib
import os
import signal
import sys

from .core import interrupt
from .core.errors import InputError, SrlError

_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

__all__ = ["main", "COMMANDS"]

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("srl_planner.commands.demo", "the panel-holding case end to end"),
    "actuator": ("srl_planner.commands.actuator", "actuation-line model, bandwidth and the three force controllers"),
    "plan": ("srl_planner.commands.plan", "plan one task file"),
    "check": ("srl_planner.commands.check", "plan every task and compare with its expected verdict"),
    "optimise": ("srl_planner.commands.optimise", "stance, elbow branch and mount that spare the wearer and the arm"),
    "explore": ("srl_planner.commands.explore", "sweep design parameters over the task library"),
    "view": ("srl_planner.commands.view", "plan a task and play it in meshcat (served on 127.0.0.1)"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser(selected: str | None) -> argparse.ArgumentParser:
    """The parser; only the selected command's module is imported (``--help`` stays fast)."""
    parser = _Parser(
        prog="srl-plan", description="Plan and check wall-force tasks for the wearable MR-hydrostatic arm."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == selected:
            importlib.import_module(module).add_arguments(p)
        else:
            p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    return parser


def one_line(text: str) -> str:
    """``text`` with control characters (newlines, tabs, escapes) shown escaped, so it prints as one line."""
    from .core.inputs import printable

    return printable(text)


def _printable_streams() -> None:
    """Let the standard streams print any path: a name's undecodable bytes (held as surrogates) as those bytes.

    Under a UTF-8 locale Python's streams are strict, and a folder name with a byte 0xFF would stop a
    finished run with a traceback at its "wrote ..." line; a stream of another encoding shows what
    it cannot encode as a backslash escape instead. Only the process's own streams are changed:
    a stream a caller (or pytest) put in their place is left as it is.
    """
    for stream, own in ((sys.stdout, sys.__stdout__), (sys.stderr, sys.__stderr__)):
        if stream is not own or getattr(stream, "errors", None) != "strict":  # a caller's or pytest's stream: left
            continue
        with contextlib.suppress(AttributeError, LookupError, ValueError, OSError):  # no reconfigure, or closed
            utf8 = codecs.lookup(stream.encoding).name == "utf-8"
            stream.reconfigure(errors="surrogateescape" if utf8 else "backslashreplace")


def main(argv: list[str] | None = None) -> int:
    """Run ``srl-plan``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    _printable_streams()
    # A command's parallel work runs as processes (the force-tracking runs, the design sweep), so each
    # process keeps to one BLAS thread unless the user chose a number (read when numpy loads, below).
    if "numpy" not in sys.modules and not any(os.environ.get(name) for name in _THREAD_VARIABLES):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = _build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    with interrupt.handlers():  # a Ctrl-C or SIGTERM that a library swallows still stops it (core/interrupt.py)
        return _run(args, f"srl-plan {args.command}")


_PATH_OPTIONS = ("out", "params", "line", "golden", "write_golden")  # options naming a file or a folder


def _no_empty_paths(args: argparse.Namespace) -> None:
    """Refuse a path option given as an empty string (``--out ""``): it would be ignored, or mean the current folder."""
    for name in _PATH_OPTIONS:
        value = getattr(args, name, None)
        if isinstance(value, str) and not value:  # (a name of blanks is a folder like any other)
            what = "folder" if name == "out" else "file"
            raise InputError(f"--{name.replace('_', '-')} {value!r}: an empty path; give a {what}")


def _run(args: argparse.Namespace, prefix: str) -> int:
    """The command of ``args``; its exit code, errors as one line on stderr."""
    try:
        module = importlib.import_module(COMMANDS[args.command][0])
        from .core.cache_folder import check_cache_dir, max_size_bytes
        from .core.forked import available_workers

        available_workers()  # a bad $SRL_WORKERS, $SRL_CACHE_MAX_MB or $SRL_CACHE is refused before any work
        max_size_bytes()
        check_cache_dir()
        _no_empty_paths(args)
        code = int(module.run(args))
        interrupt.check()  # the command ran on past a swallowed Ctrl-C or SIGTERM: still stopped
        return code
    except SrlError as exc:
        print(f"{prefix}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): nothing more to say
        return 1
    except OSError as exc:  # the file system refused something srl-plan did not check first
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"{prefix}: error: {one_line(where + (exc.strerror or str(exc)))}", file=sys.stderr)
        return 2
    except (RecursionError, MemoryError) as exc:
        print(f"{prefix}: error: input too large or nested too deeply ({type(exc).__name__})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return _stopped(prefix, signal.SIGINT)
    except interrupt.Terminated:  # SIGTERM: unwound (compilers, children and temporary folders stopped)
        return _stopped(prefix, signal.SIGTERM)
    except Exception:
        if interrupt.requested():  # a library turned the signal's exception into another one
            return _stopped(prefix, interrupt.requested())
        raise


def _stopped(prefix: str, signum: int) -> int:
    """One line for a command stopped by ``signum``; its exit code, 128 + the signal (130, 143)."""
    print(f"{prefix}: {'terminated' if signum == signal.SIGTERM else 'interrupted'}", file=sys.stderr)
    return 128 + int(signum)


if __name__ == "__main__":
    sys.exit(main())
