"""Ctrl-C and SIGTERM stop a command, also when a library swallows them (srl_planner/core/interrupt.py)."""

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from srl_planner import cli
from srl_planner.commands import actuator
from srl_planner.core import forked, interrupt
from srl_planner.planning import compiled
from srl_planner.progress import Stages

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def installed():
    """The CLI's handlers for the test's length (from Python's own), a clear flag afterwards."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler), signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        with interrupt.handlers():
            yield
    finally:
        signal.signal(signal.SIGINT, before[0])
        signal.signal(signal.SIGTERM, before[1])
        interrupt.handled()


def _swallowed(sig=signal.SIGINT) -> None:
    """What CasADi's wrapper does with a Ctrl-C that lands in it: caught, and the work goes on."""
    try:
        signal.raise_signal(sig)  # to this thread: its handler runs at the next line, inside the try
        time.sleep(1.0)
    except BaseException:  # noqa: BLE001 - the swallowing library
        pass


@pytest.mark.parametrize("sig, raised", [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, interrupt.Terminated)])
def test_a_swallowed_signal_is_raised_again_at_the_next_stage(installed, sig, raised):
    _swallowed(sig)
    assert interrupt.requested()
    with pytest.raises(raised):
        Stages("plan", quiet=True).start("solving")


def test_without_a_signal_or_once_handled_nothing_is_raised(installed):
    Stages("plan", quiet=True).start("solving")  # no SIGINT: goes on
    _swallowed()
    interrupt.handled()  # e.g. the viewer, which stops on Ctrl-C by design
    Stages("plan", quiet=True).start("solving")
    interrupt.check()


def test_the_handlers_start_clear_and_are_put_back(installed):
    _swallowed()
    with interrupt.handlers():  # the next command of the same process (the outer block's handlers in place)
        assert not interrupt.requested()
    assert interrupt.ours(signal.getsignal(signal.SIGINT))  # the outer block's, not taken away by the inner one
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    with interrupt.handlers():
        assert interrupt.ours(signal.getsignal(signal.SIGINT)) and interrupt.ours(signal.getsignal(signal.SIGTERM))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_a_sigterm_unwinds_the_block_and_exits_143(installed, tmp_path):
    marker = tmp_path / "cleaned"
    with pytest.raises(interrupt.Terminated) as info:
        try:
            signal.raise_signal(signal.SIGTERM)
            time.sleep(1.0)
        finally:
            marker.write_text("finally ran")
    assert info.value.code == 143 and marker.exists()


def _cli_with(monkeypatch, run) -> tuple[int, str]:
    """``srl-plan actuator --json`` with ``run`` as the command: (exit code, stderr stripped)."""
    monkeypatch.setattr(actuator, "run", run)
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            rc = cli.main(["actuator", "--json"])
    finally:
        interrupt.handled()
    return rc, err.getvalue().strip()


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_a_command_that_ran_past_a_swallowed_signal_still_stops(monkeypatch, sig, code, word):
    """The command returns 0 after a library swallowed the signal: the CLI still stops (130 / 143), one line."""
    rc, err = _cli_with(monkeypatch, lambda args: _swallowed(sig) or 0)
    assert rc == code
    assert err == f"srl-plan actuator: {word}"
    assert not interrupt.ours(signal.getsignal(signal.SIGTERM))  # the CLI put the old handlers back


@pytest.mark.parametrize("sig, raised", [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, interrupt.Terminated)])
def test_a_lost_signal_while_a_source_is_written_stops_the_compilers(installed, tmp_path, monkeypatch, sig, raised):
    """The stage C is written between compiler launches (a generator): a signal lost there stops them all."""
    monkeypatch.setenv("SRL_WORKERS", "2")
    marker = tmp_path / "finished"
    slow = [sys.executable, "-c", f"import time; time.sleep(3); open({str(marker)!r}, 'w')"]

    def commands():
        yield slow
        _swallowed(sig)
        yield [sys.executable, "-c", "pass"]

    t0 = time.perf_counter()
    with pytest.raises(raised):
        compiled.run_compilers(commands())
    assert time.perf_counter() - t0 < 2.5
    time.sleep(0.1)
    assert not marker.exists()  # the slow one was stopped


def _child_signals(_):
    held = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    return signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, bool({signal.SIGTERM, signal.SIGINT} & held)


@pytest.mark.skipif(not forked._can_fork(), reason="forked children need Linux")
def test_forked_children_never_run_the_cli_handler(installed, monkeypatch):
    """A child forked under the CLI's handlers: SIGTERM's default action, SIGTERM and SIGINT no longer held back."""
    monkeypatch.setenv("SRL_WORKERS", "2")
    results = forked.fork_map(_child_signals, range(2))
    assert results[1] == (True, False)  # the forked one
    assert results[0] == (False, False)  # this process: the CLI's handler, nothing held back
    assert interrupt.ours(signal.getsignal(signal.SIGTERM))


def _leftovers(tag: str) -> list[str]:
    """Processes (other than this one) whose environment carries ``tag``."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if tag.encode() in (proc / "environ").read_bytes():
                found.append((proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()[:120])
        except OSError:
            pass
    return found


def _stopped_run(argv, cache: Path, marker: str, after_s: float, sig: int, tag: str) -> tuple[int, str, float]:
    """Run the CLI; ``after_s`` after its stderr shows ``marker``, send ``sig``; (exit code, stderr, time to exit)."""
    env = dict(os.environ, SRL_CACHE=str(cache), SRL_SIGNAL_TEST=tag, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "srl_planner.cli", *argv],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's foreground job
    )
    seen = []
    while not any(marker in line for line in seen):
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
    time.sleep(after_s)
    sent = time.monotonic()
    proc.send_signal(sig)
    err = "".join(seen) + proc.communicate(timeout=60)[1]
    return proc.returncode, err, time.monotonic() - sent


@pytest.mark.skipif(not forked._can_fork() or compiled.compiler() is None, reason="needs Linux and a C compiler")
def test_sigterm_while_compiling_leaves_no_compiler_and_no_build_folder(tmp_path):
    """A cold plan told to stop while its knot roles compile: exit 143, one line, the cache folder clean."""
    cache = tmp_path / "cache"
    tag = f"sigterm-plan-{os.getpid()}"
    argv = ["plan", "tasks/panel_hold_drilling.toml", "--json"]
    rc, err, took = _stopped_run(argv, cache, "building", 0.5, signal.SIGTERM, tag)
    assert rc == 143, (rc, err)
    assert err.strip().splitlines()[-1] == "srl-plan plan: terminated"
    assert took < 5.0
    assert not _leftovers(tag)
    assert not [p.name for p in cache.glob(".build-*")]


@pytest.mark.skipif(not forked._can_fork(), reason="needs Linux")
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stopped_sweep_stops_its_workers_at_once(tmp_path, sig, code):
    """``explore --workers 2`` (a cold sweep of the task library, about 40 s) stopped 0.5 s in: done within seconds."""
    tag = f"stopped-sweep-{sig}-{os.getpid()}"
    argv = ["explore", "--workers", "2", "--json"]
    rc, err, took = _stopped_run(argv, tmp_path / "cache", "designs x", 0.5, sig, tag)
    assert rc == code, err
    assert took < 8.0
    time.sleep(0.5)
    assert not _leftovers(tag)
    assert json.dumps(err).count("Traceback") == 0


@pytest.mark.parametrize("sig, raised", [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, interrupt.Terminated)])
def test_a_signal_inside_the_solver_is_reported_as_the_signal(installed, sig, raised):
    """CasADi runs the handler inside the solve and returns ``SystemError`` (exception set): the signal instead."""
    import casadi as ca

    from srl_planner.planning import solve

    x = ca.SX.sym("x")
    solver = ca.nlpsol("tiny", "ipopt", {"x": x, "f": (x - 1.0) ** 2}, {"print_time": False, "ipopt.print_level": 0})
    buffered = solve._SolverBuffer(solver)

    def evaluate():  # what CasADi's buffer does when the handler raises inside its signal check
        try:
            signal.raise_signal(sig)
            time.sleep(1.0)
        except BaseException as exc:  # noqa: BLE001
            raise SystemError("_function_buffer_eval returned a result with an exception set") from exc

    buffered.evaluate = evaluate
    values = tuple(np.zeros(solver.nnz_in(i)) for i in buffered.inputs)
    with pytest.raises(raised):
        buffered.call(values)
    interrupt.handled()
    buffered.evaluate = lambda: (_ for _ in ()).throw(SystemError("not a signal"))
    with pytest.raises(SystemError):  # without a signal: the error as it was
        buffered.call(values)


def test_a_signal_turned_into_another_error_by_a_library_still_stops(monkeypatch):
    def run(args):
        _swallowed(signal.SIGTERM)
        raise RuntimeError("a library's own error after it caught the signal")

    rc, err = _cli_with(monkeypatch, run)
    assert rc == 143 and err == "srl-plan actuator: terminated"


def test_terminated_crosses_a_pipe():
    """A child's Terminated comes back whole: pickled, or made without ``__init__`` (tblib's pickling, Dask's)."""
    import pickle

    back = pickle.loads(pickle.dumps(interrupt.Terminated()))
    assert isinstance(back, SystemExit) and back.code == 143, (type(back), back.args)
    assert interrupt.Terminated.__new__(interrupt.Terminated).code == 143
    tblib = pytest.importorskip("tblib.pickling_support")
    tblib.install(interrupt.Terminated())
    assert pickle.loads(pickle.dumps(interrupt.Terminated())).code == 143
