"""Independent calls in forked processes (srl_planner.core.forked): the in-process results, in order."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from srl_planner.core.errors import InputError
from srl_planner.core.forked import WORKERS_ENV, available_workers, fork_map, standby

PARENT = os.getpid()
FORKS = hasattr(os, "fork") and sys.platform.startswith("linux")  # where fork_map forks
needs_fork = pytest.mark.skipif(not FORKS, reason="fork_map runs every call in-process here (not Linux)")


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def test_results_come_back_in_order_from_children(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "3")
    out = fork_map(_square_and_pid, range(7))
    assert [v for v, _ in out] == [x * x for x in range(7)]
    pids = {pid for _, pid in out}
    if FORKS:
        assert out[0][1] == PARENT and len(pids) > 1  # the first here, the others in children
    monkeypatch.setenv(WORKERS_ENV, "1")
    assert {pid for _, pid in fork_map(_square_and_pid, range(4))} == {PARENT}


def test_a_child_sends_the_same_bits_as_in_process(monkeypatch):
    """Closures over unpicklable state work (the child has this process's memory); arrays are bitwise equal."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((40, 40))
    state = {"A": A, "f": lambda v: np.tanh(A @ v)}  # a lambda: not picklable, never sent

    def work(seed: int) -> np.ndarray:
        v = np.random.default_rng(seed).standard_normal(40)
        for _ in range(50):
            v = state["f"](v) + 0.1 * v
        return v

    monkeypatch.setenv(WORKERS_ENV, "2")
    forked = fork_map(work, range(5))
    monkeypatch.setenv(WORKERS_ENV, "1")
    here = fork_map(work, range(5))
    for a, b in zip(forked, here, strict=True):
        assert np.array_equal(a, b)


def test_an_exception_in_a_child_is_raised_here(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")

    def fail_on_two(x: int) -> int:
        if x == 2:
            raise ValueError(f"item {x} is bad")
        return x

    with pytest.raises(ValueError, match="item 2 is bad"):
        fork_map(fail_on_two, range(4))


@needs_fork
def test_a_child_that_dies_without_a_result_has_its_call_run_here(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")

    def die_in_a_child(x: int) -> tuple[int, int]:
        if os.getpid() != PARENT:
            os._exit(7)  # killed before it sends anything
        return x + 1, os.getpid()

    assert fork_map(die_in_a_child, range(3)) == [(1, PARENT), (2, PARENT), (3, PARENT)]


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5"])
def test_a_bad_worker_count_is_refused_naming_the_variable(monkeypatch, value):
    monkeypatch.setenv(WORKERS_ENV, value)
    with pytest.raises(InputError, match=f"SRL_WORKERS = '{value}' must be an integer >= 1"):
        available_workers()


def test_the_default_is_the_cpus_available(monkeypatch):
    monkeypatch.delenv(WORKERS_ENV, raising=False)
    assert available_workers() >= 1


@needs_fork
def test_a_child_that_raised_is_not_killed_or_closed_again_once_reaped(monkeypatch):
    """After a child's exception is raised here, its (reaped) pid gets no signal and its fd no second close."""
    monkeypatch.setenv(WORKERS_ENV, "2")
    reaped, late_kills, closed = set(), [], []
    real_waitpid, real_kill, real_close = os.waitpid, os.kill, os.close

    def waitpid(pid, options):
        out = real_waitpid(pid, options)
        reaped.add(pid)
        return out

    def kill(pid, sig):
        if pid in reaped:
            late_kills.append(pid)  # this pid may belong to another process by now
        return real_kill(pid, sig)

    def close(fd):
        closed.append(fd)
        return real_close(fd)

    def fail_on_one(x: int) -> int:
        if x == 1:
            raise ValueError("item 1 is bad")
        return x

    monkeypatch.setattr(os, "waitpid", waitpid)
    monkeypatch.setattr(os, "kill", kill)
    monkeypatch.setattr(os, "close", close)
    with pytest.raises(ValueError, match="item 1 is bad"):
        fork_map(fail_on_one, range(2))
    monkeypatch.undo()
    assert late_kills == []
    assert len(closed) == len(set(closed)), closed  # the pipe's read end was closed by the reader already


@needs_fork
def test_what_a_child_prints_is_not_lost(tmp_path):
    """A child's buffered stdout reaches the stream (os._exit does not flush it)."""
    import subprocess
    import sys

    code = (
        "from srl_planner.core.forked import fork_map\n"
        "def f(x):\n"
        "    print(f'item {x}')\n"
        "    return x\n"
        "fork_map(f, range(3))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    env[WORKERS_ENV] = "3"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert sorted(out.split()) == sorted("item 0 item 1 item 2".split()), out


@needs_fork
def test_what_a_child_prints_through_c_is_not_lost_nor_printed_twice():
    """Solvers print through C's stdio, fully buffered into a pipe: a child's lines arrive, the parent's once."""
    import subprocess

    code = (
        "import ctypes\n"
        "from srl_planner.core.forked import fork_map\n"
        "libc = ctypes.CDLL(None)\n"
        "libc.printf(b'parent before\\n')\n"  # still in C's buffer when the children fork
        "def f(x):\n"
        "    libc.printf(b'c item %d\\n', x)\n"
        "    return x\n"
        "fork_map(f, range(3))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # it unbuffers C's stdio too
    env[WORKERS_ENV] = "3"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert sorted(out.splitlines()) == ["c item 0", "c item 1", "c item 2", "parent before"], out


def test_a_result_that_cannot_be_pickled_is_computed_here(monkeypatch):
    """As in-process: only a picklable result travels back; another is computed in this process."""
    monkeypatch.setenv(WORKERS_ENV, "2")
    out = fork_map(lambda x: lambda: (x, os.getpid()), range(3))  # a lambda: not picklable
    assert [f()[0] for f in out] == [0, 1, 2]


@needs_fork
def test_children_do_not_outlive_a_killed_parent(tmp_path):
    """SIGTERM to the parent while its children work: the kernel stops them too (no orphan keeps running)."""
    import signal
    import subprocess
    import time

    script = tmp_path / "parent.py"
    pid_file = tmp_path / "child.pid"
    script.write_text(
        "import os, time\n"
        "from srl_planner.core.forked import fork_map\n"
        "def work(i):\n"
        f"    if i == 1: open({str(pid_file)!r}, 'w').write(str(os.getpid()))\n"
        "    time.sleep(60)\n"
        "fork_map(work, range(2))\n"
    )
    parent = subprocess.Popen([sys.executable, str(script)], env={**os.environ, WORKERS_ENV: "2"})
    try:
        deadline = time.monotonic() + 30.0
        while not (pid_file.exists() and pid_file.read_text()) and time.monotonic() < deadline:
            time.sleep(0.05)
        child = int(pid_file.read_text())
        parent.send_signal(signal.SIGTERM)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            if Path(f"/proc/{child}/stat").exists() and Path(f"/proc/{child}/stat").read_text().split()[2] == "Z":
                break  # a zombie waiting for init to reap it: no longer running
            time.sleep(0.05)
        else:
            os.kill(child, signal.SIGKILL)
            pytest.fail("the child kept running after its parent was killed")
    finally:
        if parent.poll() is None:
            parent.kill()


# -- standby: one call prepared in a child while this process works on ---------------------------------

_PREPARED: list = []


def _prepare() -> None:
    _PREPARED.append(os.getpid())  # in the child's memory only


def _with_what_was_prepared(x: int) -> tuple[int, int, list]:
    return x * x, os.getpid(), list(_PREPARED)


@needs_fork
def test_a_standby_child_prepares_at_once_then_runs_the_call_on_the_item_sent(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")
    child = standby(_prepare, _with_what_was_prepared)
    assert child is not None
    value, pid, prepared = child.result(7)
    assert value == 49 and pid != PARENT and prepared == [pid]  # the call saw what the same child prepared
    assert _PREPARED == []  # nothing was prepared here
    with pytest.raises(RuntimeError, match="already used"):
        child.result(7)


@needs_fork
def test_a_standby_call_sends_the_same_bits_and_raises_here_what_it_raised(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")

    def work(seed: int) -> np.ndarray:
        if seed < 0:
            raise ValueError(f"seed {seed} is bad")
        v = np.random.default_rng(seed).standard_normal(40)
        return np.tanh(np.outer(v, v) @ v)

    assert np.array_equal(standby(lambda: None, work).result(3), work(3))
    with pytest.raises(ValueError, match="seed -1 is bad"):
        standby(lambda: None, work).result(-1)


@needs_fork
def test_a_standby_child_that_dies_has_its_call_run_here(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")

    def die() -> None:
        os._exit(3)  # in prepare: the item's pipe then has no reader

    def die_in_the_call(x: int) -> tuple[int, int]:
        if os.getpid() != PARENT:
            os._exit(3)
        return x + 1, os.getpid()

    assert standby(die, lambda x: (x + 1, os.getpid())).result(1) == (2, PARENT)
    assert standby(lambda: None, die_in_the_call).result(1) == (2, PARENT)
    big = np.arange(200_000.0)  # larger than a pipe's buffer: the write meets the dead reader
    assert standby(die, lambda x: float(x.sum())).result(big) == float(big.sum())


def _reaped(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True  # no such child any more
    return False


def _unwinding(marker: Path):
    """A prepare (or call) that waits, and writes ``marker`` when it unwinds."""

    def wait(*_):
        import time

        try:
            time.sleep(30.0)
        finally:
            marker.write_text("unwound")

    return wait


@needs_fork
def test_a_cancelled_standby_child_unwinds_and_is_gone_and_a_single_worker_gets_none(tmp_path, monkeypatch):
    import time

    from srl_planner.core import forked

    monkeypatch.setenv(WORKERS_ENV, "2")
    marker = tmp_path / "unwound"
    child = standby(_unwinding(marker), _with_what_was_prepared)
    pid = child._pid
    time.sleep(0.3)  # [s] the child is in prepare
    t0 = time.perf_counter()
    child.cancel()
    assert time.perf_counter() - t0 < forked.STOP_WAIT_S  # it left on its own, not killed after the wait
    assert marker.read_text() == "unwound"  # its finally ran (a library's lock file, its own children)
    assert _reaped(pid)
    child.cancel()  # a second cancel does nothing
    with pytest.raises(RuntimeError, match="already used or cancelled"):
        child.result(1)
    monkeypatch.setenv(WORKERS_ENV, "1")
    assert standby(_prepare, _with_what_was_prepared) is None


@needs_fork
def test_a_standby_not_given_an_item_sends_what_it_prepared(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")
    prepared = standby(lambda: {"pid": os.getpid()}, _with_what_was_prepared).prepared()
    assert prepared["pid"] != PARENT

    def fail():
        raise ValueError("no gains")

    assert standby(fail, _with_what_was_prepared).prepared() is None  # prepare raised: nothing prepared
    assert standby(lambda: os._exit(3), _with_what_was_prepared).prepared() is None  # the child died


@needs_fork
def test_a_standby_interrupted_while_it_computes_stops_its_child_which_unwinds(tmp_path, monkeypatch):
    import signal

    monkeypatch.setenv(WORKERS_ENV, "2")
    marker = tmp_path / "unwound"
    child = standby(lambda: None, _unwinding(marker))
    pid = child._pid

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.5)  # Ctrl-C while the child computes
        with pytest.raises(KeyboardInterrupt):
            child.result(1)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    assert marker.read_text() == "unwound" and _reaped(pid)


@needs_fork
def test_a_failed_fork_gives_no_standby_and_leaks_no_descriptor(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")

    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    before = len(os.listdir("/proc/self/fd"))
    monkeypatch.setattr(os, "fork", no_fork)
    assert standby(_prepare, _with_what_was_prepared) is None
    assert len(os.listdir("/proc/self/fd")) == before


@needs_fork
def test_a_standby_dropped_unused_is_stopped(monkeypatch):
    import gc

    monkeypatch.setenv(WORKERS_ENV, "2")
    child = standby(lambda: None, _with_what_was_prepared)
    pid = child._pid
    del child
    gc.collect()
    assert _reaped(pid)


@needs_fork
def test_a_standby_call_neither_waits_for_another_holder_of_its_pipe_nor_needs_a_picklable_item(monkeypatch):
    """A child forked after the standby holds its pipe's write end: the item still arrives (its length first)."""
    import time

    monkeypatch.setenv(WORKERS_ENV, "2")
    child = standby(lambda: None, _with_what_was_prepared)
    other = os.fork()
    if other == 0:  # e.g. a tracking run forked meanwhile: it holds every pipe of this process
        time.sleep(5.0)
        os._exit(0)
    try:
        t0 = time.perf_counter()
        value, pid, _ = child.result(4)
        assert value == 16 and pid != PARENT and time.perf_counter() - t0 < 4.0
    finally:
        os.kill(other, 9)
        os.waitpid(other, 0)
    unpicklable = standby(lambda: None, lambda f: (f(), os.getpid()))
    assert unpicklable.result(lambda: 3) == (3, PARENT)


@needs_fork
def test_a_standby_child_stopped_outside_its_work_never_runs_the_callers_code(tmp_path, monkeypatch):
    """A SIGTERM before the child prepares (while it sets up): it leaves at once, never unwinding into the caller."""
    import signal
    import time

    from srl_planner.core import forked

    monkeypatch.setenv(WORKERS_ENV, "2")
    marker = tmp_path / "escaped"
    real = forked.die_with

    def slow_die_with(parent, sig=None):
        real(parent, sig)
        time.sleep(0.5)  # [s] the window: after the handler is set, before prepare

    monkeypatch.setattr(forked, "die_with", slow_die_with)
    try:
        child = standby(lambda: None, lambda x: x)
    finally:
        if os.getpid() != PARENT:  # this test's code, run by the child: must never happen
            marker.write_text("escaped")
            os._exit(0)
    pid = child._pid
    time.sleep(0.2)
    os.kill(pid, signal.SIGTERM)
    _, status = os.waitpid(pid, 0)
    child.cancel()  # already reaped: nothing to do
    assert not marker.exists()
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 1
