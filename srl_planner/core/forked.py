"""Independent calls run side by side in forked processes, results in order.

:func:`fork_map` computes ``[fn(item) for item in items]`` with the calls after the first in
child processes forked from this one, and the first in this process meanwhile. A forked child
starts with this process's memory (built plants, loaded solvers, tuned gains), so nothing is
rebuilt and neither ``fn`` nor the items need to be picklable; only the results travel back,
pickled through a pipe. Each call is the same code on the same data in either place, so the
results are the same to the last bit as in-process (tested).

It runs in-process instead where forking is not possible or not worth it: not Linux (Windows has
no ``os.fork``; on macOS a fork without exec is unsafe), a daemonic process, one CPU available,
one item, or ``$SRL_WORKERS`` set to 1 (the design sweep's pool workers set it). A child that
dies without a result (killed, out of memory) or whose result cannot be pickled has its call run
again here; an exception raised in a child is raised here. What a child prints is flushed before
it leaves.

:func:`standby` forks one child now for a call whose argument is not known yet: the child runs
``prepare()`` at once (e.g. imports and tunings the call will need) while this process works on,
then waits for the argument; :meth:`Standby.result` sends it (pickled) and returns ``fn(item)``,
under the same rules (an exception raised there is raised here; a child that dies, or whose
result cannot be pickled, has the call run here). When the call is not wanted,
:meth:`Standby.prepared` takes what ``prepare()`` returned (the work is not lost) and
:meth:`Standby.cancel` stops the child, which unwinds before it leaves.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import signal
import sys
import typing
import weakref
from collections.abc import Callable, Iterable

from .errors import InputError
from .interrupt import ours

__all__ = ["WORKERS_ENV", "available_workers", "cpu_count", "fork_map", "Standby", "standby", "die_with"]

WORKERS_ENV = "SRL_WORKERS"  # processes a command may use at once (default: the CPUs available)


def available_workers() -> int:
    """Processes that may run at once: ``$SRL_WORKERS`` if set, else the CPUs this process may use.

    Raises:
        InputError: ``$SRL_WORKERS`` is not an integer >= 1.
    """
    text = os.environ.get(WORKERS_ENV)
    if text is not None and text.strip():
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise InputError(f"${WORKERS_ENV} = {text!r} must be an integer >= 1 (processes at once)")
        return value
    return cpu_count()


def cpu_count() -> int:
    """The CPUs this process may use (its affinity mask where there is one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _can_fork() -> bool:
    if not (hasattr(os, "fork") and sys.platform.startswith("linux")):  # macOS: fork without exec is unsafe
        return False
    import multiprocessing

    return not multiprocessing.current_process().daemon


def fork_map(fn: Callable, items: Iterable) -> list:
    """``[fn(item) for item in items]``, the calls after the first in forked children (module docstring).

    At most :func:`available_workers` processes run at once, this one included, except that up to
    twice that many calls all run at once: calls of equal length then share the CPUs evenly (three
    on two CPUs take the time of 1.5 calls, not of 2).
    """
    items = list(items)
    cpus = available_workers()
    workers = len(items) if cpus > 1 and len(items) <= 2 * cpus else min(cpus, len(items))
    if workers <= 1 or not _can_fork():
        return [fn(item) for item in items]
    results: list = [None] * len(items)
    pending = list(range(1, len(items)))
    running: dict[int, tuple[int, int]] = {}  # pid -> (item index, read end of its pipe)
    try:
        for _ in range(workers - 1):
            _start(fn, items, pending.pop(0), running)
        results[0] = fn(items[0])
        while running:
            pid, (index, fd) = next(iter(running.items()))
            del running[pid]  # _collect reaps it and closes its pipe, whatever happens
            results[index] = _collect(fn, items[index], pid, fd)
            if pending:
                _start(fn, items, pending.pop(0), running)
    finally:
        for pid, (_, fd) in running.items():  # an exception here: stop the children still running
            _stop(pid, fd)
    return results


def _start(fn: Callable, items: list, index: int, running: dict) -> None:
    read_fd, write_fd = os.pipe()
    _flush()
    parent = os.getpid()
    pid = _fork()
    if pid == 0:  # the child: compute, send, and leave without running this process's exit handlers
        try:
            _default_stop()  # a standby child's or the CLI's handler is not this child's
            _release_stop()
            os.close(read_fd)
            die_with(parent)
            _serve(lambda: fn(items[index]), write_fd)
        finally:
            os._exit(1)
    os.close(write_fd)
    running[pid] = (index, read_fd)


def _serve(call: Callable[[], object], write_fd: int) -> typing.NoReturn:
    """In a child: send ``(True, call())`` or ``(False, exception)`` through ``write_fd`` and leave.

    Leaves without running this process's exit handlers. A result that cannot be pickled is not
    sent (exit status 1): the parent runs the call itself. A standby child told to stop
    (:class:`_Stopped`) sends nothing.
    """
    status = 0
    try:
        try:
            sent = (True, call())
        except _Stopped:
            raise
        except BaseException as exc:  # noqa: BLE001 - sent to the parent, raised there
            sent = (False, exc)
        payload = pickle.dumps(sent, protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(write_fd, "wb") as out:
            out.write(payload)
    except BaseException:  # noqa: BLE001 - nothing sent: the parent runs the call itself
        status = 1
    finally:
        _flush()  # what the call printed: os._exit does not flush it
        os._exit(status)


class _Stopped(BaseException):
    """Raised in a standby child by SIGTERM: it unwinds (its locks, files and own children) and leaves."""


_UNWIND = [False]  # in a standby child: whether a SIGTERM now unwinds (else the child leaves at once)


def _on_stop(signum, frame) -> None:
    """A standby child's SIGTERM: unwind inside prepare, the item's read and the call; elsewhere leave now.

    The child leaves within :data:`STOP_WAIT_S` whatever it runs (SIGALRM's default action), also
    when no parent is left to kill it.
    """
    if not _UNWIND[0]:
        os._exit(1)
    _UNWIND[0] = False  # a second signal while unwinding: leave at once
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(max(1, math.ceil(STOP_WAIT_S)))
    raise _Stopped


@contextlib.contextmanager
def _unwinding():
    """Where a SIGTERM raises :class:`_Stopped` in a standby child (its ``finally`` blocks then run)."""
    _UNWIND[0] = True
    try:
        yield
    finally:
        _UNWIND[0] = False


STOP_WAIT_S = 2.0  # [s] how long a standby child told to stop may take to unwind before it is killed
_PREPARED = 0  # an item of this length asks a standby child for what it prepared


class Standby:
    """A child forked by :func:`standby`: it runs ``prepare()`` at once, then waits for its item.

    Exactly one of :meth:`result`, :meth:`prepared` and :meth:`cancel` ends it (the others then
    raise; :meth:`cancel` does nothing). Told to stop (SIGTERM), the child unwinds where it runs
    ``prepare``, the call or waits for its item (a ``try``/``finally`` or ``with`` it is in runs,
    e.g. a library's lock file is removed, and its own children are stopped) and leaves, at most
    :data:`STOP_WAIT_S` later (then killed, by this process or by its own alarm); the same when
    this process exits without ending it (a finalizer) or dies (``PR_SET_PDEATHSIG``).

    Raises:
        OSError: the fork failed (:func:`standby` returns ``None`` instead).
    """

    def __init__(self, prepare: Callable[[], object], fn: Callable):
        self._fn = fn
        fds: list[int] = []  # item (read, write), result (read, write)
        try:
            fds.extend(os.pipe())
            fds.extend(os.pipe())
            _flush()
            parent = os.getpid()
            pid = _fork()
        except OSError:
            for fd in fds:
                os.close(fd)
            raise
        if pid == 0:
            try:
                os.close(fds[1])
                os.close(fds[2])
                _standby_child(prepare, fn, fds[0], fds[3], parent)
            finally:
                os._exit(1)
        os.close(fds[0])
        os.close(fds[3])
        self._pid: int | None = pid
        self._item_fd, self._result_fd = fds[1], fds[2]
        self._finalizer = weakref.finalize(self, _stop_gently, pid, (self._item_fd, self._result_fd))

    def _take(self) -> int:
        if self._pid is None:
            raise RuntimeError("this standby call was already used or cancelled")
        pid, self._pid = self._pid, None
        self._finalizer.detach()
        return pid

    def _send(self, pid: int, payload: bytes) -> None:
        """``payload`` to the child, its length first (another child of this process may hold the pipe too)."""
        try:
            with os.fdopen(self._item_fd, "wb") as pipe:
                pipe.write(len(payload).to_bytes(8, "little") + payload)
        except BrokenPipeError:  # the child is gone: nothing will be read back
            pass
        except BaseException:
            _stop_gently(pid, (self._result_fd,))
            raise

    def _collect(self, fn: Callable, item, pid: int):
        return _collect(fn, item, pid, self._result_fd, stop=lambda: _stop_gently(pid, ()))

    def result(self, item):
        """``fn(item)``: computed by the child (``item`` pickled to it), or here if the child cannot.

        An exception raised by the call in the child is raised here; an item that cannot be
        pickled has the call run here.
        """
        pid = self._take()
        try:
            payload = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - an item that cannot be pickled: the call runs here
            _stop_gently(pid, (self._item_fd, self._result_fd))
            return self._fn(item)
        self._send(pid, payload)  # never empty: an empty item asks for what was prepared
        return self._collect(self._fn, item, pid)

    def prepared(self):
        """What ``prepare()`` returned, once the child has it (waited for), the call not wanted; or ``None``.

        ``None`` also when ``prepare()`` raised an exception, or the child died or could not send it.
        """
        pid = self._take()
        self._send(pid, b"")
        try:
            return self._collect(lambda item: None, None, pid)
        except Exception:  # noqa: BLE001 - prepare raised: nothing prepared
            return None

    def cancel(self) -> None:
        """Stop the child (it unwinds first, see the class); nothing if it was already ended."""
        if self._pid is None:
            return
        _stop_gently(self._take(), (self._item_fd, self._result_fd))


def _default_stop() -> None:
    """SIGTERM's default action again in a child: a standby child's handler or the CLI's is not its own."""
    handler = signal.getsignal(signal.SIGTERM)
    if handler is _on_stop or ours(handler):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _UNWIND[0] = False


_HELD = [None]  # the signal mask before _fork held SIGTERM and SIGINT back (restored by the child, _release_stop)


def _fork() -> int:
    """``os.fork()`` with SIGTERM and SIGINT held back in the child until it is in its ``try`` (:func:`_release_stop`).

    The parent's handlers raise (the CLI's, :mod:`.interrupt`; Python's own for SIGINT): in the
    child, before its first lines (inside a ``try`` that ends in ``os._exit``) set its own, that
    would run this process's stack above the fork. The parent gets its mask back whatever happens,
    also when a handler raises between the calls (``pthread_sigmask`` itself runs the handlers of
    signals already pending): a signal held meanwhile is then handled.
    """
    before = signal.pthread_sigmask(signal.SIG_BLOCK, ())  # the mask now; a handler raising here changed nothing
    pid = -1
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT})
        pid = os.fork()
    finally:
        if pid == 0:
            _HELD[0] = before
        else:
            signal.pthread_sigmask(signal.SIG_SETMASK, before)
    return pid


def _release_stop() -> None:
    """In a child of :func:`_fork`, inside its ``try``, its SIGTERM handler set: the mask of before the fork again."""
    if _HELD[0] is not None:
        held, _HELD[0] = _HELD[0], None
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _standby_child(prepare: Callable[[], object], fn: Callable, item_fd: int, result_fd: int, parent: int):
    """A standby child's life: prepare, read the item's length, then send the call's or prepare's result.

    Never returns: the parent's stack above the fork is not this process's to run.
    """
    try:
        signal.signal(signal.SIGTERM, _on_stop)
        _release_stop()
        die_with(parent, signal.SIGTERM)  # the parent gone: unwind as when told to stop
        try:
            with _unwinding():
                prepared = (True, prepare())
        except _Stopped:
            raise
        except BaseException as exc:  # noqa: BLE001 - the call meets the failure again (and raises it)
            prepared = (False, exc)
        with _unwinding(), os.fdopen(item_fd, "rb") as pipe:
            header = pipe.read(8)
            size = int.from_bytes(header, "little") if len(header) == 8 else -1
            payload = pipe.read(size) if size > 0 else b""
        if size == _PREPARED:
            ok, value = prepared

            def what_was_prepared():
                if not ok:
                    raise value
                return value

            _serve(what_was_prepared, result_fd)
        if size < 0 or len(payload) != size:  # the pipe closed without an item: not wanted
            _flush()
            os._exit(0)

        def call():
            with _unwinding():
                return fn(pickle.loads(payload))

        _serve(call, result_fd)
    finally:  # told to stop, or the parent is gone: leave
        os._exit(1)


def _stop_gently(pid: int, fds: tuple[int, ...]) -> None:
    """Close ``fds``, tell the standby child ``pid`` to stop (SIGTERM), reap it; kill it after :data:`STOP_WAIT_S`."""
    import time

    for fd in fds:
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        os.kill(pid, signal.SIGTERM)
    except OSError:
        pass
    deadline = time.monotonic() + STOP_WAIT_S
    while True:
        try:
            done, _ = os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            return
        if done:
            return
        if time.monotonic() > deadline:
            break
        time.sleep(0.01)
    _stop(pid, None)


def standby(prepare: Callable[[], object], fn: Callable) -> Standby | None:
    """A :class:`Standby` child for ``fn``, preparing with ``prepare()``; ``None`` where it would not pay or fails.

    ``None`` where :func:`fork_map` runs in-process (not Linux, a daemonic process, one worker),
    or when the fork fails: the caller then runs ``prepare`` and ``fn`` itself.
    """
    if available_workers() <= 1 or not _can_fork():
        return None
    try:
        return Standby(prepare, fn)
    except OSError:
        return None


def die_with(parent: int, sig: int | None = None) -> None:
    """Have the kernel send this child ``sig`` (SIGKILL) when its parent dies (Linux ``PR_SET_PDEATHSIG``)."""
    try:
        _c_library().prctl(1, int(signal.SIGKILL if sig is None else sig), 0, 0, 0)  # 1: PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001 - no prctl (not Linux; ctypes cannot load the C library): nothing to ask
        return
    if os.getppid() != parent:  # the parent died before the request: leave now
        os._exit(1)


def _flush() -> None:
    """Flush Python's streams and C's (solvers print through C's stdio).

    Before a fork, so that a child does not inherit (and print again) what is still buffered;
    in a child before it leaves, since ``os._exit`` flushes neither.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: nothing to keep
            pass
    try:
        _c_library().fflush(None)  # fflush(NULL): every C output stream
    except (OSError, AttributeError):
        pass


_LIBC: list = []


def _c_library():
    if not _LIBC:
        import ctypes

        _LIBC.append(ctypes.CDLL(None))
    return _LIBC[0]


def _collect(fn: Callable, item, pid: int, fd: int, stop: Callable[[], None] | None = None):
    try:
        with os.fdopen(fd, "rb") as pipe:
            payload = pipe.read()
    except BaseException:  # interrupted while reading: stop the child (its pipe is closed)
        if stop is None:
            _stop(pid, None)
        else:
            stop()
        raise
    os.waitpid(pid, 0)
    try:
        ok, value = pickle.loads(payload)
    except Exception:  # noqa: BLE001 - the child died before sending its result: compute it here
        return fn(item)
    if not ok:
        raise value
    return value


def _stop(pid: int, fd: int | None) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except OSError:
        pass
    if fd is not None:
        try:
            os.close(fd)
        except OSError:
            pass
